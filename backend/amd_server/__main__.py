"""`python -m amd_server`: serve with the settings from the environment (as the tests' real servers do)."""

from amd_server.server import serve
from amd_server.settings import Settings

serve(Settings.from_env())
