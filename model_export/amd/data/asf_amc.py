"""Acclaim ASF/AMC (CMU's original mocap format): parsers and forward kinematics.

ASF describes the skeleton (units, root, bones with direction, length, axis and dofs, hierarchy); AMC
holds the per-frame dof values. The forward kinematics is the one shared/data/cmu-dance/README.md states
(and that matches the cgspeed BVH conversion of 05_03 to print rounding):

* local M = Rz·Ry·Rx from the bone's dof values, whatever order the dofs are listed in (missing dofs = 0);
* C = the bone's `axis ax ay az XYZ`, composed so that the first listed axis is applied first to a vector
  (for XYZ: C = Rz(az)·Ry(ay)·Rx(ax));
* bone global = parent global · C·M·C⁻¹; bone end = bone start + global · direction·length;
* the root: position = ASF `position` + (TX, TY, TZ); global = C·M·C⁻¹ with M = Rz·Ry·Rx of (RX, RY, RZ)
  and C from the root's `orientation` in its `axis` order;
* a bone starts where its parent ends; the root's children start at the root position;
* translation and length dofs of bones (tx ty tz l) are parsed but not applied (CMU's bones have none).

Positions are in the file's length unit (CMU: 1/0.45 inch = 0.056444 m). Every problem with the input is
raised as `MocapError` naming the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from amd.data.bvh import euler_matrices, is_float
from amd.data.mocap_errors import MocapError

_DOF_NAMES = ("tx", "ty", "tz", "rx", "ry", "rz", "l")
_MAX_BONES = 1024
_ZYX_COLUMN = {"rz": 0, "ry": 1, "rx": 2}  # M = Rz·Ry·Rx is intrinsic "ZYX" on (rz, ry, rx)


@dataclass(frozen=True, eq=False)
class AsfBone:
    id: int
    name: str
    direction: np.ndarray  # (3,) unit vector, world frame at rest
    length: float
    axis: np.ndarray  # (3,) degrees
    axis_order: str  # e.g. "XYZ"
    dof: tuple[str, ...]  # lower case, in listed order, e.g. ("rx", "ry", "rz")


@dataclass(frozen=True, eq=False)
class AsfSkeleton:
    name: str
    units: dict[str, str]  # e.g. {"mass": "1.0", "length": "0.45", "angle": "deg"}
    root_order: tuple[str, ...]  # e.g. ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis: str  # e.g. "XYZ"
    root_position: np.ndarray  # (3,)
    root_orientation: np.ndarray  # (3,) degrees
    bones: tuple[AsfBone, ...]  # parents before children (depth first from the root)
    parents: tuple[int, ...]  # index into `bones`, -1 for a child of the root

    @property
    def length_unit(self) -> float:
        """The ASF `:units length` value (0.45 for CMU: one file unit = 1/0.45 inch)."""
        return float(self.units.get("length", "1"))

    @property
    def metres_per_unit(self) -> float:
        """0.0254 / length: CMU's FAQ factor (1/0.45)·2.54/100 = 0.056444 m for `length 0.45`."""
        return 0.0254 / self.length_unit

    @property
    def degrees(self) -> bool:
        return self.units.get("angle", "deg").lower().startswith("deg")

    def bone_index(self) -> dict[str, int]:
        return {b.name: i for i, b in enumerate(self.bones)}


@dataclass(frozen=True, eq=False)
class AmcMotion:
    """Per-frame dof values: `root` (F, 6) in the root's `order`, and per bone (F, len(dof))."""

    root: np.ndarray
    bones: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.root.shape[0])


@dataclass(frozen=True, eq=False)
class BonePositions:
    """Forward-kinematics output: `names` = ("root", bones…); starts/ends (F, B, 3) in file units."""

    names: tuple[str, ...]
    starts: np.ndarray  # root: the root position; a bone: where its parent ends
    ends: np.ndarray  # root: the root position; a bone: start + global · direction·length


