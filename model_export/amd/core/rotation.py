"""Small rotation helpers in numpy: rotations about +Y, minimal rotations between directions, 6-D.

Hand-written (not scipy) because every one of them is ported to TypeScript line for line, and the
recovery path must read the same in both languages.
"""

from __future__ import annotations

import numpy as np


def rotate_y(v: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotate vectors (…, 3) about +Y by `angle` (radians, broadcast over …): +Z turns towards +X."""
    c, s = np.cos(angle), np.sin(angle)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(np.broadcast_arrays(x * c + z * s, y, -x * s + z * c), axis=-1)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def y_rotation_matrix(angle: np.ndarray) -> np.ndarray:
    """(…, 3, 3) matrices of `rotate_y`."""
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(np.shape(angle) + (3, 3))
    m[..., 0, 0], m[..., 0, 2], m[..., 1, 1], m[..., 2, 0], m[..., 2, 2] = c, s, 1.0, -s, c
    return m


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The minimal rotation matrices (…, 3, 3) turning unit vectors u onto unit vectors v."""
    u, v = np.broadcast_arrays(u, v)
    w = 1.0 + np.sum(u * v, axis=-1)
    axis = np.cross(u, v)
    # Opposite directions: any axis perpendicular to u will do; take one away from u's largest component.
    opposite = w < 1e-9
    if np.any(opposite):
        helper = np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        perp = np.cross(u, helper)
        perp /= np.linalg.norm(perp, axis=-1, keepdims=True)
        axis = np.where(opposite[..., None], perp, axis)
        w = np.where(opposite, 0.0, w)
    q = np.concatenate([w[..., None], axis], axis=-1)
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return quaternion_to_matrix(q)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) (…, 4) to rotation matrices (…, 3, 3)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - w * z)
    m[..., 0, 2] = 2 * (x * z + w * y)
    m[..., 1, 0] = 2 * (x * y + w * z)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - w * x)
    m[..., 2, 0] = 2 * (x * z - w * y)
    m[..., 2, 1] = 2 * (y * z + w * x)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def matrix_to_6d(m: np.ndarray) -> np.ndarray:
    """The continuous 6-D representation: first and second columns of (…, 3, 3), concatenated."""
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def gaussian_filter_nearest(x: np.ndarray, sigma: float, axis: int = 0) -> np.ndarray:
    """Gaussian smoothing along `axis` with edge values repeated (scipy's mode='nearest', truncate 4).

    Written out because the same filter runs in the browser when a user imports a BVH.
    """
    radius = int(4.0 * sigma + 0.5)
    k = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    k /= k.sum()
    x = np.moveaxis(x, axis, 0)
    n = x.shape[0]
    idx = np.clip(np.arange(-radius, n + radius), 0, n - 1)
    padded = x[idx]
    out = np.zeros_like(x, dtype=np.float64)
    for i, w in enumerate(k):
        out += w * padded[i : i + n]
    return np.moveaxis(out, 0, axis)
