"""`amd generate` and amd.generate on a tiny exported model; the text-encoder and seam-readout vectors."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from amd.cli import main as cli_main
from amd.core.beats import click_track
from amd.core.features import features_to_joints
from amd.core.music import analysis_of_track, spec_music_from_analysis
from amd.core.timeline import Conditioning, generate_timeline, to_features
from amd.eval.metrics import foot_skate_ratio, jerk_curve, transition_jerk, transition_window
from amd.export import guided_step_module
from amd.generate import (
    DURATION_MIN_UNITS,
    DURATION_UNIT_FRAMES,
    GenerationError,
    build_spec,
    check_spec,
    generate_clip,
    load_models,
    ort_denoiser,
    suggest_durations,
    understand_prompts,
)
from amd.model import Denoiser, DenoiserConfig
from amd.text_encoder import TextEncoder
from amd.tiny_model import make_tiny_model, write_checkpoint
from amd.vocabulary import GROUNDING, ground, understand

TESTDATA = Path(__file__).resolve().parents[2] / "testdata"
WALK, WAVE = "a person walks forward", "then waves with the right hand"
SWIM = "a person swims the breaststroke across a pool"  # nothing like the tiny model's walks


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory) -> Path:
    return make_tiny_model(tmp_path_factory.mktemp("models"))


@pytest.fixture(scope="module")
def models(model_dir):
    return load_models(model_dir)


def two_blocks(models, mode: str = "AMD", seconds=(2.4, 2.0), seed: int = 3) -> dict:
    return build_spec(models.version, [WALK, WAVE], list(seconds), [mode], seed)


# ----------------------------------------------------------------------------- the library


def test_load_models_checks_the_directory_first(model_dir, tmp_path):
    copy = tmp_path / "m"
    shutil.copytree(model_dir, copy)
    data = bytearray((copy / "denoiser.onnx").read_bytes())
    data[len(data) // 2] ^= 1
    (copy / "denoiser.onnx").write_bytes(bytes(data))
    with pytest.raises(GenerationError, match="denoiser.onnx: sha256 mismatch") as e:
        load_models(copy)
    assert e.value.code == "model_invalid"
    with pytest.raises(GenerationError, match="no manifest.json"):
        load_models(tmp_path / "nowhere")


def test_the_clip_has_the_contract_layout_and_is_reproducible(models):
    spec = build_spec(models.version, [WALK, WAVE, "a person jumps", "sits down"], [2.4, 2.0, 3.0, 2.2],
                      ["AMD", "J", "F"], 11)  # fmt: skip
    passes: list[dict] = []
    clip = generate_clip(models, spec, on_segment=passes.append)
    frames = 48 + 40 + 60 + 44
    assert clip["fps"] == 20 and clip["spec"] is spec
    joints, features = np.asarray(clip["joints"]), np.asarray(clip["features"])
    assert joints.shape == (frames, 22, 3) and features.shape == (frames, 263) and np.isfinite(joints).all()
    assert np.abs(features_to_joints(features) - joints).max() < 1e-4  # joints are the features' recovery
    assert [s["end"] for s in clip["segments"]] == [48, 88, 148, 192] and clip["segments"][1]["prompt"] == WAVE
    assert [(p["kind"], p["index"]) for p in passes] == [("unit", 0), ("unit", 1), ("unit", 2), ("seam", 2)]
    assert len(clip["timings"]["per_segment_s"]) == 4 and clip["timings"]["total_s"] > 0
    again = generate_clip(models, spec)
    assert again["joints"] == clip["joints"] and again["features"] == clip["features"]
    other = generate_clip(models, {**spec, "blocks": [{**b, "seed": 12} for b in spec["blocks"]]})
    assert other["joints"] != clip["joints"]


def test_ort_generation_matches_the_torch_denoiser_within_1mm(models, tmp_path):
    ckpt = torch.load(write_checkpoint(tmp_path) / "ckpt.pt", weights_only=False)  # the fixture's weights (seed 0)
    net = Denoiser(DenoiserConfig(**ckpt["denoiser"]))
    net.load_state_dict(ckpt["ema"])
    step = guided_step_module(net.eval())

    def torch_denoise(x: np.ndarray, t: int, c: Conditioning) -> tuple[np.ndarray, np.ndarray]:
        b, f, _ = x.shape
        with torch.no_grad():
            u, cc = step(torch.from_numpy(x.astype(np.float32)), torch.full((b,), t, dtype=torch.int64),
                         *(torch.from_numpy(a.astype(np.float32)) for a in (c.prev_motion, c.prev_mask, c.text_prev,
                                                                           c.text_cur)),
                         torch.from_numpy(c.length.astype(np.int64)),
                         torch.from_numpy(c.music.astype(np.float32)),
                         torch.from_numpy(c.music_mask.astype(np.float32)))  # fmt: skip
        return u.numpy(), cc.numpy()

    strings = [WALK, WAVE, f"{WALK}, then {WAVE}"]
    texts = dict(zip(strings, models.model_text(models.text.encode(strings)), strict=True))
    for spec in (two_blocks(models, "I"), {**two_blocks(models, "F"), "music": _click_music(3.0)}):
        joints = []
        for denoise in (ort_denoiser(models.denoiser, models.n_music), torch_denoise):
            t = generate_timeline(denoise, models.shape, models.sampling, spec, texts)
            joints.append(features_to_joints(t.clip * models.std + models.mean))
        assert np.abs(joints[0] - joints[1]).max() <= 1e-3


def _click_music(seconds: float, tempo: float = 120.0) -> dict:
    """The spec music of a click track (amd.core.beats.click_track) through the CLI's conversion."""
    return spec_music_from_analysis(analysis_of_track(click_track(tempo, round(seconds * 20), first_beat_s=0.1)))


