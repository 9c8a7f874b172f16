"""The per-frame beat signal: one definition for dance motion and for music (DESIGN.md sections 4 and 9).

The denoiser's reserved per-frame slot (`amd.model.denoiser`, n_music = 4, music (B, F, 4), music_mask (B, F))
carries this signal. Training computes it from the dance itself (`motion_beat_signal`), inference from the
uploaded track's analysis (`music_beat_signal`); both end in the same channel builder (`beat_channels`), so a
model trained on one source reads the other. `music_beat_signal`, `beat_channels` and `gaussian_smooth` are
ported to web/src/core/beats.ts and held to testdata/beats.json, and so are the scores the page puts on a played
clip: `amd.eval.metrics.kinematic_beats` (Bailando's calc_db) and `beat_align_score` (BA), as `kinematicBeats`
and `beatAlignScore` (vectors "kinematic" and "align").

THE CONTRACT

1. Frames: FPS = 20 frames per second (`amd.core.skeleton.FPS`); frame f sits at time f / FPS seconds. A beat
   is a frame position b (a float: music beats fall between frames, kinematic beats on them).
2. Beat list: the beats are sorted ascending; a beat closer than MIN_BEAT_GAP_FRAMES = 0.5 frames to the last
   kept beat is dropped (duplicates, and a downbeat that restates a beat), which keeps every interval > 0.
   Beats may lie outside [0, F): they still set the phase of the frames near them. Non-finite beats are an
   error. Fewer than MIN_BEATS = 2 beats give no interval, hence no tempo: all four channels are 0 and the
   mask is 0 on every frame (a silent slot, exactly what the denoiser sees for text-only generation).
3. Channels, for frames f = 0 .. F - 1 (the mask is 1 on every frame otherwise):
   0, 1. sin(2 pi phase), cos(2 pi phase). Between consecutive beats b_k <= f < b_{k+1} the phase runs
         linearly from 0 to 1: phase = (f - b_k) / (b_{k+1} - b_k). Before the first beat and from the last
         beat on, the neighbouring interval is extrapolated: phase = frac((f - b_0) / (b_1 - b_0)) and
         phase = frac((f - b_{n-1}) / (b_{n-1} - b_{n-2})), frac(x) = x - floor(x). So phase = 0 (sin 0,
         cos 1) at every beat.
   2.    pulse = max_k exp(-(f - b_k)^2 / (2 PULSE_SIGMA_FRAMES^2)), PULSE_SIGMA_FRAMES = 2 frames (0.1 s):
         1 on a beat that falls on a frame, 0.044 five frames away, so beats at up to 240 BPM (5 frames
         apart) stay separate peaks. The max, not the sum, keeps the peak at 1 however close two beats are.
   3.    accent = the envelope divided by its maximum over the F frames (in [0, 1]; all 0 when that maximum
         is <= 0 or not finite). The envelope is a source's energy after `gaussian_smooth` with
         ENVELOPE_SIGMA_FRAMES = 5 frames, the σ Bailando smooths the kinetic velocity with
         (`amd.eval.metrics.KINEMATIC_BEAT_SIGMA`), so motion energy and music onsets are equally smooth.
         The signal of a take or track is made whole and windows are cut from it, so the normalising max
         is the take's (training) or the track's (inference), never a window's.
4. `gaussian_smooth(x, sigma)` is scipy.ndimage.gaussian_filter1d's default: weights
   w_i = exp(-i^2 / (2 sigma^2)), i = -r .. r, r = floor(4 sigma + 0.5), divided by their sum; the signal
   extended by mode "reflect" (d c b a | a b c d | d c b a, repeated for signals shorter than r).
5. Sources.
   - Motion (`motion_beat_signal(joints)`, joints (T, J, 3) metres at 20 fps, F = T): beats = the kinematic
     beats of `amd.eval.metrics.kinematic_beats` (Bailando's `calc_db`: strict local minima of the mean joint
     speed smoothed with σ = 5). Energy = the click energy of those beats (`click_energy`: 1 on each beat's
     frame, else 0), smoothed as in 3 — the envelope of a perfect onset detector on a track whose beats are
     the dancer's. Not the dancer's speed: music onsets fall on the beats, where a dancer's speed has its
     minima (that is what a kinematic beat is), so a speed envelope peaks between beats and would teach the
     accent channel the opposite phase of every track's (measured: the first fine-tune, trained on speed,
     scored the same BAS on click tracks with the slot as without it).
   - Music (`music_beat_signal(beat_times, onset_strength, n_frames, downbeats)`, the backend's
     /api/music/analyze output: beat and downbeat times in seconds, onset strength sampled at 20 fps): beats
     = beat_times * FPS, with the downbeats (times in seconds) merged in before rule 2, so a downbeat the beat
     tracker missed is still a beat. The 4-channel slot has no bar channel: the motion source cannot supply
     one, and one definition for both sources is the point; bars are used by the studio, not the model.
     Energy = onset strength, cut or zero-padded to n_frames frames, negative or non-finite values set to 0,
     smoothed as in 3.
   - Random control (`random_beat_track(tempo, n_frames, seed)`): beats at the same tempo as the music, at a
     random phase and with random per-beat jitter, drawn from `amd.core.noise` at key (seed,
     RANDOM_TRACK_SEGMENT = 0xBEA7): period P = 60 FPS / tempo frames; offset o = P u with
     u = (bits(seed, 0xBEA7, 0, 1)[0] + 1) / 2^32 in (0, 1]; beat k = o - P + k P + j_k for
     k = 0 .. K, K = ceil((n_frames - o) / P) + 1 (the first beat before frame 0 and the last at or past the
     end, so extrapolation never decides the phase); j_k = clip(RANDOM_JITTER_FRAMES n_k, -P/4, P/4) with
     RANDOM_JITTER_FRAMES = 1 frame and n_k = normals(seed, 0xBEA7, 1, K + 1)[k], so beats keep their order.
     Its energy is that of a click track on those beats (a unit impulse on the nearest frame of each beat
     inside [0, F)), unless an envelope (e.g. the real track's onset strength) is given, which then keeps
     everything but the beat times equal to the music condition.
6. Synthetic tracks for the tests and the evaluation (`click_track`, `real_style_track`): the analysis a
   perfect beat tracker would return for a click track at a fixed tempo, and for a track with tempo drift,
   swing, accented downbeats and onset noise; see their docstrings.
7. Evaluation conditions (`control_signals`, issue 7's Beat Align Score against two controls): for one music
   signal (a track's, or a held-out dance take's own motion signal) the slot is fed three ways: "music" (the
   signal itself), "masked" (all channels 0, mask 0: the text-only model) and "random" (beats from
   `random_beat_frames` at the music's tempo, the music's accent channel unchanged, so only the beat times
   differ). Every condition is scored against the *music's* beats (`beat_alignment`: Bailando's BA per
   clip, `amd.eval.metrics.beat_align_score`, then `mean_ci95` over clips): a model that follows its slot
   scores high with "music" and near chance with "random".

Outputs are float64; the port agrees to the tolerance written in testdata/beats.json (libm's sin, cos and exp
may differ in the last bit between numpy and JavaScript).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from amd.core import noise
from amd.core.skeleton import FPS

N_CHANNELS = 4  # sin phase, cos phase, pulse, accent: the denoiser's n_music
MIN_BEATS = 2  # one interval is needed to know the tempo
MIN_BEAT_GAP_FRAMES = 0.5  # beats closer than this to the last kept beat are the same beat
PULSE_SIGMA_FRAMES = 2.0  # the beat pulse's Gaussian σ (0.1 s at 20 fps)
ENVELOPE_SIGMA_FRAMES = 5.0  # = Bailando's kinetic-velocity σ, applied to both sources' energy
SMOOTH_TRUNCATE = 4.0  # scipy gaussian_filter1d's default truncate: radius = floor(4 σ + 0.5)
RANDOM_TRACK_SEGMENT = 0xBEA7  # the noise key's second word for random beat tracks ("beat")
RANDOM_JITTER_FRAMES = 1.0  # σ of the per-beat jitter of the random control, frames
VECTORS_DECIMALS = 10  # testdata/beats.json rounding; far below its tolerance
VECTORS_TOLERANCE = 1e-8


@dataclass(frozen=True)
class BeatSignal:
    """channels (F, 4) and mask (F,) for the denoiser's music slot; beats: the frame positions used (rule 2)."""

    channels: NDArray[np.float64]
    mask: NDArray[np.float64]
    beats: NDArray[np.float64]

    @property
    def tempo_bpm(self) -> float:
        """60 FPS / the median beat interval (0.0 without an interval)."""
        if len(self.beats) < MIN_BEATS:
            return 0.0
        return float(60.0 * FPS / np.median(np.diff(self.beats)))


