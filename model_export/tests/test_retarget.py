"""Namings -> 22 SMPL joints, units, frame rates and the take readers, on corpus files and made-up ones."""

from __future__ import annotations

import random
import time

import numpy as np
import pytest
from amd.core.skeleton import JOINT_NAMES
from amd.data.asf_amc import amc_bone_positions, parse_amc, parse_asf
from amd.data.bvh import bvh_global_positions, parse_bvh
from amd.data.mocap_errors import MocapError
from amd.data.retarget import (
    CMU_UNIT_M,
    NAMINGS,
    cgspeed_fps,
    detect_naming,
    guess_scale_to_metres,
    read_amc_take,
    read_bvh_take,
    to_smpl22,
)
from corpus_files import member

J = JOINT_NAMES.index


# A Mixamo-like rig in centimetres: (name, parent, offset); T-pose facing +Z, left = +X, Y up.
MIXAMO_RIG = (
    ("Hips", None, (0, 100, 0)),
    ("Spine", "Hips", (0, 10, 0)),
    ("Spine1", "Spine", (0, 12, 0)),
    ("Spine2", "Spine1", (0, 14, 0)),
    ("Neck", "Spine2", (0, 16, 0)),
    ("Head", "Neck", (0, 10, 0)),
    ("LeftShoulder", "Spine2", (6, 12, 0)),
    ("LeftArm", "LeftShoulder", (12, 0, 0)),
    ("LeftForeArm", "LeftArm", (28, 0, 0)),
    ("LeftHand", "LeftForeArm", (26, 0, 0)),
    ("RightShoulder", "Spine2", (-6, 12, 0)),
    ("RightArm", "RightShoulder", (-12, 0, 0)),
    ("RightForeArm", "RightArm", (-28, 0, 0)),
    ("RightHand", "RightForeArm", (-26, 0, 0)),
    ("LeftUpLeg", "Hips", (9, -6, 0)),
    ("LeftLeg", "LeftUpLeg", (0, -42, 0)),
    ("LeftFoot", "LeftLeg", (0, -40, 0)),
    ("LeftToeBase", "LeftFoot", (0, -8, 12)),
    ("RightUpLeg", "Hips", (-9, -6, 0)),
    ("RightLeg", "RightUpLeg", (0, -42, 0)),
    ("RightFoot", "RightLeg", (0, -40, 0)),
    ("RightToeBase", "RightFoot", (0, -8, 12)),
)


def mixamo_bvh(prefix: str = "mixamorig:", unit: float = 1.0, root_y: float = 100.0, frames: int = 4) -> str:
    """BVH text of MIXAMO_RIG (lengths × `unit`, i.e. unit 1 = cm, 0.01 = m), knees bending over frames."""
    children: dict[str | None, list[int]] = {}
    for k, (_, parent, _) in enumerate(MIXAMO_RIG):
        children.setdefault(parent, []).append(k)
    lines = ["HIERARCHY"]

    def emit(k: int, depth: int) -> None:
        name, parent, off = MIXAMO_RIG[k]
        pad = "\t" * depth
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {prefix}{name}")
        lines.append(f"{pad}{{")
        x, y, z = (0.0, 0.0, 0.0) if parent is None else (v * unit for v in off)
        lines.append(f"{pad}\tOFFSET {x:.9f} {y:.9f} {z:.9f}")
        pos = "Xposition Yposition Zposition " if parent is None else ""
        lines.append(f"{pad}\tCHANNELS {6 if parent is None else 3} {pos}Zrotation Xrotation Yrotation")
        kids = children.get(name, [])
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t{{", f"{pad}\t\tOFFSET 0 {5 * unit:.6f} 0", f"{pad}\t}}"])
        lines.append(f"{pad}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0333333"]
    order = [k for k in _depth_first(children)]
    for f in range(frames):
        row: list[float] = []
        for k in order:
            name = MIXAMO_RIG[k][0]
            if k == 0:
                row += [0.0, root_y * unit, 5.0 * f * unit]
            knee = 20.0 * f if name.endswith("Leg") and not name.endswith("UpLeg") else 0.0
            row += [0.0, knee, 0.0]  # Z X Y
        lines.append(" ".join(f"{v:.10g}" for v in row))
    return "\n".join(lines) + "\n"