# ------------------------------------------------------------------------------------------------ ASF


@dataclass
class _BoneDraft:
    line: int
    id: int = 0
    name: str = ""
    direction: np.ndarray | None = None
    length: float | None = None
    axis: np.ndarray | None = None
    axis_order: str = "XYZ"
    dof: tuple[str, ...] = ()


class _Lines:
    def __init__(self, text: str, name: str) -> None:
        self.name = name
        self.items: list[tuple[int, list[str]]] = []
        for lineno, line in enumerate(text.splitlines(), start=1):
            body = line.split("#", 1)[0]
            toks = body.split()
            if toks:
                self.items.append((lineno, toks))
        self.i = 0

    def error(self, problem: str, lineno: int | None = None) -> MocapError:
        if lineno is None:
            lineno = self.items[min(self.i, len(self.items)) - 1][0] if self.items else 0
        return MocapError(self.name, f"line {lineno}: {problem}")


def _float(tok: str, what: str, err: _Lines, lineno: int) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise err.error(f"{what}: {tok[:40]!r} is not a number", lineno) from None
    if not math.isfinite(v):
        raise err.error(f"{what} is {tok}", lineno)
    if abs(v) > 1e9:
        raise err.error(f"{what} is {tok[:40]}, not a plausible value", lineno)
    return v


def _vec3(toks: list[str], what: str, err: _Lines, lineno: int) -> np.ndarray:
    if len(toks) < 3:
        raise err.error(f"{what} needs 3 numbers, found {len(toks)}", lineno)
    return np.array([_float(t, what, err, lineno) for t in toks[:3]])


def _axis_order(tok: str, what: str, err: _Lines, lineno: int) -> str:
    order = tok.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise err.error(f"{what}: {tok[:40]!r} is not an axis order like XYZ", lineno)
    return order


