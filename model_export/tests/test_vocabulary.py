"""What the model knows: card, int8 bank, understanding and the badge's calibration (issue 8)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from amd.data import prepare as prep
from amd.text_encoder import EmbeddingCache
from amd.vocabulary import (
    badge,
    bank_array,
    build_vocabulary,
    caption_bank,
    choose_thresholds,
    ground,
    grounded,
    known_prompts,
    quantise,
    read_prompt_list,
    roc_auc,
    understand,
    vocabulary_card,
)

TAKES = [
    {"split": "train", "content": "walk", "style": "elderly", "n_frames": 1200, "captions": ["an old man walks", "x"]},
    {"split": "train", "content": "walk", "style": "neutral", "n_frames": 600, "captions": ["a person walks", "x"]},
    {"split": "train", "content": "dance", "style": "salsa", "n_frames": 2400, "captions": ["a person dances salsa"]},
    {"split": "test", "content": "run", "style": "neutral", "n_frames": 600, "captions": ["runs"]},
    {"split": "test", "content": "walk", "style": "neutral", "n_frames": 60, "captions": [], "heldout_captions": ["h"]},
]


def _unit(rng: np.random.Generator, n: int, d: int = 16) -> np.ndarray:
    v = rng.normal(size=(n, d))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_card_counts_training_takes_only_with_minutes_examples_and_dance_styles():
    card = vocabulary_card(TAKES)
    assert set(card["contents"]) == {"walk", "dance"}  # the test take's "run" was never trained on
    assert card["contents"]["walk"] == {
        "takes": 2,
        "minutes": 1.5,
        "examples": ["an old man walks", "x", "a person walks"],
    }
    assert card["styles"]["salsa"] == {"takes": 1, "minutes": 2.0}
    assert card["dance_styles"] == ["salsa"]


def test_bank_is_distinct_training_captions_with_their_labels():
    captions, contents, styles = caption_bank(TAKES)
    assert captions == ["an old man walks", "x", "a person walks", "a person dances salsa"]
    assert contents == ["walk", "walk", "walk", "dance"] and styles[0] == "elderly" and styles[1] == "elderly"
    assert known_prompts(TAKES) == ["h"]


def test_quantise_keeps_cosine_within_a_percent_and_never_clips():
    e = _unit(np.random.default_rng(0), 200, 384)
    q = quantise(e)
    assert q.dtype == np.int8 and np.abs(q).max() <= 127
    cos = (q.astype(np.float64) @ e[0]) / 127
    np.testing.assert_allclose(cos, e @ e[0], atol=0.01)


def test_roc_auc_on_known_cases():
    assert roc_auc(np.array([0.9, 0.8]), np.array([0.1, 0.2])) == 1.0
    assert roc_auc(np.array([0.1]), np.array([0.9])) == 0.0
    assert roc_auc(np.array([0.5, 0.5]), np.array([0.5])) == 0.5
    assert roc_auc(np.array([0.9, 0.3]), np.array([0.5, 0.1])) == 0.75


def test_thresholds_follow_the_precision_and_kept_share_rules():
    known = np.linspace(0.6, 1.0, 100)
    unknown = np.linspace(0.2, 0.7, 100)
    t_unknown, t_known = choose_thresholds(known, unknown)
    assert t_unknown <= t_known
    calls = [badge(s, t_unknown, t_known) for s in known]
    assert calls.count("unknown") <= 5  # >= 95 % of known prompts are never called unknown
    tp, fp = int((known >= t_known).sum()), int((unknown >= t_known).sum())
    assert tp / (tp + fp) >= 0.99
    # perfectly separated sets: the thresholds meet between them, no unsure band
    t_u, t_k = choose_thresholds(np.array([0.9, 0.95]), np.array([0.1, 0.2]))
    assert t_u == t_k and 0.2 < t_k <= 0.9


def test_understanding_votes_content_and_style_over_the_nearest_and_badges_by_similarity():
    rng = np.random.default_rng(1)
    emb = _unit(rng, 4)
    table = dict(zip(caption_bank(TAKES)[0], emb, strict=True))

    def embed(texts: list[str]) -> np.ndarray:
        return np.stack([table[t] if t in table else _unit(rng, 1)[0] for t in texts])

    vocab = build_vocabulary(TAKES, embed, outside=["o1", "o2", "o3"])
    assert bank_array(vocab).shape == (4, 16)
    u = understand(vocab, emb[3])  # exactly the salsa caption
    assert u["nearest"][0]["caption"] == "a person dances salsa" and u["similarity"] == pytest.approx(1.0, abs=0.01)
    assert u["content"] == "dance" and u["style"] == "salsa" and u["badge"] == "known"
    assert len(u["nearest"]) == 4  # fewer captions than NEAREST: all of them


def test_grounding_pulls_a_prompt_toward_its_nearest_captions_by_the_rule():
    rng = np.random.default_rng(2)
    bank_q = quantise(_unit(rng, 6))
    b = bank_q.astype(np.float64) / 127
    e = _unit(rng, 1)[0] * 0.2 + b[4] / np.linalg.norm(b[4])  # near caption 4
    e /= np.linalg.norm(e)
    g = ground(e, bank_q, nearest=2, temperature=0.05, keep=0.5)
    s = b @ e
    top = np.argsort(-s)[:2]
    assert top[0] == 4
    w = np.exp((s[top] - s[top[0]]) / 0.05)
    m = (w / w.sum()) @ b[top]
    want = 0.5 * e + 0.5 * m / np.linalg.norm(m)
    assert np.allclose(g, want / np.linalg.norm(want), atol=1e-6)
    assert np.linalg.norm(g) == pytest.approx(1.0) and (b @ g)[4] > s[4]  # closer to the caption it is near
    # keep 1: the prompt as it is; keep 0, one neighbour, the caption itself
    assert np.allclose(ground(e, bank_q, 1, 0.05, 1.0), e)
    assert np.allclose(ground(e, bank_q, 1, 0.05, 0.0), b[4] / np.linalg.norm(b[4]))
    # rows: float32, and unchanged without a grounding or a bank
    rows = np.stack([e, -e]).astype(np.float32)
    out = grounded(rows, bank_q, {"nearest": 2, "temperature": 0.05, "keep": 0.5})
    assert out.dtype == np.float32 and np.allclose(out[0], g, atol=1e-6)
    assert np.array_equal(grounded(rows, None, {"nearest": 2, "temperature": 0.05, "keep": 0.5}), rows)
    assert np.array_equal(grounded(rows, bank_q, None), rows)


def test_outside_prompts_are_enough_distinct_and_never_training_captions():
    outside = read_prompt_list()
    assert len(outside) >= 100 and len(set(outside)) == len(outside)
    takes = json.loads((prep.prepare(quiet=True) / "index.json").read_text())["takes"]
    captions = set(caption_bank(takes)[0])
    assert not captions & set(outside)
    assert len(known_prompts(takes)) >= 100


def test_calibration_on_the_real_bank_separates_held_out_phrasings_from_outside_prompts():
    takes = json.loads((prep.prepare(quiet=True) / "index.json").read_text())["takes"]
    vocab = build_vocabulary(takes, EmbeddingCache().get_many)
    cal = vocab["calibration"]
    assert cal["roc_auc_held_out_half"] > 0.9
    assert cal["t_unknown"] <= cal["t_known"]
    assert cal["held_out_half"]["known"]["recall"] > 0.8
    swim = understand(vocab, EmbeddingCache().get_many(["a person swims the breaststroke across a pool"])[0])
    assert swim["badge"] != "known"


# ----------------------------------------------------------------------------- the measured section (item 5)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny model and the takes of its synthetic prepared folder (the same seed writes the same folder)."""
    from amd.generate import load_models
    from amd.tiny_model import make_tiny_model, write_prepared

    root = tmp_path_factory.mktemp("vocab")
    models = load_models(make_tiny_model(root / "models"))
    takes = json.loads((write_prepared(root, seed=0) / "index.json").read_text())["takes"]
    return models, takes


