"""BVH parser and forward kinematics: real Bandai and CMU files, hand-made files, bad input, fuzz, speed."""

from __future__ import annotations

import random
import time

import numpy as np
import pytest
from amd.data.bvh import bvh_global_positions, euler_matrices, parse_bvh
from amd.data.mocap_errors import MocapError
from amd.data.retarget import read_bvh_take
from corpus_files import member


def bandai() -> tuple[str, str]:
    return member("bandai-namco/dataset-1.tar.xz", ".bvh")


SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
  JOINT Leg
  {
    OFFSET 2 -1 0
    CHANNELS 3 Xrotation Yrotation Zrotation
    JOINT Foot
    {
      OFFSET 0 -8 0
      CHANNELS 3 Yrotation Zrotation Xrotation
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
1 90 3 90 0 0 0 0 0 0 0 0 0 0 0
0 0 0 0 0 0 30 45 60 90 0 0 0 0 0
-1 2.5 1e2 10 20 30 40 50 60 70 80 90 11 22 33
"""


# ------------------------------------------------------------------------------------------- real files


def test_bandai_take_has_22_joints_132_channels_at_30_fps():
    name, text = bandai()
    m = parse_bvh(text, name)
    assert m.n_joints == 22
    assert m.names[:3] == ("joint_Root", "Hips", "Spine")
    assert m.frames.shape[1] == 132
    assert all(
        ch == ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation") for ch in m.channels
    )
    assert m.parents[:3] == (-1, 0, 1)
    assert m.frame_time == pytest.approx(1 / 30, rel=1e-5)
    take = read_bvh_take(text, name)
    assert take.naming == "bandai"
    assert take.fps == 30.0
    assert take.joints.shape == (m.n_frames, 22, 3)


def test_bandai_pelvis_stands_at_about_0_9_m_and_bone_lengths_are_constant():
    name, text = bandai()
    m = parse_bvh(text, name)
    pos = bvh_global_positions(m) * 0.01  # cm -> m
    # Every bone below Hips (joint_Root -> Hips is the global translation, not a bone).
    parents = np.array(m.parents[2:])
    lengths = np.linalg.norm(pos[:, 2:] - pos[:, parents], axis=-1)  # (F, 20)
    assert lengths.std(axis=0).max() < 1e-6
    # A bone's length equals its OFFSET length (FK only rotates offsets).
    np.testing.assert_allclose(lengths[0], np.linalg.norm(m.offsets[2:], axis=-1) * 0.01, atol=1e-6)
    take = read_bvh_take(text, name)
    assert 0.85 < np.median(take.joints[:, 0, 1]) < 0.97  # README: pelvis height ~93 cm
    assert take.joints[:, [10, 11], 1].min() > -0.05  # feet do not go through the floor


def test_cgspeed_05_03_has_31_joints_96_channels_and_435_frames():
    name, text = member("cmu-dance/cgspeed-bvh.tar.xz", "05_03.bvh")
    m = parse_bvh(text, name)
    assert (m.n_joints, m.frames.shape) == (31, (435, 96))
    assert m.channels[0] == ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
    assert m.names.count("LeftFingerBase") == 1 and "End Site" not in m.names
    np.testing.assert_allclose(m.offsets[m.names.index("LeftLeg")], [2.24963, -6.18082, 0.0])


def test_max_bvh_mixed_channel_orders_parse():
    name, text = member("cmu-dance/max-bvh.tar.xz", "131_01.bvh")
    m = parse_bvh(text, name)  # CRLF and LF mixed, arm chain Z X Y, the rest Z Y X
    assert m.frames.shape == (994, 96)
    assert m.channels[m.names.index("LeftShoulder")] == ("Zrotation", "Xrotation", "Yrotation")
    assert m.channels[m.names.index("LeftKnee")] == ("Zrotation", "Yrotation", "Xrotation")


# ---------------------------------------------------------------------------------- forward kinematics


def test_euler_matrices_are_intrinsic_in_listed_order():
    deg = np.array([[30.0, 45.0, 60.0]])
    rz, rx, ry = (euler_matrices(a, deg[:, [k]])[0] for k, a in enumerate("ZXY"))
    np.testing.assert_allclose(euler_matrices("ZXY", deg)[0], rz @ rx @ ry, atol=1e-15)
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    np.testing.assert_allclose(rz, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-15)


def test_fk_rotates_offsets_by_the_parent_and_uses_root_position_channels():
    m = parse_bvh(SMALL, "small.bvh")
    assert m.names == ("Hips", "Spine", "Leg", "Foot") and m.parents == (-1, 0, 0, 2)
    pos = bvh_global_positions(m)
    # Frame 0: root at (1, 90, 3), rotated 90° about Z: +Y offsets point to -X.
    np.testing.assert_allclose(pos[0, 0], [1, 90, 3])
    np.testing.assert_allclose(pos[0, 1], [1 - 10, 90, 3], atol=1e-12)
    np.testing.assert_allclose(pos[0, 2], [1 + 1, 90 + 2, 3], atol=1e-12)  # (2, -1, 0) -> (1, 2, 0)
    np.testing.assert_allclose(pos[0, 3], [1 + 1 + 8, 90 + 2, 3], atol=1e-12)
    # Frame 1: Leg rotated X90 (its own order X Y Z); Foot = Leg + R_leg · (0, -8, 0) = Leg + (0, 0, -8).
    np.testing.assert_allclose(pos[1, 2], [2, -1, 0], atol=1e-12)
    np.testing.assert_allclose(pos[1, 3], [2, -1, -8], atol=1e-12)
    # Frame 2: every joint rotated; check Foot against the chain composed by hand.
    f = m.frames[2]
    r_hips = euler_matrices("ZXY", f[None, 3:6])[0]
    r_leg = euler_matrices("XYZ", f[None, 9:12])[0]
    leg = f[0:3] + r_hips @ [2, -1, 0]
    np.testing.assert_allclose(pos[2, 3], leg + r_hips @ r_leg @ [0, -8, 0], atol=1e-12)


def test_position_channels_replace_the_offset_on_any_joint():
    text = (
        "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\n"
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        "JOINT Spine\n{\nOFFSET 0 10 0\nCHANNELS 6 Yposition Zrotation Xrotation Yrotation Xposition Zposition\n"
        "JOINT Neck\n{\nOFFSET 0 3 0\nCHANNELS 1 Yposition\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n}\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.01\n1 90 3 90 0 0  4 0 0 0 2 1  7\n"
    )
    m = parse_bvh(text, "pos.bvh")
    assert m.frames.shape == (1, 13)
    pos = bvh_global_positions(m)[0]
    # Spine: t = (2, 4, 1) from its channels (the OFFSET 0 10 0 is not used), rotated by the root's Z90.
    np.testing.assert_allclose(pos[1], [1 - 4, 90 + 2, 3 + 1], atol=1e-12)
    # Neck: only Y from its channel, X and Z from the OFFSET: t = (0, 7, 0) -> (-7, 0, 0).
    np.testing.assert_allclose(pos[2], pos[1] + [-7, 0, 0], atol=1e-12)


def test_crlf_and_lf_files_parse_identically():
    lf = parse_bvh(SMALL, "lf.bvh")
    crlf = parse_bvh(SMALL.replace("\n", "\r\n"), "crlf.bvh")
    np.testing.assert_array_equal(lf.frames, crlf.frames)
    np.testing.assert_array_equal(bvh_global_positions(lf), bvh_global_positions(crlf))


def test_end_sites_are_not_joints_and_frame_time_is_kept():
    m = parse_bvh(SMALL, "small.bvh")
    assert m.n_joints == 4 and m.frame_time == pytest.approx(0.0333333)
    assert m.frames[2, 2] == 100.0


# ------------------------------------------------------------------------------------------ bad input


def _raises(text: str, *fragments: str, name: str = "dataset-2_x.bvh") -> str:
    with pytest.raises(MocapError) as e:
        parse_bvh(text, name)
    msg = str(e.value)
    assert msg.startswith(f"{name}: "), msg
    for frag in fragments:
        assert frag in msg, msg
    return msg


def test_truncated_file_is_an_error_naming_the_file():
    _raises(SMALL.rsplit("\n", 2)[0] + "\n", "truncated", "Frames: says 3 but only 2")
    _raises(SMALL.split("MOTION")[0], "no MOTION")
    _raises(SMALL[: SMALL.index("JOINT Leg")], "no MOTION")


def test_wrong_value_count_names_the_frame():
    bad = SMALL.replace("0 0 0 0 0 0 30 45 60 90 0 0 0 0 0", "0 0 0 0 0 0 30 45 60 90 0 0 0 0")
    _raises(bad, "frame 1 has 14 values, expected 15", "line 30")


def test_nan_and_infinite_values_are_errors():
    _raises(SMALL.replace("30 45 60", "30 nan 60"), "frame 1", "Spine Xrotation", "NaN")
    _raises(SMALL.replace("30 45 60", "30 inf 60"), "frame 1", "infinite")
    _raises(SMALL.replace("30 45 60", "30 1e999 60"), "frame 1")
    _raises(SMALL.replace("OFFSET 0 -8 0", "OFFSET 0 nan 0"), "OFFSET y is nan")


def test_zero_frames_is_an_error():
    empty = SMALL.split("Frames:")[0] + "Frames: 0\nFrame Time: 0.0333333\n"
    _raises(empty, "Frames: 0", "no motion")


def test_non_numeric_values_are_errors():
    _raises(SMALL.replace("30 45 60", "30 abc 60"), "frame 1", "'abc' is not a number")
    _raises(SMALL.replace("OFFSET 2 -1 0", "OFFSET 2 x 0"), "'x' is not a number")
    _raises(SMALL.replace("Frames: 3", "Frames: three"), "not a count")
    _raises(SMALL.replace("Frame Time: 0.0333333", "Frame Time: 0"), "Frame Time")


def test_unbalanced_braces_are_errors():
    _raises(SMALL.replace("    }\n  }\n  JOINT Leg", "    }\n  JOINT Leg", 1), "unbalanced braces")
    _raises(SMALL.replace("MOTION", "}\nMOTION"), "'}' without a matching '{'")


def test_bad_channels_are_errors():
    _raises(
        SMALL.replace("CHANNELS 3 Xrotation Yrotation Zrotation", "CHANNELS 1000000000 Xrotation"), "expected 0 to 6"
    )
    _raises(
        SMALL.replace("Xrotation Yrotation Zrotation", "Xrotation Wrotation Zrotation"), "unknown channel 'Wrotation'"
    )
    _raises(SMALL.replace("Xrotation Yrotation Zrotation", "Xrotation Xrotation Zrotation"), "listed twice")


def test_huge_frames_count_fails_fast_without_allocating():
    start = time.perf_counter()
    _raises(SMALL.replace("Frames: 3", f"Frames: {10**12}"), "truncated", str(10**12))
    _raises(SMALL.replace("Frames: 3", "Frames: " + "9" * 5000), "not a count")
    assert time.perf_counter() - start < 0.5


def test_nesting_deeper_than_256_is_an_error():
    depth = 300
    head = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n"
    body = "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n" for k in range(depth))
    text = head + body + "}\n" * (depth + 1) + "MOTION\nFrames: 1\nFrame Time: 0.01\n" + "0 " * 3 * (depth + 1)
    _raises(text, "nested deeper than 256")
    ok = 200
    body = "".join(f"JOINT j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n" for k in range(ok))
    text = head + body + "}\n" * (ok + 1) + "MOTION\nFrames: 1\nFrame Time: 0.01\n" + "0 " * 3 * (ok + 1)
    assert bvh_global_positions(parse_bvh(text, "deep.bvh"))[0, -1, 1] == pytest.approx(ok)


def test_duplicate_joint_names_are_errors():
    _raises(SMALL.replace("JOINT Foot", "JOINT Spine"), "'Spine' appears twice")


def test_random_byte_mutations_raise_only_mocap_error():
    rng = random.Random(20240613)
    base = SMALL.encode()
    outcomes = {"ok": 0, "error": 0}
    for trial in range(300):
        data = bytearray(base)
        for _ in range(rng.randint(1, 3)):
            op = rng.randrange(4)
            pos = rng.randrange(len(data))
            if op == 0:
                data[pos] = rng.randrange(256)
            elif op == 1:
                data.insert(pos, rng.choice(b"{}0123456789.-+e \n\tnaXYZ:"))
            elif op == 2:
                del data[pos : pos + rng.randint(1, 12)]
            else:
                data[pos:pos] = data[rng.randrange(len(data)) :][: rng.randint(1, 40)]
        text = data.decode("latin-1")
        start = time.perf_counter()
        try:
            m = parse_bvh(text, f"fuzz{trial}.bvh")
            bvh_global_positions(m)
            outcomes["ok"] += 1
        except MocapError as e:
            assert str(e).startswith(f"fuzz{trial}.bvh: ")
            outcomes["error"] += 1
        with pytest.raises(MocapError):  # unknown naming at best
            read_bvh_take(text, f"fuzz{trial}.bvh")
        assert time.perf_counter() - start < 1.0
    assert outcomes["ok"] >= 1 and outcomes["error"] > 100, outcomes


def test_non_text_input_is_a_mocap_error():
    with pytest.raises(MocapError, match="^b.bvh: expected text"):
        parse_bvh(b"HIERARCHY", "b.bvh")  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------------ speed


def test_bandai_parse_and_fk_take_under_50_ms_median():
    name, text = bandai()
    times = []
    for _ in range(9):
        start = time.perf_counter()
        bvh_global_positions(parse_bvh(text, name))
        times.append(time.perf_counter() - start)
    assert float(np.median(times)) < 0.050, times
