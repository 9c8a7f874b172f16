"""The timeline: a spec of prompt blocks and seam modes -> one continuous motion (ported to web/src/core/timeline.ts).

Pure numpy, given a denoiser callable and the text embeddings; the Python reference that `amd generate`, the
backend, the evaluator and the studio's browser generation all follow. Everything below is in the model's
*normalised* feature space (x = (features - mean) / std, stats.json) until `to_features`.

THE CONTRACT

Inputs. spec = {"blocks": [{"prompt", "duration_s", "seed"}], "modes": [one of "AMD", "J", "I", "F" per seam],
optionally "music"} (already validated against limits.json; `plan_units` re-checks what the algorithm relies on;
"music" is amd.core.music's rule 1, the track to dance to). The model shape:
P = prev_frames, max_frames, frames_per_token, D = n_features (263). Sampling: steps, eta, w, variant
(manifest.json "sampling"). texts: prompt string -> embedding (E floats, 384 for MiniLM), for every string of
`texts_needed(spec)`: the embedding the networks see, MiniLM's grounded in the caption bank where the manifest
has "grounding" (amd.vocabulary.ground; web/src/vocab/vocabulary.ts ground). Optionally the user's previous
motion for block 0 (normalised, (n, D), n >= 1).

1. Frames. Block i has frames_i = round(duration_s * FPS) (FPS = 20; the 0.2 s step makes it a multiple of 4,
   never a tie). Each must be a multiple of frames_per_token and >= MIN_BLOCK_FRAMES, else "invalid_spec".
2. Units (`plan_units`). A J seam joins its two blocks into one generation: a unit is a maximal run of blocks
   joined by J seams, blocks first..last. frames = the sum of its blocks' frames; if it exceeds max_frames the
   timeline is refused with code "j_too_long" naming the blocks (1-based in the message). text = the prompt
   for a single block, else the prompts joined by JOIN_TEXT (", then "). Noise key: seed = blocks[first].seed,
   segment = first (the block index). mode = the mode of the seam before the unit (None for unit 0).
3. Conditioning of unit u (`conditioning`). prev_motion is (P, D), prev_mask (P,), both right-aligned: the last
   row is the frame just before the unit; with m < P frames available rows P-m..P-1 hold them, the rest are
   zeros with mask 0.
   - u = 0 without previous motion, or mode "I" / "F": prev_motion zeros, prev_mask zeros, text_prev zeros.
   - u = 0 with the user's previous motion: its last min(n, P) frames, mask 1; text_prev = the embedding of
     block 0's prompt (the model never saw previous motion without previous text; its nearest training case
     is a take split in two, both halves captioned alike).
   - mode "AMD": the last min(frames, P) frames of unit u-1's RAW segment (step 4), mask 1; text_prev = the
     embedding of the prompt of block first-1 (the last block of unit u-1).
   text_cur = the embedding of the unit's text; length = the frames the pass samples (step 4).
   Music (every pass, also F's in step 5): signal = amd.core.music.music_signal(spec["music"]) (the beat signal
   of the whole track, amd.core.beats.music_beat_signal(beats, onset / Q, len(onset), downbeats)); a pass over
   clip frames [a, a + L) gets music = its channels on those frames (L, 4) and music_mask = its mask there (L,)
   (`music_window`): frames at or past len(onset) get zeros and mask 0, and without "music" (or with fewer than
   2 beats) every pass gets zeros and mask 0, exactly what the model saw before music existed. Unit u's pass
   covers [start_u, start_u + n) (steps 4, 5); the previous-motion frames carry no music (the denoiser has no
   music input for them).
4. Raw segments. n = sampled_frames(frames) = frames + frames_per_token when that is <= max_frames, else
   frames; raw_u = sampler.sample(model, (n, D), steps, eta, w, seed, segment, variant)[:frames] with the
   unit's conditioning and length = n: one (frames, D) float64 array per unit. The extra token is sampled and
   dropped because a segment's last token has no right neighbour in the output head (its frames get half the
   overlap-add): kept, the last frames' jerk doubled (0.080 / 0.111 m/frame^3 on the last two against 0.051
   inside, model 2d0f88945ca3, 18 single 4 s clips); sampled and dropped, 0.036 / 0.054; `amd evaluate` on that
   model (5 repeats against 20 before it): transition peak jerk 0.118 -> 0.085, AUJ 0.875 -> 0.823. The last
   unit samples it too, though no seam follows it: without, appending a block would sample the former last
   unit again and change it (DESIGN.md section 5: blocks before the changed one stay bit-identical). That costs
   content accuracy: with the last unit sampled at its own length, `amd evaluate` of model c395f5041d35 gave
   single-segment content accuracy 0.813 against 0.786, FID 0.081 against 0.085. Units are sampled in order;
   only an AMD unit depends on its predecessor (through its raw segment, never through the assembled clip).
   The model is the exported step (amd.generate.ort_denoiser): inputs cast to float32 (music and music_mask
   included), t as int64, outputs (x0_uncond, x0_cond) widened back to float64 by the sampler.
5. Assembly (`assemble_start`, `apply_seam`, `f_pass_item`). clip = raw_0, then raw_1, ... concatenated;
   start_u = the clip frame where unit u starts. Then, before anything else, if there is a user previous
   motion: clip[0:B] = seam_blend(prev[-3:], clip[0:B+2]). Then the seams in order u = 1, 2, ... (each sees
   the result of the ones before it), s = start_u:
   - "AMD": clip[s : s+B] = seam_blend(clip[s-3 : s], clip[s : s+B+2]). One-sided: nothing before s changes,
     so the earlier blocks stay bit-identical.
   - "I": clip[s-H : s+H] = seam_interpolate(clip[s-H-1], clip[s+H], 2H): the seam window (SEAM_WINDOW_FRAMES
     = 2H frames, centred on the seam) replaced by the straight line between the frames either side of it.
   - "F": hf = f_half_window(frames_{u-1}, frames_u) = (frames_{u-1} + frames_u + 10) // 20, i.e. a window of
     2 hf ~ 10 % of the two units' duration, centred on the seam. La = min(frames_{u-1}, L), Lb = min(frames_u,
     L) with L = f_context(shape) = (max_frames // 2) // frames_per_token * frames_per_token. One
     inpainting pass: known = clip[s-La : s+Lb], mask = 1 on every frame except [La-hf, La+hf) (all D
     features of a frame alike), sampler.sample(model, (La+Lb, D), ..., seed = blocks[b].seed, segment =
     F_SEGMENT_BASE + (b - 1), known, mask) where b = unit u's first block (the seam's index is b - 1), with
     prev_motion/prev_mask/text_prev zeros, text_cur = the embedding of prompt[b-1] + JOIN_TEXT + prompt[b],
     length La+Lb, music the window of clip frames [s-La, s+Lb). Then clip[s-hf : s+hf] = pass[La-hf : La+hf]
     and the window's two edges are bridged (`f_bridge_edges`): with bf = min(B, hf - 1) (none when bf < 1),
     a = s-hf and e = s+hf, clip[a : a+bf] = seam_blend(clip[max(a-3, 0) : a], clip[a : a+bf+2]) and, in reverse time,
     clip[e-bf : e] = reversed(seam_blend(reversed(clip[e : min(e+3, s+frames_u)]), reversed(clip[e-bf-2 : e])))
     (the frames after the window read from unit u only: a port may place unit u+1 later). Only the window
     changes. Why: replacement inpainting leaves the pass disagreeing with the kept frames at both edges, the
     transition jerk peaked there at 0.24 and 0.27 m/frame^3 (real 0.04; 3 repeats of 48 test compound pairs,
     model 722e0c225710), and an x0-replacing sampler (the known region's noise kept consistent) gave the same
     0.26 / 0.27; bridged, `amd evaluate` (20 repeats) gave F's peak jerk 0.270 -> 0.061, AUJ 1.770 -> 0.597,
     content accuracy 0.765 -> 0.781, FID 0.097 -> 0.096. bf <= hf - 1 keeps the two bridges from reading each
     other's frames.
6. seam_blend(before, head) with B = SEAM_BRIDGE_FRAMES = 6 (at an AMD seam; F's edges bridge bf frames, and then B
   below reads bf): the new segment's first B frames replaced by the quintic that leaves the last frame before the
   seam with its position, velocity and acceleration and meets frame B of the new segment with its own. Per frame
   (finite differences): p0 = before[-1], v0 = before[-1] - before[-2], a0 = before[-1] - 2 before[-2] + before[-3]
   (v0 = 0 with one frame before, a0 = 0 with fewer than three); with q = head[B-1 : B+2]: p1 = q[1], v1 = (q[2] -
   q[0]) / 2, a1 = q[2] - 2 q[1] + q[0]. With L = B + 1 and x_k = (k + 1) / L, head'[k] = H0 p0 + H1 L v0 + H2 L^2 a0
   + G0 p1 + G1 L v1 + G2 L^2 a1 for k = 0..B-1, the quintic Hermite basis at x_k: H0 = 1 - 10x^3 + 15x^4 - 6x^5, H1
   = x - 6x^3 + 8x^4 - 3x^5, H2 = (x^2 - 3x^3 + 3x^4 - x^5) / 2, G0 = 10x^3 - 15x^4 + 6x^5, G1 = -4x^3 + 7x^4 - 3x^5,
   G2 = (x^3 - 2x^4 + x^5) / 2. All D features alike: every channel of the layout is a root-frame quantity, and
   bridging them together keeps the redundant ones (ric, rot6d, local_vel) consistent. Why a bridge and why 6: a
   segment's first token, like its last (step 4), has no neighbour on one side in the output head, and its first
   frames jerk whatever they are blended onto; the earlier blend (the head's offset from the previous motion's
   continuation eased out with cosine weights over 5 frames) left that jerk, transition peak jerk 0.086 (real 0.042)
   on 96 test compound pairs of model c395f5041d35. Bridging B = 4, 5, 6, 8, 12 frames: 0.085, 0.057, 0.048, 0.048,
   0.047, AUJ 0.649, 0.631, 0.633, 0.740, 0.896 (real 0.860): 6 is the shortest bridge that removes the peak, and a
   longer one only smooths the motion below real motion's jerk. `amd evaluate` (20 repeats): peak jerk 0.089 -> 0.052
   (real 0.043), AUJ 0.824 -> 0.668.
7. seam_interpolate(a, b, n)[k] = (1 - s_k) a + s_k b with s_k = (k + 1) / (n + 1), k = 0..n-1.
8. Segments: block i covers clip frames [sum of frames_j for j < i, + frames_i) (end exclusive), also inside
   a J unit. The clip is T = sum frames_i frames.
9. Features and joints (`to_features`): features = amd.core.planting.plant_feet(clip * std + mean) (float64;
   the root's path moved so that feet in predicted contact or on the floor do not slide), joints =
   amd.core.features.features_to_joints(features) on the whole clip at once.

Partial regeneration (`reusable_units`). Given the earlier Timeline of the same model and sampling and a new
spec, a unit's raw segment is reused when the unit (blocks first..last, frames, text, seed, segment, mode) is
equal to the earlier one at the same index, every unit before it is reused too, its last block is before
`from_block` (None: no block is forced), the user previous motion is the same, and the music signal is the
same (channels and mask equal, or no music both times; the embeddings are the model's, so the same text is
taken to have the same embedding). Everything else is sampled again, and the
assembly (step 5) always runs over all raw segments, so the result equals a fresh generation of the new spec
bit for bit. With an AMD seam before the first regenerated unit, every frame before that unit is unchanged; an
I or F seam there also rewrites the last H (I) or hf (F) frames of the unit before it. A port keeps the raw
segments with the clip (Timeline.raw) to regenerate from them.

Batching. `generate_timelines` runs many timelines in lockstep: round r samples unit r of every timeline that
has one (one `sample_batch`, one denoiser call per step), then the seams are assembled in rounds by seam index
with every F pass of a round in one batch. Each timeline's result is the same as running it alone whenever the
denoiser's item b does not depend on the other items (true of the ONNX callable, which runs item by item).
Items of a batch are padded to the longest on the frame axis (music with zeros, mask 0); the noise of the valid
prefix is unchanged (sample_batch) and the denoiser masks frames past `length`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .beats import N_CHANNELS, BeatSignal
from .music import music_signal, music_window, same_signal
from .planting import plant_feet
from .sampler import DEFAULT_ETA, DEFAULT_STEPS, DEFAULT_VARIANT, DEFAULT_W, OnStep, Variant, sample_batch
from .skeleton import FPS, N_FEATURES

MODES = ("AMD", "J", "I", "F")
JOIN_TEXT = ", then "
SEAM_WINDOW_S = 0.5
SEAM_WINDOW_FRAMES = round(SEAM_WINDOW_S * FPS)  # 10
SEAM_HALF = SEAM_WINDOW_FRAMES // 2  # H = 5
F_WINDOW_FRACTION = 0.1  # of the two units' duration; f_half_window rounds it in integers
F_SEGMENT_BASE = 65536  # noise segment of F's pass at seam j: F_SEGMENT_BASE + j, above every block index
SEAM_BRIDGE_FRAMES = 6  # B: the frames AMD's seam bridges (step 6)
MIN_BLOCK_FRAMES = 2 * SEAM_HALF + 2  # room for an I window and its two anchors (and B + 2); limits.json asks 40


class GenerationError(ValueError):
    """A timeline that cannot be generated; `code` is stable, the message says what to change."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class ModelShape:
    """What the timeline needs of the denoiser (manifest.json "denoiser")."""

    prev_frames: int
    max_frames: int
    frames_per_token: int = 4
    n_features: int = N_FEATURES


