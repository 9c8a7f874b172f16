"""`amd train`: the duration network E_D, then the AMD denoiser, on the prepared corpus.

Read top to bottom: the config (flat named values, `configs/<name>.json` over these defaults), the data
(segments cut from the prepared features, with their captions' embeddings), the diffusion loss, the duration
network's short fit, then the one training loop with its validation, checkpoints and loss curve.

Examples (TRAIN split only; VAL for the validation loss):
- a window alone: previous motion and previous text masked (a first or single segment);
- a window split in two at a random unit (split_prob): its first part is the previous motion, same caption;
- a consecutive pair of windows of one take: prev = the previous window's last `prev_frames` frames;
- a compound pair (index.json "compound_pairs", compound.npz, once prepare writes them): prev from take A,
  current from take B, each with its own captions.
The per-frame slot (issue 7, DESIGN.md section 9): a dance take's current segment carries the take's own beat
signal (amd.core.beats.motion_beat_signal of its joints, cut from the whole take) with probability p_music and
is masked otherwise, as every other example is — so the music condition is learned from the dance itself and
text-only generation (mask 0) stays what it was. dance_repeat > 1 draws each dance example that many times per
epoch (dance is ~4 % of the windows). init_from starts a fine-tune from another run's EMA weights (a parent
without the overlapping output head gets one grown with zero tails, `grow_overlap`: the same predictions).
Every current segment may be cropped (crop_prob) to a random length of 40..its own in units of 4, so all
lengths are seen; crops that follow a previous motion keep their start. Batches hold segments of similar
length (sorted within groups of batches) so little compute goes to padding.

Diffusion (amd.core.sampler's schedule): T = 1000, linear beta 1e-4 -> 0.02, t uniform, the network predicts
x0; the current text is replaced by the null (zeros) with probability p_uncond for classifier-free guidance.

Runs on CPU (torch.set_num_threads), on CUDA when there is one, and under `torchrun` with DDP (gloo on CPU,
nccl on GPU): rank 0 writes checkpoints and logs; DistributedSampler shards the examples; every rank takes
the same number of steps. Out folder (default .cache/train/<config name>/):
  ckpt.pt        model, EMA, optimiser, step, data position, RNG states, loss history
  config.json    this run's config, the denoiser config and the prepared data's key and hashes
  duration.pt    E_D and its test figures (also in duration.json)
  loss.png       the loss curve
  log.jsonl      one line per logged step and per validation
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import Tensor
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DistributedSampler
from tqdm import tqdm

from .core.beats import N_CHANNELS as N_MUSIC
from .core.sampler import NUM_TRAIN_TIMESTEPS, alphas_cumprod
from .core.skeleton import N_FEATURES
from .data.corpus import REPO_ROOT
from .model.denoiser import TEXT_DIM, Denoiser, DenoiserConfig, forward_flops, grow_overlap
from .model.duration import (
    N_CLASSES,
    DurationConfig,
    DurationNet,
    accuracy,
    baseline_predict,
    frames_to_class,
    median_baseline,
)
from .model.recovery import LossWeights, motion_losses

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
TRAIN_ROOT = REPO_ROOT / ".cache" / "train"
UNIT = 4  # frames: the window unit
MIN_FRAMES = 40

# ----------------------------------------------------------------------------- config


@dataclass(frozen=True)
class TrainConfig:
    name: str = "default"
    notes: tuple[str, ...] = ()  # free text kept with the config: measurements, why these values
    # denoiser
    width: int = 192
    depth: int = 4
    heads: int = 4
    mlp_ratio: int = 4
    frames_per_token: int = 4
    prev_frames: int = 40
    n_music: int = 4
    out_overlap: int = 0
    dropout: float = 0.1
    adaln: bool = False
    # losses: feature L2 (weight 1) plus these, in physical units (amd.model.recovery). On real batches with a
    # prediction x0 + 0.1 N (normalised) the unweighted terms are, relative to the feature term: root height
    # 0.0028, positions 0.072, rotations 0.068, velocities 0.0008, foot sliding 0.077, so 30 / 1 / 1 / 100 put
    # each at 7-9 % of it: the feature L2 leads and the geometry is not ignored. The trained model's feet slide
    # far less than noise makes them (0.0009 m² against 0.49 at step 1200 of the short run), so foot sliding
    # gets 25 to stay at a few per cent.
    w_root_height: float = 30.0
    w_positions: float = 1.0
    w_rotations: float = 1.0
    w_velocities: float = 100.0
    w_foot_sliding: float = 25.0
    w_joint_velocities: float = 0.0
    # conditioning
    p_uncond: float = 0.1
    p_music: float = 0.0  # a dance example carries its beat signal with this probability (0: the slot stays empty)
    dance_repeat: int = 1  # each dance example is drawn this many times per epoch
    init_from: str = ""  # a checkpoint (ckpt.pt) whose EMA weights start this run: a fine-tune; "" = random init
    # data
    data_dir: str = ""  # a prepared folder; "" = amd.data.prepare.prepared_dir()
    embedding_cache: str = ""  # the caption embedding SQLite file; "" = the text encoder's default
    crop_prob: float = 0.5
    split_prob: float = 0.3
    compound_pairs: bool = True
    val_items: int = 256
    # optimisation
    batch_size: int = 32
    max_steps: int = 14000
    lr: float = 5e-4
    min_lr: float = 5e-5
    warmup_steps: int = 500
    weight_decay: float = 0.01
    grad_clip: float = 1.0
    ema_decay: float = 0.999
    seed: int = 0
    # bookkeeping
    log_every: int = 25
    val_every: int = 500
    checkpoint_minutes: float = 5.0
    threads: int = 0  # torch threads per process on CPU; 0 = the CPU count divided among local ranks
    device: str = "auto"  # auto | cpu | cuda
    # duration network
    duration_hidden: int = 256
    duration_dropout: float = 0.1
    duration_steps: int = 1500
    duration_batch: int = 256
    duration_lr: float = 1e-3

    def denoiser(self) -> DenoiserConfig:
        return DenoiserConfig(
            width=self.width,
            depth=self.depth,
            heads=self.heads,
            mlp_ratio=self.mlp_ratio,
            frames_per_token=self.frames_per_token,
            prev_frames=self.prev_frames,
            n_music=self.n_music,
            out_overlap=self.out_overlap,
            dropout=self.dropout,
            adaln=self.adaln,
        )

    def loss_weights(self) -> LossWeights:
        return LossWeights(
            root_height=self.w_root_height,
            positions=self.w_positions,
            rotations=self.w_rotations,
            velocities=self.w_velocities,
            foot_sliding=self.w_foot_sliding,
            joint_velocities=self.w_joint_velocities,
        )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["notes"] = list(self.notes)
        return d


# Fields a resumed run may change: they do not change what is learned, only how the run is kept.
RESUMABLE_CHANGES = {"notes", "max_steps", "log_every", "val_every", "checkpoint_minutes", "threads", "device"}


def config_from_dict(values: dict, origin: str = "config") -> TrainConfig:
    known = {f.name: f for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise ValueError(f"{origin}: unknown keys {unknown}; known keys are {sorted(known)}")
    out: dict[str, Any] = {}
    for k, v in values.items():
        default = getattr(TrainConfig, k)
        if k == "notes":
            out[k] = tuple(v) if isinstance(v, list | tuple) else (str(v),)
        elif isinstance(default, bool):
            if not isinstance(v, bool):
                raise ValueError(f"{origin}: {k} must be true or false, got {v!r}")
            out[k] = v
        elif isinstance(default, int):
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"{origin}: {k} must be an integer, got {v!r}")
            out[k] = v
        elif isinstance(default, float):
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"{origin}: {k} must be a number, got {v!r}")
            out[k] = float(v)
        else:
            out[k] = str(v)
    cfg = TrainConfig(**out)
    cfg.denoiser()  # validates the architecture
    return cfg


def load_config(name_or_path: str) -> TrainConfig:
    """A config file's values over the defaults: a path to a .json file, or a name in amd/configs/."""
    path = Path(name_or_path)
    if not path.is_file():
        path = CONFIG_DIR / f"{name_or_path}.json"
    if not path.is_file():
        names = sorted(p.stem for p in CONFIG_DIR.glob("*.json"))
        raise FileNotFoundError(f"no config {name_or_path!r}: give a .json path or one of {names}")
    values = json.loads(path.read_text())
    values.setdefault("name", path.stem)
    return config_from_dict(values, str(path))