def _without_music(denoise):
    """The denoiser as it was before music: the Conditioning's music dropped, so ort_denoiser feeds zeros."""

    def run(x, t, c):
        return denoise(x, t, dataclasses.replace(c, music=np.zeros((0, 0, 4)), music_mask=np.zeros((0, 0))))

    return run


def test_music_changes_the_clip_and_a_spec_without_music_is_the_clip_of_before(models):
    spec = two_blocks(models, "F")  # F: the inpainting pass gets music too
    plain = generate_clip(models, spec)
    strings = [WALK, WAVE, f"{WALK}, then {WAVE}"]
    texts = dict(zip(strings, models.model_text(models.text.encode(strings)), strict=True))
    before = generate_timeline(_without_music(models.denoise()), models.shape, models.sampling, spec, texts)
    assert plain["features"] == np.round(to_features(before.clip, models.mean, models.std), 6).tolist()  # bit for bit
    music = _click_music(4.4)
    danced = generate_clip(models, {**spec, "music": music})
    moved = np.abs(np.asarray(danced["joints"]) - np.asarray(plain["joints"])).max()
    assert moved > 1e-3, "the tiny model's music layer is random: music must move the joints"
    assert danced["spec"]["music"] == music
    silent = generate_clip(models, {**spec, "music": {**music, "beats": [0.5], "downbeats": []}})  # no tempo
    assert silent["joints"] == plain["joints"]
    with pytest.raises(GenerationError, match="/music/tempo_bpm: the tempo must be") as e:
        generate_clip(models, {**spec, "music": {**music, "tempo_bpm": 12}})
    assert e.value.code == "invalid_music"


def test_cli_music_takes_the_analysis_json(models, model_dir, tmp_path, capsys):
    analysis = analysis_of_track(click_track(100.0, 80, first_beat_s=0.2))
    (tmp_path / "track.json").write_text(json.dumps(analysis))
    out = tmp_path / "clip.json"
    args = ["generate", "--prompt", WALK, "--seconds", "4", "--model", str(model_dir), "--out", str(out)]
    assert cli_main([*args, "--music", str(tmp_path / "track.json")]) == 0
    clip = json.loads(out.read_text())
    assert clip["spec"]["music"] == spec_music_from_analysis(analysis)
    assert "music 100 BPM (7 beats)" in capsys.readouterr().out
    (tmp_path / "silent.json").write_text(json.dumps({**analysis, "tempo_bpm": None}))
    assert cli_main([*args, "--music", str(tmp_path / "silent.json")]) == 2
    assert "no beat was found in the track" in capsys.readouterr().err


