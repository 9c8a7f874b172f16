"""`amd train` on a small synthetic prepared folder: examples, batches, loss, checkpoints, resume, DDP, E_D."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from amd.core.features import joints_to_features  # noqa: E402
from amd.core.skeleton import N_FEATURES, PARENTS, REST_DIRECTIONS  # noqa: E402
from amd.model.duration import (  # noqa: E402
    DurationConfig,
    DurationNet,
    accuracy,
    baseline_predict,
    frames_to_class,
    median_baseline,
)
from amd.train import (  # noqa: E402
    TrainConfig,
    _lr,
    collate,
    config_from_dict,
    diffusion_losses,
    epoch_batches,
    load_checkpoint,
    load_config,
    load_data,
    train,
)

BONES = [0, 0.1, 0.1, 0.12, 0.38, 0.38, 0.14, 0.4, 0.4, 0.06, 0.14, 0.14, 0.2, 0.12, 0.12, 0.1, 0.12, 0.12, 0.26, 0.26]
BONES += [0.25, 0.25]
CAPTIONS = {
    "walk": ["a person walks forward", "someone walks ahead"],
    "wave": ["a person waves the right hand", "someone waves hello"],
    "jump": ["a person jumps in place", "someone hops up and down"],
}
# (content, n_joint_frames, split)
TAKES = [
    ("walk", 260, "train"), ("walk", 130, "train"), ("wave", 61, "train"), ("wave", 90, "train"),
    ("jump", 120, "train"), ("jump", 75, "train"), ("walk", 420, "train"), ("wave", 110, "train"),
    ("walk", 150, "val"), ("wave", 81, "val"), ("jump", 100, "test"), ("walk", 140, "test"),
]  # fmt: skip
REPO = Path(__file__).resolve().parents[2]


def _synthetic_joints(n: int, content: str, rng: np.random.Generator) -> np.ndarray:
    """A body that drifts, turns and wiggles: enough structure for features, contacts and recovery."""
    rest = np.zeros((22, 3))
    for j in range(1, 22):
        rest[j] = rest[PARENTS[j]] + np.asarray(REST_DIRECTIONS[j]) * BONES[j]
    rest[:, 1] -= rest[:, 1].min()
    t = np.arange(n)[:, None, None] / 20.0
    speed = {"walk": 1.2, "wave": 0.0, "jump": 0.1}[content]
    phase = rng.uniform(0, 2 * np.pi, (1, 22, 3))
    wiggle = 0.04 * np.sin(2 * np.pi * rng.uniform(0.5, 2.0) * t + phase)
    joints = rest[None] + wiggle
    heading = rng.uniform(-0.3, 0.3) * t[:, 0, 0]
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    x, z = joints[..., 0].copy(), joints[..., 2].copy()
    joints[..., 0], joints[..., 2] = x * c + z * s, -x * s + z * c
    joints[..., 2] += speed * t[:, :, 0]
    joints[..., 1] -= joints[..., 1].min()
    return joints


def _windows(n: int) -> list[tuple[int, int]]:
    out, start = [], 0
    while n - start >= 40:
        length = min(196, (n - start) // 4 * 4)
        out.append((start, length))
        start += length
    return out


def make_prepared(root: Path) -> Path:
    """A prepared folder in prepare's format (index.json, motion.npz, stats.npz) plus one compound pair."""
    rng = np.random.default_rng(0)
    root.mkdir(parents=True)
    takes, feats, joints, windows, pairs = [], [], [], [], []
    f0 = j0 = 0
    for i, (content, n, split) in enumerate(TAKES):
        j = _synthetic_joints(n, content, rng)
        f = joints_to_features(j).astype(np.float32)
        first = len(windows)
        for start, length in _windows(len(f)):
            windows.append([i, start, length])
        pairs.extend([w, w + 1] for w in range(first, len(windows) - 1))
        takes.append(
            {
                "id": f"synthetic/{content}_{i:03d}",
                "source": "synthetic",
                "content": content,
                "style": "neutral",
                "n_frames": len(f),
                "split": split,
                "captions": CAPTIONS[content],
                "feature_range": [f0, f0 + len(f)],
                "joint_range": [j0, j0 + len(j)],
                "windows": list(range(first, len(windows))),
            }
        )
        feats.append(f)
        joints.append(j.astype(np.float32))
        f0, j0 = f0 + len(f), j0 + len(j)
    features = np.concatenate(feats)
    train_rows = np.concatenate([np.arange(*t["feature_range"]) for t in takes if t["split"] == "train"])
    mean, std = features[train_rows].mean(0), np.maximum(features[train_rows].std(0), 1e-3)
    # a compound pair as prepare's joins write it: prev from take 0 (walk), current from take 2 (wave)
    compound = np.concatenate([feats[0][-40:], feats[2][:56]])
    entry = {
        "pairs": [
            {"split": "train", "a": 0, "b": 2, "prev_len": 40, "cur_len": 56, "feature_range": [0, 96]},
        ]
    }
    index = {"config": {}, "takes": takes, "windows": windows, "pairs": pairs, "compound_pairs": entry}
    (root / "index.json").write_text(json.dumps(index))
    np.savez(root / "motion.npz", features=features, joints=np.concatenate(joints))
    np.savez(root / "compound.npz", features=compound, joints=np.zeros((97, 22, 3), np.float32))
    np.savez(root / "stats.npz", mean=mean.astype(np.float32), std=std.astype(np.float32))
    return root


