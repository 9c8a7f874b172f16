"""The representation core on synthetic motion: exact round trip, canonical frame, layout, resampling."""

from __future__ import annotations

import numpy as np
import pytest
from amd.core.features import (
    canonicalize,
    facing_headings,
    features_to_joints,
    foot_contacts,
    joints_to_features,
    resample,
    uniform_skeleton,
)
from amd.core.rotation import gaussian_filter_nearest, rotate_y
from amd.core.skeleton import FEATURE_SLICES, N_FEATURES, PARENTS, Skeleton, bone_lengths


def rest_pose(lengths: np.ndarray) -> np.ndarray:
    sk = Skeleton.from_bone_lengths(lengths)
    p = np.zeros((22, 3))
    for j in range(1, 22):
        p[j] = p[PARENTS[j]] + sk.offsets[j]
    return p


LENGTHS = np.array(
    [0, 0.1, 0.1, 0.12, 0.4, 0.4, 0.14, 0.4, 0.4, 0.06, 0.14, 0.14, 0.2, 0.08, 0.08, 0.1]
    + [0.12, 0.12, 0.28, 0.28, 0.25, 0.25]
)


def wandering(n: int = 240, seed: int = 0, start_heading: float = 2.5) -> np.ndarray:
    """A jittered rest pose walking a random path with turns through ±π, placed anywhere in the world."""
    rng = np.random.default_rng(seed)
    base = rest_pose(LENGTHS)
    base[:, 1] += 0.9
    heading = start_heading + np.cumsum(rng.normal(0, 0.08, n))
    joints = np.stack([rotate_y(base + rng.normal(0, 0.01, (22, 3)), h) for h in heading])
    path = np.cumsum(rotate_y(np.array([0.0, 0.0, 0.05]), heading), axis=0) + np.array([3.0, 0.2, -7.0])
    return joints + path[:, None]


def test_round_trip_is_exact_to_a_micrometre_with_float32_features():
    j = canonicalize(wandering())
    f = joints_to_features(j).astype(np.float32)
    assert f.shape == (239, N_FEATURES)
    assert np.abs(features_to_joints(f) - j[:-1]).max() < 1e-6


def test_round_trip_survives_a_full_spin_in_a_few_frames():
    base = rest_pose(LENGTHS)
    heading = np.linspace(0, 4 * np.pi, 60)  # 0.21 rad per frame, two full turns
    j = canonicalize(np.stack([rotate_y(base, h) for h in heading]))
    assert np.abs(features_to_joints(joints_to_features(j)) - j[:-1]).max() < 1e-9


def test_canonical_take_starts_at_origin_facing_plus_z_on_the_floor():
    j = canonicalize(wandering(seed=3))
    assert abs(j[..., 1].min()) < 1e-12
    assert np.allclose(j[0, 0, [0, 2]], 0, atol=1e-12)
    assert abs(facing_headings(j)[0]) < 1e-9
    # facing +Z with the body's left at +X: the left hip is on the +X side of the right hip
    assert j[0, 1, 0] > j[0, 2, 0]


def test_features_do_not_depend_on_where_the_take_was_captured():
    a = joints_to_features(canonicalize(wandering(seed=5)))
    moved = rotate_y(wandering(seed=5), 1.1) + np.array([10.0, 0.5, 4.0])
    b = joints_to_features(canonicalize(moved))
    assert np.abs(a - b).max() < 1e-9