@dataclass(frozen=True)
class Sampling:
    steps: int = DEFAULT_STEPS
    eta: float = DEFAULT_ETA
    w: float = DEFAULT_W
    variant: Variant = DEFAULT_VARIANT

    @staticmethod
    def from_manifest(manifest: Mapping[str, Any]) -> Sampling:
        s = manifest.get("sampling") or {}
        return Sampling(
            int(s.get("steps", DEFAULT_STEPS)),
            float(s.get("eta", DEFAULT_ETA)),
            float(s.get("w", DEFAULT_W)),
            s.get("variant", DEFAULT_VARIANT),
        )


def _no_music() -> np.ndarray:
    return np.zeros((0, 0, N_CHANNELS))


def _no_music_mask() -> np.ndarray:
    return np.zeros((0, 0))


@dataclass
class Conditioning:
    """The denoiser's inputs besides x_t and t, for a batch of B items (float64).

    music / music_mask: the beat signal of each item's frames (step 3); left empty (size 0) by callers that
    have no music, which the callable reads as zeros with mask 0."""

    prev_motion: np.ndarray  # (B, P, D)
    prev_mask: np.ndarray  # (B, P)
    text_prev: np.ndarray  # (B, E)
    text_cur: np.ndarray  # (B, E)
    length: np.ndarray  # (B,) int64 frames; x_t rows >= length[b] are padding
    music: np.ndarray = field(default_factory=_no_music)  # (B, F, 4), or size 0: none
    music_mask: np.ndarray = field(default_factory=_no_music_mask)  # (B, F), or size 0: none


