"""Reading single members of the corpus archives in tests (streamed, never unpacked)."""

from __future__ import annotations

import tarfile
from functools import cache
from pathlib import Path

from amd.data.corpus import data_dir

DATA = data_dir()


def archive(rel: str) -> Path:
    path = DATA / rel
    assert path.exists(), f"corpus archive {path} not present (set AMD_DATA_DIR)"
    return path


@cache
def member(rel: str, suffix: str) -> tuple[str, str]:
    """(base name, text) of the first member of the archive whose name ends with `suffix`."""
    with tarfile.open(archive(rel), "r:xz") as tf:
        for m in tf:
            if m.isfile() and m.name.endswith(suffix):
                f = tf.extractfile(m)
                assert f is not None
                return Path(m.name).name, f.read().decode("utf-8")
    raise FileNotFoundError(f"no member *{suffix} in {rel}")
