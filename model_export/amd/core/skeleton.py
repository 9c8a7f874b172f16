"""The 22 SMPL-order joints, their parents, the 263-d feature layout and the skeleton file.

The skeleton file (`skeleton.json`) is the one description of the body that Python and TypeScript both
read; its rest offsets are the median bone lengths over the corpus along fixed rest directions.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FPS = 20

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "l_hip", "r_hip", "spine1", "l_knee", "r_knee", "spine2", "l_ankle", "r_ankle", "spine3",
    "l_foot", "r_foot", "neck", "l_collar", "r_collar", "head", "l_shoulder", "r_shoulder", "l_elbow",
    "r_elbow", "l_wrist", "r_wrist",
)  # fmt: skip
PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
N_JOINTS = len(JOINT_NAMES)

# Rest pose directions (facing +Z, Y up, the body's left at +X; arms out as in a T-pose).
REST_DIRECTIONS: tuple[tuple[float, float, float], ...] = (
    (0, 0, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, -1, 0), (0, 1, 0), (0, -1, 0),
    (0, -1, 0), (0, 1, 0), (0, 0, 1), (0, 0, 1), (0, 1, 0), (1, 0, 0), (-1, 0, 0), (0, 1, 0),
    (1, 0, 0), (-1, 0, 0), (1, 0, 0), (-1, 0, 0), (1, 0, 0), (-1, 0, 0),
)  # fmt: skip

# Joints whose across-body vector gives the facing: (r_hip - l_hip) + (r_shoulder - l_shoulder).
L_HIP, R_HIP, L_SHOULDER, R_SHOULDER = 1, 2, 16, 17
# Foot contact joints, in the feature order l_ankle, l_foot, r_ankle, r_foot.
FOOT_JOINTS: tuple[int, ...] = (7, 10, 8, 11)

FEATURE_SLICES: dict[str, tuple[int, int]] = {
    "root_rot_vel": (0, 1),
    "root_lin_vel": (1, 3),
    "root_y": (3, 4),
    "ric": (4, 4 + 3 * (N_JOINTS - 1)),
    "rot6d": (67, 67 + 6 * (N_JOINTS - 1)),
    "local_vel": (193, 193 + 3 * N_JOINTS),
    "foot_contact": (259, 263),
}
N_FEATURES = 263


@dataclass(frozen=True)
class Skeleton:
    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray  # (22, 3) metres, rest offsets from the parent
    fps: int = FPS

    @property
    def bone_lengths(self) -> np.ndarray:
        return np.linalg.norm(self.offsets, axis=-1)

    def to_json(self) -> dict:
        return {
            "names": list(self.names),
            "parents": list(self.parents),
            "offsets": [[round(float(v), 6) for v in row] for row in self.offsets],
            "fps": self.fps,
            "n_features": N_FEATURES,
            "feature_slices": {k: list(v) for k, v in FEATURE_SLICES.items()},
            "foot_joints": list(FOOT_JOINTS),
            "face_joints": [L_HIP, R_HIP, L_SHOULDER, R_SHOULDER],
        }

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(self.to_json(), indent=1) + "\n")

    @staticmethod
    def from_json(data: dict) -> Skeleton:
        if tuple(data["names"]) != JOINT_NAMES or tuple(data["parents"]) != PARENTS:
            raise ValueError("skeleton file does not describe the 22 SMPL-order joints")
        if int(data["n_features"]) != N_FEATURES:
            raise ValueError(f"skeleton file has {data['n_features']} features, expected {N_FEATURES}")
        return Skeleton(JOINT_NAMES, PARENTS, np.asarray(data["offsets"], dtype=np.float64), int(data["fps"]))

    @staticmethod
    def load(path: Path) -> Skeleton:
        return Skeleton.from_json(json.loads(path.read_text()))

    @staticmethod
    def from_bone_lengths(lengths: np.ndarray) -> Skeleton:
        offsets = np.asarray(REST_DIRECTIONS, dtype=np.float64) * np.asarray(lengths)[:, None]
        return Skeleton(JOINT_NAMES, PARENTS, offsets)


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """Per-frame bone lengths (…, 22) of joint positions (…, 22, 3); the pelvis gets 0."""
    parents = np.array(PARENTS)
    out = np.zeros(joints.shape[:-1])
    out[..., 1:] = np.linalg.norm(joints[..., 1:, :] - joints[..., parents[1:], :], axis=-1)
    return out