def test_vocabulary_section_scores_the_evaluators_content_per_badge(tiny):
    from amd.eval.vocabulary_eval import vocabulary_section
    from amd.generate import suggest_durations

    models, takes = tiny
    seen: list[np.ndarray] = []

    def evaluate_content(clips: list[np.ndarray]) -> list[str]:
        seen.extend(clips)
        return ["walk", "run", "walk"][: len(clips)]  # a stand-in evaluator: the 2nd clip is judged wrong

    section = vocabulary_section(models, evaluate_content, takes, limit=None)
    phrasings = known_prompts(takes)
    assert len(phrasings) == 3
    # one clip per held-out phrasing, at the duration network's length
    frames = [round(d["seconds"] * 20) for d in suggest_durations(models, phrasings)]
    assert [c.shape for c in seen] == [(f, 263) for f in frames]
    acc = section["content_accuracy"]
    assert acc["all"] == {"accuracy": round(2 / 3, 4), "n": 3}
    badges = [understand(models.vocabulary, e)["badge"] for e in models.text.encode(phrasings)]
    known_hits = [h for h, b in zip([True, False, True], badges, strict=True) if b == "known"]
    assert acc["known"]["n"] == len(known_hits)
    assert acc["known"]["accuracy"] == (round(float(np.mean(known_hits)), 4) if known_hits else None)
    assert acc["known"]["n"] + acc["unsure"]["n"] + acc["unknown"]["n"] == 3
    assert acc["understood_content_acc"] == 1.0  # every synthetic take is a walk, so is every caption
    badge_part = section["badge"]
    assert badge_part["calibration"] == models.vocabulary["calibration"]
    assert badge_part["all_prompts"]["sizes"] == {"held_out": 3, "outside": len(read_prompt_list())}
    assert 0.0 <= badge_part["all_prompts"]["roc_auc"] <= 1.0


def test_vocabulary_section_generates_what_generate_clip_generates_and_draws_a_subset(tiny):
    from amd.eval.vocabulary_eval import timeline_generate, vocabulary_section
    from amd.generate import build_spec, generate_clip

    models, takes = tiny
    prompt = known_prompts(takes)[0]
    spec = build_spec(models.version, [prompt], [2.4], None, 7)
    (features,) = timeline_generate(models)([spec])
    np.testing.assert_allclose(features, np.asarray(generate_clip(models, spec)["features"]), atol=2e-6)

    clips: list[np.ndarray] = []
    section = vocabulary_section(models, lambda c: clips.extend(c) or ["walk"] * len(c), takes, limit=2, seed=1)
    assert section["content_accuracy"]["phrasings"] == {"generated": 2, "of": 3, "seed": 1}
    assert section["content_accuracy"]["all"] == {"accuracy": 1.0, "n": 2} and len(clips) == 2
    again: list[np.ndarray] = []
    vocabulary_section(models, lambda c: again.extend(c) or ["walk"] * len(c), takes, limit=2, seed=1)
    assert all(np.array_equal(a, b) for a, b in zip(clips, again, strict=True))  # deterministic per seed


def test_vocabulary_section_refuses_a_model_without_vocabulary(tiny):
    import dataclasses

    from amd.eval.vocabulary_eval import vocabulary_section

    models, takes = tiny
    with pytest.raises(ValueError, match="no vocabulary.json"):
        vocabulary_section(dataclasses.replace(models, vocabulary=None), lambda c: [], takes)
