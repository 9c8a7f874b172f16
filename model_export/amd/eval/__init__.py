"""Evaluation: the paper's metrics as pure numpy/scipy functions (the evaluator networks hand them embeddings)."""

from amd.eval.metrics import (
    accuracy,
    beat_align_score,
    diversity,
    fid,
    foot_skate_ratio,
    frechet_distance,
    jerk_curve,
    kinematic_beats,
    mean_ci95,
    mean_jerk,
    mm_dist,
    multimodality,
    r_precision,
    transition_jerk,
    transition_window,
)

__all__ = [
    "accuracy",
    "beat_align_score",
    "diversity",
    "fid",
    "foot_skate_ratio",
    "frechet_distance",
    "jerk_curve",
    "kinematic_beats",
    "mean_ci95",
    "mean_jerk",
    "mm_dist",
    "multimodality",
    "r_precision",
    "transition_jerk",
    "transition_window",
]