def gaussian_smooth(x: ArrayLike, sigma: float) -> NDArray[np.float64]:
    """Rule 4: scipy.ndimage.gaussian_filter1d(x, sigma) (mode reflect, truncate 4) written out for the port."""
    a = np.asarray(x, dtype=np.float64).ravel()
    n = len(a)
    if n == 0 or sigma <= 0:
        return a.copy()
    r = int(SMOOTH_TRUNCATE * sigma + 0.5)
    i = np.arange(-r, r + 1, dtype=np.float64)
    w = np.exp(-(i * i) / (2.0 * sigma * sigma))
    w /= w.sum()
    out = np.zeros(n)
    for k in range(2 * r + 1):  # one tap at a time, in the port's order of summation
        idx = np.arange(n) + (k - r)
        m = np.mod(idx, 2 * n)  # reflect: period 2n, the second half mirrored
        m = np.where(m >= n, 2 * n - 1 - m, m)
        out += w[k] * a[m]
    return out


def clean_beats(beat_frames: ArrayLike) -> NDArray[np.float64]:
    """Rule 2: sorted, near-duplicates (< MIN_BEAT_GAP_FRAMES after the last kept beat) dropped."""
    b = np.sort(np.asarray(beat_frames, dtype=np.float64).ravel())
    if not np.isfinite(b).all():
        raise ValueError("beat positions must be finite")
    kept: list[float] = []
    for v in b:
        if not kept or v - kept[-1] >= MIN_BEAT_GAP_FRAMES:
            kept.append(float(v))
    return np.asarray(kept, dtype=np.float64)


