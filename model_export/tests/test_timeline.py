"""The timeline contract (amd.core.timeline) on the toy model of its vectors, and sample_batch against sample."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from amd.core import timeline as tl
from amd.core.music import music_signal, music_window
from amd.core.sampler import sample, sample_batch
from amd.vectors import (
    TIMELINE_TOY_SHAPE,
    _softsign,
    _timeline_doc,
    _toy_music,
    _toy_prev,
    _toy_texts,
    timeline_toy_denoiser,
)

TESTDATA = Path(__file__).resolve().parents[2] / "testdata"
SHAPE = TIMELINE_TOY_SHAPE
SAMPLING = tl.Sampling(steps=4, eta=0.5, w=2.5, variant="ddim")
H = tl.SEAM_HALF


def spec(*blocks: tuple[str, float, int], modes: list[str]) -> dict:
    return {"blocks": [{"prompt": p, "duration_s": d, "seed": s} for p, d, s in blocks], "modes": modes}


def texts_for(*specs: dict) -> dict[str, np.ndarray]:
    strings = sorted({t for s in specs for t in tl.texts_needed(s)})
    return {t: np.sin(1.3 * (k + 1) + 0.7 * np.arange(4)) for k, t in enumerate(strings)}


def run(s: dict, **kw) -> tl.Timeline:
    texts = kw.pop("texts", None) or texts_for(s)
    return tl.generate_timeline(timeline_toy_denoiser, SHAPE, kw.pop("sampling", SAMPLING), s, texts, **kw)


FIVE = spec(("walk", 2.0, 1), ("run", 2.2, 2), ("wave", 2.0, 3), ("jump", 2.4, 4), ("sit", 2.2, 5), modes=["AMD"] * 4)


def with_modes(s: dict, modes: list[str]) -> dict:
    return {**s, "modes": modes}


def independent(t: tl.Timeline) -> np.ndarray:
    return np.concatenate(t.raw)


# ----------------------------------------------------------------------------- sample_batch


def _itemwise_model(c: np.ndarray):
    """Item b depends only on x[b] (and its own constant), so sample_batch must match sample exactly."""

    def batch(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        return _softsign(0.9 * x + 0.1 * t / 1000), _softsign(0.9 * x + 0.3 * c + 0.1 * t / 1000)

    def one(b: int):
        return lambda x, t: (_softsign(0.9 * x + 0.1 * t / 1000), _softsign(0.9 * x + 0.3 * c[b] + 0.1 * t / 1000))

    return batch, one


CASES = [("ddim", 0.0, False), ("ddim", 1.0, False), ("renoise", 0.0, False), ("ddim", 0.5, True)]


@pytest.mark.parametrize(("variant", "eta", "inpaint"), CASES)
def test_sample_batch_item_b_equals_sample_with_seed_b_exactly(variant, eta, inpaint):
    b, shape = 3, (12, 5)
    c = np.sin(np.arange(b * 60, dtype=np.float64)).reshape(b, *shape)
    batch, one = _itemwise_model(c)
    seeds, segments = [7, 0, 4294967295], [0, 3, 65536]
    known = np.cos(np.arange(b * 60, dtype=np.float64)).reshape(b, *shape) if inpaint else None
    mask = (
        (np.arange(12)[None, :, None] < np.array([3, 6, 0])[:, None, None]) * np.ones((b, *shape)) if inpaint else None
    )
    got = sample_batch(batch, (b, *shape), 6, eta, 2.5, seeds, segments, variant, known, mask)
    for i in range(b):
        want = sample(one(i), shape, 6, eta, 2.5, seeds[i], segments[i], variant,
                      None if known is None else known[i], None if mask is None else mask[i])  # fmt: skip
        assert np.array_equal(got[i], want), i


def test_sample_batch_needs_one_seed_and_segment_per_item():
    batch, _ = _itemwise_model(np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="one seed and one segment per item"):
        sample_batch(batch, (2, 4, 2), 2, 0.0, 1.0, [1], [0, 1])


# ----------------------------------------------------------------------------- modes


def test_units_join_j_blocks_and_key_noise_by_first_block():
    s = spec(("a", 2.0, 10), ("b", 2.0, 11), ("c", 2.0, 12), ("d", 2.0, 13), modes=["J", "AMD", "F"])
    units = tl.plan_units(s, SHAPE)
    assert [(u.first, u.last, u.frames, u.seed, u.segment, u.mode) for u in units] == [
        (0, 1, 80, 10, 0, None),
        (2, 2, 40, 12, 2, "AMD"),
        (3, 3, 40, 13, 3, "F"),
    ]
    assert units[0].text == "a, then b"
    assert tl.texts_needed(s) == ["a", "b", "c", "d", "a, then b", "c, then d"]


def test_j_past_max_frames_is_refused_naming_the_blocks():
    s = spec(("a", 2.0, 1), ("b", 2.0, 1), ("c", 2.4, 1), ("d", 2.0, 1), modes=["AMD", "J", "J"])
    with pytest.raises(tl.GenerationError, match=r"blocks 2-4 joined by J last 6\.4 s \(128 frames\).*96") as e:
        tl.plan_units(s, SHAPE)
    assert e.value.code == "j_too_long"


@pytest.mark.parametrize(
    ("s", "match"),
    [
        (spec(("a", 2.0, 1), ("b", 2.0, 1), modes=["X"]), "seam 1 has mode 'X'"),
        (spec(("a", 2.0, 1), ("b", 2.0, 1), modes=[]), "2 blocks need 1 seam modes"),
        (spec(("a", 2.1, 1), modes=[]), "block 1 lasts 2.1 s"),
        (spec(("a", 5.0, 1), modes=[]), "block 1 lasts 5.0 s .100 frames.: the model takes 12..96"),
    ],
)
def test_specs_the_model_cannot_take_are_refused(s, match):
    with pytest.raises(tl.GenerationError, match=match) as e:
        tl.plan_units(s, SHAPE)
    assert e.value.code == "invalid_spec"


def test_j_is_one_generation_of_the_joined_text_without_previous_motion():
    s = spec(("a", 2.0, 3), ("b", 2.2, 4), modes=["J"])
    t = run(s)
    assert len(t.raw) == 1 and t.raw[0].shape == (84, 6)
    assert t.segments == [{"prompt": "a", "start": 0, "end": 40}, {"prompt": "b", "start": 40, "end": 84}]
    texts = texts_for(s)
    one = run(spec(("a, then b", 4.2, 3), modes=[]), texts=texts)  # the same unit spelled as one block
    assert np.array_equal(one.clip, t.clip)


def test_amd_seam_bridges_only_the_new_head():
    t = run(FIVE)
    raw = independent(t)
    b = tl.SEAM_BRIDGE_FRAMES
    for s in tl.unit_starts(t.units)[1:]:
        assert np.array_equal(t.clip[s : s + b], tl.seam_blend(t.clip[s - 3 : s], raw[s : s + b + 2]))
    changed = np.flatnonzero(np.abs(t.clip - raw).max(axis=1))
    heads = {s + k for s in tl.unit_starts(t.units)[1:] for k in range(b)}
    assert set(changed) <= heads


def test_seam_blend_keeps_a_straight_line_and_bridges_a_jump_smoothly():
    b = tl.SEAM_BRIDGE_FRAMES
    line = 0.3 * np.arange(3 + b + 2, dtype=np.float64)[:, None] * np.ones((1, 4)) - 1.0
    assert np.allclose(tl.seam_blend(line[:3], line[3:]), line[3 : 3 + b], atol=1e-12)
    # a jump of 1 between a resting previous motion and a resting head: the third difference of the seam
    # (2 unbridged) stays that of the quintic, 60 / (B + 1)^3 at most
    jump = np.concatenate([np.zeros((3, 1)), np.ones((b + 2, 1))])
    bridged = jump.copy()
    bridged[3 : 3 + b] = tl.seam_blend(jump[:3], jump[3:])
    assert np.abs(np.diff(jump, n=3, axis=0)).max() == 2.0
    assert np.abs(np.diff(bridged, n=3, axis=0)).max() < 60 / (b + 1) ** 3
    assert np.all(np.diff(bridged[:, 0]) >= 0)  # no overshoot
    # one frame before: it rests there (velocity and acceleration 0), two frames: no acceleration
    moving = np.arange(3, dtype=np.float64)[:, None]
    assert np.allclose(tl.seam_blend(moving[-1:], jump[3:]), tl.seam_blend(np.full((3, 1), 2.0), jump[3:]))
    assert np.allclose(tl.seam_blend(moving[-2:], jump[3:]), tl.seam_blend(moving, jump[3:]))  # a line: a0 = 0
    with pytest.raises(ValueError, match=">= 3 after"):
        tl.seam_blend(moving, jump[3:5])  # two frames: nothing to bridge


def test_f_bridge_edges_join_the_window_to_both_sides_and_touch_nothing_else():
    b, s, hf = tl.SEAM_BRIDGE_FRAMES, 30, 10
    line = 0.1 * np.arange(60, dtype=np.float64)[:, None] * np.ones((1, 3))
    kept = line.copy()
    tl.f_bridge_edges(kept, s, hf, 60)
    assert np.allclose(kept, line, atol=1e-12)  # a straight line through the window stays one
    # a window pasted one unit too high: each edge jumps by 1; bridged, both edges are quintics
    clip = np.zeros((60, 1))
    clip[s - hf : s + hf] = 1.0
    bridged = clip.copy()
    tl.f_bridge_edges(bridged, s, hf, 60)
    assert np.array_equal(bridged[: s - hf], clip[: s - hf]) and np.array_equal(bridged[s + hf :], clip[s + hf :])
    assert np.array_equal(bridged[s - hf + b : s + hf - b], clip[s - hf + b : s + hf - b])  # the middle: the pass
    assert np.abs(np.diff(bridged, n=3, axis=0)).max() < 60 / (b + 1) ** 3
    assert np.allclose(bridged[s - hf : s + hf, 0], bridged[s - hf : s + hf, 0][::-1])  # the two edges mirror
    # a window of 8 frames: 3 bridged at each edge, so neither bridge reads the other's frames
    short = clip.copy()
    short[s - hf : s + hf] = 0.0
    short[s - 4 : s + 4] = 1.0
    tl.f_bridge_edges(short, s, 4, 60)
    assert np.array_equal(short[s - 1 : s + 1], [[1.0], [1.0]]) and 0 < short[s - 4, 0] < short[s - 2, 0] < 1
    # the frames after the window come from unit u only: past its end (here 1 frame after the window) nothing is read
    x = clip.copy()
    x[s + hf :, 0] = 0.1 * np.arange(60 - s - hf)
    y = x.copy()
    y[s + hf + 1 :] = 5.0
    tl.f_bridge_edges(x, s, hf, s + hf + 1)
    tl.f_bridge_edges(y, s, hf, s + hf + 1)
    assert np.array_equal(x[: s + hf + 1], y[: s + hf + 1])
    # a window starting 2 frames into the clip (a first block of 12 frames, hf 10): bridged from those 2
    early = np.zeros((60, 1))
    early[2:22] = 1.0
    tl.f_bridge_edges(early, 12, 10, 60)
    assert np.array_equal(early[:2], [[0.0], [0.0]]) and 0 < early[2, 0] < early[4, 0] < 1
    one = clip.copy()
    tl.f_bridge_edges(one, s, 1, 60)  # a window of 2 frames: nothing to bridge
    assert np.array_equal(one, clip)


def test_amd_segments_are_conditioned_on_the_previous_raw_segment():
    t = run(FIVE)
    indep = run(with_modes(FIVE, ["I"] * 4))
    assert np.array_equal(t.raw[0], indep.raw[0])
    assert np.abs(t.raw[1] - indep.raw[1]).max() > 1e-3  # same seed and text, but previous motion and text
    motion, mask, text_prev, _ = tl.conditioning(FIVE, t.units, 1, t.raw[0], None, texts_for(FIVE), SHAPE)
    assert np.array_equal(mask, np.ones(SHAPE.prev_frames)) and np.array_equal(motion, t.raw[0][-SHAPE.prev_frames :])
    assert np.array_equal(text_prev, texts_for(FIVE)["walk"])


def test_i_replaces_the_seam_window_by_a_straight_line():
    t = run(with_modes(FIVE, ["AMD", "I", "AMD", "AMD"]))
    s = tl.unit_starts(t.units)[2]
    a, b = t.clip[s - H - 1], t.clip[s + H]
    for k in range(2 * H):
        f = (k + 1) / (2 * H + 1)
        assert np.allclose(t.clip[s - H + k], (1 - f) * a + f * b, atol=1e-12)
    assert np.array_equal(t.raw[2], run(with_modes(FIVE, ["I"] * 4)).raw[2])  # independent of block 2


def test_f_changes_only_its_window_of_ten_percent_around_the_seam():
    t = run(with_modes(FIVE, ["I", "I", "F", "I"]))
    ref = run(with_modes(FIVE, ["I"] * 4))  # the same raw segments, I at every seam
    assert all(np.array_equal(a, b) for a, b in zip(t.raw, ref.raw, strict=True))
    s = tl.unit_starts(t.units)[3]
    hf = tl.f_half_window(t.units[2].frames, t.units[3].frames)
    assert hf == (40 + 48 + 10) // 20 == 4  # 8 frames = 9 % of the 88 frames either side
    raw = independent(t)
    diff = np.abs(t.clip - ref.clip).max(axis=1)
    assert set(np.flatnonzero(diff)) <= set(range(s - H, s + H))  # only this seam's frames differ from I's
    window = np.abs(t.clip - raw).max(axis=1)
    assert window[s - hf : s + hf].min() > 0  # every window frame was inpainted
    assert np.array_equal(t.clip[s - H : s - hf], raw[s - H : s - hf])  # outside it, the raw frames
    assert np.array_equal(t.clip[s + hf : s + H], raw[s + hf : s + H])


def test_user_previous_motion_conditions_block_zero_right_aligned_and_blends_its_head():
    s = spec(("walk", 2.0, 5), ("run", 2.0, 6), modes=["AMD"])
    prev = _toy_prev(5)
    t, plain = run(s, prev=prev), run(s)
    assert np.abs(t.raw[0] - plain.raw[0]).max() > 1e-3
    motion, mask, text_prev, text_cur = tl.conditioning(s, t.units, 0, None, prev, texts_for(s), SHAPE)
    assert np.array_equal(mask, [0, 0, 0, 1, 1, 1, 1, 1]) and np.array_equal(motion[3:], prev)
    assert np.array_equal(text_prev, text_cur)  # block 0's own prompt
    b = tl.SEAM_BRIDGE_FRAMES
    assert np.array_equal(t.clip[:b], tl.seam_blend(prev, t.raw[0][: b + 2]))  # bridged from the user's motion
    assert np.array_equal(t.clip[b : len(t.raw[0])], t.raw[0][b:])  # and nothing past the bridge
    with pytest.raises(tl.GenerationError, match="NaN") as e:
        run(s, prev=np.full((3, 6), np.nan))
    assert e.value.code == "invalid_prev_motion"


def test_missing_text_embedding_is_a_clear_error():
    s = spec(("walk", 2.0, 5), modes=[])
    with pytest.raises(KeyError, match="no embedding for 'walk'"):
        run(s, texts={"other": np.zeros(4)})


# ----------------------------------------------------------------------------- partial regeneration, batching


def test_regenerating_from_block_k_keeps_earlier_blocks_bit_identical_under_amd():
    changed = {**FIVE, "blocks": [dict(b) for b in FIVE["blocks"]]}
    changed["blocks"][3] = {"prompt": "dance", "duration_s": 2.8, "seed": 42}
    texts = texts_for(FIVE, changed)
    first = run(FIVE, texts=texts)
    again = run(changed, previous=first, texts=texts)
    fresh = run(changed, texts=texts)
    assert again.reused == 3 and fresh.reused == 0
    assert np.array_equal(again.clip, fresh.clip)  # reuse is invisible
    end = first.segments[2]["end"]
    assert np.array_equal(again.clip[:end], first.clip[:end])  # blocks 0-2 bit-identical
    assert np.abs(again.clip[end : end + H] - first.clip[end : end + H]).max() > 0


def test_an_i_seam_before_block_k_rewrites_only_the_last_frames_before_it():
    s = with_modes(FIVE, ["AMD", "AMD", "I", "AMD"])
    first = run(s)
    changed = {**s, "blocks": [dict(b) for b in s["blocks"]]}
    changed["blocks"][3]["seed"] = 77
    again = run(changed, previous=first)
    end = first.segments[2]["end"]
    assert again.reused == 3
    assert np.array_equal(again.clip[: end - H], first.clip[: end - H])
    assert np.abs(again.clip[end - H : end] - first.clip[end - H : end]).max() > 0


def test_from_block_forces_regeneration_and_other_sampling_reuses_nothing():
    first = run(FIVE)
    assert run(FIVE, previous=first).reused == 5
    assert run(FIVE, previous=first, from_block=2).reused == 2
    assert run(FIVE, previous=first, sampling=tl.Sampling(5, 0.5, 2.5, "ddim")).reused == 0
    assert run(FIVE, previous=first, prev=_toy_prev(3)).reused == 0


def test_a_batch_of_timelines_equals_each_run_alone():
    specs = [
        FIVE,
        with_modes(FIVE, ["F", "J", "I", "AMD"]),
        spec(("x", 3.0, 9), modes=[]),
        spec(("a", 2.4, 1), ("b", 2.0, 2), modes=["F"]),
    ]
    texts = texts_for(*specs)
    prevs = [None, _toy_prev(9), None, _toy_prev(2)]
    passes: list[dict] = []
    batch = tl.generate_timelines(timeline_toy_denoiser, SHAPE, SAMPLING, specs, texts, prevs=prevs,
                                  on_pass=passes.append)  # fmt: skip
    for s, p, got in zip(specs, prevs, batch, strict=True):
        alone = run(s, prev=p, texts=texts)
        assert np.array_equal(got.clip, alone.clip)
        assert all(np.array_equal(a, b) for a, b in zip(got.raw, alone.raw, strict=True))
    # unit rounds 0..4 and F seam rounds 1 and 3 (F before unit 1 of spec 1 and unit 1 of spec 3)
    assert [(p["kind"], p["index"], p["timelines"]) for p in passes] == [
        ("unit", 0, [0, 1, 2, 3]),
        ("unit", 1, [0, 1, 3]),
        ("unit", 2, [0, 1]),
        ("unit", 3, [0, 1]),
        ("unit", 4, [0]),
        ("seam", 1, [1, 3]),
    ]


# ----------------------------------------------------------------------------- step 4: the extra token


def test_each_unit_samples_one_token_more_where_the_model_has_room_and_keeps_its_own_frames():
    s = spec(("walk", 4.8, 1), ("run", 2.0, 2), ("wave", 4.6, 3), ("sit", 2.0, 4), modes=["AMD"] * 3)
    texts = texts_for(s)
    calls: list = []
    t = tl.generate_timeline(_recording(calls), SHAPE, SAMPLING, s, texts)
    # 96 = max_frames: no room; 40 and 92 frames: one token more, also on the last unit
    assert [calls[k * SAMPLING.steps][0] for k in range(len(t.units))] == [96, 44, 96, 44]
    assert [len(r) for r in t.raw] == [96, 40, 92, 40] and len(t.clip) == 268
    # unit 1 kept the first 40 frames of a 44-frame pass, which differ from a pass of exactly 40 frames
    motion, mask, tp, tc = tl.conditioning(s, t.units, 1, t.raw[0], None, texts, SHAPE)
    longer, exact = (
        tl._run_passes(timeline_toy_denoiser, [tl._Pass(n, 2, 1, motion, mask, tp, tc)], SHAPE, SAMPLING, None)[0]
        for n in (44, 40)
    )
    assert np.array_equal(longer[:40], t.raw[1]) and not np.allclose(exact, t.raw[1])


def test_appending_a_block_keeps_every_earlier_unit_and_removing_it_gives_the_first_timeline_back():
    three = {**FIVE, "blocks": FIVE["blocks"][:3], "modes": FIVE["modes"][:2]}
    four = {**FIVE, "blocks": FIVE["blocks"][:4], "modes": FIVE["modes"][:3]}
    texts = texts_for(FIVE)
    first = run(three, texts=texts)
    appended = run(four, previous=first, texts=texts)
    assert appended.reused == 3  # the former last unit sampled its extra token too: nothing to sample again
    assert np.array_equal(appended.clip, run(four, texts=texts).clip)
    assert np.array_equal(appended.clip[: len(first.clip)], first.clip)  # blocks 0-2 bit-identical
    removed = run(three, previous=appended, texts=texts)
    assert removed.reused == 3 and np.array_equal(removed.clip, first.clip)


# ----------------------------------------------------------------------------- music


def _recording(calls: list):
    def denoise(x, t, c):
        calls.append(
            (int(c.length[0]), c.music[0, : int(c.length[0])].copy(), c.music_mask[0, : int(c.length[0])].copy())
        )
        return timeline_toy_denoiser(x, t, c)

    return denoise


def test_every_pass_gets_the_music_of_its_own_clip_frames_and_none_past_the_track():
    music = _toy_music(0.3)  # 7.5 s: the last unit lies past its end
    s = {**with_modes(FIVE, ["AMD", "F", "I", "J"]), "music": music}
    calls: list = []
    t = tl.generate_timeline(_recording(calls), SHAPE, SAMPLING, s, texts_for(s))
    signal = music_signal(music)
    assert signal is not None and signal.mask.all() and len(signal.mask) == len(music["onset"])
    starts = tl.unit_starts(t.units)
    assert [(u.first, u.last) for u in t.units] == [(0, 0), (1, 1), (2, 2), (3, 4)]
    la = min(t.units[1].frames, tl.f_context(SHAPE))
    lb = min(t.units[2].frames, tl.f_context(SHAPE))
    # the unit passes in order, then F's pass at the seam before unit 2 (Python assembles after sampling)
    want = [(tl.sampled_frames(u.frames, SHAPE), starts[k]) for k, u in enumerate(t.units)]
    want.append((la + lb, starts[2] - la))
    per_pass = [calls[k * SAMPLING.steps] for k in range(len(calls) // SAMPLING.steps)]
    assert len(per_pass) == len(want)
    for (frames, start), (length, got, mask) in zip(want, per_pass, strict=True):
        ch, m = music_window(signal, start, frames)
        assert length == frames and np.array_equal(got, ch) and np.array_equal(mask, m)
    n = len(music["onset"]) - starts[3]  # unit 3 (blocks 3-4 joined) runs past the track's last frame
    last = per_pass[3]
    assert 0 < n < t.units[3].frames and last[2][:n].all() and not last[2][n:].any() and not last[1][n:].any()


def test_no_music_or_music_without_a_tempo_is_the_plain_clip_and_music_changes_it():
    plain = run(FIVE)
    one_beat = run({**FIVE, "music": {**_toy_music(0.3), "beats": [0.5], "downbeats": []}})
    assert np.array_equal(plain.clip, one_beat.clip) and one_beat.music is not None and not one_beat.music.mask.any()
    danced = run({**FIVE, "music": _toy_music(0.3)})
    assert np.abs(danced.clip - plain.clip).max() > 1e-3
    assert danced.spec["music"] == _toy_music(0.3) and "music" not in plain.spec


def test_partial_regeneration_reuses_only_under_the_same_music():
    music = _toy_music(0.3)
    first = run({**FIVE, "music": music})
    reseeded = {**FIVE, "music": music, "blocks": [dict(b) for b in FIVE["blocks"]]}
    reseeded["blocks"][3]["seed"] = 42
    assert run(reseeded, previous=first).reused == 3
    assert run({**reseeded, "music": {**music, "title": "other name.wav"}}, previous=first).reused == 3
    assert run({**reseeded, "music": _toy_music(0.35)}, previous=first).reused == 0
    assert run(reseeded | {"music": None}, previous=first).reused == 0
    again = run({**FIVE, "music": music}, previous=first)
    assert again.reused == 5 and np.array_equal(again.clip, first.clip)


def test_a_batch_with_and_without_music_equals_each_run_alone():
    specs = [{**FIVE, "music": _toy_music(0.3)}, with_modes(FIVE, ["F", "J", "I", "AMD"]),
             {**with_modes(FIVE, ["F", "AMD", "F", "I"]), "music": _toy_music(0.1, 4.0)}]  # fmt: skip
    texts = texts_for(*specs)
    batch = tl.generate_timelines(timeline_toy_denoiser, SHAPE, SAMPLING, specs, texts)
    for s, got in zip(specs, batch, strict=True):
        assert np.array_equal(got.clip, run(s, texts=texts).clip)


# ----------------------------------------------------------------------------- vectors


def test_timeline_vectors_are_what_the_contract_gives():
    doc = json.loads((TESTDATA / "timeline.json").read_text())
    assert doc == json.loads(json.dumps(_timeline_doc()))  # regenerated = committed
    # and re-derived from the file's own inputs, as a port reads it
    texts = {k: np.asarray(v) for k, v in doc["texts"].items()}
    assert {k: v.tolist() for k, v in _toy_texts().items()} == doc["texts"]
    shape = tl.ModelShape(**doc["shape"])
    results: dict[str, tl.Timeline] = {}
    for case in doc["cases"]:
        prev = None
        if "prev" in case:
            prev = np.asarray(case["prev"]["values"]).reshape(case["prev"]["frames"], shape.n_features)
        kw = {"prev": prev, "previous": results.get(case.get("previous", "")), "from_block": case.get("from_block")}
        if "error" in case:
            with pytest.raises(tl.GenerationError) as e:
                tl.generate_timeline(timeline_toy_denoiser, shape, tl.Sampling(**case["sampling"]), case["spec"],
                                     texts, **kw)  # fmt: skip
            assert e.value.code == case["error"]["code"] and str(e.value) == case["error"]["message"]
            continue
        t = tl.generate_timeline(
            timeline_toy_denoiser, shape, tl.Sampling(**case["sampling"]), case["spec"], texts, **kw
        )
        results[case["name"]] = t
        want = case["expect"]
        assert t.reused == want["reused"] and t.segments == want["segments"], case["name"]
        assert np.abs(t.clip.ravel() - want["clip"]).max() <= doc["tolerance"], case["name"]
    names = {c["name"] for c in doc["cases"]}
    assert any("J refused" in n for n in names) and any(c.get("previous") for c in doc["cases"])
    # music cases whose toy model reads the music: a port that drops it fails them
    music = [c for c in doc["cases"] if "music" in c["spec"]]
    assert len(music) >= 4 and any(c.get("previous") for c in music)
    by_name = {c["name"]: c for c in doc["cases"]}
    with_music = by_name["music: every mode, the track ends before the clip"]["expect"]["clip"]
    assert np.abs(np.asarray(with_music) - by_name["every mode: AMD, J, I, F"]["expect"]["clip"]).max() > 1e-3
    one_beat = by_name["music: one beat (no tempo) gives the clip without music"]["expect"]["clip"]
    assert one_beat == by_name["three blocks, AMD seams"]["expect"]["clip"]
    modes = {m for c in doc["cases"] for m in c["spec"]["modes"]}
    assert modes == set(tl.MODES)