@pytest.fixture(scope="module")
def prepared(tmp_path_factory) -> tuple[Path, Path]:
    """(prepared folder, embedding cache file), the cache already holding every caption."""
    from amd.text_encoder import EmbeddingCache

    base = tmp_path_factory.mktemp("train")
    folder = make_prepared(base / "prepared" / "synthetic0000")
    cache = base / "embeddings.sqlite"
    EmbeddingCache(path=cache).get_many([c for cs in CAPTIONS.values() for c in cs])
    return folder, cache


@pytest.fixture()
def cfg(prepared) -> TrainConfig:
    folder, cache = prepared
    return dataclasses.replace(load_config("tiny"), data_dir=str(folder), embedding_cache=str(cache))


def test_examples_cover_windows_consecutive_pairs_and_compound_pairs(cfg):
    data = load_data(cfg, Path(cfg.data_dir))
    ex = data.examples["train"]
    singles = ex[ex[:, 4] == 0]
    paired = ex[ex[:, 4] > 0]
    n_train_windows = sum(len(_windows(t["n_frames"])) for t in data.takes if t["split"] == "train")
    assert len(singles) == n_train_windows
    # consecutive windows of the two takes longer than 9.8 s, and the compound pair: prev take 0, current take 2
    assert len(paired) == 2 + 1
    compound = paired[paired[:, 2] != paired[:, 5]]
    assert compound[:, [2, 5]].tolist() == [[2, 0]]
    cur_row, cur_len, _, prev_end, prev_len, _, _ = compound[0].tolist()
    assert prev_end == cur_row and cur_len == 56 and prev_len == cfg.prev_frames
    raw = np.load(Path(cfg.data_dir) / "compound.npz")["features"][40]
    np.testing.assert_allclose(data.features[cur_row], (raw - data.mean) / data.std, rtol=1e-5, atol=1e-5)
    assert len(data.examples["val"]) > 0 and len(data.examples["test"]) > 0


def test_epoch_batches_are_sharded_deterministic_whole_units_and_continuous(cfg):
    data = load_data(cfg, Path(cfg.data_dir))
    cfg = dataclasses.replace(cfg, split_prob=0.5, crop_prob=0.5)
    one = np.concatenate(epoch_batches(data, cfg, epoch=3))
    assert np.array_equal(one, np.concatenate(epoch_batches(data, cfg, epoch=3)))
    assert not np.array_equal(one, np.concatenate(epoch_batches(data, cfg, epoch=4)))
    lengths = one[:, 1]
    assert np.all(lengths % 4 == 0) and lengths.min() >= 40 and lengths.max() <= 196
    with_prev = one[one[:, 3] > 0]
    assert len(with_prev) and np.all(with_prev[:, 2] == with_prev[:, 0]), "previous motion ends where cur starts"
    assert np.any(one[:, 4] == -1) or len(one) < 20  # some null texts at p_uncond 0.1
    r0, r1 = (np.concatenate(epoch_batches(data, cfg, 0, rank=r, world=2)) for r in (0, 1))
    assert len(r0) == len(r1) == (len(data.examples["train"]) + 1) // 2


