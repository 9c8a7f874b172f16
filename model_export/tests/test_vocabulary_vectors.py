"""testdata/vocabulary.json's writer (amd.vectors._vocabulary_doc): exact reference similarities, and a committed
file kept when only the encoder's last digit moved."""

from __future__ import annotations

import copy
import hashlib

import numpy as np
from amd import vectors
from amd.vocabulary import bank_array


def _embed(texts: list[str]) -> np.ndarray:
    """A deterministic stand-in for the text encoder: unit vectors seeded by the text."""
    out = []
    for t in texts:
        g = np.random.default_rng(int.from_bytes(hashlib.sha256(t.encode()).digest()[:8], "little"))
        v = g.normal(size=384)
        out.append(v / np.linalg.norm(v))
    return np.asarray(out, dtype=np.float32)


def _takes() -> list[dict]:
    takes = []
    for k, (content, style) in enumerate([("walk", "neutral"), ("walk", "happy"), ("run", "sad"), ("bow", "proud")]):
        base = {"content": content, "style": style, "n_frames": 100 + k}
        takes.append(
            {**base, "id": f"t/{k}", "split": "train", "captions": [f"{content} {style} {i}" for i in range(5)]}
        )
        takes.append({**base, "id": f"t/{k}-test", "split": "test", "captions": [f"{content} {style} 0"],
                      "heldout_captions": [f"held {content} {style} {i}" for i in range(4)]})  # fmt: skip
    return takes


def test_similarities_are_exact_on_the_grid() -> None:
    doc = vectors._vocabulary_doc(_takes(), _embed)
    q = bank_array(doc["vocabulary"]).astype(np.int64)
    assert doc["cases"], "no cases"
    for case in doc["cases"]:
        exact = q @ np.asarray(case["embedding_q"], dtype=np.int64)  # integer dot, times 1/4096
        want = (exact[case["order"]] / vectors.VOCABULARY_GRID).astype(np.float32) / np.float32(127)
        assert case["similarities"] == [float(w) for w in want]
        assert case["understanding"]["nearest"][0]["caption"] == doc["vocabulary"]["bank"]["captions"][case["order"][0]]


def test_a_committed_file_is_kept_for_a_last_digit_change_only() -> None:
    doc = vectors._vocabulary_doc(_takes(), _embed)
    assert vectors._same_vocabulary(doc, copy.deepcopy(doc))
    nudged = copy.deepcopy(doc)
    nudged["cases"][0]["embedding_q"][5] += 1
    assert vectors._same_vocabulary(doc, nudged)
    moved = copy.deepcopy(doc)
    moved["cases"][0]["embedding_q"][5] += 2
    assert not vectors._same_vocabulary(doc, moved)
    renamed = copy.deepcopy(doc)
    renamed["cases"][0]["prompt"] = "another prompt"
    assert not vectors._same_vocabulary(doc, renamed)
    retuned = copy.deepcopy(doc)
    retuned["vocabulary"]["thresholds"]["known"] += 1e-4
    assert not vectors._same_vocabulary(doc, retuned)
