"""The shared corpus: where it is, and every take in it as raw text with its label and frame rate.

Archives are streamed member by member (never unpacked); an AMC waits for its subject's ASF.
"""

from __future__ import annotations

import csv
import hashlib
import os
import tarfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from .labels import TakeLabel, label_bandai, label_cmu_action, label_cmu_dance

REPO_ROOT = Path(__file__).resolve().parents[3]

ARCHIVES = (
    "bandai-namco/dataset-1.tar.xz",
    "bandai-namco/dataset-2.tar.xz",
    "cmu-dance/asf-amc.tar.xz",
    "cmu-dance/cgspeed-bvh.tar.xz",
    "cmu-dance/max-bvh.tar.xz",
    "cmu-actions/asf-amc.tar.xz",
    "cmu-actions/takes.csv",
)

# cmu-dance/README.md, "True frame rates": the salsa subjects and the Macarena are 60 Hz, the rest 120.
CMU_DANCE_60HZ = ("60_", "61_", "143_35")
# The one take present twice (AMC and cgspeed BVH): the BVH is converted as a format check only.
DUPLICATE_FORMAT_TAKES = {"cgspeed-bvh/05_03.bvh": "05_03"}


def data_dir() -> Path:
    """`AMD_DATA_DIR`, else `../shared/data` beside the repository."""
    env = os.environ.get("AMD_DATA_DIR")
    return Path(env) if env else REPO_ROOT.parent / "shared" / "data"


@dataclass(frozen=True)
class RawTake:
    source: str  # "bandai" | "cmu-dance" | "cmu-actions"
    name: str  # file name inside its archive, e.g. "dataset-2_walk_normal_001.bvh", "05_03.amc"
    fmt: str  # "bvh" | "amc"
    text: str
    asf_text: str  # the subject's skeleton for AMC, "" for BVH
    fps: float  # true capture rate (0 = as the BVH states)
    label: TakeLabel | None  # None: calibration take, or no label (label_error says why)
    duplicate_of: str = ""
    label_error: str = ""


def _labelled(make_label: Callable[[str], TakeLabel | None], key: str) -> tuple[TakeLabel | None, str]:
    try:
        return make_label(key), ""
    except (KeyError, ValueError):
        return None, f"{key}: no label for this take in the committed tables"


def _members(archive: Path) -> Iterator[tuple[str, str]]:
    with tarfile.open(archive, "r:xz") as tf:
        for m in tf:
            if m.isfile():
                f = tf.extractfile(m)
                if f is not None:
                    yield m.name, f.read().decode("utf-8", errors="replace")


def _amc_takes(archive: Path, source: str, rates: dict[str, float]) -> Iterator[RawTake]:
    asf: dict[str, str] = {}
    waiting: dict[str, list[tuple[str, str]]] = {}

    def make(name: str, text: str, subject: str) -> RawTake:
        take = Path(name).stem
        if source == "cmu-dance":
            label, err = _labelled(label_cmu_dance, take)
            fps = 60.0 if take.startswith(CMU_DANCE_60HZ) else 120.0
        else:
            label, err = _labelled(label_cmu_action, take)
            fps = rates.get(take, 120.0)
        return RawTake(source, Path(name).name, "amc", text, asf[subject], fps, label, label_error=err)

    for name, text in _members(archive):
        base = Path(name).name
        if base.endswith(".asf"):
            subject = base[:-4]
            asf[subject] = text
            for n, t in waiting.pop(subject, []):
                yield make(n, t, subject)
        elif base.endswith(".amc"):
            subject = base.split("_")[0]
            if subject in asf:
                yield make(name, text, subject)
            else:
                waiting.setdefault(subject, []).append((name, text))
    for subject, items in waiting.items():
        for n, t in items:  # no skeleton: let the reader say so
            yield RawTake(source, Path(n).name, "amc", t, "", 120.0, None, label_error="no ASF")
        del subject


def iter_raw_takes(root: Path | None = None) -> Iterator[RawTake]:
    """Every take of the three corpus folders, in archive order."""
    root = root or data_dir()
    for ds in ("dataset-1", "dataset-2"):
        for name, text in _members(root / "bandai-namco" / f"{ds}.tar.xz"):
            if name.endswith(".bvh"):
                base = Path(name).name
                label, err = _labelled(label_bandai, base)
                yield RawTake("bandai", base, "bvh", text, "", 0.0, label, label_error=err)
    yield from _amc_takes(root / "cmu-dance" / "asf-amc.tar.xz", "cmu-dance", {})
    for arch in ("cgspeed-bvh", "max-bvh"):
        for name, text in _members(root / "cmu-dance" / f"{arch}.tar.xz"):
            if name.endswith(".bvh"):
                take = Path(name).stem
                dup = DUPLICATE_FORMAT_TAKES.get(name, "")
                label, err = _labelled(label_cmu_dance, take)
                yield RawTake("cmu-dance", Path(name).name, "bvh", text, "", 0.0, label, dup, err)
    rates = {}
    with open(root / "cmu-actions" / "takes.csv", newline="") as f:
        for row in csv.DictReader(f):
            rates[row["take"]] = float(row["rate_hz"])
    yield from _amc_takes(root / "cmu-actions" / "asf-amc.tar.xz", "cmu-actions", rates)


def corpus_hash(root: Path | None = None) -> str:
    """sha256 over every input file's bytes (about 190 MB: 0.3 s), the corpus part of the cache key."""
    root = root or data_dir()
    h = hashlib.sha256()
    for rel in ARCHIVES:
        h.update(rel.encode())
        with open(root / rel, "rb") as f:
            while chunk := f.read(1 << 22):
                h.update(chunk)
    return h.hexdigest()