def parse_asf(text: str, name: str) -> AsfSkeleton:
    """Parse an ASF skeleton (LF or CRLF)."""
    if not isinstance(text, str):
        raise MocapError(name, f"expected text, got {type(text).__name__}")
    ls = _Lines(text, name)
    units: dict[str, str] = {}
    skel_name = ""
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    root_axis = "XYZ"
    root_position = np.zeros(3)
    root_orientation = np.zeros(3)
    bones: list[AsfBone] = []
    children: dict[str, list[str]] = {}
    section = ""
    current: _BoneDraft | None = None
    in_hierarchy_block = False
    seen_sections: set[str] = set()
    for lineno, toks in ls.items:
        key = toks[0].lower()
        if key.startswith(":"):
            if current is not None:
                raise ls.error(f"bone {current.name[:40]!r} has no 'end'", lineno)
            section = key
            seen_sections.add(section)
            if section == ":name" and len(toks) > 1:
                skel_name = " ".join(toks[1:])
            in_hierarchy_block = False
            continue
        if section == ":units":
            if len(toks) >= 2:
                units[key] = toks[1]
        elif section == ":root":
            if key == "order":
                order = tuple(t.lower() for t in toks[1:])
                if len(order) > 6 or len(set(order)) != len(order) or not set(order) <= set(_DOF_NAMES[:6]):
                    raise ls.error(f"root order {' '.join(toks[1:])[:60]!r} is not a set of TX..RZ", lineno)
                root_order = order
            elif key == "axis" and len(toks) >= 2:
                root_axis = _axis_order(toks[1], "root axis", ls, lineno)
            elif key == "position":
                root_position = _vec3(toks[1:], "root position", ls, lineno)
            elif key == "orientation":
                root_orientation = _vec3(toks[1:], "root orientation", ls, lineno)
        elif section == ":bonedata":
            if key == "begin":
                if current is not None:
                    raise ls.error("'begin' inside a bone", lineno)
                if len(bones) >= _MAX_BONES:
                    raise ls.error(f"more than {_MAX_BONES} bones", lineno)
                current = _BoneDraft(line=lineno)
            elif key == "end":
                if current is None:
                    raise ls.error("'end' without 'begin'", lineno)
                bones.append(_make_bone(current, ls, lineno))
                current = None
            elif current is None:
                raise ls.error(f"{toks[0][:40]!r} outside a bone's begin/end", lineno)
            elif key == "id":
                current.id = int(_float(toks[1], "id", ls, lineno)) if len(toks) > 1 else 0
            elif key == "name":
                if len(toks) < 2:
                    raise ls.error("bone without a name", lineno)
                current.name = toks[1]
            elif key == "direction":
                current.direction = _vec3(toks[1:], "direction", ls, lineno)
            elif key == "length":
                if len(toks) < 2:
                    raise ls.error("length without a value", lineno)
                current.length = _float(toks[1], "length", ls, lineno)
            elif key == "axis":
                if len(toks) < 5:
                    raise ls.error("axis needs 3 angles and an order", lineno)
                current.axis = _vec3(toks[1:4], "axis", ls, lineno)
                current.axis_order = _axis_order(toks[4], "axis order", ls, lineno)
            elif key == "dof":
                dof = tuple(t.lower() for t in toks[1:])
                if len(set(dof)) != len(dof) or not set(dof) <= set(_DOF_NAMES):
                    raise ls.error(f"dof {' '.join(toks[1:])[:60]!r} is not a set of rx ry rz (tx ty tz l)", lineno)
                current.dof = dof
            # limits (possibly over several lines), bodymass, cofmass: not needed
        elif section == ":hierarchy":
            if key == "begin":
                in_hierarchy_block = True
            elif key == "end":
                in_hierarchy_block = False
            elif in_hierarchy_block:
                children.setdefault(toks[0], []).extend(toks[1:])
    if current is not None:
        raise ls.error("file ends inside a bone (no 'end')")
    if ":bonedata" not in seen_sections or not bones:
        raise MocapError(name, "no :bonedata bones (not an ASF file?)")
    if ":hierarchy" not in seen_sections:
        raise MocapError(name, "no :hierarchy section")
    if "length" in units:
        try:
            unit = float(units["length"])
        except ValueError:
            raise MocapError(name, f":units length {units['length'][:40]!r} is not a number") from None
        if not (math.isfinite(unit) and unit > 0):
            raise MocapError(name, f":units length {units['length'][:40]!r} is not a positive number")
    return _order_bones(name, skel_name, units, root_order, root_axis, root_position, root_orientation, bones, children)


def _make_bone(d: _BoneDraft, ls: _Lines, lineno: int) -> AsfBone:
    if not d.name:
        raise ls.error(f"bone begun at line {d.line} has no name", lineno)
    if d.direction is None or d.length is None:
        raise ls.error(f"bone {d.name[:40]!r} has no direction or no length", lineno)
    norm = float(np.linalg.norm(d.direction))
    if not 0 <= d.length <= 1e6:
        raise ls.error(f"bone {d.name[:40]!r}: length {d.length} is not plausible", lineno)
    if norm < 1e-9 and d.length > 0:
        raise ls.error(f"bone {d.name[:40]!r}: direction is zero", lineno)
    return AsfBone(
        id=d.id,
        name=d.name,
        direction=d.direction / norm if norm >= 1e-9 else d.direction,
        length=d.length,
        axis=d.axis if d.axis is not None else np.zeros(3),
        axis_order=d.axis_order,
        dof=d.dof,
    )