def test_collate_right_aligns_short_previous_motion_and_zeroes_null_text(cfg):
    data = load_data(cfg, Path(cfg.data_dir))
    p = cfg.prev_frames
    specs = np.array([[100, 44, 100, 4, 0, 1, 0], [300, 40, 0, 0, -1, -1, 0]])
    b = collate(data, specs, cfg)
    assert b["x0"].shape == (2, 44, N_FEATURES) and b["length"].tolist() == [44, 40]
    assert b["prev_mask"][0].tolist() == [0.0] * (p - 4) + [1.0] * 4
    assert torch.equal(b["prev_motion"][0, -4:], torch.from_numpy(data.features[96:100]))
    assert torch.all(b["prev_motion"][1] == 0) and torch.all(b["x0"][1, 40:] == 0)
    assert torch.all(b["text_cur"][1] == 0) and torch.all(b["text_prev"][1] == 0)
    assert abs(float(b["text_cur"][0].norm()) - 1) < 1e-4
    assert torch.all(b["music"] == 0) and torch.all(b["music_mask"] == 0)  # no music flag: the slot stays empty


def _with_dance(cfg, content: str = "jump"):
    """The synthetic data with one content relabelled dance, its rows' beat signal computed as training does."""
    from amd.train import dance_beat_signals

    data = load_data(cfg, Path(cfg.data_dir))
    takes = [t | {"content": "dance"} if t["content"] == content else t for t in data.takes]
    with np.load(Path(cfg.data_dir) / "motion.npz") as m:
        music, rows = dance_beat_signals(m, takes, len(data.features))
    return dataclasses.replace(data, takes=takes, music=music, music_rows=rows)


def test_dance_rows_carry_their_beat_signal_only_when_drawn(cfg):
    from amd.core.beats import motion_beat_signal

    data = load_data(cfg, Path(cfg.data_dir))
    assert not data.music_rows.any() and not data.music.any()  # no dance take: an empty slot everywhere
    danced = _with_dance(cfg)
    jump = next(t for t in danced.takes if t["content"] == "dance")
    (f0, f1), (j0, j1) = jump["feature_range"], jump["joint_range"]
    with np.load(Path(cfg.data_dir) / "motion.npz") as m:
        want = motion_beat_signal(m["joints"][j0:j1])
    assert danced.music_rows[f0:f1].all() and danced.music_rows.sum() == sum(
        t["feature_range"][1] - t["feature_range"][0] for t in danced.takes if t["content"] == "dance"
    )
    np.testing.assert_allclose(danced.music[f0:f1], want.channels[: f1 - f0], atol=1e-6)

    on = dataclasses.replace(cfg, p_music=1.0, dance_repeat=3)
    specs = np.concatenate(epoch_batches(danced, on, 0))
    dance_spec = danced.music_rows[specs[:, 0]]
    assert specs[dance_spec, 6].all() and not specs[~dance_spec, 6].any()
    n_dance_examples = int(danced.music_rows[danced.examples["train"][:, 0]].sum())
    assert len(specs) == len(danced.examples["train"]) + 2 * n_dance_examples  # drawn dance_repeat times
    row = specs[dance_spec][0]
    b = collate(danced, row[None], on)
    n = int(row[1])
    np.testing.assert_array_equal(b["music"][0, :n].numpy(), danced.music[row[0] : row[0] + n])
    assert b["music_mask"][0, :n].all()
    # p_music 0 (every config before issue 7): the flag is never drawn, the specs are what they always were
    off = np.concatenate(epoch_batches(danced, cfg, 0))
    assert not off[:, 6].any()
    np.testing.assert_array_equal(off, np.concatenate(epoch_batches(load_data(cfg, Path(cfg.data_dir)), cfg, 0)))


