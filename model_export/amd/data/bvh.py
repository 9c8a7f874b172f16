"""A small numpy BVH parser and its forward kinematics.

Why our own: FACTS measured the PyPI BVH readers as too slow or awkward for a corpus of ~3,000 takes.
This one reads the HIERARCHY with a tiny tokenizer and hands the MOTION rows to `numpy.loadtxt`'s C
parser in one call; forward kinematics composes each joint's Euler angles as quaternions for all frames
at once (scipy's `Rotation.from_euler` took 17 ms for the 7,216 rotations that this does in 1.5 ms) and
walks the joints once. Measured on this 2-core machine, parse + FK of a Bandai take (22 joints, 132
channels) costs about 2 ms + 26 µs per frame: 5.5 ms for the median dataset-1 take (166 frames), 9.5 ms
for a 328-frame one (5 ms parse, 4 ms FK), 52 ms for the longest (1,901 frames).

Every problem with the input is raised as `MocapError` naming the file (`name`) and the problem; no other
exception type escapes `parse_bvh`, whatever the bytes (the tests fuzz it).

Conventions (those of the BVH format as the corpus uses it, see shared/data/cmu-dance/README.md):
rotation channels are Euler angles in degrees, applied as intrinsic rotations in the listed order
(`Zrotation Xrotation Yrotation` -> R = Rz·Rx·Ry); joint global = parent global · R; joint position =
parent position + parent global · t, where t is the joint's position channels when it has them (Bandai
gives every joint position channels equal to its OFFSET) and its OFFSET otherwise. A position component
whose channel is absent comes from the OFFSET.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from amd.data.mocap_errors import MocapError

MAX_DEPTH = 256  # nesting of joints; deeper is not a body
MAX_JOINTS = 1024  # a body with fingers and a face has ~200
_AXES = {"x": 0, "y": 1, "z": 2}
_CHANNEL_NAMES = {f"{a}{kind}": f"{a.upper()}{kind}" for a in "xyz" for kind in ("position", "rotation")}


@dataclass(frozen=True, eq=False)
class BvhMotion:
    """A parsed BVH file: the joints (End Sites are not joints) and the raw channel values."""

    names: tuple[str, ...]
    parents: tuple[int, ...]  # -1 for a root; a parent always precedes its children
    offsets: np.ndarray  # (J, 3) float64, file units
    channels: tuple[tuple[str, ...], ...]  # per joint, e.g. ("Xposition", ..., "Yrotation"), file order
    frame_time: float  # seconds, as stated
    frames: np.ndarray  # (F, C) float64, C = total channel count, joints in file order

    @property
    def n_joints(self) -> int:
        return len(self.names)

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def channel_columns(self) -> list[range]:
        """The columns of `frames` that each joint's channels occupy."""
        out, start = [], 0
        for ch in self.channels:
            out.append(range(start, start + len(ch)))
            start += len(ch)
        return out


# ---------------------------------------------------------------------------------------------- parsing


class _Tokens:
    """The HIERARCHY's whitespace-separated tokens with their line numbers."""

    def __init__(self, lines: list[str], name: str) -> None:
        self.name = name
        self.toks: list[tuple[str, int]] = []
        for lineno, line in enumerate(lines, start=1):
            for tok in line.replace("{", " { ").replace("}", " } ").split():
                self.toks.append((tok, lineno))
        self.i = 0
        self.last_line = len(lines)

    def error(self, problem: str, line: int | None = None) -> MocapError:
        if line is None:
            line = self.toks[self.i - 1][1] if 0 < self.i <= len(self.toks) else self.last_line
        return MocapError(self.name, f"line {line}: {problem}")

    def peek(self) -> str | None:
        return self.toks[self.i][0] if self.i < len(self.toks) else None

    def next(self, what: str) -> str:
        if self.i >= len(self.toks):
            raise self.error(f"HIERARCHY ends while expecting {what} (unbalanced braces or truncated file)")
        tok = self.toks[self.i][0]
        self.i += 1
        return tok

    def expect(self, literal: str) -> None:
        tok = self.next(repr(literal))
        if tok.lower() != literal.lower():
            raise self.error(f"expected {literal!r}, found {_short(tok)}")

    def number(self, what: str) -> float:
        tok = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            raise self.error(f"{what}: {_short(tok)} is not a number") from None
        if not math.isfinite(value):
            raise self.error(f"{what} is {tok}")
        return value

    def count(self, what: str, maximum: int) -> int:
        tok = self.next(what)
        try:
            value = int(tok)
        except ValueError:
            raise self.error(f"{what}: {_short(tok)} is not a whole number") from None
        if not 0 <= value <= maximum:
            raise self.error(f"{what} is {_short(tok)}, expected 0 to {maximum}")
        return value


