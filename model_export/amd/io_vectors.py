"""Vectors for the studio's BVH import (`web/src/io/bvhImport.ts`, `web/src/io/retarget.ts`).

Two files, both written by `amd vectors` (through `vectors.write_vectors`) and compared by the test run:

- `bvh_namings.json`: the naming tables of `amd.data.retarget` (which source joint, or blend of two,
  each of the 22 SMPL joints sits at), the signatures that tell look-alike namings apart, the fixed
  corpus units, the unit candidates for user files and the cgspeed frame-rate rule, as data. The studio
  bundles this file, so the tables live in Python only and the browser reads the same bytes.
- `bvh_import.json`: for a few short excerpts of real corpus files (Bandai, cgspeed MotionBuilder,
  cgspeed 3ds-Max, and cgspeed renamed to Mixamo's names with a "mixamorig:" prefix), the BVH text and
  what the Python pipeline makes of it, stage by stage: `read_bvh_take` (22 joints, metres, true rate),
  `resample` to 20 fps, `uniform_skeleton` onto the skeleton file's bone lengths, `canonicalize`, and
  `joints_to_features`. That is exactly what `amd prepare` does to a corpus take, so an imported BVH
  becomes the same kind of previous motion the model was trained on.
"""

from __future__ import annotations

import json
import re
import tarfile
from pathlib import Path

import numpy as np

from .core.features import canonicalize, joints_to_features, resample, uniform_skeleton
from .core.skeleton import FPS, REST_DIRECTIONS, Skeleton
from .data import retarget
from .data.corpus import data_dir

NAMINGS_FILE = "bvh_namings.json"
VECTORS_FILE = "bvh_import.json"
TOLERANCE_M = 1e-6  # joints (metres) and features, TS against Python, both in float64
DECIMALS = 9

# (case name, archive, member suffix, motion rows kept, rename to Mixamo?)
EXCERPTS = (
    ("bandai dataset-1 walk", "bandai-namco/dataset-1.tar.xz", "/dataset-1_walk_normal_001.bvh", 46, False),
    ("cgspeed MotionBuilder 05_03", "cmu-dance/cgspeed-bvh.tar.xz", "/05_03.bvh", 73, False),
    ("cgspeed 3ds-Max 131_01", "cmu-dance/max-bvh.tar.xz", "/131_01.bvh", 72, False),
    ("cgspeed 05_03 renamed to Mixamo", "cmu-dance/cgspeed-bvh.tar.xz", "/05_03.bvh", 73, True),
)

# cgspeed (MotionBuilder) -> Mixamo names. Mixamo has Spine, Spine1, Spine2 and one Neck, and no CMU
# hip-joint bones; renaming those keeps cgspeed's signature joints out, so the file reads as Mixamo.
CGSPEED_TO_MIXAMO = {
    "LHipJoint": "LeftHipJoint",
    "RHipJoint": "RightHipJoint",
    "LowerBack": "Waist",
    "Neck": "Spine2",
    "Neck1": "Neck",
}
MIXAMO_PREFIX = "mixamorig:"


def rename_joints(text: str, names: dict[str, str], prefix: str = "") -> str:
    """BVH text with ROOT/JOINT names renamed (`names`, others kept) and `prefix` put before each."""

    def sub(m: re.Match[str]) -> str:
        return f"{m.group(1)}{prefix}{names.get(m.group(2), m.group(2))}"

    return re.sub(r"^(\s*(?:ROOT|JOINT)\s+)(\S+)", sub, text, flags=re.MULTILINE)


def excerpt(text: str, rows: int) -> str:
    """The HIERARCHY and the first `rows` motion rows, with `Frames:` set to match."""
    lines = text.splitlines()
    at = next(k for k, line in enumerate(lines) if line.strip().upper() == "MOTION")
    frames_at = at + 1
    assert lines[frames_at].startswith("Frames:"), lines[frames_at]
    head = lines[:frames_at] + [f"Frames: {rows}", lines[frames_at + 1]]
    return "\n".join(head + lines[frames_at + 2 : frames_at + 2 + rows]) + "\n"


def _member(archive: str, suffix: str) -> str:
    path = data_dir() / archive
    if not path.is_file():
        raise FileNotFoundError(f"corpus archive {path} not present (set AMD_DATA_DIR)")
    with tarfile.open(path, "r:xz") as tf:
        for m in tf:
            if m.isfile() and m.name.endswith(suffix):
                f = tf.extractfile(m)
                assert f is not None
                return f.read().decode("utf-8")
    raise FileNotFoundError(f"no member *{suffix} in {path}")


def namings_doc() -> dict:
    return {
        "contract": "model_export/amd/data/retarget.py",
        "order": list(retarget.NAMINGS),
        "namings": {
            naming: {joint: [[src, weight] for src, weight in source] for joint, source in table.items()}
            for naming, table in retarget.NAMINGS.items()
        },
        "signatures": {k: list(v) for k, v in retarget.SIGNATURES.items()},
        "fixed_scales": retarget.FIXED_SCALES,
        "unit_candidates": [[unit, scale] for unit, scale in retarget.UNIT_CANDIDATES],
        "leg_range_m": list(retarget.LEG_RANGE_M),
        "max_abs_m": retarget.MAX_ABS_M,
        # `cgspeed_fps`'s rule, as the rates it returns
        "cgspeed_fps": {
            "default": retarget.cgspeed_fps("01_01.bvh"),
            "slow": retarget.cgspeed_fps(f"{retarget.CMU_60HZ_SUBJECTS[0]}_01.bvh"),
            "slow_subjects": list(retarget.CMU_60HZ_SUBJECTS),
            "slow_takes": [list(t) for t in retarget.CMU_60HZ_TAKES],
        },
    }


def _rounded(a: np.ndarray) -> list:
    return np.round(np.asarray(a, dtype=np.float64), DECIMALS).tolist()


def import_case(name: str, file_name: str, text: str, skeleton: Skeleton) -> dict:
    take = retarget.read_bvh_take(text, file_name)
    at_20 = resample(take.joints, take.fps, FPS)
    joints = canonicalize(uniform_skeleton(at_20, skeleton.bone_lengths))
    features = joints_to_features(joints)
    return {
        "name": name,
        "file_name": file_name,
        "text": text,
        "naming": take.naming,
        "fps": take.fps,
        "source_frames": len(take.joints),
        "source_joints": _rounded(take.joints),
        "frames": len(joints),
        "joints": _rounded(joints),
        "features": _rounded(features),
    }


def write_bvh_import_vectors(out: Path, skeleton: Skeleton) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    namings = out / NAMINGS_FILE
    namings.write_text(json.dumps(namings_doc(), indent=1) + "\n")
    cases = []
    for name, archive, suffix, rows, to_mixamo in EXCERPTS:
        text = excerpt(_member(archive, suffix), rows)
        file_name = suffix.lstrip("/")
        if to_mixamo:
            text = rename_joints(text, CGSPEED_TO_MIXAMO, MIXAMO_PREFIX)
            file_name = "mixamo_" + file_name
        cases.append(import_case(name, file_name, text, skeleton))
    doc = {
        "contract": "model_export/amd/io_vectors.py",
        "tolerance": TOLERANCE_M,
        "fps": FPS,
        "rest_directions": [list(d) for d in REST_DIRECTIONS],
        "skeleton": skeleton.to_json(),
        "cases": cases,
    }
    vectors = out / VECTORS_FILE
    vectors.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    return [namings, vectors]
