"""Joints <-> HumanML3D's 263-d features (the reference definition; `web/src/core/features.ts` ports
`features_to_joints`).

Per frame t of a canonicalised take (T frames give T-1 feature frames):
  [0]       root_rot_vel  half the heading change from t to t+1 (HumanML3D's arcsin of the quaternion's y)
  [1:3]     root_lin_vel  root XZ displacement t -> t+1, in the root frame of t+1
  [3]       root_y        root height
  [4:67]    ric           joints 1..21 relative to the root's XZ, facing removed (heights absolute)
  [67:193]  rot6d         local rotations of joints 1..21 (bone ending at the joint), 6-D
  [193:259] local_vel     velocities of all 22 joints t -> t+1 in the root frame of t
  [259:263] foot_contact  l_ankle, l_foot, r_ankle, r_foot: squared displacement < FOOT_CONTACT_THRESHOLD

The angle phi_t used throughout is minus the heading (the rotation taking world vectors into the root
frame). Unlike HumanML3D, which canonicalises with the raw first-frame facing but takes root rotations
from a smoothed facing (and then forces frame 0 to identity), we canonicalise with the same smoothed
facing, so frame 0 is the identity exactly and the round trip is exact up to float rounding.
"""

from __future__ import annotations

import numpy as np

from .rotation import gaussian_filter_nearest, matrix_to_6d, rotate_y, rotation_between, wrap_angle
from .skeleton import (
    FEATURE_SLICES,
    FOOT_JOINTS,
    L_HIP,
    L_SHOULDER,
    N_FEATURES,
    N_JOINTS,
    PARENTS,
    R_HIP,
    R_SHOULDER,
    REST_DIRECTIONS,
)

FOOT_CONTACT_THRESHOLD = 0.002  # m² per frame at 20 fps, HumanML3D's value (0.9 m/s)
FACING_SMOOTH_SIGMA = 20.0  # frames, HumanML3D's smoothing of the forward direction


def facing_headings(joints: np.ndarray) -> np.ndarray:
    """Heading (radians, 0 = facing +Z, positive towards +X) per frame from hips and shoulders."""
    across = (joints[:, R_HIP] - joints[:, L_HIP]) + (joints[:, R_SHOULDER] - joints[:, L_SHOULDER])
    forward = np.stack([across[:, 2], np.zeros(len(across)), -across[:, 0]], axis=-1)  # +Y × across
    forward = gaussian_filter_nearest(forward, FACING_SMOOTH_SIGMA, axis=0)
    return np.arctan2(forward[:, 0], forward[:, 2])


def canonicalize(joints: np.ndarray) -> np.ndarray:
    """Lowest joint on the floor, the first frame's root at the XZ origin, its (smoothed) facing +Z."""
    j = np.array(joints, dtype=np.float64)
    j[..., 1] -= j[..., 1].min()
    j[..., [0, 2]] -= j[0, 0, [0, 2]]
    heading0 = facing_headings(j)[0]
    return rotate_y(j, -heading0)


def foot_contacts(joints: np.ndarray) -> np.ndarray:
    """(T-1, 4) contacts of l_ankle, l_foot, r_ankle, r_foot: squared frame displacement below threshold."""
    feet = joints[:, list(FOOT_JOINTS)]
    return (np.sum((feet[1:] - feet[:-1]) ** 2, axis=-1) < FOOT_CONTACT_THRESHOLD).astype(np.float64)