def _depth_first(children: dict[str | None, list[int]]) -> list[int]:
    out: list[int] = []

    def visit(k: int) -> None:
        out.append(k)
        for c in children.get(MIXAMO_RIG[k][0], []):
            visit(c)

    visit(children[None][0])
    return out


# ---------------------------------------------------------------------------------------- naming


def test_every_naming_table_lists_the_22_joints_in_order():
    for naming, table in NAMINGS.items():
        assert tuple(table) == JOINT_NAMES, naming
        for joint, src in table.items():
            assert sum(w for _, w in src) == pytest.approx(1.0), (naming, joint)


def test_detect_naming_recognises_the_corpus_skeletons():
    for archive, suffix, naming in (
        ("bandai-namco/dataset-1.tar.xz", ".bvh", "bandai"),
        ("cmu-dance/cgspeed-bvh.tar.xz", "05_03.bvh", "cgspeed"),
        ("cmu-dance/max-bvh.tar.xz", "131_01.bvh", "cmu_max"),
    ):
        name, text = member(archive, suffix)
        assert detect_naming(parse_bvh(text, name).names) == naming
    _, asf = member("cmu-dance/asf-amc.tar.xz", "05.asf")
    assert detect_naming(("root",) + tuple(b.name for b in parse_asf(asf, "05.asf").bones)) == "asf"


def test_mixamo_naming_with_and_without_prefixes():
    names = [n for n, _, _ in MIXAMO_RIG]
    for prefix in ("mixamorig:", "", "Character1:", "mixamorig1:", "mixamorig_"):
        assert detect_naming([prefix + n for n in names]) == "mixamo", prefix
    # Two names that set cgspeed (MotionBuilder) and Mixamo apart: Neck1 vs Spine2.
    assert detect_naming([n for n in names if n != "Spine2"] + ["Neck1", "Spine2"]) == "mixamo"


def test_unknown_skeleton_lists_the_target_joints_not_found():
    names = [n for n, _, _ in MIXAMO_RIG if n not in ("LeftLeg", "RightHand")]
    with pytest.raises(MocapError) as e:
        detect_naming(names, "user.bvh")
    msg = str(e.value)
    assert msg.startswith("user.bvh: unknown skeleton naming (closest: mixamo, 20/22 joints)")
    assert "l_knee (LeftLeg)" in msg and "r_wrist (RightHand)" in msg and "l_hip" not in msg
    text = mixamo_bvh().replace("mixamorig:LeftLeg", "mixamorig:LeftShin")
    with pytest.raises(MocapError, match=r"^user\.bvh: unknown skeleton naming.*l_knee \(LeftLeg\)"):
        read_bvh_take(text, "user.bvh")


def test_bandai_spine3_is_the_chest_neck_midpoint_and_the_rest_are_joints():
    name, text = member("bandai-namco/dataset-1.tar.xz", ".bvh")
    m = parse_bvh(text, name)
    pos = bvh_global_positions(m)
    smpl = to_smpl22(m.names, pos)
    i = m.names.index
    np.testing.assert_allclose(smpl[:, J("spine3")], (pos[:, i("Chest")] + pos[:, i("Neck")]) / 2)
    for joint, source in (("pelvis", "Hips"), ("l_hip", "UpperLeg_L"), ("r_foot", "Toes_R"), ("l_collar", "Shoulder_L"),
                          ("l_shoulder", "UpperArm_L"), ("r_wrist", "Hand_R"), ("head", "Head")):  # fmt: skip
        np.testing.assert_array_equal(smpl[:, J(joint)], pos[:, i(source)])


