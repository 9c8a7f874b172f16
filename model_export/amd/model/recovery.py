"""Features -> joints in torch (differentiable, batched) and the paper's explicit geometric losses.

`features_to_joints` mirrors `amd.core.features.features_to_joints` operation for operation, over a leading
batch dimension: integrate the root's rotation (2 * root_rot_vel) and its XZ velocity (rotated out of the root
frame), take the root height as is, and rotate the root-relative `ric` positions back by the heading. The
numpy one is the reference; the test holds the two within 1e-5 m on real and random features.

The losses ("Explicit Constraints" in the paper) compare a prediction with its ground truth in physical units,
after denormalising with the training split's mean and std, each masked by the valid frames of the segment.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from ..core.skeleton import FEATURE_SLICES, FOOT_JOINTS, N_FEATURES, N_JOINTS

_RIC = slice(*FEATURE_SLICES["ric"])
_ROT = slice(*FEATURE_SLICES["rot6d"])
_VEL = slice(*FEATURE_SLICES["local_vel"])
_CONTACT = slice(*FEATURE_SLICES["foot_contact"])
_ROOT_Y = FEATURE_SLICES["root_y"][0]


def rotate_y(x: Tensor, z: Tensor, angle: Tensor) -> tuple[Tensor, Tensor]:
    """The XZ part of `amd.core.rotation.rotate_y`: +Z turns towards +X by `angle` (broadcast)."""
    c, s = torch.cos(angle), torch.sin(angle)
    return x * c + z * s, -x * s + z * c


def features_to_joints(features: Tensor) -> Tensor:
    """(..., T, 263) features -> (..., T, 22, 3) joints in metres, as the numpy reference computes them."""
    if features.shape[-1] != N_FEATURES or features.dim() < 2:
        raise ValueError(f"expected features of shape (..., T, {N_FEATURES}), got {tuple(features.shape)}")
    f = features
    zero = torch.zeros_like(f[..., :1, 0])
    # phi[0] = 0, phi[t] = 2 * sum_{s < t} root_rot_vel[s]
    phi = torch.cat([zero, 2 * torch.cumsum(f[..., :-1, 0], dim=-1)], dim=-1)
    # step[0] = 0, step[t] = root_lin_vel[t - 1], turned out of the root frame of t: rotate by -phi[t]
    step_x = torch.cat([zero, f[..., :-1, 1]], dim=-1)
    step_z = torch.cat([zero, f[..., :-1, 2]], dim=-1)
    step_x, step_z = rotate_y(step_x, step_z, -phi)
    root_x, root_z = torch.cumsum(step_x, dim=-1), torch.cumsum(step_z, dim=-1)
    root = torch.stack([root_x, f[..., 3], root_z], dim=-1)
    ric = f[..., _RIC].reshape(*f.shape[:-1], N_JOINTS - 1, 3)
    bx, bz = rotate_y(ric[..., 0], ric[..., 2], -phi[..., None])
    body = torch.stack([bx + root_x[..., None], ric[..., 1], bz + root_z[..., None]], dim=-1)
    return torch.cat([root[..., None, :], body], dim=-2)


@dataclass(frozen=True)
class LossWeights:
    """Weights of the geometric terms beside the feature L2 (which has weight 1), from the training config."""

    root_height: float = 1.0
    positions: float = 1.0
    rotations: float = 1.0
    velocities: float = 1.0
    foot_sliding: float = 1.0
    joint_velocities: float = 0.0


def _masked_mean(values: Tensor, mask: Tensor) -> Tensor:
    """Mean of (B, T, ...) values over the valid (B, T) frames and every trailing element."""
    per_frame = values.reshape(*values.shape[:2], -1).mean(dim=-1)
    return (per_frame * mask).sum() / mask.sum().clamp(min=1.0)


def motion_losses(
    pred: Tensor, target: Tensor, frame_mask: Tensor, mean: Tensor, std: Tensor, weights: LossWeights
) -> dict[str, Tensor]:
    """Every loss term of one batch; "loss" is their weighted sum.

    pred, target: (B, T, 263) normalised x0 (prediction and ground truth); frame_mask (B, T) 1 on valid frames.
    Terms: "features" L2 in normalised space; then, denormalised, "root_height" (m²), "positions" of the
    recovered joints (m²), "rotations" of the 6-D slice, "velocities" of the local_vel slice ((m/frame)²),
    "foot_sliding": the squared frame-to-frame displacement of the four foot joints of the *prediction*
    where the ground truth marks contact (the velocity t -> t+1 belongs to frame t, so the last valid frame of
    each segment, whose successor is padding or unknown, does not count), and "joint_velocities": MDM's
    velocity loss, the squared error of the recovered joints' frame-to-frame displacement ((m/frame)², pairs of
    valid frames only). The local_vel slice alone lets the recovered joints jump between two frames that are
    each close to the truth; this term is what sees such a jump.
    """
    m = frame_mask.to(pred.dtype)
    terms = {"features": _masked_mean((pred - target) ** 2, m)}
    p = pred * std + mean
    g = target * std + mean
    terms["root_height"] = _masked_mean((p[..., _ROOT_Y] - g[..., _ROOT_Y]) ** 2, m)
    jp, jg = features_to_joints(p), features_to_joints(g)
    terms["positions"] = _masked_mean((jp - jg) ** 2, m)
    terms["rotations"] = _masked_mean((p[..., _ROT] - g[..., _ROT]) ** 2, m)
    terms["velocities"] = _masked_mean((p[..., _VEL] - g[..., _VEL]) ** 2, m)
    feet = list(FOOT_JOINTS)
    disp = ((jp[:, 1:, feet] - jp[:, :-1, feet]) ** 2).sum(dim=-1)  # (B, T-1, 4)
    contact = (g[:, :-1, _CONTACT] > 0.5).to(pred.dtype) * (m[:, 1:] * m[:, :-1])[..., None]
    terms["foot_sliding"] = (disp * contact).sum() / contact.sum().clamp(min=1.0)
    dp, dg = jp[:, 1:] - jp[:, :-1], jg[:, 1:] - jg[:, :-1]
    terms["joint_velocities"] = _masked_mean((dp - dg) ** 2, m[:, 1:] * m[:, :-1])
    w = weights
    terms["loss"] = (
        terms["features"]
        + w.root_height * terms["root_height"]
        + w.positions * terms["positions"]
        + w.rotations * terms["rotations"]
        + w.velocities * terms["velocities"]
        + w.foot_sliding * terms["foot_sliding"]
        + w.joint_velocities * terms["joint_velocities"]
    )
    return terms
