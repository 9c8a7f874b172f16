"""The music condition of a timeline spec: the spec's optional `music` member, its checks, its conversion from
the backend's analysis, and the per-pass slices of its beat signal (ported to web/src/core/music.ts).

THE CONTRACT (the lead's decision for issue 7; every number is limits.json "music", read here, never written)

1. Shape. A spec may carry one optional member "music" (a spec without it is exactly the earlier spec):
       {"title": str (optional), "tempo_bpm": number, "beats": [number], "downbeats": [number], "onset": [int]}
   title: the uploaded file's name, at most title_max_code_points code points, no Cc and no lone surrogate.
   tempo_bpm in [tempo_bpm.min, tempo_bpm.max]. beats and downbeats: seconds from the clip's start, each in
   [time_s.min, time_s.max], ascending (each >= the one before), at most max_beats / max_downbeats values.
   onset: the accent, one integer per frame at onset_fps from t = 0, each in 0..Q (Q = onset_levels), at most
   onset_max_frames values.
2. Checks (`music_violations`, the spec validator's music part: backend/amd_server/spec.py and
   web/src/core/validator.ts call it or its port). Pointers are relative to the spec ("/music/..."). A value
   of the wrong JSON type is "schema_violation" (a number is not a bool; an onset value must be an integer,
   1.0 counts as one); a value of the right type that breaks a rule is "invalid_music". Missing members are
   reported at their own pointer, unknown ones at "/music". A list longer than its limit is reported at the
   list and its items are not examined; otherwise only the first bad item of each list is reported (its
   pointer names it), as the motion of a clip is checked. Order: members, title, tempo_bpm, beats,
   downbeats, onset.
3. Conversion (`spec_music_from_analysis`) of POST /api/music/analyze's answer {"tempo_bpm": number | null,
   "beats_s": [..], "downbeats_s": [..], "onset": {"fps", "values": [..]}}: onset fps must be onset_fps;
   times rounded to 10^-time_decimals s as floor(t * 10^d + 0.5) / 10^d, then kept when inside time_s,
   sorted, cut to the first max_beats (max_downbeats); onset cut to the first onset_max_frames values, then
   onset_q = floor(Q * max(v, 0) / top + 0.5) with top = the largest value (all 0 when top <= 0 or any value
   is not finite). floor(x + 0.5), not Python's round, so that JavaScript's port rounds alike. tempo: the
   caller's `tempo_bpm` if given (the studio's tempo field for a track without a beat), else the analysis's;
   none, or one outside tempo_bpm, is a MusicError "no_tempo" / "tempo_out_of_range" that says what to do. The
   title, when given, loses its control characters and lone surrogates and is cut to its limit.
4. Signal (`music_signal`): amd.core.beats.music_beat_signal(beats, onset / Q, n_frames = len(onset),
   downbeats). No music: None (the slot stays silent).
5. Slices (`music_window`): a denoiser pass covering clip frames [s, s + L) gets channels[s + k] and
   mask[s + k] for k = 0..L-1; frames at or past len(onset) (or with no music at all) get zeros and mask 0.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .beats import N_CHANNELS, BeatSignal, music_beat_signal
from .skeleton import FPS

LIMITS_PATH = Path(__file__).resolve().parents[3] / "limits.json"
MUSIC_MEMBERS = ("tempo_bpm", "beats", "downbeats", "onset")
OPTIONAL_MEMBERS = ("title",)
SV = "schema_violation"
INVALID = "invalid_music"
_CONTROL_OR_SURROGATE = re.compile("[\u0000-\u001f\u007f-\u009f\ud800-\udfff]")


class MusicError(ValueError):
    """An analysis that cannot become a spec's music; `code` is stable, the message says what to do."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


@lru_cache(maxsize=4)
def _read_limits(path: str) -> dict:
    return dict(json.loads(Path(path).read_text())["music"])


def music_limits(path: Path | str = LIMITS_PATH) -> dict:
    """limits.json's "music" section."""
    return _read_limits(str(path))


def _is_number(v: object) -> bool:
    return type(v) is int or type(v) is float


def _is_integer(v: object) -> bool:
    return type(v) is int or (type(v) is float and v.is_integer())


# ----------------------------------------------------------------------------- checks (rule 2)