def test_a_fine_tune_starts_from_its_parents_ema_and_keeps_its_duration_network(cfg, tmp_path):
    train(dataclasses.replace(cfg, max_steps=2), tmp_path / "parent", quiet=True)
    parent = load_checkpoint(tmp_path / "parent" / "ckpt.pt")
    # lr 0: one step leaves the weights where they started, so the child's weights are the parent's EMA
    child_cfg = dataclasses.replace(cfg, init_from=str(tmp_path / "parent" / "ckpt.pt"), lr=0.0, p_music=0.5)
    train(dataclasses.replace(child_cfg, max_steps=1), tmp_path / "child", quiet=True)
    child = load_checkpoint(tmp_path / "child" / "ckpt.pt")
    assert child["step"] == 1
    for k, v in parent["ema"].items():
        torch.testing.assert_close(child["model"][k], v, rtol=0, atol=0)
    assert (tmp_path / "child" / "duration.pt").read_bytes() == (tmp_path / "parent" / "duration.pt").read_bytes()
    with pytest.raises(ValueError, match="denoiser"):
        train(dataclasses.replace(child_cfg, width=cfg.width * 2, max_steps=1), tmp_path / "wide", quiet=True)
    # a child with the overlapping output head: its head is the parent's, grown with zero tails
    train(dataclasses.replace(child_cfg, out_overlap=2, max_steps=1), tmp_path / "overlap", quiet=True)
    grown = load_checkpoint(tmp_path / "overlap" / "ckpt.pt")["model"]
    k, o = cfg.frames_per_token, 2
    for name in ("motion_out.weight", "motion_out.bias"):
        head = grown[name].reshape(k + 2 * o, N_FEATURES, *grown[name].shape[1:])
        torch.testing.assert_close(
            head[o : o + k].reshape(parent["ema"][name].shape), parent["ema"][name], rtol=0, atol=0
        )
        assert not head[:o].any() and not head[o + k :].any()


def test_a_few_steps_reduce_the_loss_on_a_fixed_batch(cfg):
    from amd.core.sampler import alphas_cumprod
    from amd.model import Denoiser

    data = load_data(cfg, Path(cfg.data_dir))
    specs = epoch_batches(data, cfg, 0, batch_size=8)[0]
    batch = collate(data, specs, cfg)
    torch.manual_seed(0)
    model = Denoiser(cfg.denoiser())
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    abar = torch.tensor(alphas_cumprod(), dtype=torch.float32)
    mean, std = torch.from_numpy(data.mean), torch.from_numpy(data.std)
    losses = []
    for _ in range(30):
        gen = torch.Generator().manual_seed(1)  # the same t and noise every step: a fixed problem
        loss = diffusion_losses(model, batch, abar, gen, mean, std, cfg.loss_weights())["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0], losses


def test_resume_continues_the_step_count_and_gives_the_same_next_loss(cfg, tmp_path):
    cfg = dataclasses.replace(cfg, warmup_steps=100)  # the lr then depends on the step only, not on max_steps
    straight = train(dataclasses.replace(cfg, max_steps=5), tmp_path / "straight", quiet=True)
    part = train(dataclasses.replace(cfg, max_steps=3), tmp_path / "resumed", quiet=True)
    assert part["steps"] == 3
    resumed = train(dataclasses.replace(cfg, max_steps=5), tmp_path / "resumed", resume=True, quiet=True)
    assert resumed["steps"] == 5 and resumed["samples"] == straight["samples"]
    a = load_checkpoint(tmp_path / "straight" / "ckpt.pt")["history"]["train"]
    b = load_checkpoint(tmp_path / "resumed" / "ckpt.pt")["history"]["train"]
    assert [h[0] for h in b] == [1, 2, 3, 4, 5]
    np.testing.assert_allclose(np.array(b)[:, 1], np.array(a)[:, 1], rtol=1e-6, atol=0)
    assert resumed["params_sha256"] == straight["params_sha256"]
    out = tmp_path / "resumed"
    meta = json.loads((out / "config.json").read_text())
    assert meta["data"]["prepared_key"] == "synthetic0000" and meta["config"]["name"] == "tiny"
    assert meta["data"]["sha256"]["index.json"] and meta["step"] == 5
    assert (out / "loss.png").stat().st_size > 1000 and (out / "duration.pt").is_file()
    # a config that changes what is learned is refused on resume
    with pytest.raises(ValueError, match="lr"):
        train(dataclasses.replace(cfg, max_steps=6, lr=1e-3), out, resume=True, quiet=True)


def test_max_minutes_stops_cleanly_with_a_checkpoint(cfg, tmp_path):
    s = train(dataclasses.replace(cfg, max_steps=1000), tmp_path, max_minutes=0.0, quiet=True)
    assert s["steps"] == 1 and s["stopped"].startswith("max_minutes")
    assert load_checkpoint(tmp_path / "ckpt.pt")["step"] == 1


def test_learning_rate_anneals_by_the_time_budget_when_it_runs_out_before_the_steps():
    c = TrainConfig(lr=1e-3, min_lr=1e-5, warmup_steps=10, max_steps=1000)
    assert _lr(c, 5) == pytest.approx(6e-4)  # warm-up ignores the clock
    assert _lr(c, 10) == pytest.approx(1e-3)
    assert _lr(c, 10, time_frac=1.0) == pytest.approx(1e-5)  # budget spent at step 10: already at min_lr
    assert _lr(c, 505, time_frac=0.0) == pytest.approx(_lr(c, 20, time_frac=0.5))  # whichever is further
    assert _lr(c, 1000, time_frac=0.1) == pytest.approx(1e-5)


def test_nan_checkpoint_is_refused_naming_the_tensor(cfg, tmp_path):
    train(dataclasses.replace(cfg, max_steps=2), tmp_path, quiet=True)
    ckpt = torch.load(tmp_path / "ckpt.pt", weights_only=False)
    ckpt["model"]["blocks.0.mlp.fc.weight"][0, 0] = float("nan")
    torch.save(ckpt, tmp_path / "ckpt.pt")
    with pytest.raises(ValueError, match=r"tensor model\.blocks\.0\.mlp\.fc\.weight holds NaN or Inf"):
        train(dataclasses.replace(cfg, max_steps=3), tmp_path, resume=True, quiet=True)


def test_ddp_under_torchrun_two_ranks_agree_after_steps(cfg, tmp_path):
    torchrun = Path(sys.executable).with_name("torchrun")
    assert torchrun.is_file(), "torchrun is not installed beside this python (pip install -e '.[train]')"
    config = tmp_path / "tiny_ddp.json"
    values = {k: v for k, v in cfg.to_dict().items() if k != "name"} | {"max_steps": 2, "val_every": 2}
    config.write_text(json.dumps(values))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO / "model_export")}
    cmd = [str(torchrun), "--standalone", "--nproc_per_node=2", "-m", "amd.cli", "train", "--config", str(config)]
    cmd += ["--out", str(tmp_path / "out")]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["world"] == 2 and summary["ranks_agree"] and summary["steps"] == 2
    assert "amd train: tiny_ddp, 2 steps" in r.stdout
    ckpt = load_checkpoint(tmp_path / "out" / "ckpt.pt")
    assert ckpt["world"] == 2 and len(ckpt["rng"]) == 2


