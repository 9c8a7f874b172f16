"""`amd generate` and amd.generate on a tiny exported model; the text-encoder and seam-readout vectors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from amd.eval.metrics import foot_skate_ratio, jerk_curve, transition_jerk, transition_window
from amd.text_encoder import TextEncoder

TESTDATA = Path(__file__).resolve().parents[2] / "testdata"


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