# ----------------------------------------------------------------------------- data


@dataclass
class MotionData:
    """Normalised features of one prepared folder (and its compound pairs), captions and examples per split.

    An example row is (cur_row, cur_len, cur_take, prev_end, prev_len, prev_take, splittable): global feature
    rows [cur_row, cur_row + cur_len) are the current segment, [prev_end - prev_len, prev_end) the previous
    motion (prev_len 0: none). Takes index `take_captions`; compound pairs' rows follow the takes' rows.
    """

    features: np.ndarray  # (rows, 263) float32, normalised
    music: np.ndarray  # (rows, 4) float32: the beat signal of dance takes' rows (zeros elsewhere)
    music_rows: np.ndarray  # (rows,) bool: the rows whose `music` is a signal (dance takes with >= 2 beats)
    mean: np.ndarray
    std: np.ndarray
    text: np.ndarray  # (captions, 384) float32 unit vectors, rows of all_captions(takes)
    take_captions: list[np.ndarray]  # per take: rows of `text` of its training captions
    heldout_captions: list[np.ndarray]  # per take: rows of its held-out phrasings (test takes only)
    takes: list[dict]
    examples: dict[str, np.ndarray]
    key: str  # the prepared folder's name (its cache key)
    hashes: dict[str, str] = field(default_factory=dict)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def resolve_prepared(cfg: TrainConfig) -> Path:
    if cfg.data_dir:
        path = Path(cfg.data_dir)
    else:
        from .data.prepare import prepared_dir

        path = prepared_dir()
    if not (path / "index.json").is_file() or not (path / "motion.npz").is_file():
        raise FileNotFoundError(f"no prepared data at {path}: run `amd prepare` first")
    return path


def all_captions(takes: list[dict]) -> list[str]:
    out: dict[str, None] = {}
    for t in takes:
        for c in t["captions"] + t.get("heldout_captions", []):
            out[c] = None
    return list(out)


def embed_captions(texts: list[str], cache_path: str) -> np.ndarray:
    from .text_encoder import EmbeddingCache

    return EmbeddingCache(path=cache_path or None).get_many(texts)