def beat_channels(beat_frames: ArrayLike, envelope: ArrayLike, n_frames: int) -> BeatSignal:
    """Rules 2 and 3: the shared builder. envelope: (n_frames,) already smoothed energy."""
    if n_frames < 0:
        raise ValueError(f"n_frames must be >= 0, got {n_frames}")
    env = np.asarray(envelope, dtype=np.float64).ravel()
    if len(env) != n_frames:
        raise ValueError(f"envelope has {len(env)} frames, expected {n_frames}")
    beats = clean_beats(beat_frames)
    channels = np.zeros((n_frames, N_CHANNELS))
    if len(beats) < MIN_BEATS:
        return BeatSignal(channels, np.zeros(n_frames), beats)
    f = np.arange(n_frames, dtype=np.float64)
    n = len(beats)
    # k = index of the last beat at or before f, clamped so frames before b_0 use interval 0 and frames from
    # the last beat on use interval n - 2 (extrapolation, rule 3).
    k = np.searchsorted(beats, f, side="right") - 1
    lo = np.clip(k, 0, n - 2)
    start = np.where(k < 0, beats[0], np.where(k >= n - 1, beats[n - 1], beats[lo]))
    x = (f - start) / (beats[lo + 1] - beats[lo])
    phase = x - np.floor(x)
    channels[:, 0] = np.sin(2.0 * np.pi * phase)
    channels[:, 1] = np.cos(2.0 * np.pi * phase)
    d = f[:, None] - beats[None, :]
    channels[:, 2] = np.exp(-(d * d) / (2.0 * PULSE_SIGMA_FRAMES**2)).max(axis=1) if n_frames else 0.0
    top = env.max() if n_frames else 0.0
    if np.isfinite(top) and top > 0:
        channels[:, 3] = np.clip(env / top, 0.0, 1.0)
    return BeatSignal(channels, np.ones(n_frames), beats)


