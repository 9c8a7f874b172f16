"""ASF/AMC parsers and forward kinematics on CMU's files, cross-checked with the cgspeed BVH of 05_03."""

from __future__ import annotations

import tarfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from amd.core.skeleton import JOINT_NAMES
from amd.data.asf_amc import amc_bone_positions, parse_amc, parse_asf
from amd.data.bvh import bvh_global_positions, parse_bvh
from amd.data.mocap_errors import MocapError
from amd.data.retarget import CMU_UNIT_M, read_amc_take, read_bvh_take
from corpus_files import archive

DANCE_SUBJECTS = ("05", "18", "55", "60", "61", "90", "143")
# cmu-dance/README.md: femur and humerus lengths (units) per subject.
FEMUR = {"05": 6.58, "18": 7.44, "55": 7.07, "60": 7.31, "61": 6.48, "90": 7.25, "143": 6.18}
HUMERUS = {"05": 5.42, "18": 5.38, "55": 5.71, "60": 5.02, "61": 4.59, "90": 5.24, "143": 5.05}


@cache
def dance_files() -> dict[str, str]:
    """cmu-dance's 7 ASF skeletons, 05_03.amc and the first AMC of each subject, and cgspeed's 05_03.bvh."""
    out: dict[str, str] = {}
    first_amc: set[str] = set()

    def dance(b: str) -> bool:
        subject = b.split("_")[0]
        if b.endswith(".amc") and subject not in first_amc:
            first_amc.add(subject)
            return True
        return b.endswith(".asf") or b == "05_03.amc"

    for rel, wanted in (
        ("cmu-dance/asf-amc.tar.xz", dance),
        ("cmu-dance/cgspeed-bvh.tar.xz", lambda b: b == "05_03.bvh"),
    ):
        with tarfile.open(archive(rel), "r:xz") as tf:
            for m in tf:
                base = Path(m.name).name
                if m.isfile() and wanted(base):
                    f = tf.extractfile(m)
                    assert f is not None
                    out[base] = f.read().decode("utf-8")
    return out


@cache
def action_sample(n_subjects: int = 3, max_bytes: int = 400_000) -> dict[str, tuple[str, str, str]]:
    """{subject: (asf text, amc name, amc text)} for the first few cmu-actions subjects, streamed."""
    path = archive("cmu-actions/asf-amc.tar.xz")
    asf: dict[str, str] = {}
    amc: dict[str, tuple[str, str]] = {}
    with tarfile.open(path, "r:xz") as tf:
        for m in tf:
            base = Path(m.name).name
            if not m.isfile() or not base.endswith((".asf", ".amc")):
                continue
            subject = base.split("_")[0].split(".")[0]
            if base.endswith(".amc") and (m.size > max_bytes or subject in amc):
                continue
            f = tf.extractfile(m)
            assert f is not None
            text = f.read().decode("utf-8")
            if base.endswith(".asf"):
                asf[subject] = text
            else:
                amc[subject] = (base, text)
            ready = [s for s in asf if s in amc]
            if len(ready) >= n_subjects:
                return {s: (asf[s], *amc[s]) for s in ready}
    raise AssertionError("cmu-actions archive has too few subjects")


def assert_rigid(skel, bones) -> None:
    """Each bone's end - start has the ASF length in every frame; a bone starts at its parent's end."""
    lengths = np.linalg.norm(bones.ends[:, 1:] - bones.starts[:, 1:], axis=-1)
    expected = np.array([b.length for b in skel.bones])
    assert np.abs(lengths - expected).max() < 1e-9
    assert lengths.std(axis=0).max() < 1e-9
    for i, p in enumerate(skel.parents):
        parent_end = bones.starts[:, 0] if p < 0 else bones.ends[:, p + 1]
        np.testing.assert_array_equal(bones.starts[:, i + 1], parent_end)


# ------------------------------------------------------------------------------------------------- ASF


