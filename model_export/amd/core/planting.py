"""Foot planting of generated features (`plant_feet`; ported to web/src/core/planting.ts).

Kept apart from amd.core.features, whose code is part of the prepared data's cache key: planting touches only
generated motion (timeline step 9), never the corpus.
"""

from __future__ import annotations

import numpy as np

from .rotation import rotate_y
from .skeleton import FEATURE_SLICES, FOOT_JOINTS, N_FEATURES, N_JOINTS

FOOT_PLANT_EMA = 0.75  # weight of the newest step's correction in its running mean (0.5 before: see plant_feet)
# A foot joint this low is on the floor whatever the contact channel says: contact 1 at or below FLOOR_FULL_M,
# falling linearly to 0 at FLOOR_NONE_M (the foot-skating metric's own contact height, 5 cm).
FLOOR_FULL_M = 0.02
FLOOR_NONE_M = 0.05


def plant_feet(features: np.ndarray) -> np.ndarray:
    """Generated features with the root moved so that feet in predicted contact or on the floor do not slide.

    The denoiser predicts the foot-contact channels with everything else, but its root velocity and its
    root-relative feet do not agree on them: generated feet slide where real ones stand (foot-skating ratio
    0.175 on 24 generated 6 s clips of model 2d0f88945ca3 against 0.078 for real test motion). A per-frame
    translation of the whole body keeps every bone and pose as generated and moves only the root's path:

    For each step t -> t+1 (rows t < T-1), in the root frame of t+1 (that of root_lin_vel), each foot joint f
    (FOOT_JOINTS) moves by disp_f = step_t + ric_{t+1,f} - rotate_y(ric_{t,f}, 2 root_rot_vel_t), where step_t =
    (lin_x_t, 0, lin_z_t): exactly what `features_to_joints` makes of it. The weight of foot f is
    c_f = max(clip(contact_{t,f}, 0, 1), clip((FLOOR_NONE_M - y_f) / (FLOOR_NONE_M - FLOOR_FULL_M), 0, 1)) with
    y_f = min(ric_{t,f,y}, ric_{t+1,f,y}), the foot's lower height over the step: the contact channel alone left
    feet sliding on the floor where it said "lifted". The pull is -sum_f c_f disp_f / max(sum_f c_f, 1) in X and Z
    (a foot half in contact is pulled back half, no contact no pull), and the correction delta_t =
    FOOT_PLANT_EMA pull_t + (1 - FOOT_PLANT_EMA) delta_{t-1} (delta_{-1} = 0): a causal running mean, so the
    correction does not switch on and off from one frame to the next, and rows up to t depend only on rows up
    to t+1 (a streamed prefix of the clip stays a prefix). root_lin_vel_t += delta_t; every joint's local_vel_t
    += rotate_y(delta_t, -2 root_rot_vel_t) (the same step in the root frame of t), so the features stay one
    motion. The last row, whose step nothing integrates, is unchanged.

    Measured on those 24 clips (contact channel only, FOOT_PLANT_EMA 0.5): foot skating 0.175 -> 0.051 (real
    0.078), mean jerk 0.054 -> 0.056 (0.063 without the running mean). On 256 single test prompts of model
    c395f5041d35 (foot skating without planting 0.225, real motion 0.086; mean jerk of real motion 0.0406):
    | contact channel, EMA 0.5: skating 0.123, mean jerk 0.0398 | + the floor: 0.116, 0.0396 |
    | contact channel, EMA 0.75: 0.116, 0.0415 | + the floor (shipped): 0.107, 0.0411 |
    """
    f = np.array(features, dtype=np.float64)
    if f.ndim != 2 or f.shape[1] != N_FEATURES:
        raise ValueError(f"expected features of shape (T, {N_FEATURES}), got {f.shape}")
    t = len(f)
    if t < 2:
        return f
    sl = FEATURE_SLICES
    ric = f[:, slice(*sl["ric"])].reshape(t, N_JOINTS - 1, 3)
    feet = [j - 1 for j in FOOT_JOINTS]  # ric has no row for the root
    turn = 2 * f[:-1, 0]
    step = np.zeros((t - 1, 3))
    step[:, 0], step[:, 2] = f[:-1, 1], f[:-1, 2]
    disp = step[:, None] + ric[1:, feet] - rotate_y(ric[:-1, feet], turn[:, None])  # (T-1, 4, 3)
    height = np.minimum(ric[:-1, feet, 1], ric[1:, feet, 1])
    on_floor = np.clip((FLOOR_NONE_M - height) / (FLOOR_NONE_M - FLOOR_FULL_M), 0.0, 1.0)
    c = np.maximum(np.clip(f[:-1, slice(*sl["foot_contact"])], 0.0, 1.0), on_floor)
    pull = -(c[..., None] * disp).sum(axis=1) / np.maximum(c.sum(axis=1), 1.0)[:, None]
    delta = np.zeros((t - 1, 3))
    run = np.zeros(3)
    for k in range(t - 1):
        run = FOOT_PLANT_EMA * pull[k] + (1.0 - FOOT_PLANT_EMA) * run
        delta[k, 0], delta[k, 2] = run[0], run[2]
    f[:-1, 1] += delta[:, 0]
    f[:-1, 2] += delta[:, 2]
    lv = slice(*sl["local_vel"])
    f[:-1, lv] = (f[:-1, lv].reshape(t - 1, N_JOINTS, 3) + rotate_y(delta, -turn)[:, None]).reshape(t - 1, -1)
    return f