def motion_energy(joints: ArrayLike) -> NDArray[np.float64]:
    """Rule 5 (motion): the mean joint speed per frame, m/frame, the last value repeated; (T,)."""
    j = np.asarray(joints, dtype=np.float64)
    if j.ndim != 3 or j.shape[-1] != 3:
        raise ValueError(f"joints must be (T, J, 3), got shape {j.shape}")
    if len(j) < 2:
        return np.zeros(len(j))
    v = np.linalg.norm(np.diff(j, axis=0), axis=-1).mean(axis=1)  # the velocity of kinematic_beats
    return np.append(v, v[-1])


def motion_beat_signal(joints: ArrayLike) -> BeatSignal:
    """Rule 5 (motion): the beat signal of a dance take from its kinematic beats (and their click energy)."""
    from amd.eval.metrics import kinematic_beats  # Bailando's calc_db; eval imports core, not the reverse

    n = len(np.asarray(joints))
    beats = kinematic_beats(joints) if n >= 2 else np.zeros(0)
    return beat_channels(beats, gaussian_smooth(click_energy(beats, n), ENVELOPE_SIGMA_FRAMES), n)


def music_beat_signal(
    beat_times: ArrayLike, onset_strength_20fps: ArrayLike, n_frames: int, downbeats: ArrayLike | None = None
) -> BeatSignal:
    """Rule 5 (music): the beat signal of an analysed track (times in seconds, onset strength at 20 fps)."""
    times = np.asarray(beat_times, dtype=np.float64).ravel()
    if downbeats is not None:
        times = np.concatenate([times, np.asarray(downbeats, dtype=np.float64).ravel()])
    onset = np.asarray(onset_strength_20fps, dtype=np.float64).ravel()[:n_frames]
    energy = np.zeros(max(n_frames, 0))
    energy[: len(onset)] = np.where(np.isfinite(onset) & (onset > 0), onset, 0.0)
    return beat_channels(times * FPS, gaussian_smooth(energy, ENVELOPE_SIGMA_FRAMES), n_frames)


def random_beat_frames(tempo: float, n_frames: int, seed: int) -> NDArray[np.float64]:
    """Rule 5 (random control): the beat positions, in frames."""
    if not (math.isfinite(tempo) and tempo > 0):
        raise ValueError(f"tempo must be a positive number of beats per minute, got {tempo!r}")
    period = 60.0 * FPS / tempo
    u = (float(noise.bits(seed, RANDOM_TRACK_SEGMENT, 0, 1)[0]) + 1.0) / noise.TWO_POW_32
    offset = period * u
    count = max(math.ceil((n_frames - offset) / period), 0) + 2  # K + 1 beats, k = 0 .. K
    jitter = noise.normals(seed, RANDOM_TRACK_SEGMENT, 1, count).astype(np.float64) * RANDOM_JITTER_FRAMES
    jitter = np.clip(jitter, -period / 4, period / 4)
    return offset - period + np.arange(count) * period + jitter


def click_energy(beat_frames: ArrayLike, n_frames: int) -> NDArray[np.float64]:
    """A click track's onset strength: 1 on the nearest frame of each beat inside [0, n_frames), else 0."""
    e = np.zeros(n_frames)
    for b in np.asarray(beat_frames, dtype=np.float64).ravel():
        i = int(np.floor(b + 0.5))
        if 0 <= i < n_frames:
            e[i] = 1.0
    return e


