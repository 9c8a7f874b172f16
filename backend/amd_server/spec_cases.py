"""The cases of `testdata/spec_vectors.json`: specs, clip bodies and ids, each with its test ID and outcome.

The expected codes are written here by hand, never computed by the validator; only the boundary values are
computed, from `limits.json`, so the vectors move with the file. `amd vectors` writes them; pytest runs them
through the validator and `POST /api/clips`, the studio's TypeScript validator through vitest.

- `spec_cases`: a parsed spec and its `errors` (`{pointer, code}` pointers relative to the spec; empty: valid).
- `body_cases`: a whole `POST /api/clips` body (`body` text, or `body_hex` for bytes that are not UTF-8) and
  the answer: `status`, `code`, and for a 422 its `errors`.
- `id_cases`: a clip id and whether its form is valid (a valid one is absent from any fresh store).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from .limits import Limits, load_limits
from .settings import REPO_ROOT

MODEL = "amd-test"
PROMPT = "a person walks forward"
DURATION_S = 4.0
SEED = 7
ALL_ZS = "\u0020\u00a0\u1680\u2000\u2001\u2002\u2003\u2004\u2005\u2006\u2007\u2008\u2009\u200a\u202f\u205f\u3000"
EMOJI = "\U0001f600"
SV = "schema_violation"


def _block(prompt: Any = PROMPT, duration_s: Any = DURATION_S, seed: Any = SEED) -> dict:
    return {"prompt": prompt, "duration_s": duration_s, "seed": seed}


def _spec(blocks: Any = None, modes: Any = None) -> dict:
    blocks = [_block()] if blocks is None else blocks
    modes = ["AMD"] * max(len(blocks) - 1, 0) if modes is None else modes
    return {"version": 1, "model": MODEL, "blocks": blocks, "modes": modes}


class _Cases:
    def __init__(self) -> None:
        self.items: list[dict] = []

    def add(self, test_id: str, name: str, spec: Any, *errors: tuple[str, str]) -> None:
        self.items.append(
            {"id": test_id, "name": name, "spec": spec, "errors": [{"pointer": p, "code": c} for p, c in errors]}
        )


def _structure(c: _Cases) -> None:
    for name, doc in (("an array", []), ("a string", "spec"), ("null", None), ("a number", 7), ("true", True)):
        c.add("V1", f"spec is {name}", doc, ("", SV))
    c.add("V1", "empty object", {}, ("/version", SV), ("/model", SV), ("/blocks", SV), ("/modes", SV))
    for member in ("version", "model", "blocks", "modes"):
        spec = _spec()
        del spec[member]
        c.add("V1", f"missing {member}", spec, (f"/{member}", SV))
    c.add("V1", "unknown member at the root, reported at the root", {**_spec(), "tempo": 1}, ("", SV))
    c.add(
        "V1", "unknown member in a block, reported at the block", _spec([{**_block(), "speed": 2}]), ("/blocks/0", SV)
    )
    c.add(
        "V1", "two unknown members in a block, reported once", _spec([{**_block(), "a": 1, "b": 2}]), ("/blocks/0", SV)
    )
    block = {"prompt": PROMPT, "duration_s": DURATION_S, "tempo": 1}
    c.add("V1", "a missing and an unknown member", _spec([block]), ("/blocks/0/seed", SV), ("/blocks/0", SV))
    c.add("V1", "block is a string", _spec(["walk"]), ("/blocks/0", SV))
    c.add("V1", "block is null", _spec([None]), ("/blocks/0", SV))
    c.add("V1", "blocks is an object", _spec({}, []), ("/blocks", SV))
    c.add("V1", "modes is a string", _spec([_block(), _block()], "AMD"), ("/modes", SV))
    c.add("V1", "version 1.0 counts as the integer 1", {**_spec(), "version": 1.0})
    for name, version in (("2", 2), ("0", 0), ('"1"', "1"), ("true", True), ("null", None), ("1.5", 1.5)):
        c.add("V1", f"version {name}", {**_spec(), "version": version}, ("/version", SV))
    for name, model in (("a number", 7), ("null", None), ("an array", ["amd"])):
        c.add("V1", f"model is {name}", {**_spec(), "model": model}, ("/model", SV))
    c.add("V1", "model is any string", {**_spec(), "model": ""})
    for name, prompt in (("a number", 7), ("null", None), ("an array", [PROMPT]), ("true", True)):
        c.add("V1", f"prompt is {name}", _spec([_block(prompt=prompt)]), ("/blocks/0/prompt", SV))
    for name, seed in (('"7"', "7"), ("true", True), ("false", False), ("null", None), ("an array", [7])):
        c.add("V1", f"seed {name}", _spec([_block(seed=seed)]), ("/blocks/0/seed", SV))
    c.add(
        "V1",
        "every error is collected, not only the first",
        _spec([_block(prompt=""), _block(duration_s=-1), _block(seed=-1)], ["AMD", "amd"]),
        ("/blocks/0/prompt", "prompt_empty"),
        ("/blocks/1/duration_s", "duration_out_of_range"),
        ("/blocks/2/seed", "seed_out_of_range"),
        ("/modes/1", "unknown_mode"),
    )


def _prompts(c: _Cases, limits: Limits) -> None:
    at = "/blocks/0/prompt"
    n = limits.prompt.max_code_points
    low = limits.prompt.min_code_points

    def case(name: str, prompt: str, code: str | None = None) -> None:
        c.add("V2", name, _spec([_block(prompt=prompt)]), *([(at, code)] if code else []))

    case("empty", "", "prompt_empty")
    case("spaces only", "   ", "prompt_empty")
    case("no-break spaces only", "\u00a0\u00a0", "prompt_empty")
    case("every Zs character only", ALL_ZS, "prompt_empty")
    case(f"{low} code point(s)", "a" * low)
    case(f"{n} ASCII", "a" * n)
    case(f"{n + 1} ASCII", "a" * (n + 1), "prompt_too_long")
    case(f"{n} emoji (astral, one code point each)", EMOJI * n)
    case(f"{n + 1} emoji", EMOJI * (n + 1), "prompt_too_long")
    case(f"{n} ASCII padded with no-break spaces", "\u00a0" * 3 + "a" * n + "\u00a0" * 3)
    case(f"{n} ASCII padded with every Zs character", ALL_ZS + "a" * n + ALL_ZS)
    case(f"{n + 1} ASCII padded", "  " + "a" * (n + 1) + "  ", "prompt_too_long")
    case(f"inner spaces count: {n} code points", "a" + " " * (n - 2) + "b")
    case(f"inner spaces count: {n + 1} code points", "a" + " " * (n - 1) + "b", "prompt_too_long")
    case(f"precomposed e-acute x {n}", "\u00e9" * n)
    decomposed = "e\u0301" * n
    case(f"no normalisation: {n} code points of decomposed e-acute", decomposed[:n])
    case(f"no normalisation: {n + 1} code points of decomposed e-acute", decomposed[: n + 1], "prompt_too_long")
    controls = (
        ("tab", "\t"),
        ("line feed", "\n"),
        ("carriage return", "\r"),
        ("NUL", "\x00"),
        ("U+001F", "\x1f"),
        ("DEL", "\x7f"),
        ("NEL U+0085", "\x85"),
        ("C1 U+009F", "\x9f"),
    )
    for name, ch in controls:
        case(f"{name} inside", f"walk{ch}fast", "prompt_control_char")
    case("tab as padding is not trimmed (Cc, not Zs)", "\twalk", "prompt_control_char")
    case("line feed at the end", "walk\n", "prompt_control_char")
    case("lone high surrogate", "walk\ud800", "prompt_control_char")
    case("lone low surrogate", "\udfffwalk", "prompt_control_char")
    case("surrogates in reverse order", "\ude00\ud83d", "prompt_control_char")
    case("a control character is reported instead of the length", "a" * (n + 1) + "\t", "prompt_control_char")
    # Only Cc and lone surrogates are refused and only Zs trimmed: JavaScript's trim() would also strip these.
    case("BOM U+FEFF is neither trimmed nor refused", "\ufeff")
    case("zero width space U+200B is neither trimmed nor refused", "\u200b")
    case("line separator U+2028 is allowed", "walk\u2028fast")
    case("emoji given as a surrogate pair", "\ud83d\ude00")


def _blocks(c: _Cases, limits: Limits) -> None:
    per = limits.steps_per_second
    bmax = limits.blocks.max
    lo = round(limits.duration_s.min * per)
    hi = round(limits.duration_s.max * per)
    total = limits.total_motion_s.max * per  # in steps
    dmin, dmax = lo / per, hi / per
    assert bmax * lo <= total, "limits.json: the longest timeline of shortest blocks must fit the total"

    c.add("V3", "no blocks", _spec([], []), ("/blocks", "empty_timeline"))
    c.add("V3", "no blocks and a mode", _spec([], ["AMD"]), ("/blocks", "empty_timeline"), ("/modes", SV))
    c.add("V3", "one block, no modes", _spec([_block()], []))
    many = [_block(duration_s=dmin, seed=i) for i in range(bmax)]
    c.add("V3", f"{bmax} blocks", _spec(many))
    c.add("V3", f"{bmax + 1} blocks", _spec([*many, _block(duration_s=dmin)]), ("/blocks", "too_many_blocks"))
    c.add(
        "V3",
        f"{bmax + 1} blocks: the last is past the limit and not examined",
        _spec([*many, _block(seed=-1)]),
        ("/blocks", "too_many_blocks"),
    )
    c.add(
        "V3",
        f"{bmax + 1} blocks: block {bmax - 1} is examined",
        _spec([*many[:-1], _block(seed=-1), _block()]),
        ("/blocks", "too_many_blocks"),
        (f"/blocks/{bmax - 1}/seed", "seed_out_of_range"),
    )
    modes = ["AMD"] * (bmax - 1) + ["X"]
    c.add(
        "V3",
        f"{bmax + 1} blocks: mode {bmax - 1} is past the seam limit and not examined",
        _spec([*many, _block()], modes),
        ("/blocks", "too_many_blocks"),
    )
    n_long = total // hi  # 12 blocks of 9.8 s fit 120 s
    assert n_long + 1 <= bmax, "limits.json: the total must be reachable within the block limit"
    longest = [_block(duration_s=dmax) for _ in range(n_long)]
    rest = total - n_long * hi
    c.add("V3", f"{n_long} x {dmax} s", _spec(longest))
    c.add("V3", f"{n_long + 1} x {dmax} s", _spec([*longest, _block(duration_s=dmax)]), ("/blocks", "total_too_long"))
    if lo <= rest < hi:
        c.add("V3", f"exactly {limits.total_motion_s.max} s", _spec([*longest, _block(duration_s=rest / per)]))
        over = _spec([*longest, _block(duration_s=(rest + 1) / per)])
        c.add("V3", f"{limits.total_motion_s.max} s plus one step", over, ("/blocks", "total_too_long"))
    too_many_long = [_block(duration_s=dmax) for _ in range(bmax + 1)]
    c.add(
        "V3",
        f"{bmax + 1} x {dmax} s: only too_many_blocks, the total is not summed",
        _spec(too_many_long),
        ("/blocks", "too_many_blocks"),
    )
    bad = [*longest, _block(duration_s=(hi + 1) / per)]
    c.add(
        "V3",
        "the total is not summed when a duration is invalid",
        _spec(bad),
        (f"/blocks/{n_long}/duration_s", "duration_out_of_range"),
    )
    two = [_block(), _block()]
    c.add("V3", "two blocks, no mode", _spec(two, []), ("/modes", SV))
    c.add("V3", "two blocks, two modes", _spec(two, ["AMD", "AMD"]), ("/modes", SV))
    c.add("V3", "one block, one mode", _spec([_block()], ["AMD"]), ("/modes", SV))
    c.add("V3", f"{bmax} blocks, {bmax} modes", _spec(many, ["J"] * bmax), ("/modes", SV))


def _durations(c: _Cases, limits: Limits) -> None:
    at = "/blocks/0/duration_s"
    rule = limits.duration_s
    per = limits.steps_per_second
    lo, hi = round(rule.min * per), round(rule.max * per)
    inside = rule.step_tolerance * rule.step / 2  # half the tolerance, in seconds
    outside = rule.step_tolerance * rule.step * 10

    def case(name: str, d: Any, code: str | None = None) -> None:
        c.add("V4", name, _spec([_block(duration_s=d)]), *([(at, code)] if code else []))

    for steps in (lo, lo + 1, hi - 1, hi):
        case(f"{steps / per}", steps / per)
    case("an integer", int(lo / per) if (lo / per).is_integer() else lo / per)
    case("within the tolerance above the minimum", lo / per + inside)
    case("within the tolerance below a step", (lo + 3) / per - inside)
    for name, d in (
        (f"{(lo - 1) / per}", (lo - 1) / per),
        (f"{(hi + 1) / per}", (hi + 1) / per),
        (f"{(2 * hi + 1) / (2 * per)}", (2 * hi + 1) / (2 * per)),
        ("negative minimum", -lo / per),
        ("zero", 0),
        ("1e308", 1e308),
        ("-1e308", -1e308),
        ("the range is not widened by the tolerance: above the maximum", hi / per + inside),
        ("the range is not widened by the tolerance: below the minimum", lo / per - inside),
    ):
        case(name, d, "duration_out_of_range")
    for name, d in (
        (f"{(2 * lo + 1) / (2 * per)}", (2 * lo + 1) / (2 * per)),
        (f"{(2 * lo + 3) / (2 * per)}", (2 * lo + 3) / (2 * per)),
        (f"{(2 * hi - 1) / (2 * per)}", (2 * hi - 1) / (2 * per)),
        ("a hundredth off a step", (lo + 2) / per + rule.step / 20),
        ("just past the tolerance", lo / per + outside),
    ):
        case(name, d, "duration_off_step")
    wrong_types: tuple[tuple[str, Any], ...] = (
        ('"2.0"', f"{lo / per}"),
        ("true", True),
        ("null", None),
        ("an array", [lo / per]),
        ("{}", {}),
    )
    for name, wrong in wrong_types:
        case(name, wrong, SV)


def _seeds_and_modes(c: _Cases, limits: Limits) -> None:
    at = "/blocks/0/seed"
    top = limits.seed.max
    low = limits.seed.min

    def case(name: str, seed: Any, code: str | None = None) -> None:
        c.add("V5", name, _spec([_block(seed=seed)]), *([(at, code)] if code else []))

    for name, seed in (
        ("minimum", low),
        ("maximum", top),
        ("1.0 counts as 1", 1.0),
        ("maximum as a float", float(top)),
    ):
        case(f"seed {name}", seed)
    for name, seed in (
        ("minimum - 1", low - 1),
        ("maximum + 1", top + 1),
        ("-1.0", -1.0),
        ("maximum + 1 as a float", float(top + 1)),
        ("1e300", 1e300),
    ):
        case(f"seed {name}", seed, "seed_out_of_range")
    for name, seed in (("1.5", 1.5), ("0.5", 0.5), ("maximum - 0.5", top - 0.5)):
        case(f"seed {name} is not an integer", seed, SV)

    seams = len(limits.modes)
    blocks = [_block() for _ in range(seams + 1)]
    c.add("V5", "every mode", _spec(blocks, list(limits.modes)))
    first = limits.modes[0]
    for name, mode in (
        ("lower case", first.lower()),
        ("unknown letter", "X"),
        ("empty", ""),
        ("trailing space", first + " "),
        ("leading space", " " + first),
        ("mixed case", first[0] + first[1:].lower() if len(first) > 1 else first.lower()),
    ):
        modes = [first] * seams
        modes[1] = mode
        if mode != first:
            c.add("V5", f"mode {name}", _spec(blocks, modes), ("/modes/1", "unknown_mode"))
    for name, wrong in (("a number", 7), ("null", None), ("an array", [first])):
        typed: list[Any] = [first] * seams
        typed[0] = wrong
        c.add("V5", f"mode {name}", _spec(blocks, typed), ("/modes/0", SV))
    two = [first] * seams
    two[0], two[-1] = "x", "y"
    c.add(
        "V5",
        "two unknown modes",
        _spec(blocks, two),
        ("/modes/0", "unknown_mode"),
        (f"/modes/{seams - 1}", "unknown_mode"),
    )


def _music(c: _Cases, limits: Limits) -> None:
    """M1: the optional `music` member (amd.core.music rule 2): each rule kept at its boundary and broken once."""
    rule = limits.music
    q, t_lo, t_hi = rule.onset_levels, rule.time_s.min, rule.time_s.max
    bpm_lo, bpm_hi = rule.tempo_bpm.min, rule.tempo_bpm.max
    inv = "invalid_music"

    def music(**over: Any) -> dict:
        doc: dict[str, Any] = {
            "title": "click 96.wav",
            "tempo_bpm": 96.0,
            "beats": [0.1, 0.6, 1.1, 1.6, 2.1, 2.6, 3.1, 3.6],
            "downbeats": [0.1, 2.1],
            "onset": [0, q, 3, 0, 1, q // 2, 0, 0],
        }
        doc.update(over)
        return {k: v for k, v in doc.items() if v is not None}

    def case(name: str, m: Any, *errors: tuple[str, str]) -> None:
        c.add("M1", name, {**_spec(), "music": m}, *errors)

    case("a track", music())
    case("no title", music(title=None))
    case("empty lists (a track without beats)", music(beats=[], downbeats=[], onset=[]))
    case("tempo at the minimum", music(tempo_bpm=bpm_lo))
    case("tempo at the maximum, an integer", music(tempo_bpm=int(bpm_hi)))
    case("times at both ends of the range", music(beats=[t_lo, t_hi], downbeats=[t_lo]))
    case("equal neighbours are ascending", music(beats=[0.5, 0.5, 1.0]))
    many = [t_lo + (t_hi - t_lo) * k / rule.max_beats for k in range(rule.max_beats)]
    case(f"{rule.max_beats} beats", music(beats=many))
    downs = [t_lo + (t_hi - t_lo) * k / rule.max_downbeats for k in range(rule.max_downbeats)]
    case(f"{rule.max_downbeats} downbeats", music(downbeats=downs))
    case(f"{rule.onset_max_frames} onset frames at 0 and {q}", music(onset=[0, q] * (rule.onset_max_frames // 2)))
    case("onset 1.0 counts as the integer 1", music(onset=[1.0, 0]))
    n = rule.title_max_code_points
    case(f"title of {n} emoji", music(title=EMOJI * n))
    case("empty title", music(title=""))
    for name, doc in (("an array", []), ("a string", "track"), ("null", None), ("a number", 96), ("true", True)):
        case(f"music is {name}", doc, ("/music", SV))
    for member in ("tempo_bpm", "beats", "downbeats", "onset"):
        m = music()
        del m[member]
        case(f"music without {member}", m, (f"/music/{member}", SV))
    case("unknown member in music, reported at music", {**music(), "bars": []}, ("/music", SV))
    case("a missing and an unknown member", {**music(onset=None), "x": 1}, ("/music/onset", SV), ("/music", SV))
    for name, title in (("a number", 7), ("null", None), ("an array", ["a"])):
        m = music()
        m["title"] = title
        case(f"title is {name}", m, ("/music/title", SV))
    case(f"title of {n + 1} code points", music(title="a" * (n + 1)), ("/music/title", inv))
    case("title with a line feed", music(title="a\nb.wav"), ("/music/title", inv))
    case("title with a lone surrogate", music(title="a\ud800.wav"), ("/music/title", inv))
    wrong_tempos: tuple[tuple[str, Any], ...] = (('"96"', "96"), ("true", True), ("an array", [96]))
    for name, tempo in wrong_tempos:
        case(f"tempo {name}", music(tempo_bpm=tempo), ("/music/tempo_bpm", SV))
    m = music()
    m["tempo_bpm"] = None
    case("tempo null", m, ("/music/tempo_bpm", SV))
    bad_tempos: tuple[tuple[str, Any], ...] = (
        ("just below the minimum", math.nextafter(bpm_lo, -math.inf)),
        ("just above the maximum", math.nextafter(bpm_hi, math.inf)),
        ("zero", 0),
        ("negative", -bpm_lo),
        ("1e308", 1e308),
    )
    for name, tempo in bad_tempos:
        case(f"tempo {name}", music(tempo_bpm=tempo), ("/music/tempo_bpm", inv))
    for key in ("beats", "downbeats"):
        at = f"/music/{key}"
        case(f"{key} is an object", music(**{key: {}}), (at, SV))
        case(f"{key} is a number", music(**{key: 1.5}), (at, SV))
        case(f"{key}: a string item", music(**{key: [0.5, "1.0"]}), (f"{at}/1", SV))
        case(f"{key}: a bool item", music(**{key: [True]}), (f"{at}/0", SV))
        case(f"{key}: just below the start", music(**{key: [math.nextafter(t_lo, -math.inf)]}), (f"{at}/0", inv))
        case(f"{key}: just past the end", music(**{key: [1.0, math.nextafter(t_hi, math.inf)]}), (f"{at}/1", inv))
        case(f"{key}: descending", music(**{key: [0.5, 1.0, 0.9, 2.0]}), (f"{at}/2", inv))
        case(f"{key}: only the first bad item is reported", music(**{key: [2.0, 1.0, -1.0, "x"]}), (f"{at}/1", inv))
    over = rule.max_beats + 1
    case(f"{over} beats: refused at the list, items not examined", music(beats=[-1.0] * over), ("/music/beats", inv))
    over_d = rule.max_downbeats + 1
    case(f"{over_d} downbeats", music(downbeats=[t_lo] * over_d), ("/music/downbeats", inv))
    at = "/music/onset"
    case("onset is a string", music(onset="0,1"), (at, SV))
    case(f"{rule.onset_max_frames + 1} onset frames", music(onset=[0] * (rule.onset_max_frames + 1)), (at, inv))
    case("onset 1.5", music(onset=[0, 1.5]), (f"{at}/1", SV))
    case("onset true", music(onset=[True]), (f"{at}/0", SV))
    case("onset null", music(onset=[0, 0, None]), (f"{at}/2", SV))
    case("onset -1", music(onset=[0, -1]), (f"{at}/1", inv))
    case(f"onset {q + 1}", music(onset=[q + 1]), (f"{at}/0", inv))
    case("onset: only the first bad frame is reported", music(onset=[0, q + 1, -1]), (f"{at}/1", inv))
    case(
        "every music error is collected",
        music(title=1, tempo_bpm=0, beats=[2.0, 1.0], downbeats="x", onset=[-1]),
        ("/music/title", SV),
        ("/music/tempo_bpm", inv),
        ("/music/beats/1", inv),
        ("/music/downbeats", SV),
        ("/music/onset/0", inv),
    )
    c.add(
        "M1",
        "a block error and a music error",
        {**_spec([_block(seed=-1)]), "music": music(tempo_bpm=1e308)},
        ("/blocks/0/seed", "seed_out_of_range"),
        ("/music/tempo_bpm", inv),
    )


def _motion_text(limits: Limits, first: str = "0") -> str:
    joint = "[0,0,0]"
    head = "[" + ",".join([f"[{first},0,0]"] + [joint] * (limits.motion.joints - 1)) + "]"
    rest = "[" + ",".join([joint] * limits.motion.joints) + "]"
    return f'{{"fps": {limits.motion.fps}, "joints": [{head},{rest}]}}'


def _clip_text(limits: Limits, duration: str = "", seed: str = "", first: str = "0") -> str:
    duration = duration or json.dumps(DURATION_S)
    seed = seed or json.dumps(SEED)
    block = f'{{"prompt": {json.dumps(PROMPT)}, "duration_s": {duration}, "seed": {seed}}}'
    spec = f'{{"version": 1, "model": {json.dumps(MODEL)}, "blocks": [{block}], "modes": []}}'
    return f'{{"spec": {spec}, "motion": {_motion_text(limits, first)}}}'


def _bodies(limits: Limits) -> list[dict]:
    out: list[dict] = []
    depth = limits.json_max_depth

    def body(name: str, text: str | bytes, status: int, code: str = "", *errors: tuple[str, str]) -> None:
        case: dict[str, Any] = {"id": "V1", "name": name}
        if isinstance(text, bytes):
            case["body_hex"] = text.hex()
        else:
            case["body"] = text
        case["status"] = status
        if code:
            case["code"] = code
        if errors:
            case["errors"] = [{"pointer": p, "code": c} for p, c in errors]
        out.append(case)

    valid = _clip_text(limits)
    body("a valid clip", valid, 201)
    body("7e0 is the integer seed 7", _clip_text(limits, seed="7e0"), 201)
    body("-0 is the seed 0", _clip_text(limits, seed="-0"), 201)
    body("NaN as a duration", _clip_text(limits, duration="NaN"), 400, "invalid_json")
    body("Infinity in the motion", _clip_text(limits, first="Infinity"), 400, "invalid_json")
    body("-Infinity in the motion", _clip_text(limits, first="-Infinity"), 400, "invalid_json")
    body("1e400 as a seed", _clip_text(limits, seed="1e400"), 422, "validation_failed", ("/spec/blocks/0/seed", SV))
    body(
        "-1e400 as a duration",
        _clip_text(limits, duration="-1e400"),
        422,
        "validation_failed",
        ("/spec/blocks/0/duration_s", "duration_out_of_range"),
    )
    body(
        "1e400 in the motion",
        _clip_text(limits, first="1e400"),
        422,
        "validation_failed",
        ("/motion/joints/0/0/0", "invalid_motion"),
    )
    body("a 5000-digit integer", _clip_text(limits, seed="9" * 5000), 400, "invalid_json")
    body("10 000-deep nesting", "[" * 10_000 + "]" * 10_000, 400, "invalid_json")
    body(f"nesting {depth + 1} deep", "[" * (depth + 1) + "]" * (depth + 1), 400, "invalid_json")
    body(f"nesting {depth} deep", "[" * depth + "]" * depth, 422, "validation_failed", ("", SV))
    deep = valid[:-1] + ', "x": ' + "[" * depth + "]" * depth + "}"
    body(f"nesting {depth + 1} deep inside a clip", deep, 400, "invalid_json")
    brackets = valid[:-1] + ', "x": "' + "[" * (depth + 1) + '"}'
    body("brackets inside a string do not nest", brackets, 422, "validation_failed", ("", SV))
    body("duplicate member at the root", valid[:-1] + ', "spec": {}}', 400, "invalid_json")
    body("duplicate member in a block", valid.replace('"seed": 7', '"seed": 7, "seed": 8'), 400, "invalid_json")
    for name, text in (
        ("empty body", ""),
        ("whitespace only", "  \n"),
        ("truncated", valid[: len(valid) // 2]),
        ("trailing garbage", valid + "x"),
        ("two documents", valid + " " + valid),
        ("single quotes", "{'spec': 1}"),
        ("a comment", "/* clip */" + valid),
        ("a trailing comma", valid[:-1] + ",}"),
        ("a raw tab inside a string", valid.replace("walks", "walks\t")),
        ("a raw NUL inside a string", valid.replace("walks", "walks\x00")),
    ):
        body(name, text, 400, "invalid_json")
    body("a UTF-8 byte order mark", b"\xef\xbb\xbf" + valid.encode(), 400, "invalid_json")
    body("UTF-16", valid.encode("utf-16-le"), 400, "invalid_json")
    body(
        "a byte that is never UTF-8",
        valid.replace("walks", "walks\udcff").encode("utf-8", "surrogateescape"),
        400,
        "invalid_json",
    )
    body(
        "a surrogate encoded in UTF-8 (CESU)",
        valid.replace("walks", "walks\ud800").encode("utf-8", "surrogatepass"),
        400,
        "invalid_json",
    )
    body(
        "an overlong encoding of /",
        valid.replace("walks", "walks\udcc0\udcaf").encode("utf-8", "surrogateescape"),
        400,
        "invalid_json",
    )
    body("a JSON string", '"clip"', 422, "validation_failed", ("", SV))
    return out


def _ids(limits: Limits) -> list[dict]:
    rule = limits.clip_id
    n = rule.length
    alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_"
    valid = [(alphabet * 2)[i : i + n - 1] + last for i, last in zip((0, 17, 40, 63), rule.last_chars, strict=False)]
    valid.append("A" * n)
    cases = [{"id": "V5", "name": f"well formed: {v}", "clip_id": v, "valid": True} for v in valid]
    good = valid[0]
    bad_last = sorted(set(alphabet) - set(rule.last_chars))[:4]
    invalid = [
        (f"{n - 1} characters", good[:-2] + good[-1]),
        (f"{n + 1} characters", good[:-1] + "A" + good[-1]),
        ("empty", ""),
        ("a +", "+" + good[1:]),
        ("a /", good[:5] + "/" + good[6:]),
        ("= padding", good + "=="),
        ("a .", "." + good[1:]),
        ("a space", " " + good[1:]),
        ("a non-ASCII letter", "\u00e9" + good[1:]),
        ("a NUL", "\x00" + good[1:]),
        ("a trailing line feed", good + "\n"),
        ("a line feed inside", good[:5] + "\n" + good[6:]),
        *((f"last character {ch}", good[:-1] + ch) for ch in bad_last),
    ]
    cases += [{"id": "V5", "name": name, "clip_id": v, "valid": False} for name, v in invalid]
    return cases


def spec_vectors_doc(limits: Limits) -> dict:
    spec_cases = _Cases()
    _structure(spec_cases)
    _prompts(spec_cases, limits)
    _blocks(spec_cases, limits)
    _durations(spec_cases, limits)
    _seeds_and_modes(spec_cases, limits)
    _music(spec_cases, limits)
    return {
        "contract": "backend/amd_server/spec.py",
        "limits": "limits.json",
        "spec_cases": spec_cases.items,
        "body_cases": _bodies(limits),
        "id_cases": _ids(limits),
    }


def spec_vectors_text(limits_path: Path | None = None) -> str:
    """The vector file's text: one case per line, ASCII only (lone surrogates as escapes), stable bytes."""
    doc = spec_vectors_doc(load_limits(limits_path or REPO_ROOT / "limits.json"))
    lines = ["{"]
    keys = list(doc)
    for i, key in enumerate(keys):
        value = doc[key]
        comma = "," if i < len(keys) - 1 else ""
        if isinstance(value, list):
            rows = ",\n".join("  " + json.dumps(item, ensure_ascii=True) for item in value)
            lines.append(f"{json.dumps(key)}: [\n{rows}\n]{comma}")
        else:
            lines.append(f"{json.dumps(key)}: {json.dumps(value, ensure_ascii=True)}{comma}")
    lines.append("}")
    return "\n".join(lines) + "\n"
