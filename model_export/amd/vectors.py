"""Golden vectors for the TypeScript ports, written by the Python reference (`amd vectors`).

`npm test` rewrites them and fails when they differ from the committed files, so a change to the
contract on either side cannot pass unnoticed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .core.features import canonicalize, features_to_joints, joints_to_features
from .core.rotation import rotate_y
from .core.skeleton import PARENTS, Skeleton
from .data.prepare import load_prepared, prepared_dir

FEATURES_TOLERANCE_M = 1e-6
REAL_CASE_FRAMES = 60


def _synthetic_turning_walk(skeleton: Skeleton, n: int = 80) -> np.ndarray:
    """A rest pose that walks a curve, turning more than a half circle: exercises heading wrap-around."""
    rest = np.zeros((22, 3))
    for j in range(1, 22):
        rest[j] = rest[PARENTS[j]] + skeleton.offsets[j]
    rest[:, 1] -= rest[:, 1].min()
    t = np.arange(n)
    heading = 0.3 + 0.05 * t  # radians
    sway = 0.03 * np.sin(t[:, None] * 0.7 + np.arange(22)[None, :])[..., None] * np.array([1.0, 0.2, 1.0])
    joints = np.stack([rotate_y(rest, h) for h in heading]) + sway
    step = rotate_y(np.array([0.0, 0.0, 0.06]), heading)
    joints += np.cumsum(step, axis=0)[:, None, :]
    return canonicalize(joints)


def _case(name: str, features: np.ndarray) -> dict:
    f = np.round(np.asarray(features, dtype=np.float64), 6)
    joints = np.round(features_to_joints(f), 7)
    return {"name": name, "n_frames": len(f), "features": f.tolist(), "joints": joints.tolist()}


def write_vectors(out: Path) -> list[Path]:
    prepared = prepared_dir()
    if not (prepared / "report.json").is_file():
        raise FileNotFoundError(f"no prepared data at {prepared}: run `amd prepare` first")
    index, features, _, _, skeleton = load_prepared(prepared)
    out.mkdir(parents=True, exist_ok=True)
    cases = [_case("synthetic turning walk", joints_to_features(_synthetic_turning_walk(skeleton)))]
    for want in ("bandai/dataset-2_walk-turn-left_elderly", "cmu-actions/"):
        take = min((t for t in index["takes"] if t["id"].startswith(want)), key=lambda t: t["id"])
        a, _ = take["feature_range"]
        cases.append(_case(take["id"], features[a : a + REAL_CASE_FRAMES]))
    skel_path = out / "skeleton.json"
    skeleton.save(skel_path)
    f2j = out / "features_to_joints.json"
    doc = {"tolerance_m": FEATURES_TOLERANCE_M, "skeleton": skeleton.to_json(), "cases": cases}
    f2j.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    return [skel_path, f2j]
