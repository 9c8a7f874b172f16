"""The `dance` section of `amd evaluate` (issue 7 item 3): does the music slot make the dance follow the beat?

Every clip is a one-block timeline whose spec carries `music` exactly as the studio sends it (the analysis of a
track through amd.core.music.spec_music_from_analysis, then amd.core.beats.music_beat_signal per frame), so this
measures the path users take. Three conditions per item (amd.core.beats rule 7): "music" (the item's beats),
"masked" (no music field: the text-only model) and "random" (beats at the music's tempo with a random phase and
jitter, amd.core.beats.random_beat_frames, the same accent envelope). Every condition is scored against the
*music's* beats with Bailando's Beat Align Score (σ = 3 frames at 20 fps, amd.eval.metrics.beat_align_score).

Items:
- heldout: the test split's dance windows, each "music" = the window's own kinematic beats as a perfect beat
  tracker would report a track with those beats (onset strength = their click energy, as training builds the
  motion signal: amd.core.beats rule 5), prompt = one of the take's captions, length = the window's.
- click / real_style: synthetic analyses (amd.core.beats.click_track, real_style_track) at DANCE_TEMPOS, each
  with one prompt per dance style of the training split ("a person dances salsa", ...), SYNTH_FRAMES long.
Repeats draw their own seeds (and captions); BAS is pooled over the clips of every repeat: mean and 95 %
interval over clips (amd.eval.metrics.mean_ci95). FID and diversity under the frozen evaluator: the held-out
items' generated clips (per condition) and the real test windows (GT) against the real dance windows of the
training split (the test split has too few dance windows to be its own reference), one figure per repeat with
the same number of rows in every row, mean and 95 % interval over repeats.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.beats import click_energy, click_track, random_beat_frames, real_style_track
from ..core.music import analysis_of_track, music_limits, spec_music_from_analysis
from ..core.skeleton import FPS
from . import metrics
from .generation import timeline_spec

DANCE = "dance"
DANCE_TEMPOS = (90.0, 120.0, 140.0)
SYNTH_FRAMES = 192  # 9.6 s: the longest one-block duration on the 0.2 s grid below the model's 9.8 s
CONDITIONS = ("music", "masked", "random")
RANDOM_SEED_OFFSET = 0xBEA7  # the random control's seed = the item's generation seed + this (a different track)


@dataclass
class DanceItem:
    kind: str  # heldout | click | real_style
    prompts: list[str]  # pool: one is drawn per repeat
    frames: int
    analysis: dict[str, Any]  # what POST /api/music/analyze returns (amd.core.music.analysis_of_track's layout)
    beats: np.ndarray  # the music's beats, frames (what every condition is scored against)
    window: int = -1  # the dance window (heldout items), for GT and FID


def analysis_of_motion(joints: np.ndarray) -> tuple[dict[str, Any], np.ndarray]:
    """A real dance window as if it were a track (the JSON /api/music/analyze returns): its kinematic beats, and
    their click energy as the onset strength (what training feeds, amd.core.beats.motion_beat_signal)."""
    beats = metrics.kinematic_beats(joints).astype(np.float64)
    tempo = 60.0 * FPS / float(np.median(np.diff(beats))) if len(beats) >= 2 else 0.0
    analysis = {
        "duration_s": len(joints) / FPS,
        "tempo_bpm": tempo,
        "beats_s": (beats / FPS).tolist(),
        "downbeats_s": [],
        "onset": {"fps": FPS, "values": click_energy(beats, len(joints)).tolist()},
    }
    return analysis, beats


def random_analysis(analysis: dict[str, Any], frames: int, seed: int) -> dict[str, Any]:
    """The random control: beats at the same tempo, random phase and jitter, the accent unchanged."""
    beats = random_beat_frames(float(analysis["tempo_bpm"]), frames, seed)
    beats = beats[(beats >= 0) & (beats < frames)]
    return analysis | {"beats_s": (beats / FPS).tolist(), "downbeats_s": []}


def dance_items(data: Any) -> list[DanceItem]:
    items: list[DanceItem] = []
    tempo = music_limits()["tempo_bpm"]
    for w in data.split_windows("test").tolist():
        ti = int(data.windows[w][0])
        take = data.takes[ti]
        if take["content"] != DANCE:
            continue
        analysis, beats = analysis_of_motion(data.window_joints(w))
        if not tempo["min"] <= analysis["tempo_bpm"] <= tempo["max"]:
            continue  # fewer than two beats, or a beat no spec can carry (limits.json music.tempo_bpm)
        items.append(DanceItem("heldout", list(take["captions"]), int(data.windows[w][2]), analysis, beats, w))
    styles = sorted({t["style"] for t in data.takes if t["split"] == "train" and t["content"] == DANCE})
    prompts = [dance_prompt(s) for s in styles]
    for bpm in DANCE_TEMPOS:
        for kind, track in (
            ("click", click_track(bpm, SYNTH_FRAMES, first_beat_s=0.25)),
            ("real_style", real_style_track(bpm, SYNTH_FRAMES, seed=int(bpm))),
        ):
            beats = np.asarray(track.beat_times) * FPS
            items.append(DanceItem(kind, prompts, SYNTH_FRAMES, analysis_of_track(track), beats))
    return items


def dance_prompt(style: str) -> str:
    """A training phrasing of the dance style (amd.data.labels.DANCE_STYLES) with a neutral subject."""
    from ..data.labels import DANCE_STYLES

    phrases = DANCE_STYLES.get(style)
    return f"a person {phrases.train[0]}" if phrases else "a person dances"


def dance_section(
    generate: Callable[[list[dict]], list[np.ndarray]],
    to_joints: Callable[[np.ndarray], np.ndarray],
    embed: Callable[[list[np.ndarray]], np.ndarray],
    data: Any,
    repeats: int,
    seed: int,
    say: Callable[[str], None],
) -> dict[str, Any]:
    """generate: specs -> raw features per spec; to_joints: raw features -> joints; embed: raw features ->
    evaluator embeddings. Returns the `dance` section."""
    items = dance_items(data)
    heldout = [it for it in items if it.kind == "heldout"]
    if not heldout:
        raise ValueError(f"{data.folder}: no test dance windows with two kinematic beats")
    train_dance = [
        w for w in data.split_windows("train").tolist() if data.takes[int(data.windows[w][0])]["content"] == DANCE
    ]
    reference = embed([data.window_features(w) for w in train_dance])
    gt_emb = embed([data.window_features(it.window) for it in heldout])
    n_div = min(metrics.DIVERSITY_PAIRS, len(heldout) - 1)
    kinds = ("heldout", "click", "real_style")
    scores: dict[str, dict[str, list[float]]] = {k: {c: [] for c in CONDITIONS} for k in kinds}
    fid: dict[str, list[float]] = {r: [] for r in ("GT", *CONDITIONS)}
    div: dict[str, list[float]] = {r: [] for r in ("GT", *CONDITIONS)}
    for r in range(repeats):
        t0 = time.perf_counter()
        rng = np.random.default_rng([seed, 7000 + r])
        specs, keys = [], []
        for i, it in enumerate(items):
            s = int(rng.integers(0, 2**31))
            prompt = it.prompts[int(rng.integers(len(it.prompts)))]
            conditions = {
                "music": it.analysis,
                "masked": None,
                "random": random_analysis(it.analysis, it.frames, s + RANDOM_SEED_OFFSET),
            }
            for c, analysis in conditions.items():
                music = None if analysis is None else spec_music_from_analysis(analysis)
                specs.append(timeline_spec([(prompt, it.frames, s)], music=music))
                keys.append((i, c))
        feats = generate(specs)
        per_cond: dict[str, list[np.ndarray]] = {c: [] for c in CONDITIONS}
        for (i, c), f in zip(keys, feats, strict=True):
            it = items[i]
            scores[it.kind][c].append(metrics.beat_align_score(it.beats, metrics.kinematic_beats(to_joints(f))))
            if it.kind == "heldout":
                per_cond[c].append(f)
        drng = np.random.default_rng([seed, 7000 + r, 1])
        for row, emb in [("GT", gt_emb)] + [(c, embed(per_cond[c])) for c in CONDITIONS]:
            fid[row].append(metrics.fid(reference, emb))
            div[row].append(metrics.diversity(emb, n_div, rng=drng))
        say(
            f"dance repeat {r + 1}/{repeats}: {time.perf_counter() - t0:.0f} s; heldout BAS music "
            f"{np.mean(scores['heldout']['music']):.3f} masked {np.mean(scores['heldout']['masked']):.3f} "
            f"random {np.mean(scores['heldout']['random']):.3f}"
        )

    def ci(values: list[float]) -> dict[str, float]:
        mean, half = metrics.mean_ci95(values)
        return {"mean": round(mean, 5), "ci95": round(half, 5), "n": len(values)}

    bas = {kind: {c: ci(v) for c, v in per.items()} for kind, per in scores.items()}
    pooled = {c: ci([x for per in scores.values() for x in per[c]]) for c in CONDITIONS}
    return {
        "bas": bas,
        "bas_all": pooled,
        "fid": {row: ci(v) for row, v in fid.items()},
        "diversity": {row: ci(v) for row, v in div.items()},
        "goal": {
            kind: {
                "music_above_masked": _apart(per["music"], per["masked"]),
                "music_above_random": _apart(per["music"], per["random"]),
            }
            for kind, per in bas.items()
        },
        "protocol": {
            "repeats": repeats,
            "seed": seed,
            "heldout_windows": len(heldout),
            "tempos": list(DANCE_TEMPOS),
            "synthetic_frames": SYNTH_FRAMES,
            "fid_reference": f"{len(train_dance)} real dance windows of the training split",
            "beat_align_sigma_frames": metrics.BEAT_ALIGN_SIGMA,
        },
    }


def _apart(a: dict[str, float], b: dict[str, float]) -> bool:
    """a's 95 % interval lies wholly above b's."""
    return a["mean"] - a["ci95"] > b["mean"] + b["ci95"]


def render(section: dict[str, Any]) -> str:
    lines = [
        "## Dance (music slot): Beat Align Score, mean ± 95% over clips",
        "",
        "| items | music | masked | random | music > masked | music > random |",
        "|---|---|---|---|---|---|",
    ]
    for kind, per in section["bas"].items():
        g = section["goal"][kind]
        cells = " | ".join(f"{per[c]['mean']:.3f} ± {per[c]['ci95']:.3f}" for c in CONDITIONS)
        goal = f"{g['music_above_masked']} | {g['music_above_random']}"
        lines.append(f"| {kind} (n {per['music']['n']}) | {cells} | {goal} |")
    lines += ["", "| held-out dance | FID | diversity |", "|---|---|---|"]
    for row in ("GT", *CONDITIONS):
        f, d = section["fid"][row], section["diversity"][row]
        lines.append(f"| {row} | {f['mean']:.3f} ± {f['ci95']:.3f} | {d['mean']:.3f} ± {d['ci95']:.3f} |")
    lines.append("")
    lines.append(f"FID reference: {section['protocol']['fid_reference']}.")
    return "\n".join(lines) + "\n"