def test_asf_collar_is_the_middle_of_the_clavicle_and_neck_the_upperneck_start():
    _, asf = member("cmu-dance/asf-amc.tar.xz", "05.asf")
    skel = parse_asf(asf, "05.asf")
    bones = amc_bone_positions(skel, parse_amc(":DEGREES\n1\nroot 0 16 0 0 0 0\n", skel, "rest.amc"))
    smpl = to_smpl22(bones.names, bones.starts)
    b = bones.names.index
    np.testing.assert_allclose(
        smpl[0, J("l_collar")], (bones.starts[0, b("lclavicle")] + bones.starts[0, b("lhumerus")]) / 2
    )
    np.testing.assert_array_equal(smpl[0, J("neck")], bones.starts[0, b("upperneck")])
    # Rest pose: the collar lies between the spine and the shoulder, to the left (+X).
    assert 0 < smpl[0, J("l_collar"), 0] < smpl[0, J("l_shoulder"), 0]
    assert smpl[0, J("spine1"), 1] < smpl[0, J("spine2"), 1] < smpl[0, J("spine3"), 1] < smpl[0, J("neck"), 1]


# ------------------------------------------------------------------------------------------- units


def test_synthetic_mixamo_bvh_in_centimetres_maps_and_scales_to_metres():
    take = read_bvh_take(mixamo_bvh(), "user_mixamo.bvh")
    assert take.naming == "mixamo" and take.fps == 30.0 and take.joints.shape == (4, 22, 3)
    j0 = take.joints[0]
    np.testing.assert_allclose(j0[J("pelvis")], [0, 1.0, 0], atol=1e-9)
    np.testing.assert_allclose(j0[J("l_knee")], [0.09, 0.52, 0], atol=1e-9)
    np.testing.assert_allclose(j0[J("r_foot")], [-0.09, 0.04, 0.12], atol=1e-9)
    np.testing.assert_allclose(j0[J("spine3")], [0, 1.36, 0], atol=1e-9)
    np.testing.assert_allclose(j0[J("l_wrist")], [0.72, 1.48, 0], atol=1e-9)
    # Frame 3: knees bent 60° about X (ankles swing back, -Z), the root moved 15 cm forward.
    j3 = take.joints[3]
    np.testing.assert_allclose(
        j3[J("l_ankle")] - j3[J("l_knee")], [0, -0.4 * 0.5, 0.4 * np.sin(np.radians(-60))], atol=1e-6
    )
    assert j3[J("pelvis"), 2] == pytest.approx(0.15)


def test_units_are_guessed_from_the_leg_length():
    ref = read_bvh_take(mixamo_bvh(), "cm.bvh").joints
    for unit, scale in (("m", 0.01), ("mm", 10.0), ("in", 1 / 2.54), ("cmu", 0.01 / CMU_UNIT_M)):
        take = read_bvh_take(mixamo_bvh(unit=scale), f"{unit}.bvh")
        np.testing.assert_allclose(take.joints, ref, atol=2e-6, err_msg=unit)
    joints_cm = to_smpl22([n for n, _, _ in MIXAMO_RIG], bvh_global_positions(parse_bvh(mixamo_bvh(), "x.bvh")))
    assert guess_scale_to_metres("mixamo", joints_cm) == 0.01
    assert guess_scale_to_metres("mixamo", joints_cm / 100) == 1.0
    assert guess_scale_to_metres("bandai", joints_cm) == 0.01
    assert guess_scale_to_metres("asf", joints_cm) == pytest.approx(0.056444, abs=1e-6)
    with pytest.raises(MocapError, match=r"^giant\.bvh: cannot tell the units"):
        read_bvh_take(mixamo_bvh(unit=3.0), "giant.bvh")  # legs of 2.46 m, 246 cm, … fit nothing


def test_absurd_magnitudes_are_rejected():
    with pytest.raises(MocapError, match=r"^far\.bvh: joint positions reach .* \(more than 1 km\)"):
        read_bvh_take(mixamo_bvh(root_y=2e5), "far.bvh")  # 2 km up
    with pytest.raises(MocapError, match=r"^overflow\.bvh: "):
        read_bvh_take(mixamo_bvh(root_y=1e306), "overflow.bvh")


def test_to_smpl22_checks_the_positions_shape():
    with pytest.raises(MocapError, match=r"^s: positions have shape \(2, 3, 3\), expected \(F, 22, 3\)"):
        to_smpl22([n for n, _, _ in MIXAMO_RIG], np.zeros((2, 3, 3)), name="s")