# denoise(x_t (B, F, D) float64, t, conditioning) -> (x0_uncond, x0_cond), each (B, F, D); rows past length[b]
# may hold anything.
BatchDenoiser = Callable[[np.ndarray, int, Conditioning], tuple[np.ndarray, np.ndarray]]
# on_pass(info) after each sampler pass: {"kind": "unit" | "seam", "index": int, "blocks": [first, last] per
# item, "timelines": [j per item], "seconds": float}
OnPass = Callable[[dict], None]


@dataclass(frozen=True)
class Unit:
    first: int
    last: int
    frames: int
    text: str
    seed: int
    segment: int
    mode: str | None


@dataclass
class Timeline:
    spec: dict
    units: list[Unit]
    raw: list[np.ndarray]  # (frames, D) per unit: the sampler's outputs
    clip: np.ndarray  # (T, D) the assembled clip
    segments: list[dict]  # {"prompt", "start", "end"} per block, frames
    prev: np.ndarray | None = None  # the user's previous motion (normalised), if any
    shape: ModelShape | None = None
    sampling: Sampling | None = None
    reused: int = 0  # leading units taken from the earlier timeline
    seconds: list[float] = field(default_factory=list)  # per sampler pass this timeline took part in
    music: BeatSignal | None = None  # the spec's music signal (step 3), None without music