def test_layout_slices_hold_what_they_name():
    j = canonicalize(wandering(seed=1))
    f = joints_to_features(j)
    sl = {k: slice(*v) for k, v in FEATURE_SLICES.items()}
    assert np.allclose(f[:, sl["root_y"]][:, 0], j[:-1, 0, 1])
    # ric: heights are absolute, XZ relative to the root
    ric = f[:, sl["ric"]].reshape(-1, 21, 3)
    assert np.allclose(ric[..., 1], j[:-1, 1:, 1])
    # speed of every joint is preserved by the local velocity
    lv = f[:, sl["local_vel"]].reshape(-1, 22, 3)
    assert np.allclose(np.linalg.norm(lv, axis=-1), np.linalg.norm(j[1:] - j[:-1], axis=-1))
    # 6-D rotations: two orthonormal columns
    r6 = f[:, sl["rot6d"]].reshape(-1, 21, 6)
    assert np.allclose(np.linalg.norm(r6[..., :3], axis=-1), 1) and np.allclose(
        np.sum(r6[..., :3] * r6[..., 3:], -1), 0
    )
    assert set(np.unique(f[:, sl["foot_contact"]])) <= {0.0, 1.0}


def test_rest_pose_standing_still_has_identity_rotations_and_full_contact():
    j = canonicalize(np.repeat(rest_pose(LENGTHS)[None], 10, axis=0))
    f = joints_to_features(j)
    r6 = f[:, slice(*FEATURE_SLICES["rot6d"])].reshape(-1, 21, 6)
    assert np.allclose(r6, [1, 0, 0, 0, 1, 0], atol=1e-9)
    assert np.all(f[:, slice(*FEATURE_SLICES["foot_contact"])] == 1)


def test_foot_contact_threshold_is_humanml3d_speed():
    j = np.zeros((3, 22, 3))
    j[1, 7, 0] = 0.04  # 0.0016 m²: contact
    j[2, 7, 0] = 0.04 + 0.05  # 0.0025 m²: no contact
    assert foot_contacts(j)[:, 0].tolist() == [1.0, 0.0]


def test_resample_30_to_20_fps_interpolates_positions_in_time():
    t30 = np.arange(31) / 30
    j = np.zeros((31, 22, 3))
    j[..., 0] = t30[:, None] ** 2
    r = resample(j, 30, 20)
    assert r.shape[0] == 21
    t20 = np.arange(21) / 20
    assert np.abs(r[:, 0, 0] - t20**2).max() < 1.2e-3  # linear interpolation of a parabola
    assert r[0, 0, 0] == 0 and abs(r[-1, 0, 0] - 1.0) < 1e-12


def test_uniform_skeleton_gives_every_bone_the_target_length_and_keeps_directions():
    j = wandering(seed=2)
    target = LENGTHS * 1.3
    u = uniform_skeleton(j, target)
    assert np.allclose(bone_lengths(u)[:, 1:], target[1:])
    d0 = (j[:, 4] - j[:, 1]) / np.linalg.norm(j[:, 4] - j[:, 1], axis=-1, keepdims=True)
    d1 = (u[:, 4] - u[:, 1]) / np.linalg.norm(u[:, 4] - u[:, 1], axis=-1, keepdims=True)
    assert np.allclose(d0, d1)


def test_gaussian_filter_matches_scipy_nearest():
    from scipy.ndimage import gaussian_filter1d

    x = np.random.default_rng(0).normal(size=(50, 3))
    assert np.allclose(gaussian_filter_nearest(x, 20.0), gaussian_filter1d(x, 20.0, axis=0, mode="nearest"))


def test_bad_shapes_are_refused_with_the_shape_named():
    with pytest.raises(ValueError, match=r"\(5, 21, 3\)"):
        joints_to_features(np.zeros((5, 21, 3)))
    with pytest.raises(ValueError, match="263"):
        features_to_joints(np.zeros((5, 262)))


def test_skeleton_file_round_trips_and_rejects_other_bodies(tmp_path):
    sk = Skeleton.from_bone_lengths(LENGTHS)
    sk.save(tmp_path / "s.json")
    back = Skeleton.load(tmp_path / "s.json")
    assert np.allclose(back.bone_lengths, LENGTHS, atol=1e-6) and back.fps == 20
    bad = sk.to_json()
    bad["parents"][4] = 2
    with pytest.raises(ValueError, match="22 SMPL-order joints"):
        Skeleton.from_json(bad)
