"""`amd prepare`: the corpus -> 22 joints @ 20 fps -> 263-d features, splits, windows, pairs, captions.

Output (in `.cache/prepare/<key>/`, key = hash of the corpus bytes, this package's code and CONFIG):
  motion.npz     features (ΣF, 263) float32 and canonical joints (ΣT, 22, 3) float32, per-take offsets
  index.json     takes (label, split, captions, frame ranges), windows, pairs, compound_pairs (joins.py)
  compound.npz   features (ΣF, 263) and joints (ΣT, 22, 3) float32 of the compound pairs, ranges in index.json
  stats.npz      feature mean and std of the training split (std floored)
  skeleton.json  the skeleton file (median bone lengths over the corpus)
  report.json    what `amd prepare` printed, as data
The folder is written under a temporary name and renamed when complete, so a crash leaves nothing
half-written; a second run with the same key only reads the report.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import shutil
import sys
import time
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..core.features import (
    bone_lengths_median,
    canonicalize,
    features_to_joints,
    joints_to_features,
    resample,
    uniform_skeleton,
)
from ..core.skeleton import FEATURE_SLICES, FPS, N_FEATURES, Skeleton
from .corpus import REPO_ROOT, RawTake, corpus_hash, data_dir, iter_raw_takes
from .joins import compound_pairs, print_section, report_section
from .labels import captions_for
from .mocap_errors import MocapError
from .retarget import read_amc_take, read_bvh_take


@dataclass(frozen=True)
class PrepareConfig:
    fps: int = FPS
    window_min: int = 40  # frames (2.0 s)
    window_max: int = 196  # frames (9.8 s)
    window_unit: int = 4
    test_positions: tuple[int, ...] = (5, 15)  # positions mod 20 in (content, style, hash) order
    val_positions: tuple[int, ...] = (10,)
    captions_per_take: int = 6
    heldout_captions_per_take: int = 3
    caption_seed: int = 0
    std_floor_fraction: float = 0.05  # of the median std within each feature slice


CONFIG = PrepareConfig()
# Gestures start and end standing still (bandai-namco/README.md), so a short one may be held at its end.
GESTURE_CONTENTS = ("bow", "bye", "byebye", "guide", "call", "respond", "raise-up", "wave")
CACHE_ROOT = REPO_ROOT / ".cache" / "prepare"


# The code whose behaviour shapes the output: a change to any of these makes a new cache key.
PIPELINE_CODE = (
    "core/features.py",
    "core/rotation.py",
    "core/skeleton.py",
    "data/asf_amc.py",
    "data/bvh.py",
    "data/cmu_actions_labels.csv",
    "data/corpus.py",
    "data/joins.py",
    "data/labels.py",
    "data/mocap_errors.py",
    "data/prepare.py",
    "data/retarget.py",
)


def code_hash() -> str:
    """Hash of CONFIG and the pipeline's code and committed tables."""
    h = hashlib.sha256(json.dumps(asdict(CONFIG), sort_keys=True).encode())
    pkg = Path(__file__).resolve().parents[1]
    for rel in PIPELINE_CODE:
        f = pkg / rel
        h.update(rel.encode())
        h.update(f.read_bytes() if f.is_file() else b"")
    return h.hexdigest()


def cache_key(root: Path | None = None) -> str:
    return hashlib.sha256((corpus_hash(root) + code_hash()).encode()).hexdigest()[:16]


def prepared_dir(root: Path | None = None) -> Path:
    """The cache folder for the current corpus and code (it exists once `amd prepare` has run)."""
    return CACHE_ROOT / cache_key(root)


@dataclass
class Converted:
    raw: RawTake
    joints: np.ndarray | None  # (T, 22, 3) metres at 20 fps, source proportions
    error: str = ""


def _convert(raw: RawTake) -> Converted:
    """Read one take and resample it to 20 fps (runs in a worker process)."""
    try:
        if raw.fmt == "bvh":
            src = read_bvh_take(raw.text, raw.name)
        else:
            if not raw.asf_text:
                raise MocapError(f"{raw.name}: no ASF skeleton for this subject in the archive")
            src = read_amc_take(raw.asf_text, raw.text, raw.name, raw.fps)
        joints = resample(src.joints, src.fps, FPS)
        if len(joints) < 2:
            raise MocapError(f"{raw.name}: fewer than 2 frames at {FPS} fps")
        return Converted(raw, joints)
    except MocapError as e:
        return Converted(raw, None, str(e))


