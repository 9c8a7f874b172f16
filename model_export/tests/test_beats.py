"""The beat signal (amd.core.beats): one definition for dance motion and for music."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from amd.core import beats
from amd.core.skeleton import FPS
from amd.eval.metrics import beat_align_score, kinematic_beats
from amd.model.denoiser import DenoiserConfig
from scipy.ndimage import gaussian_filter1d
from scipy.signal import argrelextrema

TESTDATA = Path(__file__).resolve().parents[2] / "testdata" / "beats.json"


def _phase(signal: beats.BeatSignal) -> np.ndarray:
    """The phase in [0, 1) read back from the sin/cos channels."""
    return np.mod(np.arctan2(signal.channels[:, 0], signal.channels[:, 1]) / (2 * np.pi), 1.0)


def _maxima(x: np.ndarray) -> np.ndarray:
    return argrelextrema(x, np.greater)[0]


def test_the_signal_fills_the_denoisers_reserved_slot() -> None:
    s = beats.click_track(120.0, 60).signal()
    assert beats.N_CHANNELS == DenoiserConfig().n_music
    assert s.channels.shape == (60, DenoiserConfig().n_music) and s.mask.shape == (60,)
    assert np.all(s.mask == 1.0)
    assert np.all(np.abs(s.channels) <= 1.0) and np.all(s.channels[:, 2:] >= 0.0)


@pytest.mark.parametrize("x, sigma", [(np.random.default_rng(0).normal(size=300), 5.0), ([1.0, 3.0, -2.0], 5.0),
                                      (np.arange(9.0), 1.3), ([2.0], 5.0)])  # fmt: skip
def test_gaussian_smooth_is_scipys_gaussian_filter1d(x, sigma) -> None:
    want = gaussian_filter1d(np.asarray(x, dtype=np.float64), sigma)
    np.testing.assert_allclose(beats.gaussian_smooth(x, sigma), want, rtol=0, atol=1e-12)


def test_periodic_motion_has_beats_at_its_period_and_a_linear_phase() -> None:
    period = 16.0
    joints = beats._synthetic_dance(n=200, period=period)  # speed |cos(pi t / 16)|: minima at 8 + 16 k
    s = beats.motion_beat_signal(joints)
    np.testing.assert_array_equal(s.beats, kinematic_beats(joints))  # the metric's beats, not a copy of them
    np.testing.assert_array_equal(s.beats, np.arange(8, 200, 16))
    assert s.tempo_bpm == pytest.approx(60 * FPS / period)
    phase = _phase(s)
    step = np.mod(np.diff(phase), 1.0)  # unwrapped across the beats
    np.testing.assert_allclose(step, 1.0 / period, atol=1e-9)  # linear everywhere, extrapolated ends included
    np.testing.assert_allclose(s.channels[s.beats.astype(int), 1], 1.0, atol=1e-12)  # phase 0 on every beat
    assert np.all(s.channels[s.beats.astype(int), 2] == 1.0)  # the pulse peaks on the beats
    # The accent peaks on the beats as a track's onsets do (rule 5: the beats' click energy, not the speed,
    # which has its minima there), and is the smoothed click track of those beats.
    accent = s.channels[:, 3]
    inner = s.beats[1:-1].astype(int)
    assert accent[inner].min() > accent[inner + 8].max()
    want = beats.gaussian_smooth(beats.click_energy(s.beats, len(joints)), beats.ENVELOPE_SIGMA_FRAMES)
    np.testing.assert_allclose(accent, want / want.max(), atol=1e-12)


def test_phase_between_irregular_beats_runs_zero_to_one_and_extrapolates() -> None:
    s = beats.beat_channels([10.0, 14.0, 30.0], np.ones(40), 40)
    phase = _phase(s)
    np.testing.assert_allclose(phase[10:14], (np.arange(10, 14) - 10) / 4.0, atol=1e-12)
    np.testing.assert_allclose(phase[14:30], (np.arange(14, 30) - 14) / 16.0, atol=1e-12)
    np.testing.assert_allclose(phase[:10], np.mod((np.arange(10) - 10) / 4.0, 1.0), atol=1e-12)  # interval 0
    np.testing.assert_allclose(phase[30:], np.mod((np.arange(30, 40) - 30) / 16.0, 1.0), atol=1e-12)  # last
    np.testing.assert_allclose(s.channels[:, 3], 1.0)


def test_a_click_tracks_signal_peaks_at_the_clicks() -> None:
    for tempo, first in ((120.0, 0.25), (60.0, 0.5)):
        track = beats.click_track(tempo, 200, first_beat_s=first)
        s = track.signal()
        clicks = np.round(track.beat_times * FPS).astype(int)
        np.testing.assert_array_equal(_maxima(s.channels[:, 2]), clicks[(clicks > 0) & (clicks < 199)])
        np.testing.assert_allclose(s.channels[clicks, 1], 1.0, atol=1e-12)  # phase 0: cos 1 on every click
        if tempo == 60.0:  # 20 frames apart the σ = 5 envelope resolves each click too
            np.testing.assert_array_equal(_maxima(s.channels[:, 3]), clicks)
        # A kinematic beat on every click aligns perfectly under Bailando's score.
        assert beat_align_score(s.beats, clicks) == pytest.approx(1.0)


def test_downbeats_merge_into_the_beats() -> None:
    s = beats.music_beat_signal([0.5, 1.0, 1.5], np.zeros(60), 60, downbeats=[0.5, 2.0, 0.51])
    np.testing.assert_allclose(s.beats, [10.0, 20.0, 30.0, 40.0])  # 0.51 s is 0.2 frames from 0.5 s: one beat
    assert np.all(s.channels[:, 3] == 0.0)  # a silent track: no accent, but the beats still set the phase
    assert np.all(s.mask == 1.0)


@pytest.mark.parametrize("times", [[], [0.7]])
def test_no_beat_gives_a_silent_masked_slot(times) -> None:
    s = beats.music_beat_signal(times, np.ones(30), 30)
    assert s.channels.shape == (30, 4)
    assert np.all(s.channels == 0.0) and np.all(s.mask == 0.0)
    still = np.zeros((50, 22, 3))
    m = beats.motion_beat_signal(still)
    assert len(m.beats) == 0 and np.all(m.channels == 0.0) and np.all(m.mask == 0.0)
    with pytest.raises(ValueError):
        beats.music_beat_signal([0.1, float("nan")], np.ones(10), 10)


def test_random_track_is_seeded_at_the_tempo_and_covers_the_clip() -> None:
    tempo, n = 96.0, 300
    a = beats.random_beat_track(tempo, n, seed=7)
    b = beats.random_beat_track(tempo, n, seed=7)
    c = beats.random_beat_track(tempo, n, seed=8)
    np.testing.assert_array_equal(a.channels, b.channels)
    np.testing.assert_array_equal(a.beats, b.beats)
    assert not np.allclose(a.beats[: len(c.beats)], c.beats[: len(a.beats)])
    period = 60 * FPS / tempo
    assert a.beats[0] <= 0 and a.beats[-1] >= n - 1  # no frame's phase comes from extrapolation
    gaps = np.diff(a.beats)
    assert np.all(gaps >= period / 2) and np.all(gaps <= 1.5 * period)
    assert a.tempo_bpm == pytest.approx(tempo, rel=0.1)
    assert np.all(a.mask == 1.0)
    # Phases spread over seeds: the control is not locked to any track's phase.
    firsts = [np.mod(beats.random_beat_frames(tempo, n, s)[1], period) for s in range(40)]
    assert np.ptp(firsts) > 0.6 * period
    with pytest.raises(ValueError):
        beats.random_beat_track(0.0, n, seed=1)


def test_real_style_track_is_seeded_and_near_its_tempo() -> None:
    t1, t2 = beats.real_style_track(110.0, 400, seed=2), beats.real_style_track(110.0, 400, seed=2)
    np.testing.assert_array_equal(t1.onset_strength, t2.onset_strength)
    s = t1.signal()
    assert s.tempo_bpm == pytest.approx(110.0, rel=0.08)
    assert np.all(s.mask == 1.0)


def test_controls_differ_from_the_music_only_where_they_should() -> None:
    track = beats.real_style_track(120.0, 240, seed=5)
    music = track.signal()
    c = beats.control_signals(music, seed=1)
    assert tuple(c) == beats.CONDITIONS and c["music"] is music
    assert np.all(c["masked"].channels == 0.0) and np.all(c["masked"].mask == 0.0)
    np.testing.assert_array_equal(c["random"].channels[:, 3], music.channels[:, 3])  # same accents
    assert c["random"].tempo_bpm == pytest.approx(music.tempo_bpm, rel=0.15)
    assert not np.allclose(c["random"].channels[:, :3], music.channels[:, :3])
    with pytest.raises(ValueError):
        beats.control_signals(beats.music_beat_signal([], np.zeros(10), 10), seed=1)


def test_beat_alignment_scores_clips_against_the_music_beats() -> None:
    period = 16.0
    clip = beats._synthetic_dance(n=200, period=period)  # kinematic beats at 8 + 16 k
    on = np.arange(8.0, 200.0, 16.0)
    off = on + 8.0  # half a period away: exp(-64 / 18)
    r = beats.beat_alignment([clip, clip], [on, on])
    assert r == {"bas": pytest.approx(1.0), "ci95": pytest.approx(0.0), "n": 2.0}
    r = beats.beat_alignment([clip, clip], [on, off])
    assert r["bas"] == pytest.approx((1.0 + np.exp(-64 / 18)) / 2)
    assert r["ci95"] > 0
    with pytest.raises(ValueError):
        beats.beat_alignment([clip], [on, off])


def test_vectors_file_is_what_the_reference_writes() -> None:
    doc = json.loads(TESTDATA.read_text())
    assert doc == json.loads(json.dumps(beats.vectors_doc()))


def test_a_cmu_dance_take_has_beats_at_a_plausible_tempo() -> None:
    from amd.data.prepare import load_prepared, prepare

    index, _, joints, _, _ = load_prepared(prepare(quiet=True))
    take = next(t for t in index["takes"] if t["id"] == "cmu-dance/60_10")  # salsa, test split, 399 frames
    a, b = take["joint_range"]
    clip = joints[a:b]
    s = beats.motion_beat_signal(clip)
    print(f"cmu-dance/60_10: {len(s.beats)} kinematic beats over {len(clip) / FPS:.1f} s, "
          f"tempo {s.tempo_bpm:.1f} BPM (median interval)")  # fmt: skip
    assert len(s.beats) >= 8
    # Kinematic beats with Bailando's σ = 5 frames at 20 fps are pauses in the steps, about one per salsa bar
    # (salsa music runs 150-220 BPM, 4 beats a bar): between 20 and 120 per minute is plausible.
    assert 20.0 <= s.tempo_bpm <= 120.0
    gaps = np.diff(s.beats)
    assert gaps.std() / gaps.mean() < 0.6  # a rhythm, not scattered minima
    assert np.all(s.mask == 1.0)
    # The accent is the same smoothing of the same speed kinematic_beats reads: its minima are those beats.
    env = beats.gaussian_smooth(beats.motion_energy(clip), beats.ENVELOPE_SIGMA_FRAMES)
    minima = argrelextrema(env[:-1], np.less)[0]
    np.testing.assert_array_equal(minima, s.beats)
    # The random control of this take scores near chance against the take's own beats (1 by construction).
    rand = [beats.control_signals(s, seed)["random"].beats for seed in range(10)]
    chance = beats.beat_alignment([clip] * 10, rand)
    print(f"cmu-dance/60_10 against random tracks of its tempo: BAS {chance['bas']:.3f} ± {chance['ci95']:.3f}")
    assert beats.beat_alignment([clip], [s.beats])["bas"] == pytest.approx(1.0)
    assert chance["bas"] + chance["ci95"] < 0.5