def load_data(cfg: TrainConfig, prepared: Path, text: np.ndarray | None = None) -> MotionData:
    """Read a prepared folder; `text` are the embeddings of all_captions(takes) when already computed."""
    index = json.loads((prepared / "index.json").read_text())
    takes: list[dict] = index["takes"]
    with np.load(prepared / "stats.npz") as s:
        mean, std = s["mean"].astype(np.float32), s["std"].astype(np.float32)
    hashes = {"index.json": _sha256(prepared / "index.json"), "stats.npz": _sha256(prepared / "stats.npz")}
    compound = index.get("compound_pairs") if cfg.compound_pairs else None
    compound_feats: list[np.ndarray] = []
    if compound is not None and (prepared / "compound.npz").is_file():
        with np.load(prepared / "compound.npz") as c:
            compound_feats.append(c["features"])
        hashes["compound.npz"] = _sha256(prepared / "compound.npz")
    else:
        compound = None
    with np.load(prepared / "motion.npz") as m:
        takes_feats = m["features"]
        base = len(takes_feats)
        features = np.concatenate([takes_feats, *compound_feats]).astype(np.float32, copy=False)
        music, music_rows = dance_beat_signals(m, takes, len(features))  # compound rows (>= base) carry none
    features -= mean
    features /= std

    captions = all_captions(takes)
    if text is None:
        text = embed_captions(captions, cfg.embedding_cache)
    row = {c: i for i, c in enumerate(captions)}
    take_captions = [np.array([row[c] for c in t["captions"]], dtype=np.int64) for t in takes]
    heldout = [np.array([row[c] for c in t.get("heldout_captions", [])], dtype=np.int64) for t in takes]

    p = cfg.prev_frames
    ex: dict[str, list[tuple[int, ...]]] = {"train": [], "val": [], "test": []}
    windows = index["windows"]
    for ti, start, length in windows:
        r0 = takes[ti]["feature_range"][0] + start
        ex[takes[ti]["split"]].append((r0, length, ti, 0, 0, -1, 1))
    for wp, wc in index["pairs"]:
        (tp, _, lp), (tc, sc, lc) = windows[wp], windows[wc]
        r0 = takes[tc]["feature_range"][0] + sc
        ex[takes[tc]["split"]].append((r0, lc, tc, r0, min(p, lp), tp, 0))
    for e in compound["pairs"] if compound else []:
        r0 = base + e["feature_range"][0] + e["prev_len"]
        ex[e["split"]].append((r0, e["cur_len"], e["b"], r0, min(p, e["prev_len"]), e["a"], 0))
    examples = {k: np.array(v, dtype=np.int64).reshape(-1, 7) for k, v in ex.items()}
    return MotionData(
        features, music, music_rows, mean, std, text, take_captions, heldout, takes, examples, prepared.name, hashes
    )


def dance_beat_signals(motion: Mapping[str, np.ndarray], takes: list[dict], rows: int) -> tuple[np.ndarray, np.ndarray]:
    """The beat signal of every dance take from its own joints, laid on the take's feature rows.

    motion: the open motion.npz (its "joints" are read only when there is a dance take).
    Feature row i of a take is joint frame i (the features hold T - 1 frames: the last joint frame only gives
    the last velocity), so the take's signal over its T joint frames is cut to the feature rows."""
    from .core.beats import motion_beat_signal
    from .data.labels import DANCE

    music = np.zeros((rows, N_MUSIC), np.float32)
    ok = np.zeros(rows, bool)
    dance = [t for t in takes if t["content"] == DANCE]
    if not dance:
        return music, ok
    joints = motion["joints"]
    for t in dance:
        (f0, f1), (j0, j1) = t["feature_range"], t["joint_range"]
        signal = motion_beat_signal(joints[j0:j1])
        n = f1 - f0
        music[f0:f1] = signal.channels[:n]
        ok[f0:f1] = signal.mask[:n] > 0
    return music, ok


