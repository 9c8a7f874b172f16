"""plant_feet (amd.core.planting): the root moved so that feet in predicted contact or on the floor stop sliding."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from amd.core.features import features_to_joints, joints_to_features
from amd.core.planting import FLOOR_FULL_M, FLOOR_NONE_M, FOOT_PLANT_EMA, plant_feet
from amd.core.rotation import rotate_y
from amd.core.skeleton import FEATURE_SLICES, FOOT_JOINTS, Skeleton
from amd.eval.metrics import foot_skate_ratio
from amd.vectors import _graded_contacts, synthetic_turning_walk

SKELETON = Skeleton.from_json(json.loads((Path(__file__).resolve().parents[2] / "testdata/skeleton.json").read_text()))
FC = slice(*FEATURE_SLICES["foot_contact"])


RIC_Y = slice(FEATURE_SLICES["ric"][0] + 1, FEATURE_SLICES["ric"][1], 3)


def standing_glide(frames: int = 30, step: float = 0.05, lift: float = 0.1) -> np.ndarray:
    """One pose of the synthetic walk held still while the root glides `step` m a frame along +Z: pure skating,
    `lift` m above the floor (by default above FLOOR_NONE_M: off the floor)."""
    f = np.repeat(joints_to_features(synthetic_turning_walk(SKELETON))[:1], frames, axis=0)
    f[:, 0], f[:, 1], f[:, 2] = 0.0, 0.0, step
    f[:, FEATURE_SLICES["root_y"][0]] += lift
    f[:, RIC_Y] += lift
    f[:, FC] = 0.0
    return f


def lowest_foot(f: np.ndarray) -> float:
    return float(features_to_joints(f)[:, list(FOOT_JOINTS), 1].min())


def slide_of(f: np.ndarray, joint: int = FOOT_JOINTS[1]) -> np.ndarray:
    return np.linalg.norm(np.diff(features_to_joints(f)[:, joint, [0, 2]], axis=0), axis=-1)


def walk_with_graded_contacts() -> np.ndarray:
    """The synthetic walk with the vectors' graded contacts (between and beyond 0 and 1, as a denoiser emits)."""
    return _graded_contacts(joints_to_features(synthetic_turning_walk(SKELETON)))


def test_no_contact_off_the_floor_changes_nothing():
    f = standing_glide()
    assert lowest_foot(f) > FLOOR_NONE_M and np.array_equal(plant_feet(f), f)


def test_a_foot_on_the_floor_is_planted_whatever_its_contact_channel_says():
    on_floor = standing_glide(lift=0.0)
    assert lowest_foot(on_floor) < FLOOR_FULL_M and not on_floor[:, FC].any()
    planted = plant_feet(on_floor)
    slide = slide_of(planted)
    assert np.allclose(slide, 0.05 * (1 - FOOT_PLANT_EMA) ** np.arange(1, len(slide) + 1))
    assert foot_skate_ratio(features_to_joints(on_floor)) == 1.0
    assert foot_skate_ratio(features_to_joints(planted)) < 0.1
    # between FLOOR_FULL_M and FLOOR_NONE_M a foot's weight falls linearly (joint heights from the joints)
    lifted = standing_glide(lift=0.04)
    heights = features_to_joints(lifted)[0, list(FOOT_JOINTS), 1]
    weight = np.clip((FLOOR_NONE_M - heights) / (FLOOR_NONE_M - FLOOR_FULL_M), 0.0, 1.0).sum()
    assert 0.1 < weight < 0.9
    assert np.allclose(slide_of(plant_feet(lifted))[-5:], 0.05 * (1 - weight))


def test_a_foot_in_contact_stops_sliding_at_the_running_mean_rate():
    f = standing_glide()
    f[:, FC.start + 1] = 1.0  # l_foot in contact throughout
    before, after = features_to_joints(f), features_to_joints(plant_feet(f))
    slide = np.linalg.norm(np.diff(after[:, FOOT_JOINTS[1], [0, 2]], axis=0), axis=-1)
    # pull = -step every frame, so the running mean leaves step (1 - EMA)^(t+1) of the glide
    assert np.allclose(slide, 0.05 * (1 - FOOT_PLANT_EMA) ** np.arange(1, len(slide) + 1))
    # heights and the pose are as generated: only the root's horizontal path moved
    assert np.array_equal(after[..., 1], before[..., 1])
    assert np.allclose(after - after[:, :1], before - before[:, :1])
    # a foot half in contact is pulled back half
    f[:, FC.start + 1] = 0.5
    assert np.allclose(slide_of(plant_feet(f))[-5:], 0.025)


def test_local_velocities_move_with_the_root_and_a_prefix_stays_a_prefix():
    f = walk_with_graded_contacts()
    planted = plant_feet(f)
    before, after = features_to_joints(f), features_to_joints(planted)
    # each joint's extra displacement t -> t+1 in the world, seen from the root frame of t, is what local_vel gained
    phi = np.concatenate([[0.0], 2 * np.cumsum(f[:-1, 0])])
    extra = rotate_y(np.diff(after, axis=0) - np.diff(before, axis=0), phi[:-1, None])
    lv = slice(*FEATURE_SLICES["local_vel"])
    gained = (planted[:-1, lv] - f[:-1, lv]).reshape(len(f) - 1, -1, 3)
    assert np.abs(gained).max() > 1e-3 and np.allclose(gained, extra, atol=1e-12)
    assert np.array_equal(planted[-1], f[-1])
    for n in (10, 40, len(f) - 1):
        assert np.array_equal(features_to_joints(plant_feet(f[:n])), after[:n])