# ----------------------------------------------------------------------------- plan


def block_frames(duration_s: float) -> int:
    return int(round(float(duration_s) * FPS))


def plan_units(spec: Mapping[str, Any], shape: ModelShape) -> list[Unit]:
    """The spec's units (step 2); raises GenerationError "invalid_spec" or "j_too_long"."""
    blocks, modes = list(spec["blocks"]), list(spec["modes"])
    if not blocks:
        raise GenerationError("invalid_spec", "the timeline has no blocks: add a prompt")
    if len(modes) != len(blocks) - 1:
        raise GenerationError(
            "invalid_spec", f"{len(blocks)} blocks need {len(blocks) - 1} seam modes, got {len(modes)}"
        )
    for j, m in enumerate(modes):
        if m not in MODES:
            raise GenerationError("invalid_spec", f"seam {j + 1} has mode {m!r}: use one of {', '.join(MODES)}")
    frames = [block_frames(b["duration_s"]) for b in blocks]
    for i, f in enumerate(frames):
        if f % shape.frames_per_token or f < MIN_BLOCK_FRAMES or f > shape.max_frames:
            raise GenerationError(
                "invalid_spec",
                f"block {i + 1} lasts {blocks[i]['duration_s']} s ({f} frames): the model takes "
                f"{MIN_BLOCK_FRAMES}..{shape.max_frames} frames in steps of {shape.frames_per_token}",
            )
    units: list[Unit] = []
    first = 0
    for i in range(len(blocks)):
        if i + 1 < len(blocks) and modes[i] == "J":
            continue
        total = sum(frames[first : i + 1])
        if total > shape.max_frames:
            raise GenerationError(
                "j_too_long",
                f"blocks {first + 1}-{i + 1} joined by J last {total / FPS:.1f} s ({total} frames), more than the "
                f"model's {shape.max_frames / FPS:.1f} s ({shape.max_frames} frames): shorten them or use "
                "another mode for one of their seams",
            )
        prompts = [blocks[k]["prompt"] for k in range(first, i + 1)]
        units.append(
            Unit(
                first=first,
                last=i,
                frames=total,
                text=JOIN_TEXT.join(prompts),
                seed=int(blocks[first]["seed"]),
                segment=first,
                mode=None if first == 0 else modes[first - 1],
            )
        )
        first = i + 1
    return units


