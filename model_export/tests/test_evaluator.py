"""The evaluator: its loss, masking, deterministic training and hash check, and that it learned to match text to
motion (a shuffled-text control scores lower), on a small synthetic prepared folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from amd.core.features import canonicalize, joints_to_features
from amd.core.rotation import rotate_y
from amd.core.skeleton import PARENTS, Skeleton
from amd.eval import metrics
from amd.eval.data import load_eval_data, npz_member
from amd.eval.train_evaluator import (
    Evaluator,
    collate_motion,
    embed_items,
    fixed_items,
    load_evaluator_config,
    train_evaluator,
)
from amd.model.evaluator import EvaluatorConfig, EvaluatorNet, contrastive_loss, weights_sha256

# (content, style) -> speed (m/frame), turn (rad/frame); captions and held-out phrasings per label
LABELS = {
    ("walk", "neutral"): (0.06, 0.0),
    ("walk-turn-left", "neutral"): (0.06, 0.035),
    ("walk", "elderly"): (0.025, 0.0),
    ("walk-turn-left", "elderly"): (0.025, 0.035),
}
CAPTIONS = {
    ("walk", "neutral"): (
        ["a person walks forward", "someone walks straight ahead"],
        ["a person strolls on"],
    ),
    ("walk-turn-left", "neutral"): (
        ["a person walks and turns left", "someone walks in a left curve"],
        ["a person veers to the left"],
    ),
    ("walk", "elderly"): (
        ["an old man walks slowly forward", "an elderly person walks ahead"],
        ["a frail senior shuffles on"],
    ),
    ("walk-turn-left", "elderly"): (
        ["an old man walks and turns left", "an elderly person curves left"],
        ["a frail senior veers left"],
    ),
}
TAKES_PER_SPLIT = {"train": 10, "val": 3, "test": 8}
TINY_EVALUATOR = {
    "width": 32,
    "layers": 1,
    "heads": 2,
    "embed_dim": 32,
    "text_hidden": 64,
    "batch_size": 16,
    "max_steps": 60,
    "warmup_steps": 5,
    "eval_every": 10,
    "patience": 3,
    "lr": 3e-3,
}


def _walk(n: int, speed: float, turn: float, rng: np.random.Generator) -> np.ndarray:
    skeleton = Skeleton.from_bone_lengths(np.r_[0.0, np.full(21, 0.12)])
    rest = np.zeros((22, 3))
    for j in range(1, 22):
        rest[j] = rest[PARENTS[j]] + skeleton.offsets[j]
    rest[:, 1] -= rest[:, 1].min()
    t = np.arange(n)
    heading = rng.uniform(-1, 1) + turn * t
    phase = rng.uniform(0, 2 * np.pi)
    sway = 0.03 * np.sin(t[:, None] * 0.7 + phase + np.arange(22)[None, :])[..., None] * np.array([1.0, 0.2, 1.0])
    joints = np.stack([rotate_y(rest, h) for h in heading]) + sway
    joints += np.cumsum(rotate_y(np.array([0.0, 0.0, speed]), heading), axis=0)[:, None, :]
    return canonicalize(joints)


def make_eval_prepared(root: Path, seed: int = 0) -> Path:
    """A prepared folder as `amd prepare` lays it out for the evaluation: takes of 4 labels in every split (one
    window each; 32 test windows), captions and held-out phrasings, and compound pairs of test takes."""
    rng = np.random.default_rng(seed)
    folder = root / f"evalsynthetic{seed:04d}"
    folder.mkdir(parents=True)
    takes, feats, joints, windows = [], [], [], []
    f0 = j0 = 0
    for split, k in TAKES_PER_SPLIT.items():
        for label, (speed, turn) in LABELS.items():
            for _ in range(k):
                n_frames = 4 * int(rng.integers(12, 25))  # 48..96 feature frames
                j = _walk(n_frames + 1, speed, turn, rng)
                f = joints_to_features(j).astype(np.float32)
                caps, held = CAPTIONS[label]
                takes.append(
                    {
                        "id": f"synthetic/{label[0]}_{label[1]}_{len(takes):03d}",
                        "source": "synthetic",
                        "content": label[0],
                        "style": label[1],
                        "n_frames": len(f),
                        "split": split,
                        "captions": caps,
                        "heldout_captions": held if split == "test" else [],
                        "feature_range": [f0, f0 + len(f)],
                        "joint_range": [j0, j0 + len(j)],
                        "windows": [len(windows)],
                    }
                )
                windows.append([len(takes) - 1, 0, len(f)])
                feats.append(f)
                joints.append(j.astype(np.float32))
                f0, j0 = f0 + len(f), j0 + len(j)
    features = np.concatenate(feats)
    train_rows = np.concatenate([np.arange(*t["feature_range"]) for t in takes if t["split"] == "train"])
    mean, std = features[train_rows].mean(0), np.maximum(features[train_rows].std(0), 1e-3)
    # compound pairs of test takes of different labels: the last 40 frames of A, then the first 40 of B
    test = [i for i, t in enumerate(takes) if t["split"] == "test"]
    pairs, cfeats, r0 = [], [], 0
    for a, b in zip(test[:16], test[16:], strict=True):
        fa, fb = feats[a], feats[b]
        cfeats.append(np.concatenate([fa[-40:], fb[:40]]))
        pairs.append({"split": "test", "a": a, "b": b, "prev_len": 40, "cur_len": 40, "feature_range": [r0, r0 + 80]})
        r0 += 80
    compound = {"pairs": pairs, "gt_jerk_mean": 0.01}
    index = {"config": {"synthetic": True}, "takes": takes, "windows": windows, "pairs": [], "compound_pairs": compound}
    (folder / "index.json").write_text(json.dumps(index))
    np.savez(folder / "motion.npz", features=features, joints=np.concatenate(joints))
    np.savez(folder / "compound.npz", features=np.concatenate(cfeats), joints=np.zeros((1, 22, 3), np.float32))
    np.savez(folder / "stats.npz", mean=mean.astype(np.float32), std=std.astype(np.float32))
    return folder


def all_strings() -> list[str]:
    return [c for caps, held in CAPTIONS.values() for c in caps + held]


@pytest.fixture(scope="module")
def prepared(tmp_path_factory) -> tuple[Path, Path]:
    """(prepared folder, embedding cache), the cache already holding every caption."""
    from amd.text_encoder import EmbeddingCache

    base = tmp_path_factory.mktemp("evaluator")
    cache = base / "embeddings.sqlite"
    EmbeddingCache(path=cache).get_many(all_strings())
    return make_eval_prepared(base / "prepared"), cache


@pytest.fixture(scope="module")
def trained(prepared, tmp_path_factory) -> tuple[Path, object]:
    folder, cache = prepared
    cfg = load_evaluator_config(None, data_dir=str(folder), embedding_cache=str(cache), **TINY_EVALUATOR)
    out = train_evaluator(cfg, tmp_path_factory.mktemp("ev") / "a", quiet=True)
    return out, cfg


def test_npz_members_are_memory_mapped_and_equal_to_numpy_load(prepared):
    folder, _ = prepared
    mm = npz_member(folder / "motion.npz", "features")
    assert isinstance(mm, np.memmap)
    with np.load(folder / "motion.npz") as m:
        np.testing.assert_array_equal(np.asarray(mm), m["features"])


def test_contrastive_loss_is_clip_infonce_with_distinct_labels_and_counts_same_label_pairs_as_positives():
    g = torch.Generator().manual_seed(0)
    t = torch.nn.functional.normalize(torch.randn(6, 8, generator=g), dim=-1)
    m = torch.nn.functional.normalize(torch.randn(6, 8, generator=g), dim=-1)
    logits = t @ m.T / 0.1
    clip = 0.5 * (
        torch.nn.functional.cross_entropy(logits, torch.arange(6))
        + torch.nn.functional.cross_entropy(logits.T, torch.arange(6))
    )
    assert float(contrastive_loss(t, m, torch.arange(6), 0.1)) == pytest.approx(float(clip), rel=1e-6)
    # two pairs of one label: the other's motion is no longer a negative, so the loss can only fall
    same = torch.tensor([0, 0, 1, 2, 3, 4])
    assert float(contrastive_loss(t, m, same, 0.1)) < float(clip)
    # all one label: every candidate is a positive, nothing to learn
    assert float(contrastive_loss(t, m, torch.zeros(6, dtype=torch.long), 0.1)) == pytest.approx(0.0, abs=1e-6)


def test_padding_and_batch_neighbours_do_not_change_a_clips_embedding():
    torch.manual_seed(0)
    net = EvaluatorNet(EvaluatorConfig(width=32, layers=1, heads=2, embed_dim=16, n_content=3, n_style=2)).eval()
    rng = np.random.default_rng(0)
    short, long = rng.normal(size=(44, 263)).astype(np.float32), rng.normal(size=(120, 263)).astype(np.float32)
    with torch.no_grad():
        alone = net.encode_motion(*collate_motion([short]))[0]
        together = net.encode_motion(*collate_motion([long, short]))[0]
    np.testing.assert_allclose(alone[0].numpy(), together[1].numpy(), atol=1e-5)
    x, length = collate_motion([short, long])
    assert x.shape == (2, 120, 259) and length.tolist() == [44, 120] and float(x[0, 44:].abs().sum()) == 0.0


def test_training_is_deterministic_and_a_changed_weight_is_refused(trained, tmp_path):
    out, cfg = trained
    again = train_evaluator(cfg, tmp_path / "b", quiet=True)
    a = torch.load(out / "evaluator.pt", weights_only=False)
    b = torch.load(again / "evaluator.pt", weights_only=False)
    assert a["sha256"] == b["sha256"] == weights_sha256(a["state"])
    meta = json.loads((out / "evaluator.json").read_text())
    assert meta["sha256"] == a["sha256"] and set(meta["figures"]) >= {"val", "test"}
    assert Evaluator(out / "evaluator.pt").sha256 == a["sha256"]
    a["state"]["content_head.bias"][0] += 1e-3
    torch.save(a, tmp_path / "tampered.pt")
    with pytest.raises(ValueError, match="sha256"):
        Evaluator(tmp_path / "tampered.pt")


def test_trained_evaluator_matches_text_to_motion_better_than_a_shuffled_text_control(trained, prepared):
    out, cfg = trained
    folder, cache = prepared
    ev = Evaluator(out / "evaluator.pt")
    data = load_eval_data(folder)
    from amd.eval.data import embed_all_captions

    text = embed_all_captions(data, str(cache))
    items = fixed_items(data, data.split_windows("test"), seed=5)
    e = embed_items(ev.net, data, text, items)
    matched = np.mean([metrics.r_precision(e["text"], e["motion"], rng=r) for r in range(20)], axis=0)
    g = np.random.default_rng(1)
    shuffled = np.mean(
        [metrics.r_precision(e["text"][g.permutation(len(items))], e["motion"], rng=r) for r in range(20)], axis=0
    )
    assert matched[2] > shuffled[2] + 0.15, (matched, shuffled)
    labels = data.content_of[data.windows[items[:, 0], 0]]
    assert metrics.accuracy(e["content"], labels) > 0.8
