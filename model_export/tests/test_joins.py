"""Compound pairs (joins.py): synthetic joins at known frames, rejection, continuity, splits; the real cache."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from amd.core.features import facing_headings, features_to_joints, joints_to_features
from amd.core.rotation import rotate_y, wrap_angle
from amd.core.skeleton import N_JOINTS, PARENTS, REST_DIRECTIONS
from amd.data import joins
from amd.data import prepare as prep

LENGTHS = np.array([0, 0.1, 0.1, 0.12, 0.4, 0.4, 0.14, 0.4, 0.4, 0.05, 0.14, 0.14]
                   + [0.1, 0.08, 0.08, 0.12, 0.12, 0.12, 0.27, 0.27, 0.25, 0.25])  # fmt: skip
L_ELBOW, L_WRIST, L_SHOULDER = 18, 20, 16


def _pose(theta: float) -> np.ndarray:
    """A standing body (rest directions, legs down) whose left arm hangs at angle theta from down."""
    j = np.zeros((N_JOINTS, 3))
    j[0] = [0, 0.95, 0]
    for k in range(1, N_JOINTS):
        j[k] = j[PARENTS[k]] + LENGTHS[k] * np.asarray(REST_DIRECTIONS[k], dtype=np.float64)
    arm = np.array([np.sin(theta), -np.cos(theta), 0.0])  # in the body's XY plane, +X is the body's left
    j[L_ELBOW] = j[L_SHOULDER] + LENGTHS[L_ELBOW] * arm
    j[L_WRIST] = j[L_ELBOW] + LENGTHS[L_WRIST] * arm
    return j


def _motion(thetas: np.ndarray, speed: float = 0.0, heading: float = 0.0, origin=(0.0, 0.0)) -> np.ndarray:
    """Poses along a straight line at `speed` m/frame, facing `heading`, starting at `origin` (XZ)."""
    frames = np.stack([_pose(t) for t in thetas])
    frames[..., 2] += speed * np.arange(len(thetas))[:, None]
    frames = rotate_y(frames, heading)
    frames[..., 0] += origin[0]
    frames[..., 2] += origin[1]
    return frames


def _takes(*specs):
    """(takes, features, joints) from (content, style, split, joints) tuples."""
    takes, feats, jts = [], [], []
    for k, (content, style, split, j) in enumerate(specs):
        takes.append(
            {
                "id": f"t{k}",
                "content": content,
                "style": style,
                "split": split,
                "n_frames": len(j) - 1,
                "padded_frames": 0,
            }
        )
        feats.append(joints_to_features(j).astype(np.float32))
        jts.append(j.astype(np.float32))
    return takes, feats, jts


I0, J0, N = 80, 12, 100  # A joins B at A's frame 80 and B's frame 12; both have 100 feature frames
V = 0.02  # rad per frame


def _matching_pair():
    theta_a = 0.3 + V * np.arange(N + 1)
    t = np.arange(N + 1) - J0
    theta_b = theta_a[I0] + V * t + 0.003 * t * (t - 1)  # B passes A's pose and velocity at j0 only
    a = _motion(theta_a, speed=0.01)
    b = _motion(theta_b, speed=0.01, heading=1.3, origin=(4.0, -2.0))
    return a, b


def _joins_of(entry, takes, ca, cb):
    return [p for p in entry["pairs"] if takes[p["a"]]["content"] == ca and takes[p["b"]]["content"] == cb]


def test_a_pair_that_matches_at_known_frames_is_joined_there():
    a, b = _matching_pair()
    takes, feats, jts = _takes(("wave", "neutral", "train", a), ("bow", "neutral", "train", b))
    entry, cf, cj = joins.compound_pairs(takes, feats, jts)
    (p,) = _joins_of(entry, takes, "wave", "bow")
    assert (p["a_frame"], p["b_frame"]) == (I0, J0)
    assert p["distance"] < 1e-5
    assert (p["prev_len"], p["cur_len"]) == (80, 88)  # 80 frames before the join; 100 - 12 -> 88
    assert p["a_range"] == [0, 80] and p["b_range"] == [12, 100]
    f = cf[slice(*p["feature_range"])]
    assert len(f) == p["prev_len"] + p["cur_len"] and len(cj[slice(*p["joint_range"])]) == len(f) + 1
    # the joined motion is A's up to the join (A already starts at the origin facing +Z), B's after the crossfade
    seg = cj[slice(*p["joint_range"])].astype(np.float64)
    assert np.abs(seg[: p["prev_len"]] - a[:I0]).max() < 1e-5
    rel = seg - seg[:, :1]
    assert np.abs(rel[p["prev_len"] + 10 :, :, 1] - (b - b[:, :1])[J0 + 10 :, :, 1]).max() < 1e-5
    # and B is placed to continue A: its root keeps A's 0.01 m/frame straight on, A's facing
    steps = np.linalg.norm(np.diff(seg[:, 0, [0, 2]], axis=0), axis=1)
    assert np.abs(steps - 0.01).max() < 1e-4 and np.abs(facing_headings(seg)).max() < 1e-3


REAL_LIKE = {"distance_threshold": 0.15, "jerk_threshold": 0.22}  # the real corpus's values, near enough


def test_a_pair_that_never_matches_is_rejected():
    walking = _motion(np.full(N + 1, 0.1), speed=0.06)  # 1.2 m/s, arm down
    standing = _motion(np.full(N + 1, 2.6))  # still, arm up
    takes, feats, jts = _takes(("walk", "neutral", "train", walking), ("raise", "neutral", "train", standing))
    pairs, _, per, _ = joins.search_split(takes, feats, jts, [0, 1], REAL_LIKE)
    assert pairs == []
    assert per["walk -> raise"] == {"candidates": 1, "below_threshold": 0, "jerk_rejected": 0, "kept": 0}
    da = joins.descriptors(feats[0][joins.a_frames(N).start : joins.a_frames(N).stop])
    db = joins.descriptors(feats[1][: joins.b_frames(N).stop])
    assert joins.best_join(da, db)[2] > 0.3  # a 1.2 m/s velocity jump alone is 5 frames * 0.06 m/frame
    # and through the whole search the prompt pair is listed as one no real join supports
    entry, _, _ = joins.compound_pairs(takes, feats, jts)
    assert "walk -> raise" in entry["unsupported"]["train"] and not entry["pairs"]


def test_joined_motion_is_continuous_in_root_path_and_facing():
    # B is 4.5 m away and turned 75 degrees, and its arm is 0.1 rad off A's, so the crossfade has work to do
    a, _ = _matching_pair()
    t = np.arange(N + 1) - J0
    b = _motion(0.3 + V * I0 + 0.1 + V * t, speed=0.01, heading=1.3, origin=(4.0, -2.0))
    seg, f, p, c = joins.compound_segment(a, I0, b, J0, joins.JOIN_CONFIG)
    assert (p, c) == (80, 88)
    steps = np.linalg.norm(np.diff(seg[:, 0, [0, 2]], axis=0), axis=1)
    assert np.abs(steps - 0.01).max() < 1e-3  # the root keeps its 0.01 m/frame through the seam
    turn = np.abs(wrap_angle(np.diff(joins.raw_headings(seg))))
    assert turn.max() < 1e-3
    assert np.abs(facing_headings(seg)).max() < 1e-3  # one straight line, facing +Z throughout
    bones = np.linalg.norm(seg[:, 1:] - seg[:, list(PARENTS[1:])], axis=-1)
    assert np.abs(bones - LENGTHS[1:]).max() < 1e-6  # the crossfade keeps the skeleton
    # features of the joined motion integrate back to it
    assert np.abs(features_to_joints(f) - seg[:-1]).max() < 1e-6
    m = joins.seam_measures(seg, p)
    assert m["seam_root_step"] < 0.011 and m["seam_turn"] < 1e-3


def test_no_pair_mixes_splits_even_when_takes_match_across_them():
    a, b = _matching_pair()
    takes, feats, jts = _takes(
        ("wave", "neutral", "train", a),
        ("bow", "neutral", "test", b),  # a -> b would be a perfect join, across splits
        ("bow", "neutral", "train", b[::-1].copy()),
        ("wave", "neutral", "test", a[::-1].copy()),
    )
    entry, _, _ = joins.compound_pairs(takes, feats, jts)
    assert set(entry["content_pairs"]) == {"train", "test"}
    for p in entry["pairs"]:
        assert takes[p["a"]]["split"] == takes[p["b"]]["split"] == p["split"]
    assert not any((p["a"], p["b"]) == (0, 1) for p in entry["pairs"])


def test_same_input_gives_the_same_pairs():
    a, b = _matching_pair()
    specs = [("wave", "neutral", "train", a), ("bow", "neutral", "train", b), ("bow", "happy", "train", b[::-1])]
    first = joins.compound_pairs(*_takes(*specs))[0]
    again = joins.compound_pairs(*_takes(*specs))[0]
    assert joins.digest(first) == joins.digest(again) and first["pairs"] == again["pairs"]


def test_join_frames_leave_the_crossfade_and_40_frames_each_side():
    cfg = joins.JOIN_CONFIG
    assert list(joins.a_frames(100)) == list(range(70, 91))
    assert list(joins.a_frames(55)) == list(range(40, 46))
    assert len(joins.a_frames(49)) == 0
    assert list(joins.b_frames(100)) == list(range(0, 30)) and list(joins.b_frames(45)) == list(range(0, 6))
    assert joins.pair_lengths(300, 400, 10) == (196, 196) and joins.pair_lengths(61, 90, 7) == (60, 80)
    assert cfg.crossfade <= 10 and cfg.region == 30
    pc = prep.CONFIG
    assert (cfg.window_min, cfg.window_max, cfg.window_unit) == (pc.window_min, pc.window_max, pc.window_unit)


# ---------------------------------------------------------------- the real cache


@pytest.fixture(scope="module")
def real():
    path = prep.prepare(quiet=True)
    index, features, joints, _, _ = prep.load_prepared(path)
    entry, cf, cj = joins.load_compound(path)
    return path, index, features, joints, entry, cf, cj


def test_real_cache_has_compound_pairs_in_both_splits_never_mixed(real):
    _, index, _, _, entry, _, _ = real
    takes = index["takes"]
    by_split = {s: [p for p in entry["pairs"] if p["split"] == s] for s in ("train", "test")}
    print({s: len(v) for s, v in by_split.items()})
    assert len(by_split["train"]) > 500 and len(by_split["test"]) > 50
    for p in entry["pairs"]:
        a, b = takes[p["a"]], takes[p["b"]]
        assert a["split"] == b["split"] == p["split"] and p["a"] != p["b"]
        assert (a["content"], a["style"]) != (b["content"], b["style"])
        assert p["distance"] <= entry["distance_threshold"]
        for n in (p["prev_len"], p["cur_len"]):
            assert 40 <= n <= 196 and n % 4 == 0
        assert p["a_range"][1] == p["a_frame"] and p["b_range"][0] == p["b_frame"]
        assert p["b_range"][1] <= b["n_frames"] and p["a_frame"] + 10 <= a["n_frames"]


def test_real_jerk_check_holds_for_every_accepted_pair(real):
    _, index, _, _, entry, _, cj = real
    cfg, thr = entry["config"], entry["jerk_threshold"]
    assert thr == pytest.approx(entry["corpus"]["jerk_percentiles"]["99"], abs=1e-4)
    peaks = []
    for p in entry["pairs"]:
        seg = cj[slice(*p["joint_range"])].astype(np.float64)
        # FlowMDM: third difference, per joint L1 over xyz, max over joints; frames touching the seam
        jerk = np.abs(np.diff(seg, n=3, axis=0)).sum(axis=-1).max(axis=-1)
        peaks.append(jerk[p["prev_len"] - 3 : p["prev_len"] + cfg["crossfade"]].max())
    peaks_a = np.array(peaks)
    print(f"peak jerk at seams: p50 {np.median(peaks_a):.4f}, max {peaks_a.max():.4f}, threshold {thr}")
    assert peaks_a.max() <= thr + 1e-4  # float32 storage


def test_real_joins_are_continuous_and_their_features_are_the_joined_motion(real):
    _, index, _, joints, entry, cf, cj = real
    takes, c = index["takes"], entry["corpus"]
    for p in entry["pairs"][:: max(1, len(entry["pairs"]) // 300)]:
        seg = cj[slice(*p["joint_range"])].astype(np.float64)
        f = cf[slice(*p["feature_range"])]
        assert np.abs(features_to_joints(f) - seg[:-1]).max() < 1e-3
        steps = np.linalg.norm(np.diff(seg[:, 0, [0, 2]], axis=0), axis=1)
        around = slice(p["prev_len"] - 2, p["prev_len"] + 12)
        assert steps[around].max() <= c["root_step_max"]
        assert np.abs(wrap_angle(np.diff(joins.raw_headings(seg))))[around].max() <= c["turn_max"]
        # prev is A's motion and cur after the crossfade B's, moved rigidly: heights are theirs
        a, b = takes[p["a"]], takes[p["b"]]
        ja = joints[slice(*a["joint_range"])][slice(*p["a_range"])]
        jb = joints[slice(*b["joint_range"])][p["b_frame"] + 10 : p["b_range"][1] + 1]
        assert np.abs(seg[: p["prev_len"], :, 1] - ja[..., 1]).max() < 1e-5
        assert np.abs(seg[p["prev_len"] + 10 :, :, 1] - jb[..., 1]).max() < 1e-5


def test_real_threshold_is_p90_of_training_frame_steps_and_walks_only_join_gestures_when_they_stop(real):
    _, index, features, _, entry, _, _ = real
    takes = index["takes"]
    assert entry["distance_threshold"] == pytest.approx(entry["corpus"]["step_distance_percentiles"]["90"], abs=1e-4)
    walk_into_gesture = [
        p
        for p in entry["pairs"]
        if takes[p["a"]]["content"] in ("walk-turn-left", "walk-turn-right", "run")
        and takes[p["b"]]["content"].startswith(("wave", "raise-up"))
    ]
    for p in walk_into_gesture:  # joined only where A has slowed down
        assert p["speed_a"] < 0.6, (takes[p["a"]]["id"], takes[p["b"]]["id"], p["speed_a"])
    assert "run -> wave-both-hands" in entry["unsupported"]["train"]


def test_real_search_is_deterministic_on_a_subset(real):
    _, index, features, joints, _, _, _ = real
    takes = index["takes"]
    keep = [k for k, t in enumerate(takes) if t["content"] in ("walk", "run", "bow", "jump")][::3]
    sub = [takes[k] for k in keep]
    fs = [features[slice(*takes[k]["feature_range"])] for k in keep]
    js = [joints[slice(*takes[k]["joint_range"])] for k in keep]
    cfg = dataclasses.replace(joins.JOIN_CONFIG, keep_max=2)
    first, f1, _ = joins.compound_pairs(sub, fs, js, cfg)
    again, f2, _ = joins.compound_pairs([dict(t) for t in sub], [f.copy() for f in fs], [j.copy() for j in js], cfg)
    assert first["pairs"] and joins.digest(first) == joins.digest(again) and np.array_equal(f1, f2)