def texts_needed(spec: Mapping[str, Any]) -> list[str]:
    """Every string the timeline embeds: each prompt, each J unit's joined text, each F seam's joined text."""
    blocks, modes = spec["blocks"], spec["modes"]
    out = [b["prompt"] for b in blocks]
    run: list[str] = []
    for i, b in enumerate(blocks):
        run.append(b["prompt"])
        if i + 1 < len(blocks) and modes[i] == "J":
            continue
        if len(run) > 1:
            out.append(JOIN_TEXT.join(run))
        run = []
    for j, m in enumerate(modes):
        if m == "F":
            out.append(blocks[j]["prompt"] + JOIN_TEXT + blocks[j + 1]["prompt"])
    return list(dict.fromkeys(out))


def segments_of(spec: Mapping[str, Any]) -> list[dict]:
    out, start = [], 0
    for b in spec["blocks"]:
        f = block_frames(b["duration_s"])
        out.append({"prompt": b["prompt"], "start": start, "end": start + f})
        start += f
    return out


# ----------------------------------------------------------------------------- seams


def _quintic_basis(x: float) -> tuple[float, ...]:
    """H0, H1, H2, G0, G1, G2 of step 6 at x: value, slope and curvature at 0 (H) and at 1 (G)."""
    x2, x3, x4, x5 = x**2, x**3, x**4, x**5
    return (
        1 - 10 * x3 + 15 * x4 - 6 * x5,
        x - 6 * x3 + 8 * x4 - 3 * x5,
        0.5 * (x2 - 3 * x3 + 3 * x4 - x5),
        10 * x3 - 15 * x4 + 6 * x5,
        -4 * x3 + 7 * x4 - 3 * x5,
        0.5 * (x3 - 2 * x4 + x5),
    )


def seam_blend(before: np.ndarray, head: np.ndarray) -> np.ndarray:
    """The one-sided seam (step 6): the new segment's first b = len(head) - 2 frames bridged from the previous
    motion's last state to the new segment's own; `before`: the last 1..3 frames before the seam (more are
    ignored), `head`: the first b + 2 frames from the seam (b = SEAM_BRIDGE_FRAMES at an AMD seam). Returns the
    b new frames."""
    before, head = np.asarray(before, dtype=np.float64)[-3:], np.asarray(head, dtype=np.float64)
    b = len(head) - 2
    if b < 1 or len(before) < 1:
        raise ValueError(f"seam_blend needs >= 1 frame before and >= 3 after, got {len(before)}, {len(head)}")
    zero = np.zeros_like(before[-1])
    p0 = before[-1]
    v0 = before[-1] - before[-2] if len(before) >= 2 else zero
    a0 = before[-1] - 2.0 * before[-2] + before[-3] if len(before) == 3 else zero
    q = head[b - 1 : b + 2]
    p1, v1, a1 = q[1], 0.5 * (q[2] - q[0]), q[2] - 2.0 * q[1] + q[0]
    n = b + 1
    out = np.empty((b, *head.shape[1:]))
    for k in range(b):
        h0, h1, h2, g0, g1, g2 = _quintic_basis((k + 1) / n)
        out[k] = h0 * p0 + h1 * n * v0 + h2 * n * n * a0 + g0 * p1 + g1 * n * v1 + g2 * n * n * a1
    return out