# A spec is one drawn example: (cur_row, cur_len, prev_end, prev_len, text_cur, text_prev, music); text -1 = null,
# music 1 = the current segment carries its beat signal.
def draw_spec(data: MotionData, ex: np.ndarray, cfg: TrainConfig, rng: np.random.Generator, train: bool) -> list[int]:
    cur_row, cur_len, cur_take, prev_end, prev_len, prev_take, splittable = (int(v) for v in ex)
    p = cfg.prev_frames
    if splittable and prev_len == 0 and cur_len >= p + MIN_FRAMES and rng.random() < cfg.split_prob:
        k = UNIT * int(rng.integers(math.ceil(p / UNIT), (cur_len - MIN_FRAMES) // UNIT + 1))
        prev_end, prev_len, prev_take = cur_row + k, p, cur_take
        cur_row, cur_len = cur_row + k, cur_len - k
    if rng.random() < cfg.crop_prob:
        new_len = UNIT * int(rng.integers(MIN_FRAMES // UNIT, cur_len // UNIT + 1))
        if prev_len == 0:
            cur_row += int(rng.integers(0, cur_len - new_len + 1))
        cur_len = new_len
    text_cur = int(rng.choice(data.take_captions[cur_take]))
    if train and rng.random() < cfg.p_uncond:
        text_cur = -1
    text_prev = int(rng.choice(data.take_captions[prev_take])) if prev_len > 0 else -1
    # Drawn only where it can be on, so configs without music draw exactly the numbers they always drew.
    music = int(cfg.p_music > 0 and bool(data.music_rows[cur_row]) and rng.random() < cfg.p_music)
    return [cur_row, cur_len, prev_end, prev_len, text_cur, text_prev, music]


def epoch_batches(
    data: MotionData, cfg: TrainConfig, epoch: int, rank: int = 0, world: int = 1, batch_size: int | None = None
) -> list[np.ndarray]:
    """This rank's batches of specs for one epoch over the training examples, deterministic in (seed, epoch, rank).

    DistributedSampler shards and shuffles the examples (every rank gets as many); each is drawn into a spec;
    specs are sorted by length within groups of 16 batches, cut into batches, and the batches shuffled.
    """
    bs = batch_size or cfg.batch_size
    examples = data.examples["train"]
    if cfg.dance_repeat > 1:
        dance = examples[data.music_rows[examples[:, 0]]]
        examples = np.concatenate([examples, *[dance] * (cfg.dance_repeat - 1)])
    shard: Any = range(len(examples))  # the sampler needs only len()
    sampler: DistributedSampler = DistributedSampler(shard, num_replicas=world, rank=rank, shuffle=True, seed=cfg.seed)
    sampler.set_epoch(epoch)
    rng = np.random.default_rng([cfg.seed, epoch, rank])
    specs = np.array([draw_spec(data, examples[i], cfg, rng, train=True) for i in sampler], dtype=np.int64)
    batches: list[np.ndarray] = []
    group = 16 * bs
    for g in range(0, len(specs), group):
        chunk = specs[g : g + group]
        chunk = chunk[np.argsort(chunk[:, 1], kind="stable")]
        batches.extend(chunk[i : i + bs] for i in range(0, len(chunk), bs))
    order = np.random.default_rng([cfg.seed, epoch]).permutation(len(batches))  # one order: equal sizes per step
    return [batches[i] for i in order]


def validation_specs(data: MotionData, cfg: TrainConfig) -> np.ndarray:
    """A fixed set of validation specs (same every call, every run of the config), sorted by length."""
    rng = np.random.default_rng([cfg.seed, 12345])
    examples = data.examples["val"]
    if len(examples) > cfg.val_items:
        examples = examples[np.sort(rng.choice(len(examples), cfg.val_items, replace=False))]
    specs = np.array([draw_spec(data, e, cfg, rng, train=False) for e in examples], dtype=np.int64).reshape(-1, 7)
    return specs[np.argsort(specs[:, 1], kind="stable")]


def collate(data: MotionData, specs: np.ndarray, cfg: TrainConfig) -> dict[str, Tensor]:
    """Specs -> the denoiser's inputs (without x_t and t) and the clean target x0, padded to the longest."""
    b, p = len(specs), cfg.prev_frames
    f = int(specs[:, 1].max())
    x0 = np.zeros((b, f, N_FEATURES), np.float32)
    prev = np.zeros((b, p, N_FEATURES), np.float32)
    prev_mask = np.zeros((b, p), np.float32)
    text_cur = np.zeros((b, TEXT_DIM), np.float32)
    text_prev = np.zeros((b, TEXT_DIM), np.float32)
    music = np.zeros((b, f, cfg.n_music), np.float32)
    music_mask = np.zeros((b, f), np.float32)
    for i, (cur_row, cur_len, prev_end, prev_len, tc, tp, mu) in enumerate(specs.tolist()):
        x0[i, :cur_len] = data.features[cur_row : cur_row + cur_len]
        if mu:
            music[i, :cur_len] = data.music[cur_row : cur_row + cur_len]
            music_mask[i, :cur_len] = data.music_rows[cur_row : cur_row + cur_len]
        if prev_len > 0:
            prev[i, p - prev_len :] = data.features[prev_end - prev_len : prev_end]  # right-aligned
            prev_mask[i, p - prev_len :] = 1.0
        if tc >= 0:
            text_cur[i] = data.text[tc]
        if tp >= 0:
            text_prev[i] = data.text[tp]
    return {
        "x0": torch.from_numpy(x0),
        "prev_motion": torch.from_numpy(prev),
        "prev_mask": torch.from_numpy(prev_mask),
        "text_prev": torch.from_numpy(text_prev),
        "text_cur": torch.from_numpy(text_cur),
        "length": torch.from_numpy(specs[:, 1].copy()),
        "music": torch.from_numpy(music),
        "music_mask": torch.from_numpy(music_mask),
    }


# ----------------------------------------------------------------------------- the diffusion loss


def diffusion_losses(
    model: torch.nn.Module,
    batch: dict[str, Tensor],
    abar: Tensor,
    gen: torch.Generator,
    mean: Tensor,
    std: Tensor,
    weights: LossWeights,
) -> dict[str, Tensor]:
    """q(x_t | x0) at t ~ U{0..T-1}, the network's x0 prediction, and every loss term (masked by length)."""
    x0 = batch["x0"]
    b, f, _ = x0.shape
    t = torch.randint(0, NUM_TRAIN_TIMESTEPS, (b,), generator=gen, device=gen.device).to(x0.device)
    noise = torch.randn(x0.shape, generator=gen, device=gen.device).to(x0.device)
    a = abar[t][:, None, None]
    x_t = a.sqrt() * x0 + (1 - a).sqrt() * noise
    inputs = {k: v for k, v in batch.items() if k != "x0"}
    pred = model(x_t=x_t, t=t, **inputs)
    frame_mask = (torch.arange(f, device=x0.device)[None] < batch["length"][:, None]).to(x0.dtype)
    return motion_losses(pred, x0, frame_mask, mean, std, weights)


# ----------------------------------------------------------------------------- checkpoints


def check_finite(state: dict, prefix: str, origin: str) -> None:
    """Refuse a checkpoint holding NaN or Inf, naming the first such tensor."""
    for k, v in state.items():
        name = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            check_finite(v, name, origin)
        elif isinstance(v, list | tuple):
            check_finite(dict(enumerate(v)), name, origin)
        elif isinstance(v, Tensor) and v.is_floating_point() and not bool(torch.isfinite(v).all()):
            raise ValueError(
                f"{origin}: tensor {name} holds NaN or Inf; it cannot be resumed or exported: "
                "train afresh (without --resume) or restore an earlier checkpoint"
            )


def load_checkpoint(path: Path) -> dict:
    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    for part in ("model", "ema", "optimizer"):
        if part in ckpt:
            check_finite(ckpt[part], part, str(path))
    return ckpt


def _atomic_save(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def _atomic_text(text: str, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def plot_losses(history: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    if history["train"]:
        s, loss = np.array(history["train"]).T[:2]
        k = max(1, len(loss) // 50)
        smooth = np.convolve(loss, np.ones(k) / k, mode="valid")
        ax.plot(s, loss, color="tab:blue", alpha=0.25, lw=0.8)
        ax.plot(s[k - 1 :], smooth, color="tab:blue", label="train loss")
    if history["val"]:
        s, loss = np.array(history["val"]).T[:2]
        ax.plot(s, loss, "o-", color="tab:orange", label="val loss")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- the duration network


def fit_duration(data: MotionData, cfg: TrainConfig, device: torch.device, quiet: bool = False) -> dict:
    """Train E_D on (caption, natural length) of the training takes; figures on the test split's captions and on
    its held-out phrasings, against the per-content median of the training takes."""
    torch.manual_seed(cfg.seed)
    sets: dict[str, tuple[list[int], list[int], list[str]]] = {"train": ([], [], []), "test": ([], [], [])}
    sets["heldout"] = ([], [], [])
    for ti, t in enumerate(data.takes):
        c = int(frames_to_class([t["n_frames"]])[0])
        for name, rows in (("train", data.take_captions[ti]), ("test", data.take_captions[ti])):
            if t["split"] == name:
                sets[name][0].extend(rows.tolist())
                sets[name][1].extend([c] * len(rows))
                sets[name][2].extend([t["content"]] * len(rows))
        if t["split"] == "test":
            rows = data.heldout_captions[ti].tolist()
            sets["heldout"][0].extend(rows)
            sets["heldout"][1].extend([c] * len(rows))
            sets["heldout"][2].extend([t["content"]] * len(rows))
    x = {k: torch.from_numpy(data.text[np.array(v[0], dtype=np.int64)]).to(device) for k, v in sets.items()}
    y = {k: torch.tensor(v[1], dtype=torch.long, device=device) for k, v in sets.items()}
    n = len(y["train"])
    if n == 0:
        raise ValueError("no training takes for the duration network")
    dcfg = DurationConfig(hidden=cfg.duration_hidden, dropout=cfg.duration_dropout)
    net = DurationNet(dcfg).to(device)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.duration_lr, weight_decay=cfg.weight_decay)
    gen = torch.Generator().manual_seed(cfg.seed)
    net.train()
    for step in tqdm(range(cfg.duration_steps), desc="duration", disable=quiet, file=sys.stderr, mininterval=1):
        for g in opt.param_groups:
            g["lr"] = cfg.duration_lr * 0.5 * (1 + math.cos(math.pi * step / cfg.duration_steps))
        idx = torch.randint(0, n, (min(cfg.duration_batch, n),), generator=gen).to(device)
        loss = torch.nn.functional.cross_entropy(net(x["train"][idx]), y["train"][idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    net.eval()
    train_takes = [t for t in data.takes if t["split"] == "train"]
    train_classes = frames_to_class([t["n_frames"] for t in train_takes])
    table = median_baseline([t["content"] for t in train_takes], train_classes)
    overall = sorted(train_classes.tolist())[(len(train_classes) - 1) // 2]
    out: dict[str, Any] = {"state": net.state_dict(), "config": dcfg.to_dict(), "n_classes": N_CLASSES}
    out["baseline_table"] = table
    for name in ("train", "test", "heldout"):
        target = y[name].cpu().numpy()
        with torch.no_grad():
            logits = net(x[name]) if len(target) else torch.zeros(0, N_CLASSES)
        out[name] = {
            "examples": len(target),
            "loss": float(torch.nn.functional.cross_entropy(logits, y[name])) if len(target) else 0.0,
            "model": accuracy(logits.argmax(-1).cpu().numpy(), target),
            "baseline": accuracy(baseline_predict(table, sets[name][2], overall), target),
        }
    return out


# ----------------------------------------------------------------------------- the training loop


def _dist_setup() -> tuple[int, int, int]:
    """(rank, world size, local rank) from torchrun's environment; one process without it."""
    if "RANK" not in os.environ or int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return 0, 1, 0
    backend = "nccl" if torch.cuda.is_available() else "gloo"
    dist.init_process_group(backend)
    return dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", "0"))


def warmup_cosine(step: int, lr: float, min_lr: float, warmup: int, max_steps: int, time_frac: float = 0.0) -> float:
    """Linear warm-up, then cosine to min_lr. The cosine follows whichever runs out first, the steps or the
    time budget (`time_frac` = elapsed / --max-minutes), so a run on a loaded machine still anneals before it
    is stopped instead of ending at peak learning rate. (The evaluator's trainer uses it too.)"""
    if step < warmup:
        return lr * (step + 1) / warmup
    frac = min(1.0, max(time_frac, (step - warmup) / max(1, max_steps - warmup)))
    return min_lr + 0.5 * (lr - min_lr) * (1 + math.cos(math.pi * frac))


def _lr(cfg: TrainConfig, step: int, time_frac: float = 0.0) -> float:
    return warmup_cosine(step, cfg.lr, cfg.min_lr, cfg.warmup_steps, cfg.max_steps, time_frac)


def _optimizer(model: torch.nn.Module, cfg: TrainConfig, device: torch.device) -> torch.optim.Optimizer:
    decay = [p for p in model.parameters() if p.dim() >= 2]
    no_decay = [p for p in model.parameters() if p.dim() < 2]
    groups = [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}]
    return torch.optim.AdamW(groups, lr=cfg.lr, betas=(0.9, 0.99), fused=device.type == "cuda")


@torch.no_grad()
def validate(
    model: torch.nn.Module,
    data: MotionData,
    specs: np.ndarray,
    cfg: TrainConfig,
    abar: Tensor,
    mean: Tensor,
    std: Tensor,
    device: torch.device,
) -> dict[str, float]:
    """Mean loss terms over the fixed validation specs, with t and noise from a fixed seed (comparable over time)."""
    was_training = model.training
    model.eval()
    gen = torch.Generator().manual_seed(cfg.seed + 777)
    totals: dict[str, float] = {}
    n = 0
    for i in range(0, len(specs), 64):
        chunk = specs[i : i + 64]
        batch = {k: v.to(device) for k, v in collate(data, chunk, cfg).items()}
        terms = diffusion_losses(model, batch, abar, gen, mean, std, cfg.loss_weights())
        for k, v in terms.items():
            totals[k] = totals.get(k, 0.0) + float(v) * len(chunk)
        n += len(chunk)
    model.train(was_training)
    return {k: v / max(n, 1) for k, v in totals.items()}


def train(
    cfg: TrainConfig,
    out: Path | None = None,
    resume: bool = False,
    max_minutes: float | None = None,
    quiet: bool = False,
) -> dict:
    """Train (or resume) the duration network and the denoiser; returns the run's summary."""
    t_start = time.time()
    rank, world, local_rank = _dist_setup()
    try:
        summary = _train(
            cfg, out or TRAIN_ROOT / cfg.name, resume, max_minutes, quiet, rank, world, local_rank, t_start
        )
        if world > 1:
            dist.barrier()  # leave together: a rank tearing gloo down while its peer still talks aborts the process
        return summary
    finally:
        if world > 1:
            dist.destroy_process_group()


def _train(
    cfg: TrainConfig,
    out: Path,
    resume: bool,
    max_minutes: float | None,
    quiet: bool,
    rank: int,
    world: int,
    local_rank: int,
    t_start: float,
) -> dict:
    main = rank == 0
    quiet = quiet or not main
    use_cuda = cfg.device == "cuda" or (cfg.device == "auto" and torch.cuda.is_available())
    device = torch.device(f"cuda:{local_rank}" if use_cuda else "cpu")
    if use_cuda:
        torch.cuda.set_device(device)
        torch.backends.cuda.matmul.allow_tf32 = True
    else:
        local_world = int(os.environ.get("LOCAL_WORLD_SIZE", str(world)))
        torch.set_num_threads(cfg.threads or max(1, (os.cpu_count() or 1) // local_world))

    def log(msg: str) -> None:
        if not quiet:
            print(msg, flush=True)

    # --- data: rank 0 fills the caption cache first, so ranks never embed the same captions twice
    prepared = resolve_prepared(cfg)
    ckpt_path = out / "ckpt.pt"
    ckpt = load_checkpoint(ckpt_path) if resume and ckpt_path.is_file() else None
    if resume and ckpt is None:
        log(f"no checkpoint at {ckpt_path}: starting afresh")
    if ckpt is not None:
        _check_resumable(ckpt, cfg, prepared, ckpt_path)
    captions = all_captions(json.loads((prepared / "index.json").read_text())["takes"])
    text = embed_captions(captions, cfg.embedding_cache) if main else None
    if world > 1:
        dist.barrier()
    data = load_data(cfg, prepared, text)
    n_train = len(data.examples["train"])
    if n_train == 0:
        raise ValueError(f"{prepared}: no training examples")
    log(
        f"data {data.key}: {data.features.shape[0]} frames, {len(data.text)} captions; examples "
        + ", ".join(f"{k} {len(v)}" for k, v in data.examples.items())
    )

    # --- the duration network (small: rank 0 fits it once per out folder)
    if main:
        out.mkdir(parents=True, exist_ok=True)
        init_duration = _init_path(cfg).parent / "duration.pt" if cfg.init_from else None
        if resume and (out / "duration.pt").is_file():
            pass
        elif init_duration is not None and init_duration.is_file():  # a fine-tune keeps its parent's E_D
            _atomic_save(torch.load(init_duration, map_location="cpu", weights_only=False), out / "duration.pt")
            log(f"duration E_D taken from {init_duration}")
        else:
            d = fit_duration(data, cfg, device, quiet)
            _atomic_save(d, out / "duration.pt")
            figures = {k: v for k, v in d.items() if k != "state"}
            _atomic_text(json.dumps(figures, indent=1) + "\n", out / "duration.json")
            for name in ("test", "heldout"):
                m, b = d[name]["model"], d[name]["baseline"]
                log(
                    f"duration E_D on {d[name]['examples']} {name} captions: top-1 {m['top1']:.3f}, ±1 unit "
                    f"{m['within1']:.3f}; per-content median baseline top-1 {b['top1']:.3f}, ±1 {b['within1']:.3f}"
                )
    if world > 1:
        dist.barrier()

    # --- model, EMA, optimiser, RNG
    torch.manual_seed(cfg.seed)
    dcfg = cfg.denoiser()
    raw_model = Denoiser(dcfg).to(device)
    ema = copy.deepcopy(raw_model).eval()
    for p in ema.parameters():
        p.requires_grad_(False)
    opt = _optimizer(raw_model, cfg, device)
    gen = torch.Generator(device=device).manual_seed(cfg.seed * 1000 + rank)
    step, epoch, batch_pos, samples, elapsed = 0, 0, 0, 0, 0.0
    history: dict[str, list] = {"train": [], "val": []}
    if ckpt is not None:
        raw_model.load_state_dict(ckpt["model"])
        ema.load_state_dict(ckpt["ema"])
        opt.load_state_dict(ckpt["optimizer"])
        step, epoch, batch_pos = ckpt["step"], ckpt["epoch"], ckpt["batch_pos"]
        samples, elapsed, history = ckpt["samples"], ckpt["elapsed_s"], ckpt["history"]
        rng = ckpt["rng"][rank] if rank < len(ckpt["rng"]) else ckpt["rng"][0]
        gen.set_state(rng["gen"])
        torch.set_rng_state(rng["torch"])
        if use_cuda and "cuda" in rng:
            torch.cuda.set_rng_state(rng["cuda"], device)
        log(f"resumed {ckpt_path} at step {step} ({samples} samples)")
    elif cfg.init_from:
        parent = load_checkpoint(_init_path(cfg))
        if parent.get("data_key") != prepared.name:
            raise ValueError(
                f"init_from {cfg.init_from} was trained on prepared data {parent.get('data_key')}, the current "
                f"one is {prepared.name}: a fine-tune needs the data its parent saw"
            )
        weights, pcfg = parent["ema"], DenoiserConfig(**parent["denoiser"])  # older checkpoints lack newer fields
        if pcfg.out_overlap == 0 < dcfg.out_overlap and dataclasses.replace(pcfg, out_overlap=dcfg.out_overlap) == dcfg:
            weights = grow_overlap(weights, dcfg)  # the same function, with room to overlap
        elif pcfg != dcfg:
            raise ValueError(f"init_from {cfg.init_from}: its denoiser {parent['denoiser']} is not this config's")
        raw_model.load_state_dict(weights)
        ema.load_state_dict(weights)
        log(f"fine-tune from {cfg.init_from} (step {parent['step']}, {parent['samples']} samples): its EMA weights")
    model: torch.nn.Module = raw_model
    if world > 1:
        model = DistributedDataParallel(raw_model, device_ids=[local_rank] if use_cuda else None)

    abar = torch.tensor(alphas_cumprod(NUM_TRAIN_TIMESTEPS), dtype=torch.float32, device=device)
    mean = torch.from_numpy(data.mean).to(device)
    std = torch.from_numpy(data.std).to(device)
    weights = cfg.loss_weights()
    val_specs = validation_specs(data, cfg)
    flops = forward_flops(dcfg)
    log(
        f"denoiser {raw_model.num_params() / 1e6:.2f} M parameters, {flops['tokens']} tokens, "
        f"{flops['total'] / 1e9:.3f} GFLOP per guided step (batch 2, 196 frames); {world} process(es) on {device}"
    )

    def rng_state() -> dict:
        state = {"gen": gen.get_state(), "torch": torch.get_rng_state()}
        if use_cuda:
            state["cuda"] = torch.cuda.get_rng_state(device)
        return state

    def save() -> None:
        if not main:
            return
        rngs = [rng_state()]
        if world > 1:  # every rank's generator, so a resumed run draws what an uninterrupted one would
            gathered: list[Any] = [None] * world
            dist.gather_object(rngs[0], gathered, dst=0)
            rngs = gathered
        state = {
            "model": raw_model.state_dict(),
            "ema": ema.state_dict(),
            "optimizer": opt.state_dict(),
            "step": step,
            "epoch": epoch,
            "batch_pos": batch_pos,
            "samples": samples,
            "elapsed_s": elapsed + (time.time() - t_loop),
            "history": history,
            "rng": rngs,
            "config": cfg.to_dict(),
            "denoiser": dcfg.to_dict(),
            "data_key": data.key,
            "world": world,
        }
        _atomic_save(state, ckpt_path)
        meta = {
            "config": cfg.to_dict(),
            "denoiser": dcfg.to_dict(),
            "data": {"prepared_key": data.key, "prepared_dir": str(prepared), "sha256": data.hashes},
            "step": step,
            "samples": samples,
            "flops_per_guided_step": flops,
        }
        _atomic_text(json.dumps(meta, indent=1) + "\n", out / "config.json")
        plot_losses(history, out / "loss.png", f"{cfg.name}: step {step}, {samples} samples")

    def save_all_ranks() -> None:
        # gather_object is collective: every rank calls it, rank 0 writes
        if world > 1 and not main:
            dist.gather_object(rng_state(), None, dst=0)
            return
        save()

    logf = (out / "log.jsonl").open("a") if main else None
    t_loop = time.time()
    t_ckpt = t_loop
    loop_samples = 0
    stop_reason = "max_steps"
    bar = tqdm(total=cfg.max_steps, initial=step, desc=cfg.name, disable=quiet, file=sys.stderr, mininterval=2)
    model.train()
    last_val: dict[str, float] = {}
    train_loss = float("nan")
    window: list[float] = []
    batches = epoch_batches(data, cfg, epoch, rank, world)
    while step < cfg.max_steps:
        if batch_pos >= len(batches):
            epoch, batch_pos = epoch + 1, 0
            batches = epoch_batches(data, cfg, epoch, rank, world)
            continue
        specs = batches[batch_pos]
        time_frac = 0.0 if not max_minutes else (time.time() - t_start) / (max_minutes * 60)
        lr = _lr(cfg, step, time_frac)
        for g in opt.param_groups:
            g["lr"] = lr
        batch = {k: v.to(device, non_blocking=True) for k, v in collate(data, specs, cfg).items()}
        terms = diffusion_losses(model, batch, abar, gen, mean, std, weights)
        loss = terms["loss"]
        if not bool(torch.isfinite(loss)):
            raise FloatingPointError(
                f"loss is {loss.item()} at step {step}: lower lr (now {lr:.2e}) or grad_clip; "
                f"the last good checkpoint is {ckpt_path}"
            )
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(raw_model.parameters(), cfg.grad_clip)
        opt.step()
        with torch.no_grad():
            decay = min(cfg.ema_decay, (1 + step) / (10 + step))
            for pe, pm in zip(ema.parameters(), raw_model.parameters(), strict=True):
                pe.lerp_(pm, 1 - decay)
        step += 1
        batch_pos += 1
        n_batch = len(specs) * world
        samples += n_batch
        loop_samples += n_batch
        train_loss = loss.item()
        history["train"].append([step, train_loss, terms["features"].item()])
        window.append(train_loss)
        bar.update(1)

        # Rank 0 decides (from its clock) whether to validate, save or stop; every rank follows.
        now = time.time()
        flags = torch.tensor(
            [
                step % cfg.val_every == 0 or step == cfg.max_steps,
                now - t_ckpt >= cfg.checkpoint_minutes * 60,
                max_minutes is not None and now - t_start >= max_minutes * 60,
            ],
            dtype=torch.int64,
            device=device,
        )
        if world > 1:
            dist.broadcast(flags, src=0)
        do_val, do_save, do_stop = (bool(v) for v in flags.tolist())
        if step % cfg.log_every == 0 or do_val:
            rate = loop_samples / max(now - t_loop, 1e-9)
            bar.set_postfix(loss=f"{np.mean(window):.4f}", lr=f"{lr:.1e}", sps=f"{rate:.1f}")
            if logf is not None:
                rec = {"step": step, "samples": samples, "lr": lr, "samples_per_s": round(rate, 2)}
                rec |= {k: round(v.item(), 6) for k, v in terms.items()}
                logf.write(json.dumps(rec) + "\n")
                logf.flush()
            window = []
        if do_val and main:
            last_val = validate(ema, data, val_specs, cfg, abar, mean, std, device)
            history["val"].append([step, last_val["loss"], last_val["features"]])
            bar.write(
                f"step {step}: val loss {last_val['loss']:.4f} (features {last_val['features']:.4f}, "
                f"positions {last_val['positions']:.5f} m², foot sliding {last_val['foot_sliding']:.6f})"
            )
            if logf is not None:
                logf.write(json.dumps({"step": step, "val": {k: round(v, 6) for k, v in last_val.items()}}) + "\n")
                logf.flush()
        if do_stop:
            stop_reason = f"max_minutes {max_minutes}"
            break
        if do_save:
            save_all_ranks()
            t_ckpt = time.time()
    bar.close()
    if main and (not last_val or history["val"][-1][0] != step):
        last_val = validate(ema, data, val_specs, cfg, abar, mean, std, device)
        history["val"].append([step, last_val["loss"], last_val["features"]])
    save_all_ranks()
    if logf is not None:
        logf.close()
    digest = hashlib.sha256(b"".join(p.detach().cpu().numpy().tobytes() for p in raw_model.parameters())).hexdigest()
    digests = [digest]
    if world > 1:  # DDP keeps replicas equal; say so, or fail loudly if it did not
        digests = [""] * world
        dist.all_gather_object(digests, digest)
    minutes = (time.time() - t_start) / 60
    loop_s = time.time() - t_loop
    summary = {
        "config": cfg.name,
        "steps": step,
        "samples": samples,
        "minutes": round(minutes, 2),
        "samples_per_s": round(loop_samples / max(loop_s, 1e-9), 2),
        "train_loss": round(float(np.mean([h[1] for h in history["train"][-50:]])), 5) if history["train"] else None,
        "val_loss": round(last_val.get("loss", float("nan")), 5) if main else None,
        "stopped": stop_reason,
        "out": str(out),
        "world": world,
        "ranks_agree": len(set(digests)) == 1,
        "params_sha256": digest[:16],
    }
    if not summary["ranks_agree"]:
        raise RuntimeError(f"DDP replicas differ after {step} steps: parameter digests {digests}")
    if main:
        _atomic_text(json.dumps(summary, indent=1) + "\n", out / "summary.json")
        print(
            f"amd train: {cfg.name}, {step} steps, {samples} samples in {minutes:.1f} min "
            f"({summary['samples_per_s']} samples/s, {world} process(es), {device}), train loss "
            f"{summary['train_loss']}, val loss {summary['val_loss']}, stopped at {stop_reason} -> {out}",
            flush=True,
        )
    return summary


def _init_path(cfg: TrainConfig) -> Path:
    """init_from as given, or relative to the repository root (configs are run from anywhere)."""
    path = Path(cfg.init_from)
    return path if path.is_absolute() else REPO_ROOT / path


def _check_resumable(ckpt: dict, cfg: TrainConfig, prepared: Path, path: Path) -> None:
    if ckpt.get("data_key") != prepared.name:
        raise ValueError(
            f"{path} was trained on prepared data {ckpt.get('data_key')}, the current one is {prepared.name}: "
            "train afresh into another --out, or set data_dir to the old prepared folder"
        )
    old, new = ckpt["config"], cfg.to_dict()
    changed = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k) and k not in RESUMABLE_CHANGES)
    if changed:
        diff = ", ".join(f"{k}: {old.get(k)} -> {new.get(k)}" for k in changed)
        raise ValueError(
            f"{path} was trained with a different config ({diff}): "
            "resume with the same config or train afresh into another --out"
        )


# ----------------------------------------------------------------------------- measuring candidates


def bench(names: list[str], seconds: float = 60.0, steps_per_round: int = 5) -> list[dict]:
    """Training samples/s of candidate configs on the same real batches, interleaved round by round so a busy
    machine slows every candidate alike; FLOPs per guided step beside. `python -m amd.train bench A B C`."""
    cfgs = [load_config(n) for n in names]
    torch.set_num_threads(cfgs[0].threads or os.cpu_count() or 1)
    data = load_data(cfgs[0], resolve_prepared(cfgs[0]))
    batches = epoch_batches(data, cfgs[0], epoch=0)
    abar = torch.tensor(alphas_cumprod(NUM_TRAIN_TIMESTEPS), dtype=torch.float32)
    mean, std = torch.from_numpy(data.mean), torch.from_numpy(data.std)
    runs: list[dict[str, Any]] = []
    for cfg in cfgs:
        torch.manual_seed(0)
        model = Denoiser(cfg.denoiser()).train()
        runs.append({"cfg": cfg, "model": model, "opt": _optimizer(model, cfg, torch.device("cpu")), "s": 0.0, "n": 0})
    gen = torch.Generator().manual_seed(0)
    t_end, k = time.time() + seconds, 0
    while time.time() < t_end or k < len(runs) * 2 * steps_per_round:
        for run in runs:
            cfg = run["cfg"]
            for _ in range(steps_per_round):
                batch = collate(data, batches[k % len(batches)], cfg)
                t0 = time.time()
                loss = diffusion_losses(run["model"], batch, abar, gen, mean, std, cfg.loss_weights())["loss"]
                run["opt"].zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(run["model"].parameters(), cfg.grad_clip)
                run["opt"].step()
                if k >= len(runs) * steps_per_round:  # the first round warms up
                    run["s"] += time.time() - t0
                    run["n"] += len(batch["length"])
                k += 1
    rows = []
    for run in runs:
        cfg = run["cfg"]
        f = forward_flops(cfg.denoiser())
        sps = run["n"] / max(run["s"], 1e-9)
        rows.append(
            {
                "config": cfg.name,
                "width/depth": f"{cfg.width}/{cfg.depth}",
                "tokens": f["tokens"],
                "params_M": round(run["model"].num_params() / 1e6, 2),
                "gflop_guided_step": round(f["total"] / 1e9, 3),
                "gflop_transformer": round(f["transformer"] / 1e9, 3),
                "samples_per_s": round(sps, 1),
                "samples_in_90_min": int(sps * 5400),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    return rows


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "bench":
        bench(sys.argv[2:])
    else:
        print("usage: python -m amd.train bench CONFIG [CONFIG ...]   (training is `amd train`)", file=sys.stderr)
        sys.exit(2)