def _order_bones(
    name: str,
    skel_name: str,
    units: dict[str, str],
    root_order: tuple[str, ...],
    root_axis: str,
    root_position: np.ndarray,
    root_orientation: np.ndarray,
    bones: list[AsfBone],
    children: dict[str, list[str]],
) -> AsfSkeleton:
    by_name: dict[str, AsfBone] = {}
    for b in bones:
        if b.name == "root" or b.name in by_name:
            raise MocapError(name, f"bone name {b.name[:40]!r} appears twice")
        by_name[b.name] = b
    for parent_name, kids in children.items():
        if parent_name != "root" and parent_name not in by_name:
            raise MocapError(name, f":hierarchy names unknown bone {parent_name[:40]!r}")
        for kid in kids:
            if kid not in by_name:
                raise MocapError(name, f":hierarchy names unknown bone {kid[:40]!r}")
    ordered: list[AsfBone] = []
    parents: list[int] = []
    index: dict[str, int] = {}
    stack: list[tuple[str, int]] = [(kid, -1) for kid in reversed(children.get("root", []))]
    while stack:
        bone_name, parent = stack.pop()
        if bone_name in index:
            raise MocapError(name, f":hierarchy reaches bone {bone_name[:40]!r} twice (a cycle or two parents)")
        index[bone_name] = len(ordered)
        ordered.append(by_name[bone_name])
        parents.append(parent)
        stack.extend((kid, index[bone_name]) for kid in reversed(children.get(bone_name, [])))
    missing = [b.name for b in bones if b.name not in index]
    if missing:
        raise MocapError(name, f"bones not connected to the root by :hierarchy: {', '.join(missing[:10])}")
    return AsfSkeleton(
        name=skel_name,
        units=units,
        root_order=root_order,
        root_axis=root_axis,
        root_position=root_position,
        root_orientation=root_orientation,
        bones=tuple(ordered),
        parents=tuple(parents),
    )


# ------------------------------------------------------------------------------------------------ AMC


def parse_amc(text: str, skeleton: AsfSkeleton, name: str) -> AmcMotion:
    """Parse AMC frames for `skeleton`: frames numbered 1, 2, …; bone lines in any order; missing = 0."""
    if not isinstance(text, str):
        raise MocapError(name, f"expected text, got {type(text).__name__}")
    dof_count = {"root": len(skeleton.root_order)}
    dof_count.update({b.name: len(b.dof) for b in skeleton.bones})
    column: dict[str, int] = {}
    n_cols = 0
    for bone_name, n in dof_count.items():
        column[bone_name] = n_cols
        n_cols += n
    lines = text.splitlines()
    angles_in_degrees = skeleton.degrees
    body = len(lines)
    for k, line in enumerate(lines):
        head = line.strip()
        if not head or head.startswith("#"):
            continue
        if not head.startswith(":"):
            body = k
            break
        if head.upper().startswith(":RADIANS"):
            angles_in_degrees = False
        elif head.upper().startswith(":DEGREES"):
            angles_in_degrees = True
    data = _amc_fast(lines[body:], dof_count, column, n_cols)
    if data is None:
        data = _amc_slow(lines, body, dof_count, column, n_cols, name)
    if not np.isfinite(data).all():
        f, c = np.argwhere(~np.isfinite(data))[0]
        bone_name = max((b for b in column if column[b] <= c), key=lambda b: column[b])
        raise MocapError(name, f"frame {f + 1}: {bone_name} has a NaN or infinite value")
    if not angles_in_degrees:  # store degrees throughout
        data = _radians_to_degrees(data, skeleton, column)
    root = data[:, : len(skeleton.root_order)]
    bones = {b.name: data[:, column[b.name] : column[b.name] + len(b.dof)] for b in skeleton.bones}
    return AmcMotion(root=root, bones=bones)