def test_all_seven_dance_skeletons_parse_with_30_bones_and_readme_lengths():
    files = dance_files()
    for subject in DANCE_SUBJECTS:
        skel = parse_asf(files[f"{subject}.asf"], f"{subject}.asf")
        names = [b.name for b in skel.bones]
        assert len(names) == 30 and names[0] == "lhipjoint"
        assert skel.units == {"mass": "1.0", "length": "0.45", "angle": "deg"}
        assert skel.metres_per_unit == pytest.approx(0.056444, abs=1e-6)
        assert skel.root_order == ("tx", "ty", "tz", "rx", "ry", "rz") and skel.root_axis == "XYZ"
        by = {b.name: b for b in skel.bones}
        assert by["lfemur"].length == pytest.approx(FEMUR[subject], abs=0.006)
        assert by["lhumerus"].length == pytest.approx(HUMERUS[subject], abs=0.006)
        assert by["lfemur"].dof == ("rx", "ry", "rz") and by["ltibia"].dof == ("rx",) and by["lhipjoint"].dof == ()
        assert by["lclavicle"].dof == ("ry", "rz")
        np.testing.assert_allclose(by["lfemur"].direction, [0.34202, -0.939693, 0], atol=1e-5)
        parent = {
            b.name: (skel.bones[p].name if p >= 0 else "root") for b, p in zip(skel.bones, skel.parents, strict=True)
        }
        assert parent["lhipjoint"] == parent["lowerback"] == "root"
        assert parent["lclavicle"] == parent["lowerneck"] == "thorax"
        assert parent["lthumb"] == "lwrist" and parent["head"] == "upperneck"


def test_one_take_of_each_dance_subject_has_rigid_bones_and_a_standing_pelvis():
    files = dance_files()
    takes = sorted(b for b in files if b.endswith(".amc"))
    assert {t.split("_")[0] for t in takes} == set(DANCE_SUBJECTS)
    for take in takes:
        subject = take.split("_")[0]
        skel = parse_asf(files[f"{subject}.asf"], f"{subject}.asf")
        bones = amc_bone_positions(skel, parse_amc(files[take], skel, take))
        assert_rigid(skel, bones)
        # 90th percentile: the Russian dance (90_31) squats most of the time (median pelvis 0.55 m).
        pelvis_m = np.percentile(bones.starts[:, 0, 1], 90) * skel.metres_per_unit
        assert 0.8 < pelvis_m < 1.1, (take, pelvis_m)


def test_rest_pose_has_legs_splayed_20_degrees_and_arms_out():
    files = dance_files()
    skel = parse_asf(files["05.asf"], "05.asf")
    amc = ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 0 16 0 0 0 0\n"  # every other bone missing -> 0
    bones = amc_bone_positions(skel, parse_amc(amc, skel, "rest.amc"))
    idx = {n: i for i, n in enumerate(bones.names)}
    femur = bones.ends[0, idx["lfemur"]] - bones.starts[0, idx["lfemur"]]
    np.testing.assert_allclose(
        femur / np.linalg.norm(femur), [np.sin(np.radians(20)), -np.cos(np.radians(20)), 0], atol=1e-5
    )
    arm = bones.ends[0, idx["lradius"]] - bones.starts[0, idx["lhumerus"]]
    np.testing.assert_allclose(arm / np.linalg.norm(arm), [1, 0, 0], atol=1e-5)  # left = +X
    toes = bones.ends[0, idx["ltoes"]] - bones.starts[0, idx["ltoes"]]
    assert toes[2] > 0.99 * np.linalg.norm(toes)  # toes point +Z


# ------------------------------------------------------------------------------------------------- AMC


def test_05_03_amc_has_434_frames_and_rigid_bones():
    files = dance_files()
    skel = parse_asf(files["05.asf"], "05.asf")
    motion = parse_amc(files["05_03.amc"], skel, "05_03.amc")
    assert motion.n_frames == 434
    np.testing.assert_allclose(motion.root[0], [2.4417, 16.1603, 15.5875, 19.8173, -15.2011, 0.802894])
    np.testing.assert_allclose(motion.bones["lhumerus"][1], [9.92623, 46.3195, 80.6994])
    assert motion.bones["lhipjoint"].shape == (434, 0)
    bones = amc_bone_positions(skel, motion)
    assert bones.starts.shape == (434, 31, 3) and bones.names[0] == "root"
    np.testing.assert_array_equal(bones.starts[:, 0], motion.root[:, :3])
    assert_rigid(skel, bones)