def _times(v: object, at: str, most: int, rules: Mapping[str, Any], out: list[tuple[str, str]]) -> None:
    if type(v) is not list:
        out.append((at, SV))
        return
    if len(v) > most:
        out.append((at, INVALID))
        return
    lo, hi = rules["time_s"]["min"], rules["time_s"]["max"]
    for k, x in enumerate(v):
        if not _is_number(x):
            out.append((f"{at}/{k}", SV))
            return
        if not lo <= x <= hi or (k > 0 and x < v[k - 1]):  # also refuses NaN and inf
            out.append((f"{at}/{k}", INVALID))
            return


def music_violations(music: object, rules: Mapping[str, Any], at: str = "/music") -> list[tuple[str, str]]:
    """Every (pointer, code) of rule 2 that `music` (parsed JSON) breaks; empty when it is valid."""
    out: list[tuple[str, str]] = []
    if type(music) is not dict:
        return [(at, SV)]
    for name in MUSIC_MEMBERS:
        if name not in music:
            out.append((f"{at}/{name}", SV))
    if any(key not in MUSIC_MEMBERS and key not in OPTIONAL_MEMBERS for key in music):
        out.append((at, SV))
    if "title" in music:
        title = music["title"]
        if type(title) is not str:
            out.append((f"{at}/title", SV))
        elif _CONTROL_OR_SURROGATE.search(title) or len(title) > rules["title_max_code_points"]:
            out.append((f"{at}/title", INVALID))
    if "tempo_bpm" in music:
        tempo = music["tempo_bpm"]
        if not _is_number(tempo):
            out.append((f"{at}/tempo_bpm", SV))
        elif not rules["tempo_bpm"]["min"] <= tempo <= rules["tempo_bpm"]["max"]:
            out.append((f"{at}/tempo_bpm", INVALID))
    if "beats" in music:
        _times(music["beats"], f"{at}/beats", rules["max_beats"], rules, out)
    if "downbeats" in music:
        _times(music["downbeats"], f"{at}/downbeats", rules["max_downbeats"], rules, out)
    if "onset" in music:
        onset = music["onset"]
        if type(onset) is not list:
            out.append((f"{at}/onset", SV))
        elif len(onset) > rules["onset_max_frames"]:
            out.append((f"{at}/onset", INVALID))
        else:
            for k, x in enumerate(onset):
                if not _is_integer(x):
                    out.append((f"{at}/onset/{k}", SV))
                    break
                if not 0 <= x <= rules["onset_levels"]:
                    out.append((f"{at}/onset/{k}", INVALID))
                    break
    return out


# ----------------------------------------------------------------------------- conversion (rule 3)


def _round_time(t: float, scale: float) -> float:
    return math.floor(t * scale + 0.5) / scale


def _analysis_times(v: object, name: str, most: int, rules: Mapping[str, Any]) -> list[float]:
    if type(v) is not list or not all(_is_number(x) and math.isfinite(x) for x in v):
        raise MusicError("invalid_analysis", f"the analysis's {name} must be a list of finite seconds")
    scale = 10 ** rules["time_decimals"]
    lo, hi = rules["time_s"]["min"], rules["time_s"]["max"]
    kept = [r for r in (_round_time(float(x), scale) for x in v) if lo <= r <= hi]
    return sorted(kept)[:most]


def quantise_onset(values: list[float], levels: int) -> list[int]:
    """Rule 3's onset: floor(Q max(v, 0) / top + 0.5), all 0 when top <= 0 or a value is not finite."""
    finite = all(math.isfinite(v) for v in values)
    top = max(values) if values else 0.0
    if not finite or top <= 0:
        return [0] * len(values)
    return [math.floor(levels * max(v, 0.0) / top + 0.5) for v in values]


def clean_title(title: str, rules: Mapping[str, Any]) -> str:
    """A file name as a spec title: control characters and lone surrogates dropped, cut to the limit."""
    return _CONTROL_OR_SURROGATE.sub("", title)[: rules["title_max_code_points"]]