def random_beat_track(tempo: float, n_frames: int, seed: int, envelope: ArrayLike | None = None) -> BeatSignal:
    """Rule 5 (random control): beats at `tempo` BPM, random phase and jitter, deterministic in `seed`.

    envelope: optional onset strength at 20 fps (smoothed as the music's); by default a click track's.
    """
    beats = random_beat_frames(tempo, n_frames, seed)
    onset = click_energy(beats, n_frames) if envelope is None else envelope
    return music_beat_signal(beats / FPS, onset, n_frames)


# ----------------------------------------------------------------------------- evaluation conditions (rule 7)

CONDITIONS = ("music", "masked", "random")


def control_signals(music: BeatSignal, seed: int) -> dict[str, BeatSignal]:
    """Rule 7: the music signal and its two controls, keyed by CONDITIONS. music needs a tempo (mask 1)."""
    n = len(music.mask)
    if music.tempo_bpm <= 0:
        raise ValueError("the music signal has no tempo (fewer than 2 beats): no random control can match it")
    masked = BeatSignal(np.zeros((n, N_CHANNELS)), np.zeros(n), np.zeros(0))
    random = beat_channels(random_beat_frames(music.tempo_bpm, n, seed), music.channels[:, 3], n)
    return {"music": music, "masked": masked, "random": random}


def beat_alignment(clips: list[ArrayLike], music_beats: list[ArrayLike]) -> dict[str, float]:
    """Rule 7: Bailando's Beat Align Score of each clip's kinematic beats against its music beats (frames),
    as {"bas": mean, "ci95": 95% half-width over clips, "n": clips}."""
    from amd.eval.metrics import beat_align_score, kinematic_beats, mean_ci95

    if len(clips) != len(music_beats) or not clips:
        raise ValueError(f"need one music beat list per clip, got {len(clips)} clips, {len(music_beats)} lists")
    scores = [beat_align_score(mb, kinematic_beats(c)) for c, mb in zip(clips, music_beats, strict=True)]
    mean, half = mean_ci95(scores)
    return {"bas": mean, "ci95": half, "n": float(len(scores))}


# ----------------------------------------------------------------------------- synthetic tracks (rule 6)


@dataclass(frozen=True)
class Track:
    """What /api/music/analyze returns for a track: tempo (BPM), beat and downbeat times (s), onset at 20 fps."""

    tempo: float
    beat_times: NDArray[np.float64]
    downbeats: NDArray[np.float64]
    onset_strength: NDArray[np.float64]

    def signal(self, n_frames: int | None = None) -> BeatSignal:
        n = len(self.onset_strength) if n_frames is None else n_frames
        return music_beat_signal(self.beat_times, self.onset_strength, n, self.downbeats)


def click_track(tempo: float, n_frames: int, first_beat_s: float = 0.0, beats_per_bar: int = 4) -> Track:
    """A click every 60 / tempo seconds from `first_beat_s`, a downbeat every `beats_per_bar` clicks, and the
    onset strength of the clicks (`click_energy`): the analysis of a perfect tracker."""
    if not (math.isfinite(tempo) and tempo > 0):
        raise ValueError(f"tempo must be positive, got {tempo!r}")
    times = np.arange(first_beat_s, n_frames / FPS, 60.0 / tempo)
    return Track(float(tempo), times, times[::beats_per_bar].copy(), click_energy(times * FPS, n_frames))


