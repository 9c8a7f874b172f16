"""The networks (torch): the AMD denoiser, the duration network E_D, and the differentiable recovery + losses."""

from .denoiser import Denoiser, DenoiserConfig, forward_flops
from .duration import DurationConfig, DurationNet
from .recovery import LossWeights, features_to_joints, motion_losses

__all__ = [
    "Denoiser",
    "DenoiserConfig",
    "DurationConfig",
    "DurationNet",
    "LossWeights",
    "features_to_joints",
    "forward_flops",
    "motion_losses",
]
