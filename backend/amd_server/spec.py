"""The timeline spec, shared by the clip store, the generate endpoint and the studio's share link.

    {"version": 1, "model": str, "blocks": [{"prompt": str, "duration_s": number, "seed": int}], "modes": [str],
     "music": {...} (optional)}

`modes` has one entry per seam (blocks - 1). `music` is the track's analysis (issue 7); its rules and checks are
`amd.core.music` (`music_violations`, codes `schema_violation` and `invalid_music`), called from here so the
server and `amd generate` share one definition. The validator is a plain function over parsed JSON, ported line
for line to the studio's TypeScript; both are held to `testdata/spec_vectors.json`. Its rules, beyond
RELIABILITY.md section 2:

- Types are JavaScript's: a number is an int or float but not a bool; an integer is a number with no
  fractional part (so `1.0` is one); `"7"` and `true` are `schema_violation`.
- A missing member is reported at its own pointer (`/blocks/0/seed`), an unknown one at its parent (the
  member's name is input and is never echoed).
- One code per value: a prompt with a control character is `prompt_control_char` whatever its length; a
  duration out of range is not also checked for its step.
- Blocks past the block limit, and modes past the seam limit, are not examined (the timeline is refused
  anyway and the error list stays bounded). The total is checked only when the block count is within the
  limits and every duration is valid; it is summed in whole steps, so it is exact.
- Errors come in a fixed order (missing and unknown members of an object first), each pair once; music's
  come last.

The pydantic models at the end describe the same shape for OpenAPI only; they are not the validator.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Annotated, Any, cast

from amd.core.music import music_violations
from pydantic import BaseModel, ConfigDict, Field

from .errors import ItemCode, Violation
from .limits import Limits

SPEC_VERSION = 1
SPEC_MEMBERS = ("version", "model", "blocks", "modes")
SPEC_OPTIONAL = ("music",)
BLOCK_MEMBERS = ("prompt", "duration_s", "seed")
CLIP_MEMBERS = ("spec", "motion")
MOTION_MEMBERS = ("fps", "joints")

# Unicode general category Zs (stable since Unicode 6.3, when U+180E left it); test_spec checks it against
# unicodedata.
ZS = "\u0020\u00a0\u1680\u2000\u2001\u2002\u2003\u2004\u2005\u2006\u2007\u2008\u2009\u200a\u202f\u205f\u3000"
# Cc (immutable by Unicode policy) and the surrogate range: in a decoded string a surrogate is always lone.
_CONTROL_OR_SURROGATE = re.compile("[\u0000-\u001f\u007f-\u009f\ud800-\udfff]")


def is_number(v: object) -> bool:
    return type(v) is int or type(v) is float


def is_integer(v: object) -> bool:
    return type(v) is int or (type(v) is float and v.is_integer())


class _Collector:
    def __init__(self) -> None:
        self.items: list[Violation] = []

    def add(self, pointer: str, code: ItemCode) -> None:
        v = Violation(pointer, code)
        if v not in self.items:
            self.items.append(v)

    def members(self, doc: Mapping[str, Any], names: Sequence[str], at: str, optional: Sequence[str] = ()) -> None:
        for name in names:
            if name not in doc:
                self.add(f"{at}/{name}", "schema_violation")
        if any(key not in names and key not in optional for key in doc):
            self.add(at, "schema_violation")


def prompt_code(prompt: str, limits: Limits) -> ItemCode | None:
    if _CONTROL_OR_SURROGATE.search(prompt):
        return "prompt_control_char"
    n = len(prompt.strip(ZS))  # code points; no normalisation
    if n < limits.prompt.min_code_points:
        return "prompt_empty"
    if n > limits.prompt.max_code_points:
        return "prompt_too_long"
    return None


def duration_code(d: float, limits: Limits) -> ItemCode | None:
    rule = limits.duration_s
    if not rule.min <= d <= rule.max:  # also refuses inf
        return "duration_out_of_range"
    steps = d / rule.step
    if abs(steps - round(steps)) > rule.step_tolerance:
        return "duration_off_step"
    return None


def _block(block: object, at: str, limits: Limits, out: _Collector) -> int | None:
    """Checks one block; returns its duration in whole steps when the duration is valid."""
    if type(block) is not dict:
        out.add(at, "schema_violation")
        return None
    out.members(block, BLOCK_MEMBERS, at)
    if "prompt" in block:
        prompt = block["prompt"]
        if type(prompt) is not str:
            out.add(f"{at}/prompt", "schema_violation")
        elif code := prompt_code(prompt, limits):
            out.add(f"{at}/prompt", code)
    steps = None
    if "duration_s" in block:
        d = block["duration_s"]
        if not is_number(d):
            out.add(f"{at}/duration_s", "schema_violation")
        elif code := duration_code(d, limits):
            out.add(f"{at}/duration_s", code)
        else:
            steps = round(d / limits.duration_s.step)
    if "seed" in block:
        seed = block["seed"]
        if not is_integer(seed):
            out.add(f"{at}/seed", "schema_violation")
        elif not limits.seed.min <= seed <= limits.seed.max:
            out.add(f"{at}/seed", "seed_out_of_range")
    return steps


def _spec(doc: object, at: str, limits: Limits, out: _Collector) -> None:
    if type(doc) is not dict:
        out.add(at, "schema_violation")
        return
    out.members(doc, SPEC_MEMBERS, at, SPEC_OPTIONAL)
    if "version" in doc and not (is_integer(doc["version"]) and doc["version"] == SPEC_VERSION):
        out.add(f"{at}/version", "schema_violation")
    if "model" in doc and type(doc["model"]) is not str:
        out.add(f"{at}/model", "schema_violation")

    n_blocks = None
    if "blocks" in doc:
        blocks = doc["blocks"]
        if type(blocks) is not list:
            out.add(f"{at}/blocks", "schema_violation")
        else:
            n_blocks = len(blocks)
            if n_blocks < limits.blocks.min:
                out.add(f"{at}/blocks", "empty_timeline")
            elif n_blocks > limits.blocks.max:
                out.add(f"{at}/blocks", "too_many_blocks")
            steps = [_block(b, f"{at}/blocks/{i}", limits, out) for i, b in enumerate(blocks[: limits.blocks.max])]
            within = limits.blocks.min <= n_blocks <= limits.blocks.max
            if within and all(s is not None for s in steps):
                total = sum(s for s in steps if s is not None)
                if total > limits.total_motion_s.max * limits.steps_per_second:
                    out.add(f"{at}/blocks", "total_too_long")

    if "modes" in doc:
        modes = doc["modes"]
        if type(modes) is not list:
            out.add(f"{at}/modes", "schema_violation")
        else:
            if n_blocks is not None and len(modes) != max(n_blocks - 1, 0):
                out.add(f"{at}/modes", "schema_violation")
            for j, mode in enumerate(modes[: limits.blocks.max - 1]):
                if type(mode) is not str:
                    out.add(f"{at}/modes/{j}", "schema_violation")
                elif mode not in limits.modes:
                    out.add(f"{at}/modes/{j}", "unknown_mode")

    if "music" in doc:
        for pointer, code in music_violations(doc["music"], limits.music.model_dump(), f"{at}/music"):
            out.add(pointer, cast(ItemCode, code))


def _motion(doc: object, at: str, limits: Limits, out: _Collector) -> None:
    """The motion: fps, then T x joints x coords finite numbers; only the first bad place is reported."""
    rule = limits.motion
    if type(doc) is not dict:
        out.add(at, "schema_violation")
        return
    out.members(doc, MOTION_MEMBERS, at)
    if "fps" in doc:
        fps = doc["fps"]
        if not is_number(fps):
            out.add(f"{at}/fps", "schema_violation")
        elif fps != rule.fps:
            out.add(f"{at}/fps", "invalid_motion")
    if "joints" not in doc:
        return
    frames = doc["joints"]
    if type(frames) is not list:
        out.add(f"{at}/joints", "schema_violation")
        return
    if not 1 <= len(frames) <= rule.max_frames:
        out.add(f"{at}/joints", "invalid_motion")
        return
    isfinite = math.isfinite
    for t, frame in enumerate(frames):
        if type(frame) is not list or len(frame) != rule.joints:
            out.add(f"{at}/joints/{t}", "invalid_motion")
            return
        for j, joint in enumerate(frame):
            if type(joint) is not list or len(joint) != rule.coords:
                out.add(f"{at}/joints/{t}/{j}", "invalid_motion")
                return
            for k, x in enumerate(joint):
                if not ((type(x) is float and isfinite(x)) or type(x) is int):
                    out.add(f"{at}/joints/{t}/{j}/{k}", "invalid_motion")
                    return


def validate_spec(doc: object, limits: Limits, at: str = "") -> list[Violation]:
    """Every reason `doc` (parsed JSON) is not a valid spec; empty when it is one."""
    out = _Collector()
    _spec(doc, at, limits, out)
    return out.items


def validate_clip(doc: object, limits: Limits) -> list[Violation]:
    """Every reason `doc` is not a valid clip `{"spec", "motion"}`; empty when it is one."""
    out = _Collector()
    if type(doc) is not dict:
        out.add("", "schema_violation")
        return out.items
    out.members(doc, CLIP_MEMBERS, "")
    if "spec" in doc:
        _spec(doc["spec"], "/spec", limits, out)
    if "motion" in doc:
        _motion(doc["motion"], "/motion", limits, out)
    return out.items


class SpecModels:
    """The spec and clip shapes as pydantic models, their constraints read from the limits, for OpenAPI."""

    def __init__(self, limits: Limits) -> None:
        p, d, s, m = limits.prompt, limits.duration_s, limits.seed, limits.motion

        class Block(BaseModel):
            model_config = ConfigDict(extra="forbid")
            prompt: Annotated[
                str,
                Field(
                    min_length=p.min_code_points,
                    max_length=p.max_code_points,
                    description="code points after trimming leading/trailing Unicode Zs; no Cc, no lone "
                    "surrogate; not normalised",
                ),
            ]
            duration_s: Annotated[float, Field(ge=d.min, le=d.max, multiple_of=d.step)]
            seed: Annotated[int, Field(ge=s.min, le=s.max)]

        mu = limits.music
        Times = Annotated[
            list[Annotated[float, Field(ge=mu.time_s.min, le=mu.time_s.max)]],
            Field(description="seconds from the clip's start, ascending"),
        ]

        class Music(BaseModel):
            """A track's analysis for dance (issue 7; amd.core.music): beats, bars and the accent per frame."""

            model_config = ConfigDict(extra="forbid")
            # Optional but never null (the validator refuses null): a default the schema shows as absent.
            title: Annotated[
                str,
                Field(max_length=mu.title_max_code_points, description="the file's name; no control characters"),
            ] = ""
            tempo_bpm: Annotated[float, Field(ge=mu.tempo_bpm.min, le=mu.tempo_bpm.max)]
            beats: Annotated[Times, Field(max_length=mu.max_beats)]
            downbeats: Annotated[Times, Field(max_length=mu.max_downbeats, description="bar lines")]
            onset: Annotated[
                list[Annotated[int, Field(ge=0, le=mu.onset_levels)]],
                Field(
                    max_length=mu.onset_max_frames,
                    description=f"the accent at {mu.onset_fps} fps from t = 0, quantised to 0..{mu.onset_levels}",
                ),
            ]

        class Spec(BaseModel):
            """A timeline: prompt blocks and one transition mode per seam."""

            model_config = ConfigDict(extra="forbid")
            version: Annotated[int, Field(ge=SPEC_VERSION, le=SPEC_VERSION)]
            model: str
            blocks: Annotated[list[Block], Field(min_length=limits.blocks.min, max_length=limits.blocks.max)]
            modes: Annotated[
                list[Annotated[str, Field(json_schema_extra={"enum": list(limits.modes)})]],
                Field(max_length=limits.blocks.max - 1, description="blocks - 1 entries, one per seam"),
            ]
            music: Annotated[Music, Field(description="optional (never null): the track to dance to")] = None  # type: ignore[assignment]

        Coords = Annotated[list[float], Field(min_length=m.coords, max_length=m.coords)]
        Frame = Annotated[list[Coords], Field(min_length=m.joints, max_length=m.joints)]

        class Motion(BaseModel):
            """Joint positions in metres, SMPL joint order, at the fixed frame rate."""

            model_config = ConfigDict(extra="forbid")
            fps: Annotated[int, Field(ge=m.fps, le=m.fps)]
            joints: Annotated[list[Frame], Field(min_length=1, max_length=m.max_frames)]

        class Clip(BaseModel):
            """A stored clip: its spec and its motion."""

            model_config = ConfigDict(extra="forbid")
            spec: Spec
            motion: Motion

        self.Block, self.Spec, self.Motion, self.Clip, self.Music = Block, Spec, Motion, Clip, Music