def local_rotations_6d(joints: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """(T, 21, 6) local rotations of joints 1..21 solved from positions.

    Each bone's global rotation is the minimal rotation from its rest direction to its current
    direction (no twist can be seen in positions); the pelvis's is the facing. Local = parent⁻¹ · own.
    """
    t = len(joints)
    glob = np.empty((t, N_JOINTS, 3, 3))
    c, s = np.cos(-phi), np.sin(-phi)  # root frame -> world is a rotation by -phi
    glob[:, 0] = 0.0
    glob[:, 0, 0, 0], glob[:, 0, 0, 2], glob[:, 0, 1, 1], glob[:, 0, 2, 0], glob[:, 0, 2, 2] = c, s, 1, -s, c
    parents = np.array(PARENTS)
    rest = np.asarray(REST_DIRECTIONS, dtype=np.float64)
    bones = joints[:, 1:] - joints[:, parents[1:]]
    norms = np.linalg.norm(bones, axis=-1, keepdims=True)
    dirs = np.where(norms > 1e-9, bones / np.maximum(norms, 1e-12), rest[None, 1:])
    glob[:, 1:] = rotation_between(np.broadcast_to(rest[None, 1:], dirs.shape), dirs)
    local = np.einsum("tjki,tjkl->tjil", glob[:, parents[1:]], glob[:, 1:])  # parentᵀ · own
    return matrix_to_6d(local)


def joints_to_features(joints: np.ndarray) -> np.ndarray:
    """(T, 22, 3) canonicalised joints in metres -> (T-1, 263) features (float64)."""
    if joints.ndim != 3 or joints.shape[1:] != (N_JOINTS, 3) or len(joints) < 2:
        raise ValueError(f"expected joints of shape (T>=2, {N_JOINTS}, 3), got {joints.shape}")
    phi = -facing_headings(joints)
    root = joints[:, 0]
    feats = np.zeros((len(joints) - 1, N_FEATURES))
    sl = FEATURE_SLICES
    feats[:, 0] = wrap_angle(phi[1:] - phi[:-1]) / 2
    feats[:, 1:3] = rotate_y(root[1:] - root[:-1], phi[1:])[:, [0, 2]]
    feats[:, 3] = root[:-1, 1]
    rel = joints[:-1, 1:].copy()
    rel[..., [0, 2]] -= root[:-1, None, [0, 2]]
    feats[:, slice(*sl["ric"])] = rotate_y(rel, phi[:-1, None]).reshape(len(rel), -1)
    feats[:, slice(*sl["rot6d"])] = local_rotations_6d(joints[:-1], phi[:-1]).reshape(len(rel), -1)
    vel = rotate_y(joints[1:] - joints[:-1], phi[:-1, None])
    feats[:, slice(*sl["local_vel"])] = vel.reshape(len(vel), -1)
    feats[:, slice(*sl["foot_contact"])] = foot_contacts(joints)
    return feats


def features_to_joints(features: np.ndarray) -> np.ndarray:
    """(T, 263) features -> (T, 22, 3) joints: integrate the root's rotation and velocity, add `ric`."""
    f = np.asarray(features, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != N_FEATURES:
        raise ValueError(f"expected features of shape (T, {N_FEATURES}), got {f.shape}")
    t = len(f)
    phi = np.zeros(t)
    phi[1:] = 2 * np.cumsum(f[:-1, 0])
    root = np.zeros((t, 3))
    step = np.zeros((t, 3))
    step[1:, 0], step[1:, 2] = f[:-1, 1], f[:-1, 2]
    root[:, [0, 2]] = np.cumsum(rotate_y(step, -phi), axis=0)[:, [0, 2]]
    root[:, 1] = f[:, 3]
    ric = f[:, slice(*FEATURE_SLICES["ric"])].reshape(t, N_JOINTS - 1, 3)
    body = rotate_y(ric, -phi[:, None])
    body[..., 0] += root[:, None, 0]
    body[..., 2] += root[:, None, 2]
    return np.concatenate([root[:, None], body], axis=1)


def uniform_skeleton(joints: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Re-pose joints on bones of the given lengths: same bone directions, root path scaled by leg length.

    As HumanML3D's `uniform_skeleton`, so every take plays on the one body of the skeleton file.
    """
    parents = PARENTS
    src = bone_lengths_median(joints)
    legs = [4, 7, 5, 8]  # thigh and shin bones (knees, ankles): what carries the root's height
    scale = float(np.sum(lengths[legs]) / max(np.sum(src[legs]), 1e-9))
    out = np.empty_like(joints, dtype=np.float64)
    out[:, 0] = joints[:, 0] * scale
    rest = np.asarray(REST_DIRECTIONS, dtype=np.float64)
    for j in range(1, N_JOINTS):
        bone = joints[:, j] - joints[:, parents[j]]
        n = np.linalg.norm(bone, axis=-1, keepdims=True)
        d = np.where(n > 1e-9, bone / np.maximum(n, 1e-12), rest[j])
        out[:, j] = out[:, parents[j]] + lengths[j] * d
    return out


def bone_lengths_median(joints: np.ndarray) -> np.ndarray:
    """Median over frames of each bone's length (22,), pelvis 0."""
    p = np.array(PARENTS)
    lengths = np.zeros(N_JOINTS)
    lengths[1:] = np.median(np.linalg.norm(joints[:, 1:] - joints[:, p[1:]], axis=-1), axis=0)
    return lengths


def resample(joints: np.ndarray, src_fps: float, dst_fps: float) -> np.ndarray:
    """Linear interpolation of positions in time from src_fps to dst_fps (first frame kept)."""
    if abs(src_fps - dst_fps) < 1e-9:
        return np.array(joints, dtype=np.float64)
    n_src = len(joints)
    n_dst = int(np.floor((n_src - 1) * dst_fps / src_fps + 1e-9)) + 1
    pos = np.arange(n_dst) * (src_fps / dst_fps)
    i0 = np.minimum(np.floor(pos).astype(int), n_src - 1)
    i1 = np.minimum(i0 + 1, n_src - 1)
    w = (pos - i0)[:, None, None]
    return joints[i0] * (1 - w) + joints[i1] * w