def real_style_track(tempo: float, n_frames: int, seed: int, beats_per_bar: int = 4) -> Track:
    """A track shaped like real music: the tempo drifts ±3% (one slow sine over the track), off-beats swing
    late by 4% of a beat, downbeats are accented (onset 1.0, other beats 0.6), and the onset strength has
    seeded noise (uniform 0..0.25 from amd.core.noise at (seed, RANDOM_TRACK_SEGMENT, 2)) between beats."""
    if not (math.isfinite(tempo) and tempo > 0):
        raise ValueError(f"tempo must be positive, got {tempo!r}")
    duration = n_frames / FPS
    times: list[float] = []
    t, k = 0.1, 0
    while t < duration:
        swing = 0.04 * 60.0 / tempo if k % 2 else 0.0
        times.append(t + swing)
        local = tempo * (1.0 + 0.03 * math.sin(2.0 * math.pi * t / max(duration, 1e-9)))
        t += 60.0 / local
        k += 1
    beat_times = np.asarray(times)
    u = (noise.bits(seed, RANDOM_TRACK_SEGMENT, 2, n_frames).astype(np.float64) + 1.0) / noise.TWO_POW_32
    onset = 0.25 * u
    for i, bt in enumerate(beat_times):
        f = int(np.floor(bt * FPS + 0.5))
        if 0 <= f < n_frames:
            onset[f] = 1.0 if i % beats_per_bar == 0 else 0.6
    return Track(float(tempo), beat_times, beat_times[::beats_per_bar].copy(), onset)


# ----------------------------------------------------------------------------- vectors for the port


def _r(a: ArrayLike) -> list:
    return np.round(np.asarray(a, dtype=np.float64), VECTORS_DECIMALS).ravel().tolist()


def _music_case(name: str, beat_times, onset, n_frames: int, downbeats=None) -> dict:
    beat_times = np.round(np.asarray(beat_times, dtype=np.float64), 6)
    onset = np.round(np.asarray(onset, dtype=np.float64), 6)
    db = None if downbeats is None else np.round(np.asarray(downbeats, dtype=np.float64), 6)
    s = music_beat_signal(beat_times, onset, n_frames, db)
    return {
        "name": name,
        "beat_times": beat_times.tolist(),
        "downbeats": None if db is None else db.tolist(),
        "onset_strength": onset.tolist(),
        "n_frames": n_frames,
        "beats": _r(s.beats),
        "tempo_bpm": round(s.tempo_bpm, VECTORS_DECIMALS),
        "channels": _r(s.channels),
        "mask": _r(s.mask),
    }


def _synthetic_dance(n: int = 160, period: float = 16.0) -> np.ndarray:
    """22 joints swinging with speed minima every `period` frames, at period / 2 + k period (the tests' periodic
    motion). The half-frame shift puts each zero of the speed on a frame, so each minimum is strict."""
    t = np.arange(n, dtype=np.float64) - 0.5
    joints = np.zeros((n, 22, 3))
    amp = 0.05 + 0.01 * np.arange(22)
    joints[:, :, 0] = amp[None, :] * np.sin(2.0 * np.pi * t / (2.0 * period))[:, None]
    joints[:, :, 1] = 1.0
    return joints