def test_amc_lines_in_any_order_and_missing_bones_read_as_zero():
    files = dance_files()
    skel = parse_asf(files["05.asf"], "05.asf")
    text = files["05_03.amc"].replace("\r\n", "\n")
    head, frames = text.split("\n1\n", 1)
    first, _ = frames.split("\n2\n", 1)
    lines = first.strip().split("\n")
    shuffled = "\n".join(lines[::-1])  # reversed order
    dropped = "\n".join(line for line in lines if not line.startswith("lhumerus"))
    motion = parse_amc(f"{head}\n1\n{first}\n2\n{shuffled}\n3\n{dropped}\n", skel, "mix.amc")
    assert motion.n_frames == 3
    np.testing.assert_array_equal(motion.root[0], motion.root[1])
    np.testing.assert_array_equal(motion.bones["lhumerus"][0], motion.bones["lhumerus"][1])
    np.testing.assert_array_equal(motion.bones["lhumerus"][2], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(motion.bones["rfemur"][2], motion.bones["rfemur"][0])


def test_05_03_amc_and_cgspeed_bvh_agree_below_the_thorax_and_differ_by_it_above():
    """Measured: lower body ≤ 0.006 mm apart; the upper body is offset by the thorax vector, 0.119 m
    (2.110 units) long, and after removing it agrees within 0.005 mm."""
    files = dance_files()
    skel = parse_asf(files["05.asf"], "05.asf")
    bones = amc_bone_positions(skel, parse_amc(files["05_03.amc"], skel, "05_03.amc"))
    bvh = parse_bvh(files["05_03.bvh"], "05_03.bvh")
    bvh_pos = bvh_global_positions(bvh)[1:]  # frame 0 is cgspeed's added T-pose
    assert bvh_pos.shape[0] == bones.starts.shape[0] == 434
    a, b = {n: i for i, n in enumerate(bones.names)}, {n: i for i, n in enumerate(bvh.names)}
    thorax = (bones.ends[:, a["thorax"]] - bones.starts[:, a["thorax"]]) * CMU_UNIT_M
    below = {"root": "Hips", "lfemur": "LeftUpLeg", "ltibia": "LeftLeg", "lfoot": "LeftFoot", "ltoes": "LeftToeBase",
             "rfemur": "RightUpLeg", "rtibia": "RightLeg", "rfoot": "RightFoot", "rtoes": "RightToeBase",
             "upperback": "Spine", "thorax": "Spine1"}  # fmt: skip
    above = {"lowerneck": "Neck", "upperneck": "Neck1", "head": "Head", "lclavicle": "LeftShoulder",
             "lhumerus": "LeftArm", "lradius": "LeftForeArm", "lwrist": "LeftHand", "rclavicle": "RightShoulder",
             "rhumerus": "RightArm", "rradius": "RightForeArm", "rwrist": "RightHand"}  # fmt: skip
    for asf_name, bvh_name in below.items():
        d = (bones.starts[:, a[asf_name]] - bvh_pos[:, b[bvh_name]]) * CMU_UNIT_M
        assert np.linalg.norm(d, axis=-1).max() < 1e-5, asf_name  # 0.01 mm
    for asf_name, bvh_name in above.items():
        d = (bones.starts[:, a[asf_name]] - bvh_pos[:, b[bvh_name]]) * CMU_UNIT_M
        assert np.linalg.norm(d - thorax, axis=-1).max() < 1e-5, asf_name
        assert np.linalg.norm(d, axis=-1).max() <= np.linalg.norm(thorax, axis=-1).max() + 1e-5
    assert np.linalg.norm(thorax, axis=-1).max() == pytest.approx(2.11039 * CMU_UNIT_M, abs=1e-6)

    # The same through the take readers (22 SMPL joints, metres, frame rate).
    amc_take = read_amc_take(files["05.asf"], files["05_03.amc"], "05_03.amc", 120.0)
    bvh_take = read_bvh_take(files["05_03.bvh"], "05_03.bvh")
    assert (amc_take.naming, bvh_take.naming) == ("asf", "cgspeed")
    assert amc_take.fps == bvh_take.fps == 120.0
    diff = np.linalg.norm(amc_take.joints - bvh_take.joints, axis=-1)  # (434, 22)
    lower = [JOINT_NAMES.index(j) for j in ("pelvis", "l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle",
                                             "l_foot", "r_foot", "spine1", "spine2")]  # fmt: skip
    assert diff[:, lower].max() < 1e-3
    upper = [k for k in range(22) if k not in lower]
    assert diff[:, upper].max() <= np.linalg.norm(thorax, axis=-1).max() + 1e-3
    assert diff[:, JOINT_NAMES.index("head")].min() > 0.11  # the whole thorax length, every frame


def test_cmu_actions_sample_parses_with_rigid_bones_and_a_standing_height():
    for subject, (asf_text, amc_name, amc_text) in action_sample().items():
        skel = parse_asf(asf_text, f"{subject}.asf")
        assert len(skel.bones) == 30
        bones = amc_bone_positions(skel, parse_amc(amc_text, skel, amc_name))
        assert bones.starts.shape[0] > 50
        assert_rigid(skel, bones)
        take = read_amc_take(asf_text, amc_text, amc_name, 120.0)
        assert take.naming == "asf" and take.joints.shape == (bones.starts.shape[0], 22, 3)
        femur = np.linalg.norm(
            take.joints[:, JOINT_NAMES.index("l_knee")] - take.joints[:, JOINT_NAMES.index("l_hip")], axis=-1
        )
        assert 0.3 < femur.mean() < 0.5, amc_name
        # The lower foot joint is near the floor (Y up, CMU origin on the floor) in most frames.
        floor = np.median(take.joints[:, [JOINT_NAMES.index("l_foot"), JOINT_NAMES.index("r_foot")], 1].min(axis=1))
        assert -0.1 < floor < 0.2, amc_name


# ----------------------------------------------------------------------------------------- bad input


def test_bad_asf_and_amc_raise_mocap_error_naming_the_file():
    files = dance_files()
    asf = files["05.asf"]
    skel = parse_asf(asf, "05.asf")
    amc = files["05_03.amc"].replace("\r\n", "\n")
    amc_cut = "\n".join(amc[: amc.index("\n4\n")].split("\n")[:-5])  # frame 3 loses its last 5 lines
    cases = [
        (lambda: parse_asf(asf.split(":hierarchy")[0], "a.asf"), "a.asf: ", "no :hierarchy"),
        (lambda: parse_asf(asf.replace("lfemur ltibia", "lfemur lknee"), "a.asf"), "a.asf: ", "unknown bone 'lknee'"),
        (lambda: parse_asf(asf.replace("length 6.57749", "length x"), "a.asf"), "a.asf: line", "'x' is not a number"),
        (lambda: parse_asf("hello", "a.asf"), "a.asf: ", "no :bonedata"),
        (
            lambda: parse_amc(":DEGREES\n1\nroot 1 2 3 4 5\n", skel, "b.amc"),
            "b.amc: line 3",
            "root has 5 values, expected 6",
        ),
        (lambda: parse_amc(":DEGREES\n1\nroot 1 2 3 4 5 nan\n", skel, "b.amc"), "b.amc: ", "NaN"),
        (lambda: parse_amc(":DEGREES\n1\nltibia x\n", skel, "b.amc"), "b.amc: line 3", "'x' is not a number"),
        (
            lambda: parse_amc(":DEGREES\n1\nltibia 1\n3\nltibia 1\n", skel, "b.amc"),
            "b.amc: line 4",
            "frame number 3, expected 2",
        ),
        (lambda: parse_amc(":DEGREES\n1\nlknee 1\n", skel, "b.amc"), "b.amc: ", "unknown bone 'lknee'"),
        (lambda: parse_amc(":DEGREES\n1\nltibia 1\nltibia 2\n", skel, "b.amc"), "b.amc: ", "given twice"),
        (lambda: parse_amc(":DEGREES\n", skel, "b.amc"), "b.amc: ", "no frames"),
        (lambda: parse_amc(amc_cut, skel, "cut.amc"), "cut.amc: ", "truncated: the last frame (3) lacks"),
        (lambda: parse_asf(asf.replace("direction 0.34202", "direction 1e300"), "a.asf"), "a.asf: line", "plausible"),
        (lambda: read_amc_take("", "1\n", "c.amc", 120.0), "c.amc (ASF): ", "no :bonedata"),
        (lambda: read_amc_take(asf, ":DEGREES\n1\nroot 1 2 3 4 5 6\n", "c.amc", 0.0), "c.amc: ", "frame rate"),
        (lambda: read_amc_take(asf, ":DEGREES\n1\nroot 1e30 2 3 4 5 6\n", "c.amc", 120.0), "c.amc: ", "1 km"),
    ]
    for call, prefix, fragment in cases:
        with pytest.raises(MocapError) as e:
            call()
        assert str(e.value).startswith(prefix) and fragment in str(e.value), str(e.value)


def test_amc_frames_may_be_numbered_from_any_start():
    skel = parse_asf(dance_files()["05.asf"], "05.asf")
    m = parse_amc(":DEGREES\n700\nroot 0 0 0 0 0 0\nltibia 5\n701\nroot 0 0 0 0 0 0\nltibia 6\n", skel, "s.amc")
    assert m.n_frames == 2 and m.bones["ltibia"][:, 0].tolist() == [5.0, 6.0]