# ------------------------------------------------------------------------------- CMU BVH takes


def test_max_bvh_131_01_has_plausible_bones_and_standing_height():
    name, text = member("cmu-dance/max-bvh.tar.xz", "131_01.bvh")
    take = read_bvh_take(text, name)
    assert take.naming == "cmu_max" and take.fps == 120.0
    assert take.joints.shape == (994, 22, 3)  # no T-pose frame to drop
    for side in ("l", "r"):
        femur = np.linalg.norm(take.joints[:, J(f"{side}_knee")] - take.joints[:, J(f"{side}_hip")], axis=-1)
        assert 0.35 < femur.mean() < 0.45 and femur.std() < 1e-9
    assert 0.85 < np.median(take.joints[:, J("pelvis"), 1]) < 1.05
    assert np.median(take.joints[:, J("head"), 1]) > 1.3


def test_cgspeed_bvh_drops_the_t_pose_frame_and_keeps_120_fps():
    name, text = member("cmu-dance/cgspeed-bvh.tar.xz", "05_03.bvh")
    m = parse_bvh(text, name)
    take = read_bvh_take(text, name)
    assert take.naming == "cgspeed" and take.fps == 120.0 and take.joints.shape[0] == m.n_frames - 1 == 434
    expected = to_smpl22(m.names, bvh_global_positions(m)[1:2]) * 0.0254 / 0.45
    np.testing.assert_allclose(take.joints[:1], expected)
    # Frame 0 of the file is cgspeed's T-pose (LeftUpLeg Z -21, README), dropped from the take.
    assert m.frames[0, 9] == -21.0  # LeftUpLeg Z -21


def test_cgspeed_frame_rate_follows_the_capture_not_the_file():
    name, text = member("cmu-dance/cgspeed-bvh.tar.xz", "05_03.bvh")
    slow = text.replace("Frame Time: .0083333", "Frame Time: .033333")
    assert "Frame Time: .033333\n" in slow
    assert read_bvh_take(slow, "05_03.bvh").fps == 120.0
    assert read_bvh_take(text, "60_04.bvh").fps == 60.0
    assert read_bvh_take(slow, "cgspeed-bvh/61_01.bvh").fps == 60.0
    assert read_bvh_take(text, "143_35.bvh").fps == 60.0
    assert read_bvh_take(text, "143_34.bvh").fps == 120.0
    assert cgspeed_fps("160_04.bvh") == 120.0 and cgspeed_fps("no_take_here.bvh") == 120.0


def test_amc_take_keeps_the_given_rate_and_all_frames():
    _, asf = member("cmu-dance/asf-amc.tar.xz", "05.asf")
    _, amc = member("cmu-dance/asf-amc.tar.xz", "05_03.amc")
    take = read_amc_take(asf, amc, "05_03.amc", 120.0)
    assert (take.naming, take.fps, take.joints.shape) == ("asf", 120.0, (434, 22, 3))
    assert take.joints.dtype == np.float64
    assert 0.85 < np.median(take.joints[:, J("pelvis"), 1]) < 0.97  # README: root ≈ 16 units ≈ 0.9 m


def test_mutated_mixamo_files_give_a_take_or_a_mocap_error():
    rng = random.Random(7)
    base = mixamo_bvh().encode()
    ok = 0
    for trial in range(150):
        data = bytearray(base)
        pos = rng.randrange(len(data))
        if trial % 3 == 0:
            data[pos] = rng.randrange(256)
        elif trial % 3 == 1:
            del data[pos : pos + rng.randint(1, 8)]
        else:
            data.insert(pos, rng.choice(b"0123456789.- \n{}"))
        start = time.perf_counter()
        try:
            take = read_bvh_take(data.decode("latin-1"), f"m{trial}.bvh")
            assert take.joints.shape[1:] == (22, 3) and np.isfinite(take.joints).all()
            ok += 1
        except MocapError as e:
            assert str(e).startswith(f"m{trial}.bvh: ")
        assert time.perf_counter() - start < 1.0
    assert ok >= 10