def spec_music_from_analysis(
    analysis: Mapping[str, Any],
    rules: Mapping[str, Any] | None = None,
    *,
    title: str | None = None,
    tempo_bpm: float | None = None,
) -> dict:
    """Rule 3: the spec's `music` from POST /api/music/analyze's JSON; MusicError when it cannot be one."""
    rules = music_limits() if rules is None else rules
    if not isinstance(analysis, Mapping):
        raise MusicError("invalid_analysis", "the analysis must be the JSON object /api/music/analyze returns")
    onset = analysis.get("onset")
    if not isinstance(onset, Mapping) or not isinstance(onset.get("values"), list):
        raise MusicError("invalid_analysis", 'the analysis has no "onset": {"fps", "values"}')
    if onset.get("fps") != rules["onset_fps"]:
        raise MusicError("invalid_analysis", f"the onset must be sampled at {rules['onset_fps']} fps")
    values = onset["values"][: rules["onset_max_frames"]]
    if not all(_is_number(v) for v in values):
        raise MusicError("invalid_analysis", "the onset values must be numbers")
    tempo = analysis.get("tempo_bpm") if tempo_bpm is None else tempo_bpm
    lo, hi = rules["tempo_bpm"]["min"], rules["tempo_bpm"]["max"]
    if tempo is None:
        raise MusicError("no_tempo", "no beat was found in the track: give its tempo in beats per minute")
    if not _is_number(tempo) or not lo <= tempo <= hi:
        raise MusicError("tempo_out_of_range", f"the tempo must be {lo:g}-{hi:g} beats per minute")
    music: dict[str, Any] = {}
    if title is not None:
        music["title"] = clean_title(title, rules)
    music["tempo_bpm"] = tempo
    music["beats"] = _analysis_times(analysis.get("beats_s"), "beats_s", rules["max_beats"], rules)
    music["downbeats"] = _analysis_times(analysis.get("downbeats_s"), "downbeats_s", rules["max_downbeats"], rules)
    music["onset"] = quantise_onset([float(v) for v in values], rules["onset_levels"])
    return music


# ----------------------------------------------------------------------------- signal and slices (rules 4, 5)


def music_signal(music: Mapping[str, Any] | None, rules: Mapping[str, Any] | None = None) -> BeatSignal | None:
    """Rule 4: the beat signal of a (valid) spec music over its onset frames; None without music."""
    if music is None:
        return None
    levels = (music_limits() if rules is None else rules)["onset_levels"]
    onset = np.asarray(music["onset"], dtype=np.float64) / levels
    return music_beat_signal(music["beats"], onset, len(onset), music["downbeats"])