def _short(tok: str, limit: int = 40) -> str:
    return repr(tok if len(tok) <= limit else tok[:limit] + "…")


def _parse_hierarchy(
    lines: list[str], name: str
) -> tuple[list[str], list[int], list[tuple[float, float, float]], list[tuple[str, ...]]]:
    tk = _Tokens(lines, name)
    tk.expect("HIERARCHY")
    names: list[str] = []
    parents: list[int] = []
    offsets: list[tuple[float, float, float] | None] = []
    channels: list[tuple[str, ...] | None] = []
    stack: list[int] = []  # open joints
    seen: set[str] = set()
    while True:
        tok = tk.peek()
        if tok is None:
            break
        tk.next("a keyword")
        key = tok.upper()
        if key in ("ROOT", "JOINT"):
            if key == "ROOT" and stack:
                raise tk.error("ROOT inside another joint")
            if key == "JOINT" and not stack:
                raise tk.error("JOINT outside any ROOT")
            joint = tk.next("a joint name")
            if joint in ("{", "}"):
                raise tk.error(f"{tok} has no name")
            if joint in seen:
                raise tk.error(f"joint name {_short(joint)} appears twice")
            if len(names) >= MAX_JOINTS:
                raise tk.error(f"more than {MAX_JOINTS} joints")
            if len(stack) >= MAX_DEPTH:
                raise tk.error(f"joints nested deeper than {MAX_DEPTH}")
            tk.expect("{")
            seen.add(joint)
            names.append(joint)
            parents.append(stack[-1] if stack else -1)
            offsets.append(None)
            channels.append(None)
            stack.append(len(names) - 1)
        elif key == "END":
            if not stack:
                raise tk.error("End Site outside any joint")
            tk.expect("Site")
            tk.expect("{")
            tk.expect("OFFSET")
            for axis in "xyz":
                tk.number(f"End Site OFFSET {axis}")
            tk.expect("}")
        elif key == "OFFSET":
            if not stack:
                raise tk.error("OFFSET outside any joint")
            j = stack[-1]
            if offsets[j] is not None:
                raise tk.error(f"joint {_short(names[j])} has two OFFSETs")
            offsets[j] = (tk.number("OFFSET x"), tk.number("OFFSET y"), tk.number("OFFSET z"))
        elif key == "CHANNELS":
            if not stack:
                raise tk.error("CHANNELS outside any joint")
            j = stack[-1]
            if channels[j] is not None:
                raise tk.error(f"joint {_short(names[j])} has two CHANNELS lines")
            n = tk.count(f"joint {_short(names[j])} CHANNELS count", 6)
            chans = []
            for _ in range(n):
                ch = tk.next("a channel name")
                canon = _CHANNEL_NAMES.get(ch.lower())
                if canon is None:
                    raise tk.error(f"joint {_short(names[j])}: unknown channel {_short(ch)}")
                if canon in chans:
                    raise tk.error(f"joint {_short(names[j])}: channel {canon} listed twice")
                chans.append(canon)
            channels[j] = tuple(chans)
        elif key == "}":
            if not stack:
                raise tk.error("unbalanced braces: '}' without a matching '{'")
            j = stack.pop()
            if offsets[j] is None:
                raise tk.error(f"joint {_short(names[j])} has no OFFSET")
        elif key == "{":
            raise tk.error("unexpected '{'")
        else:
            raise tk.error(f"unexpected {_short(tok)} in HIERARCHY")
    if stack:
        raise tk.error(f"unbalanced braces: {len(stack)} joint(s) not closed before MOTION", tk.last_line)
    if not names:
        raise tk.error("HIERARCHY has no joints", tk.last_line)
    out_offsets = [o if o is not None else (0.0, 0.0, 0.0) for o in offsets]
    out_channels = [c if c is not None else () for c in channels]
    return names, parents, out_offsets, out_channels