def test_one_padded_ort_call_per_step_matches_item_by_item(models):
    rng = np.random.default_rng(0)
    p = models.shape.prev_frames
    c = Conditioning(
        prev_motion=rng.normal(size=(2, p, 263)),
        prev_mask=np.array([np.ones(p), np.zeros(p)]),
        text_prev=rng.normal(size=(2, 384)),
        text_cur=rng.normal(size=(2, 384)),
        length=np.array([48, 40]),
    )
    x = rng.normal(size=(2, 48, 263))
    one = ort_denoiser(models.denoiser, models.n_music)(x, 500, c)
    batch = ort_denoiser(models.denoiser, models.n_music, per_item=False)(x, 500, c)
    for a, b in zip(one, batch, strict=True):
        assert np.abs(a[0] - b[0]).max() < 1e-4 and np.abs(a[1, :40] - b[1, :40]).max() < 1e-4
        assert not a[1, 40:].any()  # per item: nothing past the item's length


def test_every_mode_generates_and_j_past_the_model_is_refused(models):
    clips = {m: generate_clip(models, two_blocks(models, m)) for m in ("AMD", "J", "I", "F")}
    assert len({json.dumps(c["features"][40:56]) for c in clips.values()}) == 4  # four different seams
    with pytest.raises(GenerationError, match=r"blocks 1-2 joined by J last 19\.6 s .* 9\.8 s") as e:
        generate_clip(models, two_blocks(models, "J", seconds=(9.8, 9.8)))
    assert e.value.code == "j_too_long"


def test_user_previous_motion_changes_block_zero_and_bad_ones_are_refused(models):
    spec = two_blocks(models)
    prev = np.asarray(generate_clip(models, two_blocks(models, seed=8))["features"])[-30:]
    plain, cont = generate_clip(models, spec), generate_clip(models, spec, prev_features=prev)
    assert np.abs(np.asarray(plain["features"][:10]) - np.asarray(cont["features"][:10])).max() > 1e-3
    for bad, match in ((np.zeros((5, 10)), "frames x 263"), (np.full((5, 263), np.nan), "NaN")):
        with pytest.raises(GenerationError, match=match) as e:
            generate_clip(models, spec, prev_features=bad)
        assert e.value.code == "invalid_prev_motion"


def test_cancel_stops_generation_and_a_foreign_model_is_refused(models):
    calls = []
    with pytest.raises(GenerationError, match="cancelled") as e:
        generate_clip(models, two_blocks(models), should_cancel=lambda: calls.append(1) or len(calls) > 3)
    assert e.value.code == "cancelled" and len(calls) == 4
    with pytest.raises(GenerationError, match="made with model 'other'") as e:
        generate_clip(models, {**two_blocks(models), "model": "other"})
    assert e.value.code == "model_mismatch"


def test_duration_suggestions_are_the_duration_networks_argmax(models):
    from amd.model.duration import MIN_UNITS, UNIT_FRAMES

    assert (DURATION_MIN_UNITS, DURATION_UNIT_FRAMES) == (MIN_UNITS, UNIT_FRAMES)
    prompts = [WALK, WAVE, "a person jumps", "someone bows slowly"]
    got = suggest_durations(models, prompts)
    (logits,) = models.duration.run(["logits"], {"text": models.model_text(models.text.encode(prompts))})
    for g, row in zip(got, logits, strict=True):
        assert len(g["probs"]) == 40 and abs(sum(g["probs"]) - 1) < 1e-4
        assert g["seconds"] == (int(np.argmax(row)) + 10) * 4 / 20 and 2.0 <= g["seconds"] <= 9.8
    with pytest.raises(GenerationError, match="prompt 2 is empty"):
        suggest_durations(models, [WALK, "  "])


