"""The paper's metrics on synthetic inputs with values known by hand or in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from amd.eval import (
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
from amd.eval.metrics import SKATE_JOINTS
from scipy.special import gammaln


def gaussian(n: int, d: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, d))


def static_body(n: int, height: float = 0.9) -> np.ndarray:
    """A still body: every joint at (0, height, 0) for n frames."""
    joints = np.zeros((n, 22, 3))
    joints[:, :, 1] = height
    return joints


# --- FID ---------------------------------------------------------------------------------------------


def test_fid_of_a_set_with_itself_is_zero():
    x = gaussian(500, 16, 0)
    assert fid(x, x) == pytest.approx(0.0, abs=1e-8)


def test_fid_of_a_mean_shift_is_the_squared_shift_for_equal_covariances():
    x = gaussian(500, 16, 1)
    shift = np.linspace(-1.0, 2.0, 16)
    assert fid(x, x + shift) == pytest.approx(float(shift @ shift), rel=1e-9)
    assert fid(x + shift, x) == pytest.approx(float(shift @ shift), rel=1e-9)


def test_frechet_distance_of_two_known_gaussians():
    # N(0, 1) vs N(3, 4) in 1-D: 3² + 1 + 4 − 2·√4 = 10.
    assert frechet_distance([0.0], [[1.0]], [3.0], [[4.0]]) == pytest.approx(10.0)


def test_fid_survives_singular_covariances_from_fewer_samples_than_dimensions():
    x = gaussian(6, 12, 2)
    value = fid(x, x)
    assert math.isfinite(value)
    assert value == pytest.approx(0.0, abs=1e-5)


def test_fid_rejects_mismatched_widths():
    with pytest.raises(ValueError):
        fid(gaussian(10, 4, 0), gaussian(10, 5, 0))


# --- R-precision, MM Dist ----------------------------------------------------------------------------


def test_r_precision_of_identical_text_and_motion_embeddings_is_one():
    e = gaussian(320, 16, 3)
    np.testing.assert_array_equal(r_precision(e, e, rng=0), [1.0, 1.0, 1.0])


def test_r_precision_of_unrelated_embeddings_is_chance_k_over_32():
    t, m = gaussian(32 * 300, 16, 4), gaussian(32 * 300, 16, 5)
    np.testing.assert_allclose(r_precision(t, m, rng=0), np.array([1, 2, 3]) / 32, atol=0.012)


def test_r_precision_counts_the_rank_of_the_matched_motion_in_a_hand_built_pool():
    # Texts at 10 i, motions at 10 i + 6: for every text but the first, motion i − 1 (4 away) is nearer
    # than its own (6 away), and its own is the second nearest. Ranking is invariant to the shuffle.
    t = (10.0 * np.arange(32))[:, None]
    m = t + 6.0
    np.testing.assert_allclose(r_precision(t, m, top_k=3, rng=7), [1 / 32, 1.0, 1.0])


def test_r_precision_drops_the_last_incomplete_batch_and_is_seeded():
    t, m = gaussian(70, 8, 6), gaussian(70, 8, 7)
    a, b = r_precision(t, m, rng=11), r_precision(t, m, rng=11)
    np.testing.assert_array_equal(a, b)
    assert np.all(np.diff(a) >= 0)
    # 70 pairs make two pools of 32: every rate is a multiple of 1/64.
    np.testing.assert_allclose(a * 64, np.round(a * 64), atol=1e-12)
    with pytest.raises(ValueError):
        r_precision(t[:31], m[:31], rng=0)


def test_mm_dist_is_the_mean_distance_of_matched_pairs():
    t = np.zeros((3, 2))
    m = np.array([[3.0, 4.0], [0.0, 1.0], [0.0, 0.0]])
    assert mm_dist(t, m) == pytest.approx(2.0)


# --- Diversity, MultiModality ------------------------------------------------------------------------


def test_diversity_of_a_gaussian_set_is_the_expected_pair_distance():
    # x − y ~ N(0, 2 I_D): E‖x − y‖ = 2 Γ((D+1)/2) / Γ(D/2).
    d = 128
    expected = 2.0 * math.exp(gammaln((d + 1) / 2) - gammaln(d / 2))
    assert diversity(gaussian(3000, d, 8), rng=0) == pytest.approx(expected, abs=0.25)


def test_diversity_of_one_repeated_point_is_zero_and_needs_more_points_than_pairs():
    assert diversity(np.ones((301, 4)), rng=0) == 0.0
    with pytest.raises(ValueError):
        diversity(np.ones((300, 4)), rng=0)


def test_multimodality_of_identical_samples_per_prompt_is_zero():
    per_prompt = gaussian(5, 8, 9)  # prompts differ, samples of one prompt do not
    emb = np.repeat(per_prompt[:, None, :], 30, axis=1)
    assert multimodality(emb, rng=0) == 0.0


def test_multimodality_of_gaussian_samples_is_the_expected_pair_distance():
    d = 128
    expected = 2.0 * math.exp(gammaln((d + 1) / 2) - gammaln(d / 2))
    emb = np.random.default_rng(10).normal(size=(100, 30, d))
    # A pair shares its index (distance 0) with probability 1/30, so the mean is a little below.
    value = multimodality(emb, rng=0)
    assert 0.8 * expected < value <= expected + 0.25
    with pytest.raises(ValueError):
        multimodality(emb[:, :10], rng=0)


# --- Accuracy, intervals -----------------------------------------------------------------------------


def test_accuracy_from_logits_and_from_predicted_classes():
    logits = np.array([[0.1, 0.9], [0.8, 0.2], [0.3, 0.7], [0.6, 0.4]])
    labels = np.array([1, 0, 0, 0])
    assert accuracy(logits, labels) == pytest.approx(0.75)
    assert accuracy(np.array([1, 0, 1, 0]), labels) == pytest.approx(0.75)


def test_mean_ci95_uses_the_population_std_as_t2m():
    mean, half = mean_ci95([1.0, 2.0, 3.0, 4.0])
    assert mean == pytest.approx(2.5)
    assert half == pytest.approx(1.96 * math.sqrt(1.25) / 2.0)
    mean, half = mean_ci95([0.7] * 20)
    assert (mean, half) == (pytest.approx(0.7), pytest.approx(0.0, abs=1e-12))


# --- Foot skating --------------------------------------------------------------------------------------


def feet_track(n: int, height: float, step_m: float, moving: tuple[int, ...] = SKATE_JOINTS) -> np.ndarray:
    joints = static_body(n)
    for j in SKATE_JOINTS:
        joints[:, j, 1] = height
    for j in moving:
        joints[:, j, 0] = step_m * np.arange(n)
    return joints


def test_a_planted_foot_does_not_skate():
    assert foot_skate_ratio(feet_track(40, 0.02, 0.0)) == 0.0


def test_a_foot_sliding_on_the_floor_skates_at_every_step():
    assert foot_skate_ratio(feet_track(40, 0.02, 0.05)) == 1.0
    assert foot_skate_ratio(feet_track(40, 0.02, 0.05, moving=SKATE_JOINTS[:1])) == 1.0  # either foot


def test_a_lifted_sliding_foot_does_not_skate():
    assert foot_skate_ratio(feet_track(40, 0.30, 0.05)) == 0.0


def test_a_slow_slide_under_the_speed_threshold_does_not_skate():
    assert foot_skate_ratio(feet_track(40, 0.02, 0.02)) == 0.0  # 2 cm/frame < 2.5 cm/frame at 20 fps


def test_foot_skate_counts_the_fraction_of_sliding_steps():
    joints = feet_track(41, 0.02, 0.0)
    for j in SKATE_JOINTS:
        joints[20:, j, 0] = 0.1 * np.arange(21)  # steps 20..39 of 40 slide at 10 cm/frame
    assert foot_skate_ratio(joints) == pytest.approx(0.5)


# --- Jerk ----------------------------------------------------------------------------------------------


def test_jerk_of_a_constant_velocity_motion_is_zero():
    t = np.arange(50)[:, None, None]
    joints = static_body(50) + np.array([0.03, -0.01, 0.02]) * t
    curve = jerk_curve(joints)
    assert curve.shape == (47,)
    np.testing.assert_allclose(curve, 0.0, atol=1e-12)


def test_jerk_of_a_cubic_is_six_per_frame_cubed_in_the_l1_sense():
    t = np.arange(20.0)
    joints = static_body(20)
    joints[:, 3, 0] = t**3
    np.testing.assert_array_equal(jerk_curve(joints), np.full(17, 6.0))
    joints[:, 5, 0] = t**3  # a second joint with x = t³, y = −t³: L1 over axes gives 12, the max
    joints[:, 5, 1] = -(t**3)
    np.testing.assert_array_equal(jerk_curve(joints), np.full(17, 12.0))


def stepped(n: int, seam: int, height: float) -> np.ndarray:
    """One joint jumps by `height` metres at the seam: third differences 1, −2, 1 at frames seam−3..seam−1."""
    joints = static_body(n)
    joints[seam:, 0, 2] += height
    return joints


def test_transition_window_splits_l_half_before_and_the_rest_after_the_seam():
    assert transition_window(10, 6) == (7, 13)
    assert transition_window(10, 5) == (8, 13)
    assert transition_window(100, 60) == (70, 130)


def test_transition_jerk_averages_the_windows_centred_on_each_seam():
    # Window of 6 at seam 10: frames 7..12, curve entries cover frames 7-10, 8-11, 9-12 → |1|, |−2|, |1|.
    one = transition_jerk([stepped(20, 10, 1.0)], [[10]], window=6, gt_jerk=0.0)
    np.testing.assert_allclose(one["curve"], [1.0, 2.0, 1.0])
    assert one["peak_jerk"] == pytest.approx(2.0)
    assert one["auj"] == pytest.approx(4.0)
    two = transition_jerk([stepped(20, 10, 1.0), stepped(30, 12, 2.0)], [[10], [12]], window=6, gt_jerk=0.5)
    np.testing.assert_allclose(two["curve"], [1.5, 3.0, 1.5])
    assert two["peak_jerk"] == pytest.approx(3.0)
    assert two["auj"] == pytest.approx(1.0 + 2.5 + 1.0)
    assert two["n_transitions"] == 2


def test_transition_jerk_skips_seams_whose_window_leaves_the_sequence():
    joints = stepped(20, 10, 1.0)
    out = transition_jerk([joints], [[2, 10, 17, 18]], window=6, gt_jerk=0.0)
    assert (out["n_transitions"], out["n_skipped"]) == (2, 2)  # 2 starts at −1, 18 ends at 21 > 20
    np.testing.assert_allclose(out["curve"], [0.5, 1.0, 0.5])  # seam 17's window (14..19) is still
    with pytest.raises(ValueError):
        transition_jerk([joints], [[1, 19]], window=6, gt_jerk=0.0)


def test_mean_jerk_pools_every_frame_of_the_real_sequences():
    t = np.arange(20.0)
    cubic = static_body(20)
    cubic[:, 0, 1] = t**3
    assert mean_jerk([cubic, static_body(20)]) == pytest.approx(3.0)
    assert mean_jerk([cubic, static_body(37)]) == pytest.approx(6.0 * 17 / (17 + 34))


# --- Beats ---------------------------------------------------------------------------------------------


def test_kinematic_beats_of_a_2hz_bounce_fall_on_its_speed_minima():
    # Positions swing at 1 Hz, so the speed dips twice a second: minima at displacement index 5 + 10 k.
    n = 120
    x = 0.3 * np.sin(2 * np.pi * (np.arange(n) - 0.5) / 20)
    joints = static_body(n)
    joints[:, :, 0] += x[:, None]
    beats = kinematic_beats(joints)
    expected = np.arange(5, n, 10)
    assert all(np.min(np.abs(expected - b)) <= 1 for b in beats)
    interior = expected[(expected >= 10) & (expected <= n - 10)]
    assert all(np.min(np.abs(beats - e)) <= 1 for e in interior)


def test_beat_align_score_of_identical_beats_is_one():
    beats = [5, 15, 25, 35]
    assert beat_align_score(beats, beats) == pytest.approx(1.0)


def test_beat_align_score_of_beats_three_frames_off_is_exp_minus_half():
    assert beat_align_score([5, 15, 25], [8, 18, 28]) == pytest.approx(math.exp(-0.5))


def test_beat_align_score_takes_the_nearest_dance_beat_and_scores_empty_input_zero():
    assert beat_align_score([10], [0, 12, 40]) == pytest.approx(math.exp(-4 / 18))
    assert beat_align_score([], [1, 2]) == 0.0
    assert beat_align_score([1, 2], []) == 0.0