def _header_value(line: str, key: str, name: str, lineno: int) -> str:
    head, sep, value = line.partition(":")
    if not sep or " ".join(head.split()).lower() != key.lower():
        raise MocapError(name, f"line {lineno}: expected '{key}:', found {_short(line.strip())}")
    return value.strip()


def _parse_rows_slowly(rows: list[str], first_line: int, n_channels: int, name: str) -> np.ndarray:
    """Row-by-row parse that names the first bad row; only used when the fast path refuses the rows."""
    out = np.empty((len(rows), n_channels))
    frame = 0
    for k, line in enumerate(rows):
        toks = line.split()
        if not toks:
            continue
        if len(toks) != n_channels:
            raise MocapError(
                name,
                f"line {first_line + k}: frame {frame} has {len(toks)} values, expected {n_channels}",
            )
        try:
            out[frame] = [float(t) for t in toks]
        except ValueError:
            bad = next(t for t in toks if not is_float(t))
            raise MocapError(name, f"line {first_line + k}: frame {frame}: {_short(bad)} is not a number") from None
        frame += 1
    return out[:frame]


def is_float(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def parse_bvh(text: str, name: str) -> BvhMotion:
    """Parse BVH text (LF or CRLF). `name` is the file's name, used in every error message."""
    if not isinstance(text, str):
        raise MocapError(name, f"expected text, got {type(text).__name__}")
    lines = text.splitlines()
    motion_at = next((k for k, line in enumerate(lines) if line.strip().upper() == "MOTION"), None)
    if motion_at is None:
        raise MocapError(name, "no MOTION section")
    names, parents, offsets, channels = _parse_hierarchy(lines[:motion_at], name)
    n_channels = sum(len(c) for c in channels)
    if n_channels == 0:
        raise MocapError(name, "no joint has CHANNELS")

    # Header lines of the MOTION section (blank lines tolerated).
    k = motion_at + 1
    header: list[tuple[int, str]] = []
    while len(header) < 2 and k < len(lines):
        if lines[k].strip():
            header.append((k + 1, lines[k]))
        k += 1
    if len(header) < 2:
        raise MocapError(name, "MOTION section ends before 'Frames:' and 'Frame Time:'")
    (frames_line, frames_text), (time_line, time_text) = header
    frames_value = _header_value(frames_text, "Frames", name, frames_line)
    try:
        n_frames = int(frames_value)
    except ValueError:
        raise MocapError(name, f"line {frames_line}: Frames: {_short(frames_value)} is not a count") from None
    time_value = _header_value(time_text, "Frame Time", name, time_line)
    try:
        frame_time = float(time_value)
    except ValueError:
        raise MocapError(name, f"line {time_line}: Frame Time: {_short(time_value)} is not a number") from None
    if not (math.isfinite(frame_time) and 1e-5 <= frame_time <= 10.0):
        raise MocapError(name, f"line {time_line}: Frame Time {_short(time_value)} is not a plausible period")
    if n_frames <= 0:
        raise MocapError(name, f"line {frames_line}: Frames: {n_frames}, the file has no motion")

    # Count rows before allocating anything: a huge `Frames:` on a short file is a truncated file.
    rows = lines[k:]
    n_rows = sum(1 for line in rows if line.strip())
    if n_rows < n_frames:
        raise MocapError(name, f"truncated: Frames: says {n_frames} but only {n_rows} frame rows follow")
    if n_rows > n_frames:
        raise MocapError(name, f"Frames: says {n_frames} but {n_rows} frame rows follow")

    values: np.ndarray | None = None
    try:
        values = np.loadtxt(rows, dtype=np.float64, comments=None, ndmin=2)
    except (ValueError, TypeError, OverflowError):
        values = None
    if values is None or values.shape != (n_frames, n_channels):
        values = _parse_rows_slowly(rows, k + 1, n_channels, name)
    if not np.isfinite(values).all():
        f, c = np.argwhere(~np.isfinite(values))[0]
        joint, channel = _channel_owner(channels, int(c))
        raise MocapError(name, f"frame {f}: {names[joint]} {channel} is {values[f, c]} (NaN or infinite values)")
    return BvhMotion(
        names=tuple(names),
        parents=tuple(parents),
        offsets=np.asarray(offsets, dtype=np.float64).reshape(-1, 3),
        channels=tuple(channels),
        frame_time=frame_time,
        frames=np.ascontiguousarray(values),
    )


def _channel_owner(channels: list[tuple[str, ...]], column: int) -> tuple[int, str]:
    for j, ch in enumerate(channels):
        if column < len(ch):
            return j, ch[column]
        column -= len(ch)
    raise AssertionError("column out of range")  # pragma: no cover


# ------------------------------------------------------------------------------------ forward kinematics


def euler_matrices(axes: str, degrees: np.ndarray) -> np.ndarray:
    """Intrinsic Euler rotations: axes like "ZXY", degrees (N, len(axes)) -> R = Rz·Rx·Ry (N, 3, 3).

    Composed as quaternions (a handful of elementwise operations per axis) and turned into matrices once:
    three batched 3x3 matmuls cost several times more.
    """
    half = np.radians(degrees) * 0.5
    c, s = np.cos(half), np.sin(half)
    n = degrees.shape[0]
    w = np.ones(n)
    q = [np.zeros(n), np.zeros(n), np.zeros(n)]  # x, y, z
    for col, letter in enumerate(axes.lower()):
        # q <- q * (cos, sin * e_i): intrinsic, so each later axis multiplies on the right.
        i = _AXES[letter]
        j, k = (i + 1) % 3, (i + 2) % 3
        ca, sa = c[:, col], s[:, col]
        w, q[i], q[j], q[k] = w * ca - q[i] * sa, q[i] * ca + w * sa, q[j] * ca + q[k] * sa, q[k] * ca - q[j] * sa
    x, y, z = q
    out = np.empty((n, 3, 3))
    out[:, 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    out[:, 0, 1] = 2.0 * (x * y - w * z)
    out[:, 0, 2] = 2.0 * (x * z + w * y)
    out[:, 1, 0] = 2.0 * (x * y + w * z)
    out[:, 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    out[:, 1, 2] = 2.0 * (y * z - w * x)
    out[:, 2, 0] = 2.0 * (x * z - w * y)
    out[:, 2, 1] = 2.0 * (y * z + w * x)
    out[:, 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return out


def bvh_global_rotations_and_positions(m: BvhMotion) -> tuple[np.ndarray, np.ndarray]:
    """Global rotation matrices (F, J, 3, 3) and joint positions (F, J, 3), in file units."""
    n_frames, n_joints = m.n_frames, m.n_joints
    columns = m.channel_columns()
    # Local rotations, one batched Euler evaluation per distinct rotation order (usually one or two).
    local = np.broadcast_to(np.eye(3), (n_frames, n_joints, 3, 3)).copy()
    groups: dict[str, list[tuple[int, list[int]]]] = {}
    for j, (chans, cols) in enumerate(zip(m.channels, columns, strict=True)):
        rot = [(ch[0], col) for ch, col in zip(chans, cols, strict=True) if ch.endswith("rotation")]
        if rot:
            groups.setdefault("".join(a for a, _ in rot), []).append((j, [c for _, c in rot]))
    with np.errstate(over="ignore", invalid="ignore"):
        for axes, members in groups.items():
            joints = [j for j, _ in members]
            col_idx = np.array([c for _, c in members])  # (n, k)
            angles = m.frames[:, col_idx].reshape(n_frames * len(joints), len(axes))
            local[:, joints] = euler_matrices(axes, angles).reshape(n_frames, len(joints), 3, 3)

        glob = np.empty_like(local)
        pos = np.empty((n_frames, n_joints, 3))
        for j in range(n_joints):
            t = np.broadcast_to(m.offsets[j], (n_frames, 3))
            pos_cols = [
                (_AXES[ch[0].lower()], col)
                for ch, col in zip(m.channels[j], columns[j], strict=True)
                if ch.endswith("position")
            ]
            if pos_cols:
                t = t.copy()
                for axis, col in pos_cols:
                    t[:, axis] = m.frames[:, col]
            p = m.parents[j]
            if p < 0:
                glob[:, j] = local[:, j]
                pos[:, j] = t
            else:
                glob[:, j] = glob[:, p] @ local[:, j]
                pos[:, j] = pos[:, p] + np.einsum("fab,fb->fa", glob[:, p], t)
    return glob, pos


def bvh_global_positions(m: BvhMotion) -> np.ndarray:
    """Joint positions (F, J, 3) in file units, by forward kinematics (see the module docstring)."""
    return bvh_global_rotations_and_positions(m)[1]