def _is_gesture(content: str) -> bool:
    return content.startswith(GESTURE_CONTENTS)


def _split_of(takes: list[dict]) -> None:
    """Deterministic split by take, stratified: order by (content, style, hash), deal by position mod 20."""
    order = sorted(
        range(len(takes)),
        key=lambda i: (
            takes[i]["content"],
            takes[i]["style"],
            hashlib.sha1(takes[i]["id"].encode()).hexdigest(),
        ),
    )
    for pos, i in enumerate(order):
        r = pos % 20
        takes[i]["split"] = "test" if r in CONFIG.test_positions else "val" if r in CONFIG.val_positions else "train"


def _windows(n_frames: int) -> list[tuple[int, int]]:
    """Consecutive non-overlapping windows (start, length): 196-frame windows, then a last one >= 40."""
    wmin, wmax, unit = CONFIG.window_min, CONFIG.window_max, CONFIG.window_unit
    out, start = [], 0
    while n_frames - start >= wmin:
        length = min(wmax, (n_frames - start) // unit * unit)
        out.append((start, length))
        start += length
    return out


def _std_floored(std: np.ndarray) -> np.ndarray:
    out = std.copy()
    frac = CONFIG.std_floor_fraction
    for a, b in FEATURE_SLICES.values():
        floor = max(frac * float(np.median(std[a:b])), 1e-4)
        out[a:b] = np.maximum(out[a:b], floor)
    return out


def prepare(root: Path | None = None, workers: int | None = None, quiet: bool = False) -> Path:
    """Run the whole conversion (or reuse the cache) and return the cache folder."""
    root = root or data_dir()
    if not root.is_dir():
        raise FileNotFoundError(f"corpus not found at {root}: set AMD_DATA_DIR or put shared/ beside the repo")
    t0 = time.time()
    out = CACHE_ROOT / cache_key(root)
    if (out / "report.json").is_file():
        report = json.loads((out / "report.json").read_text())
        if not quiet:
            print_report(report, cached=True)
        return out

    workers = workers or min(2, os.cpu_count() or 1)
    converted: list[Converted] = []
    with get_context("fork").Pool(workers) as pool:
        it = pool.imap(_convert, iter_raw_takes(root), chunksize=8)
        for c in tqdm(it, desc="reading takes", unit="take", disable=quiet, file=sys.stderr):
            c.raw = dataclasses.replace(c.raw, text="", asf_text="")  # the texts are done with
            converted.append(c)

    skipped: list[dict] = [
        {"take": c.raw.name, "source": c.raw.source, "reason": c.error} for c in converted if c.joints is None
    ]
    usable = []
    for c in converted:
        if c.joints is None:
            continue
        if c.raw.label is None:
            reason = c.raw.label_error or "calibration take"
            skipped.append({"take": c.raw.name, "source": c.raw.source, "reason": reason})
        elif c.raw.duplicate_of:
            skipped.append(
                {
                    "take": c.raw.name,
                    "source": c.raw.source,
                    "reason": f"same capture as {c.raw.duplicate_of}.amc (converted as a format check)",
                }
            )
        else:
            usable.append(c)

    # The skeleton file: median over takes of each take's median bone length.
    lengths = np.median(np.stack([bone_lengths_median(c.joints) for c in usable if c.joints is not None]), axis=0)
    skeleton = Skeleton.from_bone_lengths(lengths)

    takes: list[dict] = []
    feats_all: list[np.ndarray] = []
    joints_all: list[np.ndarray] = []
    round_trip_mm: list[float] = []
    for c in tqdm(usable, desc="features", unit="take", disable=quiet, file=sys.stderr):
        assert c.joints is not None and c.raw.label is not None
        j = canonicalize(uniform_skeleton(c.joints, lengths))
        padded = 0
        need = CONFIG.window_min + 1
        if len(j) < need:
            if not _is_gesture(c.raw.label.content):
                skipped.append(
                    {
                        "take": c.raw.name,
                        "source": c.raw.source,
                        "reason": f"{(len(j) - 1) / FPS:.2f} s is shorter than 2.0 s and not a gesture",
                    }
                )
                continue
            padded = need - len(j)
            j = np.concatenate([j, np.repeat(j[-1:], padded, axis=0)])
        f = joints_to_features(j)
        if not np.all(np.isfinite(f)):
            skipped.append({"take": c.raw.name, "source": c.raw.source, "reason": "non-finite features"})
            continue
        f32 = f.astype(np.float32)
        err = float(np.abs(features_to_joints(f32) - j[:-1]).max())
        round_trip_mm.append(err * 1000)
        lab = c.raw.label
        takes.append(
            {
                "id": f"{c.raw.source}/{Path(c.raw.name).stem}",
                "source": c.raw.source,
                "file": c.raw.name,
                "content": lab.content,
                "style": lab.style,
                "n_frames": len(f32),
                "padded_frames": padded,
                "round_trip_mm": round(err * 1000, 6),
            }
        )
        feats_all.append(f32)
        joints_all.append(j.astype(np.float32))

    _split_of(takes)
    labels = {f"{c.raw.source}/{Path(c.raw.name).stem}": c.raw.label for c in usable}
    seed = CONFIG.caption_seed
    for t in takes:
        lab = labels[t["id"]]
        assert lab is not None
        t["captions"] = captions_for(lab, t["split"], seed, CONFIG.captions_per_take)
        if t["split"] == "test":
            t["heldout_captions"] = captions_for(lab, "heldout", seed, CONFIG.heldout_captions_per_take)

    windows: list[list[int]] = []
    pairs: list[list[int]] = []
    f_off = np.cumsum([0] + [len(f) for f in feats_all])
    j_off = np.cumsum([0] + [len(j) for j in joints_all])
    for ti, t in enumerate(takes):
        t["feature_range"] = [int(f_off[ti]), int(f_off[ti + 1])]
        t["joint_range"] = [int(j_off[ti]), int(j_off[ti + 1])]
        first = len(windows)
        for start, length in _windows(t["n_frames"]):
            windows.append([ti, start, length])
        t["windows"] = list(range(first, len(windows)))
        pairs.extend([w, w + 1] for w in range(first, len(windows) - 1))

    # Compound pairs: two takes of one split joined where they match (joins.py).
    t_join = time.time()
    compound, compound_features, compound_joints = compound_pairs(takes, feats_all, joints_all, workers=workers)
    t_join = time.time() - t_join
    if not quiet:
        print(f"compound pairs: {len(compound['pairs'])} in {t_join:.1f} s", file=sys.stderr)

    features = np.concatenate(feats_all)
    train_rows = np.concatenate([np.arange(*t["feature_range"]) for t in takes if t["split"] == "train"])
    mean = features[train_rows].astype(np.float64).mean(axis=0)
    std = _std_floored(features[train_rows].astype(np.float64).std(axis=0))

    tmp = out.with_name(out.name + f".tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        _write(tmp, features, joints_all, mean, std, skeleton, takes, windows, pairs, compound)
        np.savez(tmp / "compound.npz", features=compound_features, joints=compound_joints)
        report = build_report(takes, windows, pairs, skipped, converted, round_trip_mm, time.time() - t0, out.name)
        report["compound_pairs"] = report_section(compound, t_join)
        (tmp / "report.json").write_text(json.dumps(report, indent=1) + "\n")
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)  # nothing half-written stays in the cache
        raise
    if not quiet:
        print_report(report, cached=False)
    return out


def _write(
    tmp: Path,
    features: np.ndarray,
    joints_all: list[np.ndarray],
    mean: np.ndarray,
    std: np.ndarray,
    skeleton: Skeleton,
    takes: list[dict],
    windows: list[list[int]],
    pairs: list[list[int]],
    compound: dict,
) -> None:
    np.savez(tmp / "motion.npz", features=features, joints=np.concatenate(joints_all))
    np.savez(tmp / "stats.npz", mean=mean.astype(np.float32), std=std.astype(np.float32))
    skeleton.save(tmp / "skeleton.json")
    (tmp / "index.json").write_text(
        json.dumps(
            {"config": asdict(CONFIG), "takes": takes, "windows": windows, "pairs": pairs, "compound_pairs": compound}
        )
    )


def build_report(
    takes: list[dict],
    windows: list[list[int]],
    pairs: list[list[int]],
    skipped: list[dict],
    converted: list[Converted],
    round_trip_mm: list[float],
    seconds: float,
    key: str,
) -> dict:
    minutes: dict[str, dict[str, float]] = {
        "source": defaultdict(float),
        "content": defaultdict(float),
        "style": defaultdict(float),
    }
    for t in takes:
        m = t["n_frames"] / FPS / 60
        for k in minutes:
            minutes[k][t[k]] += m
    rt = np.array(round_trip_mm)
    return {
        "key": key,
        "seconds": round(seconds, 1),
        "takes_read": len(converted),
        "takes_by_source": dict(Counter(c.raw.source for c in converted)),
        "takes_used": len(takes),
        "splits": dict(Counter(t["split"] for t in takes)),
        "windows": len(windows),
        "pairs": len(pairs),
        "padded_gestures": sum(1 for t in takes if t["padded_frames"]),
        "minutes_total": round(sum(t["n_frames"] for t in takes) / FPS / 60, 2),
        "minutes": {k: {n: round(v, 2) for n, v in sorted(d.items())} for k, d in minutes.items()},
        "round_trip_mm": {
            "max": float(rt.max()),
            "p99": float(np.percentile(rt, 99)),
            "p50": float(np.percentile(rt, 50)),
            "histogram": {
                label: int(np.sum((rt >= lo) & (rt < hi)))
                for label, lo, hi in (
                    ("<0.001", 0, 0.001),
                    ("0.001-0.01", 0.001, 0.01),
                    ("0.01-0.1", 0.01, 0.1),
                    ("0.1-1", 0.1, 1.0),
                    (">=1", 1.0, np.inf),
                )
            },
        },
        "skipped": skipped,
        "skipped_by_reason": dict(Counter(_reason_kind(s["reason"]) for s in skipped)),
    }


def _reason_kind(reason: str) -> str:
    """A reason without its file name and numbers, to count skipped takes by kind."""
    return re.sub(
        r"\d+(\.\d+)?", "N", reason.split(": ", 1)[-1] if ".bvh: " in reason or ".amc: " in reason else reason
    )


def print_report(r: dict, cached: bool) -> None:
    rt = r["round_trip_mm"]
    print(f"prepare {'(cached) ' if cached else ''}{r['key']}: {r['takes_read']} takes read {r['takes_by_source']}")
    print(f"  used {r['takes_used']} takes, {r['minutes_total']} min; splits {r['splits']}")
    print(f"  windows {r['windows']}, consecutive pairs {r['pairs']}, short gestures held {r['padded_gestures']}")
    for k in ("source", "content", "style"):
        print(f"  minutes by {k}: " + ", ".join(f"{n} {v}" for n, v in r["minutes"][k].items()))
    print(f"  round trip joints->features->joints (mm): max {rt['max']:.5f}, p99 {rt['p99']:.5f}, p50 {rt['p50']:.5f}")
    print(f"  round trip histogram (mm): {rt['histogram']}")
    if "compound_pairs" in r:
        print_section(r["compound_pairs"])
    print(f"  skipped {len(r['skipped'])}: {r['skipped_by_reason']}")
    for s in r["skipped"][:20]:
        print(f"    {s['source']}/{s['take']}: {s['reason']}")
    print(
        f"amd prepare: {r['takes_used']} takes, {r['windows']} windows, {r['minutes_total']} min, "
        f"round trip max {rt['max']:.4f} mm, {len(r['skipped'])} skipped, {r['seconds']} s"
    )


def load_prepared(path: Path) -> tuple[dict, np.ndarray, np.ndarray, dict[str, np.ndarray], Skeleton]:
    """(index, features, joints, stats, skeleton) of a prepared cache folder."""
    index = json.loads((path / "index.json").read_text())
    with np.load(path / "motion.npz") as m:
        features, joints = m["features"], m["joints"]
    with np.load(path / "stats.npz") as s:
        stats = {"mean": s["mean"], "std": s["std"]}
    assert features.shape[1] == N_FEATURES
    return index, features, joints, stats, Skeleton.load(path / "skeleton.json")
