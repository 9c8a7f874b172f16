"""The one model version this server runs, and the files the studio downloads to run it in the browser.

At start the model directory is checked with `amd.export.check_model_dir` (every manifest hash and size, no
ONNX external data, no NaN/Inf tensor: RELIABILITY.md M1-M3); a failure stops the server with the file named.
The files are then held in memory and served from there, so the bytes a browser gets are the bytes whose
hashes were verified, even if the directory changes afterwards; their sha384 (SRI form) is what
`GET /api/models` lists. The text encoder (int8 MiniLM) and its tokenizer come from the installed pip
packages, found through `amd.text_encoder`'s resource helpers, and are hashed here at start.
"""

from __future__ import annotations

import base64
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .settings import REPO_ROOT

ONNX_MEDIA_TYPE = "application/octet-stream"
JSON_MEDIA_TYPE = "application/json"
IMMUTABLE = "public, max-age=31536000, immutable"  # a version's files never change: its name is their hash
MODELS_ROOT = REPO_ROOT / "models"
# The files of a version the studio fetches (manifest.json itself is part of GET /api/models).
VERSION_FILES = ("denoiser.onnx", "duration.onnx", "stats.json", "skeleton.json")
TEXT_FILES = {"text_encoder.onnx": "model.onnx", "tokenizer.json": "tokenizer.json"}  # listed name -> URL name


class ModelRefused(RuntimeError):
    """The model directory cannot be served: the server does not start."""


@dataclass(frozen=True)
class ServedFile:
    data: bytes
    media_type: str
    sha384: str

    @staticmethod
    def of(data: bytes, name: str) -> ServedFile:
        sri = "sha384-" + base64.b64encode(hashlib.sha384(data).digest()).decode("ascii")
        return ServedFile(data, ONNX_MEDIA_TYPE if name.endswith(".onnx") else JSON_MEDIA_TYPE, sri)


def default_model_dir(root: Path = MODELS_ROOT) -> Path:
    """`models/<version>` as `models/current.json` names it."""
    current = root / "current.json"
    try:
        version = json.loads(current.read_text())["version"]
    except FileNotFoundError as e:
        raise ModelRefused(
            f"{current} not found: export a model (`amd export`) or set AMD_MODEL_DIR to a model directory"
        ) from e
    except (ValueError, KeyError, TypeError) as e:
        raise ModelRefused(f'{current} is not {{"version": "<name>"}}: fix it or set AMD_MODEL_DIR') from e
    if not isinstance(version, str) or Path(version).name != version or version.startswith("."):
        raise ModelRefused(f"{current}: version is not a plain directory name")
    return root / version


def _text_file_bytes() -> dict[str, bytes]:
    from amd import text_encoder as te

    tokenizer = te._resource(te.TOKENIZER_PACKAGE, ["model", "tokenizer.json"], te.TOKENIZER_PIP)
    return {"model.onnx": te._model_bytes(), "tokenizer.json": tokenizer.read_bytes()}  # sha256 pinned by _model_bytes


class ModelFiles:
    """The loaded version: its manifest and every file the studio may fetch, by URL path."""

    def __init__(self, model_dir: Path) -> None:
        from amd.export import check_model_dir

        try:
            manifest = check_model_dir(model_dir)
        except (OSError, ValueError) as e:
            raise ModelRefused(f"model {model_dir} refused: {e}") from e
        version = manifest.get("version")
        if not isinstance(version, str) or not version or Path(version).name != version:
            raise ModelRefused(f"model {model_dir}: manifest.json has no plain version name")
        self.model_dir = model_dir
        self.version: str = version
        self.manifest: dict[str, Any] = manifest
        self.files: dict[str, ServedFile] = {}  # URL path -> file
        self.listing: dict[str, dict[str, Any]] = {}  # name -> {url, bytes, sha384}
        # vocabulary.json (issue 8) when the export has it; older exports are served without
        for name in [n for n in (*VERSION_FILES, "vocabulary.json") if n in manifest["files"]]:
            data = (model_dir / name).read_bytes()
            served = ServedFile.of(data, name)
            if served.sha384 != manifest["files"][name]["sha384"]:  # changed between the check and this read
                raise ModelRefused(f"model {model_dir}: {name} changed while loading; refused")
            self._add(f"/models/{version}/{name}", name, served)
        try:
            text = _text_file_bytes()
        except RuntimeError as e:
            raise ModelRefused(f"text encoder: {e}") from e
        for name, url_name in TEXT_FILES.items():
            self._add(f"/models/text/{url_name}", name, ServedFile.of(text[url_name], name))

    def _add(self, url: str, name: str, served: ServedFile) -> None:
        self.files[url] = served
        self.listing[name] = {"url": url, "bytes": len(served.data), "sha384": served.sha384}
