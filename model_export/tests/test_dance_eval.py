"""The dance section of `amd evaluate` (amd.eval.dance) on a tiny random-weight model whose music layer is not zero,
over the synthetic evaluation folder with one label renamed dance."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from amd.core.features import features_to_joints
from amd.eval.dance import CONDITIONS, analysis_of_motion, dance_items, dance_section, random_analysis
from amd.eval.data import load_eval_data
from test_evaluator import make_eval_prepared


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    from amd.eval.evaluate import Generator
    from amd.eval.generation import load_exported, make_denoiser
    from amd.export import export_model
    from amd.tiny_model import write_checkpoint

    base = tmp_path_factory.mktemp("dance")
    folder = make_eval_prepared(base / "prepared")
    index = json.loads((folder / "index.json").read_text())
    for t in index["takes"]:  # the elderly walkers sway like dancers: their kinematic beats are the music
        if t["style"] == "elderly" and t["content"] == "walk":
            t["content"], t["style"] = "dance", "salsa"
    (folder / "index.json").write_text(json.dumps(index))
    data = load_eval_data(folder)
    model = load_exported(export_model(write_checkpoint(base / "tiny", seed=0), base / "models"))
    gen = Generator(model, make_denoiser(model, "ort", 2, None, lambda s: None), str(base / "cache.sqlite"))
    return data, gen


def _section(setup, repeats: int = 2) -> dict:
    data, gen = setup
    rng = np.random.default_rng(0)
    proj = rng.normal(size=(263, 8))  # a fixed stand-in for the evaluator's motion embedding

    def embed(feats: list[np.ndarray]) -> np.ndarray:
        return np.stack([f.mean(axis=0) @ proj for f in feats])

    return dance_section(
        lambda specs: [gen.features(tl) for tl in gen.timelines(specs)],
        features_to_joints,
        embed,
        data,
        repeats,
        0,
        lambda s: None,
    )


def test_items_are_the_test_dance_windows_and_the_synthetic_tracks(setup):
    data, _ = setup
    items = dance_items(data)
    held = [it for it in items if it.kind == "heldout"]
    test_dance = [w for w in data.split_windows("test") if data.takes[int(data.windows[w][0])]["content"] == "dance"]
    assert 0 < len(held) <= len(test_dance)
    for it in held:  # the music of a held-out window is its own kinematic beat, tempo within the spec's range
        analysis, beats = analysis_of_motion(data.window_joints(it.window))
        np.testing.assert_array_equal(beats, it.beats)
        assert 30 <= analysis["tempo_bpm"] <= 300 and len(analysis["onset"]["values"]) == it.frames
    kinds = [it.kind for it in items]
    assert kinds.count("click") == kinds.count("real_style") == 3
    assert all(p == "a person dances salsa" for it in items if it.kind != "heldout" for p in it.prompts)


def test_the_random_control_keeps_the_tempo_and_the_accent_and_moves_the_beats(setup):
    data, _ = setup
    it = next(i for i in dance_items(data) if i.kind == "click")
    rnd = random_analysis(it.analysis, it.frames, seed=5)
    assert rnd["onset"] == it.analysis["onset"] and rnd["tempo_bpm"] == it.analysis["tempo_bpm"]
    a, b = np.asarray(rnd["beats_s"]), np.asarray(it.analysis["beats_s"])
    assert abs(np.median(np.diff(a)) - np.median(np.diff(b))) < 0.05 and not np.allclose(a[: len(b)], b[: len(a)])


def test_section_scores_every_condition_and_is_deterministic(setup):
    first = _section(setup)
    assert first == _section(setup)
    n_held = first["protocol"]["heldout_windows"]
    for kind, per in first["bas"].items():
        assert set(per) == set(CONDITIONS)
        for c, v in per.items():
            assert 0.0 <= v["mean"] <= 1.0 and v["ci95"] >= 0
            assert v["n"] == 2 * (n_held if kind == "heldout" else 3), (kind, c)
    # the slot is read: a model with a non-zero music layer moves differently with music than without
    assert first["bas"]["heldout"]["music"] != first["bas"]["heldout"]["masked"]
    assert set(first["fid"]) == {"GT", *CONDITIONS} and all(v["n"] == 2 for v in first["fid"].values())
    for kind, g in first["goal"].items():
        m, k = first["bas"][kind]["music"], first["bas"][kind]["masked"]
        assert g["music_above_masked"] == (m["mean"] - m["ci95"] > k["mean"] + k["ci95"])


def test_a_folder_without_test_dance_is_refused(tmp_path):
    data = load_eval_data(make_eval_prepared(Path(tmp_path)))
    with pytest.raises(ValueError, match="no test dance"):
        dance_section(lambda s: [], features_to_joints, lambda f: np.zeros((len(f), 2)), data, 1, 0, lambda s: None)