def music_window(signal: BeatSignal | None, start: int, frames: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rule 5: (channels (frames, 4), mask (frames,)) of the pass over clip frames [start, start + frames)."""
    channels, mask = np.zeros((frames, N_CHANNELS)), np.zeros(frames)
    if signal is not None:
        a, b = max(start, 0), min(start + frames, len(signal.mask))
        if b > a:
            channels[a - start : b - start] = signal.channels[a:b]
            mask[a - start : b - start] = signal.mask[a:b]
    return channels, mask


def same_signal(a: BeatSignal | None, b: BeatSignal | None) -> bool:
    """Whether two timelines feed the slot alike (partial regeneration reuses raw segments only then)."""
    if a is None or b is None:
        return a is b
    return bool(np.array_equal(a.channels, b.channels) and np.array_equal(a.mask, b.mask))


# ----------------------------------------------------------------------------- vectors for the port

VECTORS_DECIMALS = 10  # testdata/music.json rounding of the signal; far below its tolerance
VECTORS_TOLERANCE = 1e-8  # as testdata/beats.json: libm's sin, cos and exp may differ in the last bit


def analysis_of_track(track: Any, duration_s: float | None = None) -> dict:
    """A synthetic amd.core.beats.Track as POST /api/music/analyze answers it (times and onset rounded to 1e-6)."""
    n = len(track.onset_strength)
    return {
        "duration_s": round(n / FPS if duration_s is None else duration_s, 6),
        "tempo_bpm": round(float(track.tempo), 6),
        "beats_s": [round(float(t), 6) for t in track.beat_times],
        "downbeats_s": [round(float(t), 6) for t in track.downbeats],
        "onset": {"fps": FPS, "values": [round(float(v), 6) for v in track.onset_strength]},
    }


def _conversion_cases(rules: Mapping[str, Any]) -> list[dict]:
    from .beats import click_track, real_style_track

    fps, most = rules["onset_fps"], rules["onset_max_frames"]
    t_hi = rules["time_s"]["max"]
    cases: list[tuple[str, dict, dict]] = [
        ("click 120 BPM, 6 s", analysis_of_track(click_track(120.0, 6 * fps, first_beat_s=0.25)), {}),
        (
            f"real-style 100 BPM, {most // fps + 5} s: times past {t_hi:g} s and onset past {most} frames cut",
            analysis_of_track(real_style_track(100.0, most + 5 * fps, seed=4)),
            {"title": "dance\ttrack \ud800.wav"},
        ),
        (
            f"real-style 174 BPM, {most // fps} s (the share link's measurement)",
            analysis_of_track(real_style_track(174.0, most, seed=5)),
            {"title": "a track of typical name length.mp3"},
        ),
        (
            "unsorted, negative, duplicate and half-millisecond times; negative and tiny onset values",
            {"tempo_bpm": 97.5, "beats_s": [1.0005, 0.2, -0.01, 0.2, 0.0004, 2.12345, 1.0015],
             "downbeats_s": [2.12345, 0.2], "onset": {"fps": fps, "values": [0.0, -0.5, 2.0, 1.0, 0.01, 0.005]}},
            {},
        ),
        (
            "silent track: no tempo, the user's tempo given",
            {"tempo_bpm": None, "beats_s": [], "downbeats_s": [], "onset": {"fps": fps, "values": [0.0] * 12}},
            {"tempo_bpm": 90},
        ),
        ("the user's tempo overrides the analysis's", {"tempo_bpm": 120.0, "beats_s": [0.5, 1.0], "downbeats_s": [0.5],
         "onset": {"fps": fps, "values": [0.2, 0.4]}}, {"tempo_bpm": 60.5, "title": "x" * 250}),
        ("silent track without a tempo", {"tempo_bpm": None, "beats_s": [], "downbeats_s": [],
         "onset": {"fps": fps, "values": [0.0] * 4}}, {}),
        ("tempo past the limit", {"tempo_bpm": rules["tempo_bpm"]["max"] + 1, "beats_s": [], "downbeats_s": [],
         "onset": {"fps": fps, "values": []}}, {}),
        ("onset at another frame rate", {"tempo_bpm": 120.0, "beats_s": [], "downbeats_s": [],
         "onset": {"fps": fps + 1, "values": []}}, {}),
    ]  # fmt: skip
    out = []
    for name, analysis, options in cases:
        case: dict[str, Any] = {"name": name, "analysis": analysis, "options": options}
        try:
            case["music"] = spec_music_from_analysis(
                analysis, rules, title=options.get("title"), tempo_bpm=options.get("tempo_bpm")
            )
        except MusicError as e:
            case["error"] = e.code
        out.append(case)
    return out


def _signal_cases(rules: Mapping[str, Any]) -> list[dict]:
    q = rules["onset_levels"]
    onset = [(7 * k) % (q + 1) if k % 5 else q for k in range(60)]
    musics = [
        ("beats and downbeats, onset of 60 frames", {"tempo_bpm": 100.0, "beats": [0.15, 0.75, 1.35, 1.95, 2.55],
         "downbeats": [0.15, 2.5], "onset": onset}),
        ("one beat: no tempo, mask 0", {"tempo_bpm": 120.0, "beats": [1.0], "downbeats": [], "onset": onset[:30]}),
        ("silent accent", {"tempo_bpm": 120.0, "beats": [0.2, 0.7, 1.2], "downbeats": [0.2], "onset": [0] * 25}),
    ]  # fmt: skip
    windows = [(0, 24), (40, 32), (-4, 8), (70, 8)]  # inside, across the end, before the start, past the end
    out = []
    for name, music in musics:
        s = music_signal(music, rules)
        assert s is not None
        ws = []
        for start, frames in windows:
            ch, mask = music_window(s, start, frames)
            ws.append({"start": start, "frames": frames, "music": _r(ch), "mask": _r(mask)})
        out.append({"name": name, "music": music, "channels": _r(s.channels), "mask": _r(s.mask), "windows": ws})
    return out


def _r(a: Any) -> list:
    return np.round(np.asarray(a, dtype=np.float64), VECTORS_DECIMALS).ravel().tolist()


def vectors_doc(rules: Mapping[str, Any] | None = None) -> dict:
    """testdata/music.json: conversion cases (analysis -> spec music or error code) and signal/slice cases."""
    rules = music_limits() if rules is None else rules
    return {
        "contract": "model_export/amd/core/music.py",
        "limits": "limits.json music",
        "tolerance": VECTORS_TOLERANCE,
        "conversion": _conversion_cases(rules),
        "signal": _signal_cases(rules),
    }


def write_music_vectors(out: Path) -> Path:
    """Write testdata/music.json (fixed constants and limits.json only, no corpus)."""
    path = out / "music.json"
    path.write_text(json.dumps(vectors_doc(), separators=(",", ":"), ensure_ascii=True) + "\n")
    return path