def seam_interpolate(a: np.ndarray, b: np.ndarray, n: int = SEAM_WINDOW_FRAMES) -> np.ndarray:
    """I's seam (step 7): n frames on the straight line from a to b, both ends excluded."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    out = np.empty((n, *a.shape))
    for k in range(n):
        s = (k + 1) / (n + 1)
        out[k] = (1.0 - s) * a + s * b
    return out


def f_half_window(frames_a: int, frames_b: int) -> int:
    """hf of F's window (2 hf frames centred on the seam ~ F_WINDOW_FRACTION of the two units), integers only."""
    return max(1, (frames_a + frames_b + 10) // 20)


def f_bridge_edges(clip: np.ndarray, s: int, hf: int, end: int) -> None:
    """F's window [s-hf, s+hf) joined to the kept frames either side, in place (step 5): each edge's bf frames
    bridged like an AMD seam, the right one in reverse time from the frames before `end` (unit u's end)."""
    bf = min(SEAM_BRIDGE_FRAMES, hf - 1)
    if bf < 1:
        return
    a, e = s - hf, s + hf
    clip[a : a + bf] = seam_blend(clip[max(a - 3, 0) : a], clip[a : a + bf + 2])  # a >= 1: the first block >= 12
    clip[e - bf : e] = seam_blend(clip[e : min(e + 3, end)][::-1], clip[e - bf - 2 : e][::-1])[::-1]


def f_context(shape: ModelShape) -> int:
    """L: the most frames of each side an F pass sees (two sides fit the denoiser)."""
    k = shape.frames_per_token
    return (shape.max_frames // 2) // k * k


# ----------------------------------------------------------------------------- sampling


def sampled_frames(frames: int, shape: ModelShape) -> int:
    """Step 4: a unit's pass samples one token past its frames where the model has room, and keeps `frames`."""
    more = frames + shape.frames_per_token
    return more if more <= shape.max_frames else frames


def _right_aligned(frames: np.ndarray | None, p: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    motion, mask = np.zeros((p, d)), np.zeros(p)
    if frames is not None and len(frames) and p:
        m = min(len(frames), p)
        motion[p - m :] = frames[len(frames) - m :]
        mask[p - m :] = 1.0
    return motion, mask


def _embedding(texts: Mapping[str, np.ndarray], text: str) -> np.ndarray:
    if text not in texts:
        raise KeyError(f"no embedding for {text!r}: embed every string of texts_needed(spec)")
    return np.asarray(texts[text], dtype=np.float64)


def conditioning(
    spec: Mapping[str, Any],
    units: Sequence[Unit],
    u: int,
    raw_before: np.ndarray | None,
    prev: np.ndarray | None,
    texts: Mapping[str, np.ndarray],
    shape: ModelShape,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(prev_motion (P, D), prev_mask (P,), text_prev (E,), text_cur (E,)) of unit u (step 3)."""
    unit, blocks = units[u], spec["blocks"]
    text_cur = _embedding(texts, unit.text)
    source: np.ndarray | None = None
    text_prev = np.zeros_like(text_cur)
    if u == 0 and prev is not None:
        source, text_prev = prev, _embedding(texts, blocks[0]["prompt"])
    elif unit.mode == "AMD":
        if raw_before is None:
            raise ValueError(f"unit {u} (AMD) needs the raw segment of unit {u - 1}")
        source, text_prev = raw_before, _embedding(texts, blocks[unit.first - 1]["prompt"])
    motion, mask = _right_aligned(source, shape.prev_frames, shape.n_features)
    return motion, mask, text_prev, text_cur


@dataclass
class _Pass:
    """One item of a batched sampler pass."""

    frames: int
    seed: int
    segment: int
    prev_motion: np.ndarray
    prev_mask: np.ndarray
    text_prev: np.ndarray
    text_cur: np.ndarray
    known: np.ndarray | None = None  # (frames, D)
    keep: np.ndarray | None = None  # (frames,) 1 = known frame
    music: np.ndarray | None = None  # (frames, 4), None = zeros
    music_mask: np.ndarray | None = None  # (frames,)


def _run_passes(
    denoise: BatchDenoiser, items: list[_Pass], shape: ModelShape, sampling: Sampling, on_step: OnStep | None
) -> list[np.ndarray]:
    """All items through one sample_batch (padded to the longest); returns each item's (frames, D)."""
    b, f, d = len(items), max(it.frames for it in items), shape.n_features
    music, music_mask = np.zeros((b, f, N_CHANNELS)), np.zeros((b, f))
    for i, it in enumerate(items):
        if it.music is not None and it.music_mask is not None:
            music[i, : it.frames], music_mask[i, : it.frames] = it.music, it.music_mask
    cond = Conditioning(
        prev_motion=np.stack([it.prev_motion for it in items]),
        prev_mask=np.stack([it.prev_mask for it in items]),
        text_prev=np.stack([it.text_prev for it in items]),
        text_cur=np.stack([it.text_cur for it in items]),
        length=np.array([it.frames for it in items], dtype=np.int64),
        music=music,
        music_mask=music_mask,
    )
    known = mask = None
    if any(it.known is not None for it in items):
        known, mask = np.zeros((b, f, d)), np.zeros((b, f, d))
        for i, it in enumerate(items):
            if it.known is not None and it.keep is not None:
                known[i, : it.frames] = it.known
                mask[i, : it.frames] = it.keep[:, None]
    out = sample_batch(
        lambda x, t: denoise(x, t, cond),
        (b, f, d),
        sampling.steps,
        sampling.eta,
        sampling.w,
        [it.seed for it in items],
        [it.segment for it in items],
        sampling.variant,
        known,
        mask,
        on_step=on_step,
    )
    return [out[i, : it.frames].copy() for i, it in enumerate(items)]


# ----------------------------------------------------------------------------- reuse, assembly


def reusable_units(
    previous: Timeline | None,
    units: Sequence[Unit],
    prev: np.ndarray | None,
    from_block: int | None = None,
    music: BeatSignal | None = None,
) -> int:
    """How many leading units' raw segments of `previous` the new plan reuses (see the contract); from_block
    None = no block is forced to regenerate; music: the new spec's music signal."""
    if from_block is None:
        from_block = units[-1].last + 1 if units else 0
    if previous is None or not same_signal(previous.music, music):
        return 0
    if (previous.prev is None) != (prev is None) or (
        prev is not None and previous.prev is not None and not np.array_equal(previous.prev, prev)
    ):
        return 0
    n = 0
    while n < min(len(units), len(previous.units)) and units[n] == previous.units[n] and units[n].last < from_block:
        n += 1
    return n


def assemble_start(raw: Sequence[np.ndarray], prev: np.ndarray | None) -> np.ndarray:
    """Step 5 up to the seams: the raw segments concatenated, block 0's head blended onto the user's motion."""
    clip = np.concatenate([np.asarray(r, dtype=np.float64) for r in raw])
    if prev is not None:
        clip[:SEAM_BRIDGE_FRAMES] = seam_blend(prev, clip[: SEAM_BRIDGE_FRAMES + 2])
    return clip


def unit_starts(units: Sequence[Unit]) -> list[int]:
    return [int(v) for v in np.cumsum([0] + [u.frames for u in units])[:-1]]


def f_pass_item(
    spec: Mapping[str, Any], units: Sequence[Unit], u: int, clip: np.ndarray, texts: Mapping[str, np.ndarray],
    shape: ModelShape, music: BeatSignal | None = None,
) -> tuple[_Pass, int, int]:  # fmt: skip
    """F's inpainting pass at the seam before unit u (step 5, "F"); returns (item, La, hf)."""
    s = unit_starts(units)[u]
    fa, fb = units[u - 1].frames, units[u].frames
    hf, ctx = f_half_window(fa, fb), f_context(shape)
    la, lb = min(fa, ctx), min(fb, ctx)
    keep = np.ones(la + lb)
    keep[la - hf : la + hf] = 0.0
    b, blocks = units[u].first, spec["blocks"]
    text_cur = _embedding(texts, blocks[b - 1]["prompt"] + JOIN_TEXT + blocks[b]["prompt"])
    motion, mask = _right_aligned(None, shape.prev_frames, shape.n_features)
    channels, music_mask = music_window(music, s - la, la + lb)
    item = _Pass(la + lb, int(blocks[b]["seed"]), F_SEGMENT_BASE + b - 1, motion, mask, np.zeros_like(text_cur),
                 text_cur, known=clip[s - la : s + lb].copy(), keep=keep, music=channels,
                 music_mask=music_mask)  # fmt: skip
    return item, la, hf


def apply_seam(clip: np.ndarray, units: Sequence[Unit], u: int) -> None:
    """The AMD or I seam before unit u, in place (step 5); F goes through f_pass_item and a sampler pass."""
    s, h = unit_starts(units)[u], SEAM_HALF
    mode = units[u].mode
    if mode == "AMD":
        b = SEAM_BRIDGE_FRAMES
        clip[s : s + b] = seam_blend(clip[s - 3 : s], clip[s : s + b + 2])
    elif mode == "I":
        clip[s - h : s + h] = seam_interpolate(clip[s - h - 1], clip[s + h], 2 * h)
    else:
        raise ValueError(f"apply_seam handles AMD and I, not {mode!r}")


# ----------------------------------------------------------------------------- the whole thing


def generate_timelines(
    denoise: BatchDenoiser,
    shape: ModelShape,
    sampling: Sampling,
    specs: Sequence[Mapping[str, Any]],
    texts: Mapping[str, np.ndarray],
    *,
    prevs: Sequence[np.ndarray | None] | None = None,
    previous: Sequence[Timeline | None] | None = None,
    from_blocks: Sequence[int | None] | None = None,
    on_pass: OnPass | None = None,
    on_step: OnStep | None = None,
    clock: Callable[[], float] | None = None,
    music_rules: Mapping[str, Any] | None = None,
) -> list[Timeline]:
    """Generate every spec's timeline by the contract, batched across timelines (see "Batching").

    prevs[j]: timeline j's user previous motion (normalised, (n, D)) or None. previous[j] / from_blocks[j]:
    partial regeneration (default: none / no block forced). music_rules: limits.json "music" (default: the
    repository's file). Raises GenerationError for a spec the model cannot take (all specs are planned before
    anything is sampled).
    """
    import time

    clock = clock or time.perf_counter
    n = len(specs)
    prevs = list(prevs) if prevs is not None else [None] * n
    previous = list(previous) if previous is not None else [None] * n
    from_blocks = list(from_blocks) if from_blocks is not None else [None] * n
    if not (len(prevs) == len(previous) == len(from_blocks) == n):
        raise ValueError("prevs, previous and from_blocks need one entry per spec")
    plans = [plan_units(s, shape) for s in specs]
    signals = [music_signal(s.get("music"), music_rules) if s.get("music") is not None else None for s in specs]
    prev_arrays = [None if p is None else np.asarray(p, dtype=np.float64) for p in prevs]
    for p in prev_arrays:
        if p is not None and (p.ndim != 2 or p.shape[1] != shape.n_features or len(p) < 1):
            raise GenerationError("invalid_prev_motion", f"previous motion must be (frames >= 1, {shape.n_features})")
        if p is not None and not np.isfinite(p).all():
            raise GenerationError("invalid_prev_motion", "previous motion holds NaN or Inf: import another file")
    raws: list[list[np.ndarray | None]] = [[None] * len(p) for p in plans]
    reused = []
    for j in range(n):
        k = reusable_units(previous[j], plans[j], prev_arrays[j], from_blocks[j], signals[j])
        old = previous[j]
        if k and old is not None:
            if old.shape != shape or old.sampling != sampling:
                k = 0
            else:
                raws[j][:k] = [r.copy() for r in old.raw[:k]]
        reused.append(k)
    seconds: list[list[float]] = [[] for _ in range(n)]

    for u in range(max(len(p) for p in plans)):
        todo = [j for j in range(n) if u < len(plans[j]) and raws[j][u] is None]
        if not todo:
            continue
        items = []
        for j in todo:
            before = raws[j][u - 1] if u > 0 else None
            motion, mask, tp, tc = conditioning(specs[j], plans[j], u, before, prev_arrays[j], texts, shape)
            unit = plans[j][u]
            n_sampled = sampled_frames(unit.frames, shape)
            channels, music_mask = music_window(signals[j], unit_starts(plans[j])[u], n_sampled)
            items.append(_Pass(n_sampled, unit.seed, unit.segment, motion, mask, tp, tc, music=channels,
                               music_mask=music_mask))  # fmt: skip
        t0 = clock()
        outs = _run_passes(denoise, items, shape, sampling, on_step)
        dt = clock() - t0
        for j, out in zip(todo, outs, strict=True):
            raws[j][u] = out[: plans[j][u].frames]
            seconds[j].append(dt)
        if on_pass is not None:
            blocks = [[plans[j][u].first, plans[j][u].last] for j in todo]
            on_pass({"kind": "unit", "index": u, "blocks": blocks, "timelines": todo, "seconds": dt})

    done_raws = [[r for r in rs if r is not None] for rs in raws]
    clips = [assemble_start(done_raws[j], prev_arrays[j]) for j in range(n)]
    for u in range(1, max(len(p) for p in plans)):
        f_todo = []
        for j in range(n):
            if u < len(plans[j]):
                if plans[j][u].mode == "F":
                    f_todo.append(j)
                else:
                    apply_seam(clips[j], plans[j], u)
        if not f_todo:
            continue
        made = [f_pass_item(specs[j], plans[j], u, clips[j], texts, shape, signals[j]) for j in f_todo]
        t0 = clock()
        outs = _run_passes(denoise, [m[0] for m in made], shape, sampling, on_step)
        dt = clock() - t0
        for j, (_, la, hf), out in zip(f_todo, made, outs, strict=True):
            s = unit_starts(plans[j])[u]
            clips[j][s - hf : s + hf] = out[la - hf : la + hf]
            f_bridge_edges(clips[j], s, hf, s + plans[j][u].frames)
            seconds[j].append(dt)
        if on_pass is not None:
            blocks = [[plans[j][u].first - 1, plans[j][u].first] for j in f_todo]
            on_pass({"kind": "seam", "index": u, "blocks": blocks, "timelines": f_todo, "seconds": dt})

    return [
        Timeline(
            spec={
                "blocks": [dict(b) for b in specs[j]["blocks"]],
                "modes": list(specs[j]["modes"]),
                **({"music": specs[j]["music"]} if specs[j].get("music") is not None else {}),
            },
            units=plans[j],
            raw=done_raws[j],
            clip=clips[j],
            segments=segments_of(specs[j]),
            prev=prev_arrays[j],
            shape=shape,
            sampling=sampling,
            reused=reused[j],
            seconds=seconds[j],
            music=signals[j],
        )
        for j in range(n)
    ]


def generate_timeline(
    denoise: BatchDenoiser,
    shape: ModelShape,
    sampling: Sampling,
    spec: Mapping[str, Any],
    texts: Mapping[str, np.ndarray],
    *,
    prev: np.ndarray | None = None,
    previous: Timeline | None = None,
    from_block: int | None = None,
    on_pass: OnPass | None = None,
    on_step: OnStep | None = None,
    music_rules: Mapping[str, Any] | None = None,
) -> Timeline:
    """One timeline (generate_timelines with one spec)."""
    return generate_timelines(
        denoise, shape, sampling, [spec], texts, prevs=[prev], previous=[previous], from_blocks=[from_block],
        on_pass=on_pass, on_step=on_step, music_rules=music_rules,
    )[0]  # fmt: skip


def to_features(clip: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Step 9: normalised clip -> 263-d features (float64), feet planted."""
    std64, mean64 = np.asarray(std, dtype=np.float64), np.asarray(mean, dtype=np.float64)
    return plant_feet(np.asarray(clip, dtype=np.float64) * std64 + mean64)


def normalise(features: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Features -> the model's normalised space (to_features without planting, inverted), for a user's previous
    motion (un-normalised features, e.g. an imported BVH)."""
    return (np.asarray(features, dtype=np.float64) - np.asarray(mean, dtype=np.float64)) / np.asarray(
        std, dtype=np.float64
    )