def _amc_fast(body: list[str], dof_count: dict[str, int], column: dict[str, int], n_cols: int) -> np.ndarray | None:
    """Every frame laid out like frame 1 (as CMU writes them): one numpy conversion. None: use the slow path."""
    toks = " ".join(body).split()
    if not toks or not toks[0].isdigit():
        return None
    first = int(toks[0])
    layout: list[tuple[int, str]] = []  # (token position in the frame, bone)
    k = 1
    while k < len(toks) and not toks[k].isdigit():
        n = dof_count.get(toks[k])
        if n is None or any(b == toks[k] for _, b in layout):
            return None
        layout.append((k, toks[k]))
        k += 1 + n
    per_frame = k
    if per_frame > len(toks) or len(toks) % per_frame:
        return None
    n_frames = len(toks) // per_frame
    # Token k of every frame is toks[k::per_frame]: slicing checks and converts whole columns at C speed.
    if toks[0::per_frame] != [str(i) for i in range(first, first + n_frames)]:
        return None
    if not all(toks[pos::per_frame] == [bone] * n_frames for pos, bone in layout):
        return None
    data = np.zeros((n_frames, n_cols))
    try:
        for pos, bone in layout:
            for v in range(dof_count[bone]):
                data[:, column[bone] + v] = np.array(toks[pos + 1 + v :: per_frame], dtype=np.float64)
    except (ValueError, OverflowError):
        return None
    return data


def _amc_slow(
    lines: list[str], body: int, dof_count: dict[str, int], column: dict[str, int], n_cols: int, name: str
) -> np.ndarray:
    """Line by line: any line order within a frame, missing bones = 0, and a precise error otherwise."""
    frame_rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    n_frames = 0
    first = 1
    seen: set[str] = set()
    order: list[str] = []  # bone lines of this frame, in file order
    previous: list[str] = []
    for lineno in range(body + 1, len(lines) + 1):
        toks = lines[lineno - 1].split()
        if not toks or toks[0].startswith("#"):
            continue
        head = toks[0]
        if head.startswith(":"):
            raise MocapError(name, f"line {lineno}: header {head[:40]!r} after the first frame")
        if len(toks) == 1 and head.isdigit():
            # Frames are numbered consecutively, from 1 in nearly every CMU take (124_03 starts at 700).
            number = int(head)
            if n_frames == 0:
                first = number
            elif number != first + n_frames:
                expected = first + n_frames
                raise MocapError(name, f"line {lineno}: frame number {number}, expected {expected}")
            n_frames += 1
            previous, order, seen = order, [], set()
            continue
        if not n_frames:
            raise MocapError(name, f"line {lineno}: {head[:40]!r} before the first frame number")
        n_vals = dof_count.get(head)
        if n_vals is None:
            raise MocapError(name, f"line {lineno}: frame {n_frames}: unknown bone {head[:40]!r}")
        if head in seen:
            raise MocapError(name, f"line {lineno}: frame {n_frames}: bone {head[:40]!r} given twice")
        seen.add(head)
        order.append(head)
        if len(toks) - 1 != n_vals:
            raise MocapError(
                name, f"line {lineno}: frame {n_frames}: {head[:40]} has {len(toks) - 1} values, expected {n_vals}"
            )
        try:
            vals.extend(map(float, toks[1:]))
        except ValueError:
            bad = next(t for t in toks[1:] if not is_float(t))
            raise MocapError(name, f"line {lineno}: frame {n_frames}: {bad[:40]!r} is not a number") from None
        start = column[head]
        cols.extend(range(start, start + n_vals))
        frame_rows.extend([n_frames - 1] * n_vals)
    if n_frames == 0:
        raise MocapError(name, "no frames")
    # Bones may be missing from any frame (= 0), but a last frame that stops part way through the previous
    # frame's line sequence is a cut file.
    if n_frames > 1 and len(order) < len(previous) and previous[: len(order)] == order:
        lost = ", ".join(previous[len(order) :][:5])
        raise MocapError(name, f"truncated: the last frame ({n_frames}) lacks {lost} given in frame {n_frames - 1}")
    data = np.zeros((n_frames, n_cols))
    data[np.asarray(frame_rows, dtype=np.intp), np.asarray(cols, dtype=np.intp)] = vals
    return data


def _radians_to_degrees(data: np.ndarray, skeleton: AsfSkeleton, column: dict[str, int]) -> np.ndarray:
    data = data.copy()
    for k, dof in enumerate(skeleton.root_order):
        if dof.startswith("r"):
            data[:, k] = np.degrees(data[:, k])
    for b in skeleton.bones:
        for k, dof in enumerate(b.dof):
            if dof.startswith("r"):
                data[:, column[b.name] + k] = np.degrees(data[:, column[b.name] + k])
    return data


