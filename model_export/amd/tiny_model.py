"""A tiny random-weight model directory, exported through the real `amd export` (`python -m amd.tiny_model OUT_DIR`).

Tests, the backend's and the studio's checks need a complete, valid model directory long before (and without)
the shipped training run. This writes one in a few seconds: a random-weight checkpoint of the `tiny` config laid
out exactly as `amd train` writes it, beside a small synthetic prepared folder (feature stats, the skeleton, a few
synthetic test takes and one compound pair, so that the manifest's "reference" figures come from the same code
as a real export; the takes carry labels and captions, and again as a training split, for the vocabulary card:
six captions in the bank, three held-out phrasings, so vocabulary.json is tiny), then `export_model` turns it
into `OUT_DIR/<version>/` and `OUT_DIR/current.json`.
Everything is a function of the seed: the same seed gives the same files and so the same version.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from .core.features import features_to_joints, joints_to_features
from .core.skeleton import N_FEATURES, Skeleton

SYNTHETIC_TAKE_FRAMES = 81  # 4 s of joints (80 feature frames): long enough for the 60-frame transition window
SYNTHETIC_TAKES = 3
# Labels and captions of the synthetic walks, for the vocabulary card (amd.vocabulary): a few training captions
# and held-out phrasings per take, enough for the badge's calibration halves.
SYNTHETIC_STYLES = ("neutral", "elderly", "happy")
SYNTHETIC_CAPTIONS = (
    ("a person walks forward", "someone walks along a gentle curve"),
    ("an elderly person walks slowly", "an old man walks forward carefully"),
    ("a happy person walks forward", "someone walks cheerfully in a curve"),
)
SYNTHETIC_HELDOUT = (
    ("a human strolls ahead",),
    ("a senior citizen ambles along",),
    ("a joyful figure strides onward",),
)


def _synthetic_takes(skeleton: Skeleton, seed: int) -> list[np.ndarray]:
    """A few walks along curves (joints, T x 22 x 3): plausible enough for jerk and foot-skate figures."""
    from .vectors import synthetic_turning_walk

    g = np.random.default_rng(seed)
    return [
        synthetic_turning_walk(skeleton, SYNTHETIC_TAKE_FRAMES, turn=float(g.uniform(-0.05, 0.05)))
        for _ in range(SYNTHETIC_TAKES)
    ]


def write_prepared(root: Path, seed: int = 0) -> Path:
    """A synthetic prepared folder as `amd prepare` lays it out (the parts export and its reference figures read)."""
    prepared = root / "prepared" / f"synthetic{seed:04d}"
    prepared.mkdir(parents=True)
    rng = np.random.default_rng(seed)
    np.savez(
        prepared / "stats.npz",
        mean=rng.normal(0, 0.1, N_FEATURES).astype(np.float32),
        std=rng.uniform(0.05, 0.5, N_FEATURES).astype(np.float32),
    )
    skeleton = Skeleton.from_bone_lengths(np.r_[0.0, np.full(21, 0.12)])
    skeleton.save(prepared / "skeleton.json")

    takes = _synthetic_takes(skeleton, seed)
    joints = np.concatenate(takes)
    features = np.concatenate([joints_to_features(j) for j in takes])
    entries, j0, f0 = [], 0, 0
    for k, t in enumerate(takes):
        n = len(t) - 1
        entries.append(
            {"id": f"synthetic/walk-{k}", "split": "test", "n_frames": n, "feature_range": [f0, f0 + n],
             "joint_range": [j0, j0 + len(t)], "content": "walk", "style": SYNTHETIC_STYLES[k],
             "captions": [SYNTHETIC_CAPTIONS[k][0]], "heldout_captions": list(SYNTHETIC_HELDOUT[k])}
        )  # fmt: skip
        j0, f0 = j0 + len(t), f0 + n
    # The same walks as the training split the vocabulary card counts and the caption bank holds (the export
    # reads only their labels and lengths).
    entries += [
        {**e, "id": f"{e['id']}-train", "split": "train", "captions": list(SYNTHETIC_CAPTIONS[k]),
         "heldout_captions": []}
        for k, e in enumerate(list(entries))
    ]  # fmt: skip
    np.savez(prepared / "motion.npz", features=features.astype(np.float32), joints=joints.astype(np.float32))

    # One compound pair: take 0's features then take 1's, recovered as one motion (a real seam, no crossfade).
    p = c = SYNTHETIC_TAKE_FRAMES - 1
    pair_features = np.concatenate([joints_to_features(takes[0]), joints_to_features(takes[1])])
    pair_joints = features_to_joints(pair_features)
    pair = {"split": "test", "a": 0, "b": 1, "prev_len": p, "cur_len": c, "feature_range": [0, p + c],
            "joint_range": [0, p + c]}  # fmt: skip
    np.savez(
        prepared / "compound.npz", features=pair_features.astype(np.float32), joints=pair_joints.astype(np.float32)
    )
    from .eval.metrics import mean_jerk

    compound = {"pairs": [pair], "gt_jerk_mean": round(mean_jerk(takes), 6)}
    index = {"config": {"synthetic": True, "seed": seed}, "takes": entries, "compound_pairs": compound}
    (prepared / "index.json").write_text(json.dumps(index) + "\n")
    return prepared


def write_checkpoint(root: Path, seed: int = 0) -> Path:
    """A random-weight tiny checkpoint laid out as `amd train` writes it, with a synthetic prepared folder beside it."""
    import torch

    from .model import Denoiser, DurationConfig, DurationNet
    from .model.duration import N_CLASSES
    from .train import load_config

    prepared = write_prepared(root, seed)
    cfg = dataclasses.replace(load_config("tiny"), data_dir=str(prepared))
    dcfg = cfg.denoiser()
    torch.manual_seed(seed)
    model = Denoiser(dcfg)
    with torch.no_grad():  # random weights large enough that text and music visibly move the output
        for p in model.parameters():
            p.normal_(std=0.1)
    out = root / "train"
    out.mkdir()
    ckpt = {
        "model": model.state_dict(),
        "ema": model.state_dict(),
        "optimizer": {},
        "step": 6,
        "config": cfg.to_dict(),
        "denoiser": dcfg.to_dict(),
        "data_key": prepared.name,
        "world": 1,
    }
    torch.save(ckpt, out / "ckpt.pt")
    ecfg = DurationConfig(hidden=cfg.duration_hidden)
    duration = DurationNet(ecfg)
    with torch.no_grad():  # spread the logits so the argmax depends on the prompt
        for p in duration.parameters():
            p.normal_(std=0.2)
    torch.save({"state": duration.state_dict(), "config": ecfg.to_dict(), "n_classes": N_CLASSES}, out / "duration.pt")
    meta = {
        "config": cfg.to_dict(),
        "data": {"prepared_key": prepared.name, "prepared_dir": str(prepared), "sha256": {}},
    }
    (out / "config.json").write_text(json.dumps(meta))
    return out


def make_tiny_model(out_root: Path | str, seed: int = 0) -> Path:
    """Export a tiny random-weight model to out_root/<version>/ (and out_root/current.json); returns its path."""
    from .export import export_model

    with tempfile.TemporaryDirectory(prefix="amd-tiny-") as tmp:
        return export_model(write_checkpoint(Path(tmp), seed), Path(out_root))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m amd.tiny_model", description=__doc__.splitlines()[0])
    p.add_argument("out_dir", help="models root: the version folder and current.json are written inside")
    p.add_argument("--seed", type=int, default=0, help="weights, stats and synthetic data seed (default 0)")
    args = p.parse_args(argv)
    print(make_tiny_model(Path(args.out_dir), args.seed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