def vectors_doc() -> dict:
    """testdata/beats.json: music-side cases, channel-builder cases and smoothing cases."""
    click = click_track(120.0, 120, first_beat_s=0.23)
    real = real_style_track(100.0, 200, seed=3)
    long_onset = np.round(0.5 + 0.5 * np.sin(0.7 * np.arange(80)), 6)
    music = [
        _music_case("click 120 BPM from 0.23 s, downbeats every 4", click.beat_times, click.onset_strength, 120,
                    click.downbeats),
        _music_case("real-style 100 BPM, drift and swing, seed 3", real.beat_times, real.onset_strength, 200,
                    real.downbeats),
        _music_case("unsorted beats, a duplicate, beats outside the clip, onset longer than the clip",
                    [1.9, 0.5, 0.5, -0.2, 1.02, 2.6, 1.5], long_onset, 50),
        _music_case("downbeats the tracker missed are merged, onset shorter than the clip, negative onset",
                    [0.4, 0.9, 1.4], [0.2, -0.3, 0.8, 1.1], 40, [0.41, 1.9]),
        _music_case("one beat: no tempo, mask 0", [0.5], [0.1, 0.4, 0.2], 20),
        _music_case("no beats", [], [0.3] * 10, 10),
        _music_case("silent track: beats, zero onset", [0.1, 0.6, 1.1], [0.0] * 30, 30),
        _music_case("zero frames", [0.1, 0.6], [], 0),
    ]  # fmt: skip
    dance = _synthetic_dance()
    m = motion_beat_signal(dance)
    env = np.round(gaussian_smooth(motion_energy(dance), ENVELOPE_SIGMA_FRAMES), 9)
    builder = [
        {
            "name": "kinematic beats of a synthetic periodic dance (integer beats)",
            "beat_frames": m.beats.tolist(),
            "envelope": env.tolist(),
            "n_frames": len(env),
            "beats": _r(beat_channels(m.beats, env, len(env)).beats),
            "channels": _r(beat_channels(m.beats, env, len(env)).channels),
            "mask": _r(beat_channels(m.beats, env, len(env)).mask),
        }
    ]
    from amd.eval.metrics import BEAT_ALIGN_SIGMA, KINEMATIC_BEAT_SIGMA, beat_align_score, kinematic_beats

    kinematic = []
    u = (noise.bits(9, RANDOM_TRACK_SEGMENT, 3, 60 * 22 * 3).astype(np.float64) + 1.0) / noise.TWO_POW_32
    for name, joints in (
        ("synthetic periodic dance, minima every 16 frames", _synthetic_dance()),
        ("periodic dance of 60 frames with seeded jitter", _synthetic_dance(60, 10.0) + 0.004 * u.reshape(60, 22, 3)),
        ("still pose: no strict minimum", np.ones((12, 22, 3))),
        ("one frame", np.zeros((1, 22, 3))),
    ):
        j = np.round(joints, 6)
        kinematic.append({"name": name, "n_frames": len(j), "joints": j.ravel().tolist(),
                          "beats": [int(b) for b in kinematic_beats(j)]})  # fmt: skip
    align = []
    for name, mb, db in (
        ("music beats between dance beats", [3.5, 20.25, 41.0, 60.9], [4, 19, 37, 44, 61]),
        ("exact hits", [8.0, 16.0], [8, 16, 24]),
        ("no dance beats", [8.0], []),
        ("no music beats", [], [8, 16]),
    ):
        align.append({"name": name, "music_beats": mb, "dance_beats": db, "bas": round(beat_align_score(mb, db), 12)})
    smooth = []
    for name, x, sigma in (
        ("impulse, sigma 5", [0.0] * 12 + [1.0] + [0.0] * 12, 5.0),
        ("shorter than the radius (repeated reflection), sigma 5", [1.0, 3.0, -2.0], 5.0),
        ("ramp, sigma 1.3", list(range(9)), 1.3),
        ("empty", [], 5.0),
    ):
        smooth.append({"name": name, "x": list(map(float, x)), "sigma": sigma, "y": _r(gaussian_smooth(x, sigma))})
    return {
        "contract": "model_export/amd/core/beats.py",
        "tolerance": VECTORS_TOLERANCE,
        "constants": {
            "fps": FPS,
            "n_channels": N_CHANNELS,
            "min_beats": MIN_BEATS,
            "min_beat_gap_frames": MIN_BEAT_GAP_FRAMES,
            "pulse_sigma_frames": PULSE_SIGMA_FRAMES,
            "envelope_sigma_frames": ENVELOPE_SIGMA_FRAMES,
            "smooth_truncate": SMOOTH_TRUNCATE,
            "kinematic_beat_sigma": KINEMATIC_BEAT_SIGMA,
            "beat_align_sigma": BEAT_ALIGN_SIGMA,
        },
        "kinematic": kinematic,
        "align": align,
        "music": music,
        "builder": builder,
        "smooth": smooth,
    }


def write_beat_vectors(out: Path) -> Path:
    """Write testdata/beats.json (fixed constants only, no corpus)."""
    path = out / "beats.json"
    path.write_text(json.dumps(vectors_doc(), separators=(",", ":")) + "\n")
    return path