def _spec(**block) -> dict:
    return {
        "version": 1,
        "model": "m",
        "blocks": [{"prompt": WALK, "duration_s": 2.0, "seed": 0, **block}],
        "modes": [],
    }


@pytest.mark.parametrize(
    ("spec", "code", "match"),
    [
        (_spec(prompt=""), "prompt_empty", "block 1: the prompt is empty"),
        (_spec(prompt="\u3000 \u00a0"), "prompt_empty", "describe the motion"),
        (_spec(prompt="x" * 201), "prompt_too_long", "201 characters, at most 200: shorten it"),
        (_spec(prompt="walk\nrun"), "prompt_control_char", "control character"),
        (_spec(duration_s=1.8), "duration_out_of_range", "1.8 s is outside 2.0-9.8 s"),
        (_spec(duration_s=10.0), "duration_out_of_range", "outside 2.0-9.8 s"),
        (_spec(duration_s=2.1), "duration_off_step", "not a multiple of 0.2 s"),
        (_spec(duration_s=True), "schema_violation", "duration_s must be a number"),
        (_spec(seed=-1), "seed_out_of_range", "seed -1 is outside"),
        ({**_spec(), "modes": ["AMD"]}, "schema_violation", "1 blocks need 0 seam modes"),
        ({**_spec(), "blocks": []}, "empty_timeline", "add a prompt"),
        ({**_spec(), "blocks": _spec()["blocks"] * 17, "modes": ["AMD"] * 16}, "too_many_blocks", "at most 16"),
        ({**_spec(), "blocks": _spec(duration_s=9.8)["blocks"] * 13, "modes": ["I"] * 12}, "total_too_long", "127.4 s"),
        ({**_spec(), "blocks": _spec()["blocks"] * 2, "modes": ["X"]}, "unknown_mode", "use one of AMD, J, I, F"),
        ({**_spec(), "extra": 1}, "schema_violation", "exactly"),
    ],
)
def test_bad_specs_are_refused_with_a_message_that_says_what_to_change(spec, code, match):
    with pytest.raises(GenerationError, match=match) as e:
        check_spec(spec)
    assert e.value.code == code


def test_check_spec_agrees_with_the_backends_validator_on_every_shared_spec_vector():
    # its first error is one of the errors backend/amd_server/spec.py reports, and it passes exactly what that passes
    cases = json.loads((TESTDATA / "spec_vectors.json").read_text())["spec_cases"]
    assert len(cases) > 100
    for case in cases:
        want = {e["code"] for e in case["errors"]}
        try:
            check_spec(case["spec"])
        except GenerationError as e:
            assert e.code in want, (case["id"], case["name"], e.code, want)
        else:
            assert not want, (case["id"], case["name"], want)


def test_each_segment_says_what_the_model_understood_from_the_generations_embedding(models):
    spec = build_spec(models.version, [WALK, SWIM], [2.0, 2.0], ["AMD"], 1)
    clip = generate_clip(models, spec)
    walk, swim = (s["understanding"] for s in clip["segments"])
    # "a person walks forward" is a caption of the tiny model's bank: itself, cosine 1, its own labels
    assert walk["nearest"][0] == {"caption": WALK, "similarity": pytest.approx(1.0, abs=0.01)}
    assert (walk["content"], walk["style"], walk["badge"]) == ("walk", "neutral", "known")
    assert swim["badge"] == "unknown" and swim["similarity"] < models.vocabulary["thresholds"]["unknown"]
    want = understand(models.vocabulary, models.text.encode([SWIM])[0])
    assert swim == want  # the same as the studio computes from vocabulary.json and the prompt's embedding
    assert len(swim["nearest"]) == 5 and swim["similarity"] == swim["nearest"][0]["similarity"]