# ------------------------------------------------------------------------------------ forward kinematics


def _axis_frame(angles: np.ndarray, order: str, degrees: bool) -> np.ndarray:
    """C (3, 3) from `axis ax ay az ORDER`: the first listed axis applied first (XYZ: Rz·Ry·Rx)."""
    deg = angles if degrees else np.degrees(angles)
    by_axis = dict(zip("XYZ", deg, strict=True))
    reversed_order = order[::-1]  # intrinsic in reverse listing order == extrinsic in listing order
    return euler_matrices(reversed_order, np.array([[by_axis[a] for a in reversed_order]]))[0]


def _dof_matrix(values: dict[str, np.ndarray], n_frames: int) -> np.ndarray:
    """M = Rz·Ry·Rx (F, 3, 3) from rx/ry/rz values in degrees (absent = 0)."""
    zero = np.zeros(n_frames)
    zyx = np.stack([values.get("rz", zero), values.get("ry", zero), values.get("rx", zero)], axis=1)
    return euler_matrices("ZYX", zyx)


def amc_bone_positions(skeleton: AsfSkeleton, motion: AmcMotion) -> BonePositions:
    """Forward kinematics: start and end of every bone per frame, in the file's length unit."""
    n_frames = motion.n_frames
    root_vals = {dof: motion.root[:, k] for k, dof in enumerate(skeleton.root_order)}
    zero = np.zeros(n_frames)
    root_pos = skeleton.root_position + np.stack([root_vals.get(t, zero) for t in ("tx", "ty", "tz")], axis=1)
    c_root = _axis_frame(skeleton.root_orientation, skeleton.root_axis, skeleton.degrees)
    root_glob = c_root @ _dof_matrix(root_vals, n_frames) @ c_root.T

    # Local rotations C·M·C⁻¹ of every bone with rotation dofs, in one batch over frames and bones.
    rotating = [i for i, b in enumerate(skeleton.bones) if any(d.startswith("r") for d in b.dof)]
    local: dict[int, np.ndarray] = {}
    with np.errstate(over="ignore", invalid="ignore"):
        if rotating:
            zyx = np.zeros((n_frames, len(rotating), 3))
            for k, i in enumerate(rotating):
                bone = skeleton.bones[i]
                values = motion.bones[bone.name]
                for col, dof in enumerate(bone.dof):
                    if dof in _ZYX_COLUMN:
                        zyx[:, k, _ZYX_COLUMN[dof]] = values[:, col]
            m = euler_matrices("ZYX", zyx.reshape(-1, 3)).reshape(n_frames, len(rotating), 3, 3)
            c = np.stack(
                [_axis_frame(skeleton.bones[i].axis, skeleton.bones[i].axis_order, skeleton.degrees) for i in rotating]
            )
            cmc = c[None] @ m @ np.swapaxes(c, -1, -2)[None]
            local = {i: cmc[:, k] for k, i in enumerate(rotating)}

        n_bones = len(skeleton.bones)
        starts = np.empty((n_frames, n_bones + 1, 3))
        ends = np.empty((n_frames, n_bones + 1, 3))
        starts[:, 0] = ends[:, 0] = root_pos
        globs: list[np.ndarray] = []
        for i, bone in enumerate(skeleton.bones):
            p = skeleton.parents[i]
            parent_glob = root_glob if p < 0 else globs[p]
            glob = parent_glob @ local[i] if i in local else parent_glob
            globs.append(glob)
            start = root_pos if p < 0 else ends[:, p + 1]
            starts[:, i + 1] = start
            ends[:, i + 1] = start + glob @ (bone.direction * bone.length)
    return BonePositions(names=("root",) + tuple(b.name for b in skeleton.bones), starts=starts, ends=ends)
