"""`python -m amd_server`: serve with the settings from the environment (as the tests' real servers do)."""

import sys

from amd_server.clips import StorageRefused
from amd_server.model_files import ModelRefused
from amd_server.server import serve
from amd_server.settings import Settings

try:
    serve(Settings.from_env())
except (ModelRefused, StorageRefused, FileNotFoundError, ValueError) as e:
    # A refusal at start is a message naming what to fix, not a traceback; no port has been bound yet.
    print(f"amd_server: error: {e}", file=sys.stderr)
    sys.exit(2)