def test_duration_network_trains_and_the_median_baseline_is_right_on_a_toy_case():
    assert frames_to_class([10, 40, 43, 44, 196, 197, 400]).tolist() == [0, 0, 0, 1, 39, 39, 39]
    table = median_baseline(["a", "a", "a", "b", "b"], np.array([1, 2, 9, 4, 5]))
    assert table == {"a": 2, "b": 4}  # the lower median of an even count
    pred = baseline_predict(table, ["a", "b", "c"], fallback=7)
    assert pred.tolist() == [2, 4, 7]
    assert accuracy(pred, np.array([2, 5, 9])) == {"top1": 1 / 3, "within1": 2 / 3}

    torch.manual_seed(0)
    x = torch.nn.functional.normalize(torch.randn(64, 384), dim=-1)
    y = (x[:, 0] > 0).long() * 20 + 5  # two lengths, told apart by one direction of the embedding
    net = DurationNet(DurationConfig(hidden=32, dropout=0.0))
    opt = torch.optim.AdamW(net.parameters(), lr=1e-2)
    first = None
    for _ in range(60):
        loss = torch.nn.functional.cross_entropy(net(x), y)
        first = loss.item() if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.2 * first
    assert accuracy(net(x).argmax(-1).numpy(), y.numpy())["top1"] == 1.0


def test_configs_load_and_unknown_keys_are_refused():
    for path in sorted((REPO / "model_export" / "amd" / "configs").glob("*.json")):
        cfg = load_config(str(path))
        assert cfg.name == path.stem
    with pytest.raises(ValueError, match="unknown keys"):
        config_from_dict({"widht": 3})
    with pytest.raises(ValueError, match="integer"):
        config_from_dict({"width": 3.5})
    with pytest.raises(FileNotFoundError, match="tiny"):
        load_config("no-such-config")


def test_cli_has_the_train_subcommand():
    r = subprocess.run([sys.executable, "-m", "amd.cli", "train", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "--max-minutes" in r.stdout and "--resume" in r.stdout