def test_the_networks_see_the_grounded_embedding_the_understanding_minilms(models):
    assert models.grounding == GROUNDING
    raw = models.text.encode([SWIM])
    seen = models.model_text(raw)
    assert np.allclose(seen[0], ground(raw[0], models.vocabulary_bank, **GROUNDING), atol=1e-6)
    assert float(seen[0] @ raw[0]) < 0.99  # a prompt far from the bank is moved
    spec = build_spec(models.version, [SWIM], [2.0], None, 4)
    ungrounded = dataclasses.replace(models, grounding=None)
    a, b = generate_clip(models, spec), generate_clip(ungrounded, spec)
    # the tiny random model hears its text faintly: 4e-5 at most, against 6-decimal rounding of the clip
    assert np.abs(np.asarray(a["features"]) - np.asarray(b["features"])).max() > 1e-5
    assert a["segments"][0]["understanding"] == b["segments"][0]["understanding"]
    assert suggest_durations(models, [SWIM])[0]["probs"] != suggest_durations(ungrounded, [SWIM])[0]["probs"]


def test_a_model_exported_without_vocabulary_generates_without_understanding(model_dir, tmp_path):
    copy = tmp_path / "old"
    shutil.copytree(model_dir, copy)
    (copy / "vocabulary.json").unlink()
    manifest = json.loads((copy / "manifest.json").read_text())
    del manifest["files"]["vocabulary.json"], manifest["vocabulary"], manifest["grounding"]
    (copy / "manifest.json").write_text(json.dumps(manifest))
    old = load_models(copy)
    assert old.vocabulary is None and understand_prompts(old, [WALK]) is None
    assert old.grounding is None and np.array_equal(old.model_text(old.text.encode([SWIM])), old.text.encode([SWIM]))
    clip = generate_clip(old, build_spec(old.version, [WALK], [2.0], None, 0))
    assert set(clip["segments"][0]) == {"prompt", "start", "end"}


# ----------------------------------------------------------------------------- the command


def test_cli_writes_the_clip_with_durations_from_the_duration_network(models, model_dir, tmp_path, capsys):
    out = tmp_path / "clip.json"
    rc = cli_main(["generate", "--prompt", WALK, "--prompt", WAVE, "--mode", "i", "--seed", "5", "--model",
                   str(model_dir), "--out", str(out)])  # fmt: skip
    assert rc == 0
    clip = json.loads(out.read_text())
    assert set(clip) == {"fps", "joints", "features", "segments", "spec"}
    want = [s["seconds"] for s in suggest_durations(models, [WALK, WAVE])]
    assert [b["duration_s"] for b in clip["spec"]["blocks"]] == want and clip["spec"]["modes"] == ["I"]
    assert len(clip["joints"]) == round(sum(want) * 20)
    assert "amd generate: 2 blocks" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["clip.json"]
    assert [s["understanding"]["badge"] for s in clip["segments"]][0] == "known"


