"""Source skeletons -> the 22 SMPL-order joints, by joint names; units; one take reader per format.

A naming is a table giving, for each of the 22 SMPL joints (amd.core.skeleton.JOINT_NAMES), the source
joint it sits at, or a blend of two source joints (`_mid(a, b)` = their midpoint). The tables are data;
each non-obvious choice has its reason beside it. Source positions are joint positions from forward
kinematics (BVH) or bone START positions (ASF: a bone starts where its parent ends).

The CMU facts the tables rely on (shared/data/cmu-dance/README.md): the ASF has the true thorax bone;
both cgspeed BVH conversions drop its length, so their neck and shoulder roots (cgspeed Neck /
LeftShoulder, Max lowerneck / LeftCollar) sit at the thorax START (Spine1 / Chest2), one thorax length
(~12 cm) lower than in the ASF; and CMU's clavicles start at the spine's centre line.

`read_bvh_take` and `read_amc_take` turn a file into a `SourceTake`: (F, 22, 3) metres, Y up, at the
take's true frame rate (no resampling here).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import PurePath

import numpy as np

from amd.core.skeleton import JOINT_NAMES, N_JOINTS
from amd.data.asf_amc import amc_bone_positions, parse_amc, parse_asf
from amd.data.bvh import bvh_global_positions, parse_bvh
from amd.data.mocap_errors import MocapError

Source = tuple[tuple[str, float], ...]  # weighted source joints; weights sum to 1


def _mid(a: str, b: str) -> Source:
    return ((a, 0.5), (b, 0.5))


def _table(**joints: str | Source) -> dict[str, Source]:
    """A naming table: every SMPL joint -> a source joint name or a blend."""
    table = {k: ((v, 1.0),) if isinstance(v, str) else v for k, v in joints.items()}
    assert tuple(table) == JOINT_NAMES, f"a naming table must list the 22 joints in order: {tuple(table)}"
    return table


# Bandai-Namco (DESIGN): joint_Root is a zero, still joint above Hips and is not used.
BANDAI = _table(
    pelvis="Hips",
    l_hip="UpperLeg_L",
    r_hip="UpperLeg_R",
    spine1="Spine",
    l_knee="LowerLeg_L",
    r_knee="LowerLeg_R",
    spine2="Chest",
    l_ankle="Foot_L",
    r_ankle="Foot_R",
    spine3=_mid("Chest", "Neck"),  # Bandai has no upper-chest joint: 16 cm of chest between Chest and Neck
    l_foot="Toes_L",
    r_foot="Toes_R",
    neck="Neck",
    l_collar="Shoulder_L",  # already off the centre line (5 cm out), unlike CMU's clavicle starts
    r_collar="Shoulder_R",
    head="Head",
    l_shoulder="UpperArm_L",
    r_shoulder="UpperArm_R",
    l_elbow="LowerArm_L",
    r_elbow="LowerArm_R",
    l_wrist="Hand_L",
    r_wrist="Hand_R",
)

# CMU ASF, bone START positions ("root" = the root position).
ASF = _table(
    pelvis="root",
    l_hip="lfemur",  # lhipjoint is the pelvis-to-hip offset bone: the femur starts at the hip joint
    r_hip="rfemur",
    spine1="upperback",  # = end of lowerback, ~12 cm above the root
    l_knee="ltibia",
    r_knee="rtibia",
    spine2="thorax",  # = end of upperback, ~24 cm above the root
    l_ankle="lfoot",
    r_ankle="rfoot",
    spine3=_mid("thorax", "lowerneck"),  # the middle of the thorax bone (upper chest), as Bandai's spine3
    l_foot="ltoes",  # the ball of the foot
    r_foot="rtoes",
    # lowerneck starts at the thorax's end, level with the clavicle starts and ~3 cm BELOW the shoulder
    # joints; upperneck starts ~10 cm higher, which is where SMPL's (and Bandai's) neck joint sits
    # relative to the shoulders; head starts at the skull base, ~9 cm above that, as SMPL's head.
    neck="upperneck",
    l_collar=_mid("lclavicle", "lhumerus"),  # clavicle starts on the spine: take the clavicle's middle
    r_collar=_mid("rclavicle", "rhumerus"),
    head="head",
    l_shoulder="lhumerus",
    r_shoulder="rhumerus",
    l_elbow="lradius",
    r_elbow="rradius",
    l_wrist="lwrist",
    r_wrist="rwrist",
)

# cgspeed MotionBuilder-friendly BVH: joint J carries CMU bone J' and sits at the START of J'.
CGSPEED = _table(
    pelvis="Hips",
    l_hip="LeftUpLeg",  # LHipJoint is at the root (offset 0); LeftUpLeg = lfemur start
    r_hip="RightUpLeg",
    spine1="Spine",  # = upperback start, as in the ASF table
    l_knee="LeftLeg",
    r_knee="RightLeg",
    spine2="Spine1",  # = thorax start, as in the ASF table
    l_ankle="LeftFoot",
    r_ankle="RightFoot",
    # The thorax length is dropped: Neck (lowerneck) sits ON Spine1, so the ASF choice (middle of the
    # thorax) has no counterpart; half way from Spine1 to Neck1 keeps spine3 between spine2 and neck.
    spine3=_mid("Spine1", "Neck1"),
    l_foot="LeftToeBase",
    r_foot="RightToeBase",
    neck="Neck1",  # = upperneck start (Neck = lowerneck start sits on Spine1), as in the ASF table
    l_collar=_mid("LeftShoulder", "LeftArm"),  # LeftShoulder = lclavicle start, on the spine (at Spine1)
    r_collar=_mid("RightShoulder", "RightArm"),
    head="Head",
    l_shoulder="LeftArm",  # = lhumerus start
    r_shoulder="RightArm",
    l_elbow="LeftForeArm",
    r_elbow="RightForeArm",
    l_wrist="LeftHand",
    r_wrist="RightHand",
)

# cgspeed 3ds-Max-friendly BVH: other names for the same points; note its "LeftShoulder" is the
# shoulder JOINT (lhumerus start) while cgspeed-MotionBuilder's "LeftShoulder" is the clavicle.
CMU_MAX = _table(
    pelvis="Hips",
    l_hip="LeftHip",
    r_hip="RightHip",
    spine1="Chest",  # = upperback start (offset = lowerback length)
    l_knee="LeftKnee",
    r_knee="RightKnee",
    spine2="Chest2",  # = thorax start
    l_ankle="LeftAnkle",
    r_ankle="RightAnkle",
    spine3=_mid("Chest2", "Neck"),  # thorax dropped, as cgspeed: lowerneck sits on Chest2
    l_foot="LeftToe",
    r_foot="RightToe",
    neck="Neck",  # = upperneck start (offset from lowerneck = lowerneck length)
    l_collar=_mid("LeftCollar", "LeftShoulder"),  # LeftCollar = lclavicle start, on the spine (at Chest2)
    r_collar=_mid("RightCollar", "RightShoulder"),
    head="Head",
    l_shoulder="LeftShoulder",
    r_shoulder="RightShoulder",
    l_elbow="LeftElbow",
    r_elbow="RightElbow",
    l_wrist="LeftWrist",
    r_wrist="RightWrist",
)

# Mixamo (names after any "mixamorig:"-style prefix is removed).
MIXAMO = _table(
    pelvis="Hips",
    l_hip="LeftUpLeg",
    r_hip="RightUpLeg",
    spine1="Spine",
    l_knee="LeftLeg",
    r_knee="RightLeg",
    spine2="Spine1",
    l_ankle="LeftFoot",
    r_ankle="RightFoot",
    spine3="Spine2",  # Mixamo's top spine joint is the upper chest
    l_foot="LeftToeBase",
    r_foot="RightToeBase",
    neck="Neck",
    l_collar="LeftShoulder",  # Mixamo's clavicle joint already sits off the centre line
    r_collar="RightShoulder",
    head="Head",
    l_shoulder="LeftArm",
    r_shoulder="RightArm",
    l_elbow="LeftForeArm",
    r_elbow="RightForeArm",
    l_wrist="LeftHand",
    r_wrist="RightHand",
)

# Tried in this order; the first whose every source joint (and signature, below) is present wins.
NAMINGS: dict[str, dict[str, Source]] = {
    "bandai": BANDAI,
    "asf": ASF,
    "cmu_max": CMU_MAX,
    "cgspeed": CGSPEED,
    "mixamo": MIXAMO,
}

# Names a naming needs besides its table's, to tell it from a look-alike: cgspeed (MotionBuilder) and
# Mixamo share LeftUpLeg, Spine1, LeftShoulder, LeftArm …; only cgspeed has the CMU hip-joint bones.
SIGNATURES: dict[str, tuple[str, ...]] = {"cgspeed": ("LHipJoint", "RHipJoint", "LowerBack")}

CMU_UNIT_M = 0.0254 / 0.45  # 0.056444 m: the CMU length unit (1/0.45 inch)
FIXED_SCALES = {"bandai": 0.01, "cgspeed": CMU_UNIT_M, "cmu_max": CMU_UNIT_M, "asf": CMU_UNIT_M}
# Candidate units of user files, tried by the leg length they imply.
UNIT_CANDIDATES: tuple[tuple[str, float], ...] = (
    ("metres", 1.0),
    ("centimetres", 0.01),
    ("millimetres", 0.001),
    ("inches", 0.0254),
    ("CMU units", CMU_UNIT_M),
)
LEG_RANGE_M = (0.6, 1.2)  # median hip-knee-ankle length of a person, metres
MAX_ABS_M = 1000.0  # joints beyond 1 km of the origin are not a capture
_PREFIX = re.compile(r"^(?:.*[:|])|^mixamorig\d*_", re.IGNORECASE)


def _normalise(name: str) -> str:
    """Drop a namespace prefix ("mixamorig:", "Character1:", "mixamorig_") and letter case."""
    return _PREFIX.sub("", name.strip()).lower()


def _lookup(names: tuple[str, ...] | list[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for i, n in enumerate(names):
        out.setdefault(n.lower(), i)  # the exact name first …
    for i, n in enumerate(names):
        out.setdefault(_normalise(n), i)  # … then without prefix
    return out


def _resolve(table: dict[str, Source], lookup: dict[str, int]) -> tuple[dict[str, list[tuple[int, float]]], list[str]]:
    found: dict[str, list[tuple[int, float]]] = {}
    missing: list[str] = []
    for joint, src in table.items():
        idx = [(lookup.get(s.lower()), w) for s, w in src]
        if any(i is None for i, _ in idx):
            missing.append(f"{joint} ({' + '.join(s for s, _ in src)})")
        else:
            found[joint] = [(int(i), w) for i, w in idx if i is not None]
    return found, missing


def detect_naming(names: tuple[str, ...] | list[str], name: str = "skeleton") -> str:
    """The naming ("bandai", "asf", "cmu_max", "cgspeed", "mixamo") whose 22 joints are all present."""
    lookup = _lookup(names)
    best: tuple[int, str, list[str]] | None = None
    for naming, table in NAMINGS.items():
        found, missing = _resolve(table, lookup)
        if not missing and all(s.lower() in lookup for s in SIGNATURES.get(naming, ())):
            return naming
        if best is None or len(found) > best[0]:
            best = (len(found), naming, missing)
    assert best is not None
    n_found, closest, missing = best
    raise MocapError(
        name,
        f"unknown skeleton naming (closest: {closest}, {n_found}/{N_JOINTS} joints); "
        f"target joints not found: {', '.join(missing)}",
    )


def mapping_matrix(names: tuple[str, ...] | list[str], naming: str | None = None, name: str = "skeleton") -> np.ndarray:
    """W (22, J) with smpl = W @ source joints (each row's weights sum to 1)."""
    naming = naming or detect_naming(names, name)
    if naming not in NAMINGS:
        raise MocapError(name, f"unknown naming {naming!r}; known: {', '.join(NAMINGS)}")
    found, missing = _resolve(NAMINGS[naming], _lookup(names))
    if missing:
        raise MocapError(name, f"not a {naming} skeleton; target joints not found: {', '.join(missing)}")
    w = np.zeros((N_JOINTS, len(names)))
    for k, joint in enumerate(JOINT_NAMES):
        for i, weight in found[joint]:
            w[k, i] += weight
    return w


def to_smpl22(
    names: tuple[str, ...] | list[str], positions: np.ndarray, naming: str | None = None, name: str = "skeleton"
) -> np.ndarray:
    """Source joint positions (F, J, 3) -> the 22 SMPL-order joints (F, 22, 3), same units."""
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[1:] != (len(names), 3):
        raise MocapError(name, f"positions have shape {positions.shape}, expected (F, {len(names)}, 3)")
    w = mapping_matrix(names, naming, name)
    return np.einsum("kj,fjc->fkc", w, positions)


def leg_length(joints: np.ndarray) -> float:
    """Median over frames and both legs of |hip - knee| + |knee - ankle| (source units)."""
    j = np.asarray(joints, dtype=np.float64)
    at = JOINT_NAMES.index
    legs = []
    for side in ("l", "r"):
        thigh = np.linalg.norm(j[:, at(f"{side}_knee")] - j[:, at(f"{side}_hip")], axis=-1)
        shin = np.linalg.norm(j[:, at(f"{side}_ankle")] - j[:, at(f"{side}_knee")], axis=-1)
        legs.append(thigh + shin)
    return float(np.median(np.concatenate(legs)))


def guess_scale_to_metres(naming: str, positions: np.ndarray, name: str = "skeleton") -> float:
    """Metres per source unit: fixed for the corpus namings; for others, the unit whose leg fits.

    `positions` are the 22 SMPL-order joints (F, 22, 3) in source units. For mixamo and user files the
    candidates are metres, centimetres, millimetres, inches and CMU units; the one that puts the median
    hip-to-ankle leg length (thigh + shin) within 0.6–1.2 m wins (the ranges do not overlap).
    """
    if naming in FIXED_SCALES:
        return FIXED_SCALES[naming]
    leg = leg_length(positions)
    if not math.isfinite(leg) or leg <= 0:
        raise MocapError(name, f"cannot tell the units: leg length is {leg}")
    lo, hi = LEG_RANGE_M
    fits = [(unit, s) for unit, s in UNIT_CANDIDATES if lo <= leg * s <= hi]
    if not fits:
        tried = ", ".join(f"{leg * s:.3g} m as {unit}" for unit, s in UNIT_CANDIDATES)
        raise MocapError(name, f"cannot tell the units: a leg of {leg:.4g} units is {tried}; none is {lo}–{hi} m")
    return fits[0][1]


# ------------------------------------------------------------------------------------------ take readers


@dataclass(frozen=True, eq=False)
class SourceTake:
    name: str
    joints: np.ndarray  # (F, 22, 3) float64, metres, Y up
    fps: float  # the true capture rate
    naming: str


# cmu-dance/README.md, "True frame rates": subjects 60 and 61 (salsa) and take 143_35 are 60 Hz.
CMU_60HZ_SUBJECTS = (60, 61)
CMU_60HZ_TAKES = ((143, 35),)
_TAKE_ID = re.compile(r"(?<!\d)(\d{1,3})_(\d{1,3})(?!\d)")


def cmu_take_id(name: str) -> tuple[int, int] | None:
    """(subject, take) from a CMU file name such as "05_03.bvh" or "cgspeed-bvh/60_04.bvh"."""
    m = _TAKE_ID.search(PurePath(name.replace("\\", "/")).stem)
    return (int(m.group(1)), int(m.group(2))) if m else None


def cgspeed_fps(name: str) -> float:
    """cgspeed BVH state 120 (or 30) fps whatever the capture: 60 for subjects 60/61 and 143_35, else 120."""
    take = cmu_take_id(name)
    if take is not None and (take[0] in CMU_60HZ_SUBJECTS or take in CMU_60HZ_TAKES):
        return 60.0
    return 120.0


def _stated_fps(frame_time: float) -> float:
    """1 / Frame Time, snapped to a whole number when within 0.01 % (".0333333" -> 30, not 30.00003)."""
    fps = 1.0 / frame_time
    whole = round(fps)
    return float(whole) if whole > 0 and abs(fps - whole) <= 1e-4 * fps else fps


def _checked(name: str, joints: np.ndarray, fps: float, naming: str) -> SourceTake:
    if not np.isfinite(joints).all():
        f = int(np.argwhere(~np.isfinite(joints))[0][0])
        raise MocapError(name, f"frame {f}: joint positions are NaN or infinite")
    big = float(np.abs(joints).max(initial=0.0))
    if big > MAX_ABS_M:
        raise MocapError(name, f"joint positions reach {big:.3g} m from the origin (more than 1 km)")
    if not (math.isfinite(fps) and fps > 0):
        raise MocapError(name, f"frame rate {fps} is not positive")
    return SourceTake(name=name, joints=np.ascontiguousarray(joints, dtype=np.float64), fps=fps, naming=naming)


def read_bvh_take(text: str, name: str) -> SourceTake:
    """A BVH file -> SourceTake: parse, forward kinematics, naming, 22 joints, metres, true frame rate.

    cgspeed (MotionBuilder) files lose frame 0 (an added T-pose) and get the true rate (`cgspeed_fps`);
    Bandai, 3ds-Max and other files keep every frame at the stated rate.
    """
    motion = parse_bvh(text, name)
    naming = detect_naming(motion.names, name)
    with np.errstate(over="ignore", invalid="ignore"):
        joints = to_smpl22(motion.names, bvh_global_positions(motion), naming, name)
    fps = _stated_fps(motion.frame_time)
    if naming == "cgspeed":
        if joints.shape[0] < 2:
            raise MocapError(name, "a cgspeed BVH needs its T-pose frame and at least one motion frame")
        joints = joints[1:]
        fps = cgspeed_fps(name)
    if not np.isfinite(joints).all():
        raise MocapError(name, "forward kinematics gives NaN or infinite positions (absurd values?)")
    with np.errstate(over="ignore", invalid="ignore"):
        joints = joints * guess_scale_to_metres(naming, joints, name)
    return _checked(name, joints, fps, naming)


def read_amc_take(asf_text: str, amc_text: str, name: str, fps: float) -> SourceTake:
    """An ASF skeleton and an AMC take -> SourceTake (AMC stores no rate: `fps` is the true one)."""
    skeleton = parse_asf(asf_text, f"{name} (ASF)")
    motion = parse_amc(amc_text, skeleton, name)
    bones = amc_bone_positions(skeleton, motion)
    naming = detect_naming(bones.names, name)
    with np.errstate(over="ignore", invalid="ignore"):
        joints = to_smpl22(bones.names, bones.starts, naming, name)
        scale = skeleton.metres_per_unit if naming == "asf" else guess_scale_to_metres(naming, joints, name)
        joints = joints * scale
    return _checked(name, joints, float(fps), naming)