def test_cli_warns_on_stderr_for_each_unknown_prompt_naming_the_closest_caption(models, model_dir, tmp_path, capsys):
    out = tmp_path / "clip.json"
    rc = cli_main(["generate", "--prompt", WALK, "--prompt", SWIM, "--prompt", SWIM, "--seconds", "2", "--seconds",
                   "2", "--seconds", "2", "--model", str(model_dir), "--out", str(out)])  # fmt: skip
    assert rc == 0 and out.is_file()  # generation of an unknown prompt still goes ahead
    err = capsys.readouterr().err.splitlines()
    u = understand(models.vocabulary, models.text.encode([SWIM])[0])
    closest = f"closest: {u['nearest'][0]['caption']} ({u['content']}, {u['style']})"
    assert [line.split(":")[2].strip() for line in err] == ["block 2", "block 3"]  # never the known walk
    assert all(line.startswith("amd generate: warning: ") and line.endswith(closest) for line in err)
    assert f'"{SWIM}" is unknown to this model' in err[0]


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--prompt", ""], "prompt is empty"),
        (["--prompt", "w" * 300], "300 characters, at most 200"),
        (["--prompt", WALK, "--seconds", "1.0"], "outside 2.0-9.8 s"),
        (["--prompt", WALK, "--seconds", "12"], "outside 2.0-9.8 s"),
        (["--prompt", WALK, "--prompt", WAVE, "--mode", "X"], "unknown mode 'X'"),
        (["--prompt", WALK, "--prompt", WAVE, "--seconds", "2.0"], "2 prompts need 2 --seconds"),
        (["--prompt", WALK, "--prompt", WAVE, "--prompt", WAVE, "--mode", "I", "--mode", "F", "--mode", "J"],
         "give --mode once or 2 times"),
        (["--prompt", WALK, "--prompt", WAVE, "--seconds", "9.8", "--seconds", "9.8", "--mode", "J"], "joined by J"),
    ],
)  # fmt: skip
def test_cli_bad_input_exits_2_and_leaves_the_output_alone(args, match, model_dir, tmp_path, capsys):
    out = tmp_path / "clip.json"
    out.write_text("earlier clip\n")
    assert cli_main(["generate", *args, "--model", str(model_dir), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("amd generate: error: ") and match in err
    assert out.read_text() == "earlier clip\n" and [p.name for p in tmp_path.iterdir()] == ["clip.json"]


def test_cli_runs_without_torch_and_a_fresh_process_writes_the_same_file(model_dir, tmp_path):
    code = (
        "import sys; from amd.cli import main; rc = main(sys.argv[1:]); "
        "assert 'torch' not in sys.modules, 'torch was imported'; sys.exit(rc)"
    )
    args = ["generate", "--prompt", WALK, "--prompt", WAVE, "--mode", "F", "--model", str(model_dir), "--out"]
    r = subprocess.run([sys.executable, "-c", code, *args, str(tmp_path / "a.json")], capture_output=True, text=True,
                       timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert cli_main([*args, str(tmp_path / "b.json")]) == 0
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


# ----------------------------------------------------------------------------- vectors


def test_text_encoder_vectors_match_the_encoder_within_their_tolerance():
    doc = json.loads((TESTDATA / "text_encoder.json").read_text())
    enc = TextEncoder()
    assert doc["model_sha256"] == enc.model_sha256() and len(doc["cases"]) >= 30
    prompts = [c["prompt"] for c in doc["cases"]]
    got = enc.encode(prompts)
    for case, emb in zip(doc["cases"], got, strict=True):
        assert enc._tokenizer.encode(case["prompt"]).ids == case["ids"]
        assert np.abs(emb - np.asarray(case["embedding"])).max() <= doc["tolerance"]["embedding"]
    lengths = [len(c["ids"]) for c in doc["cases"]]
    assert max(lengths) == doc["max_tokens"] == 128  # an over-long prompt is truncated
    assert any(not p.isascii() for p in prompts) and any(p != p.lower() for p in prompts)


def test_seam_metric_vectors_are_amd_eval_metrics_of_their_clips():
    doc = json.loads((TESTDATA / "seam_metrics.json").read_text())
    tol = doc["tolerance"]
    cut = 0
    for case in doc["cases"]:
        j = np.asarray(case["joints"]).reshape(case["frames"], doc["n_joints"], 3)
        assert np.allclose(jerk_curve(j), case["jerk_curve"], atol=tol, rtol=0)
        assert abs(foot_skate_ratio(j) - case["foot_skate"]) <= tol
        for r in case["readouts"]:
            a, b = transition_window(r["frame"], doc["window"])
            start, stop = max(a, 0), min(b, len(j))
            assert [a, b, start, stop] == [*r["window"], r["start"], r["stop"]]
            cut += not r["full_window"]
            assert abs(jerk_curve(j[start:stop]).max() - r["peak_jerk"]) <= tol
            assert abs(foot_skate_ratio(j[start:stop]) - r["foot_skate"]) <= tol
        if case["transition"] is not None:
            tj = transition_jerk([j], [case["seams"]], doc["window"], gt_jerk=doc["gt_jerk"])
            assert abs(tj["peak_jerk"] - case["transition"]["peak_jerk"]) <= tol
            assert abs(tj["auj"] - case["transition"]["auj"]) <= tol
    assert cut >= 1 and any(c["readouts"][0]["foot_skate"] > 0 for c in doc["cases"])
