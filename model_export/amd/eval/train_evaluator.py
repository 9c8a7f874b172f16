"""`amd train-evaluator`: fit the evaluator (amd.model.evaluator) on the real TRAIN split, early-stopped on VAL.

Examples are the training split's windows (40..196 frames), each cropped with probability `crop_prob` to a
random whole-unit length >= 40 (generated segments have every length), with one of its take's captions drawn
at random. Batches hold crops of similar length (sorted within groups of 16 batches) so little compute goes to
padding; that also keeps the length from telling the pairs of a batch apart. Loss = InfoNCE (label positives)
+ w_content CE + w_style CE.

Validation every `eval_every` steps on the VAL windows at full length with fixed captions; the best state by
validation loss is kept and training stops after `patience` validations without improvement (or at
`max_steps`). Everything is seeded and runs on one thread (torch.set_num_threads(1)), so the same config on
the same data gives the same weights: `evaluator.pt` holds them with their sha256 (model.evaluator's
`weights_sha256`), and `load_or_train` retrains into the same folder when it is absent.

Out folder: .cache/eval/evaluator/<run key>/ (run key = hash of the config and the prepared data's key)
  evaluator.pt    state, configs, sha256, prepared key, figures
  evaluator.json  the same without the state: the test figures a person reads
  log.jsonl       one line per validation
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from ..data.corpus import REPO_ROOT
from ..model.evaluator import (
    UNIT,
    EvaluatorConfig,
    EvaluatorNet,
    contrastive_loss,
    keep_motion_dims,
    weights_sha256,
)
from ..model.evaluator import VERSION as NETWORK_VERSION
from . import metrics
from .data import EvalData, embed_all_captions, load_eval_data

CONFIG_PATH = Path(__file__).resolve().parent / "evaluator.json"
EVAL_ROOT = REPO_ROOT / ".cache" / "eval"
MIN_FRAMES = 40


@dataclass(frozen=True)
class EvaluatorTrainConfig:
    name: str = "evaluator"
    notes: tuple[str, ...] = ()
    # network
    width: int = 128
    layers: int = 2
    heads: int = 4
    embed_dim: int = 256
    text_hidden: int = 512
    dropout: float = 0.1
    # loss
    temperature: float = 0.1
    w_content: float = 1.0
    w_style: float = 0.5
    # data
    data_dir: str = ""  # a prepared folder; "" = amd.data.prepare.prepared_dir()
    embedding_cache: str = ""
    crop_prob: float = 0.5
    # optimisation
    batch_size: int = 64
    max_steps: int = 6000
    lr: float = 1e-3
    min_lr: float = 5e-5
    warmup_steps: int = 200
    weight_decay: float = 0.01
    eval_every: int = 250
    patience: int = 6
    seed: int = 0
    threads: int = 1

    def network(self, n_content: int, n_style: int) -> EvaluatorConfig:
        return EvaluatorConfig(
            width=self.width,
            layers=self.layers,
            heads=self.heads,
            embed_dim=self.embed_dim,
            text_hidden=self.text_hidden,
            dropout=self.dropout,
            n_content=n_content,
            n_style=n_style,
        )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["notes"] = list(self.notes)
        return d

    def run_key(self, data_key: str) -> str:
        """Folder name: what is learned (not notes or paths), the network code's version and the data."""
        learned = {k: v for k, v in self.to_dict().items() if k not in ("notes", "data_dir", "embedding_cache")}
        blob = json.dumps({"config": learned, "data": data_key, "network_version": NETWORK_VERSION}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


def load_evaluator_config(path: str | Path | None = None, **overrides: Any) -> EvaluatorTrainConfig:
    p = Path(path) if path else CONFIG_PATH
    values = json.loads(p.read_text()) if p.is_file() else {}
    values.update(overrides)
    known = {f.name for f in dataclasses.fields(EvaluatorTrainConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{p}: unknown keys {unknown}; known keys are {sorted(known)}")
    if "notes" in values:
        values["notes"] = tuple(values["notes"])
    return EvaluatorTrainConfig(**values)


def resolve_data_dir(cfg: EvaluatorTrainConfig) -> Path:
    if cfg.data_dir:
        path = Path(cfg.data_dir)
    else:
        from ..data.prepare import prepared_dir

        path = prepared_dir()
    if not (path / "index.json").is_file() or not (path / "motion.npz").is_file():
        raise FileNotFoundError(f"no prepared data at {path}: run `amd prepare` first")
    return path


# ----------------------------------------------------------------------------- batches


def collate_motion(clips: list[np.ndarray]) -> tuple[Tensor, Tensor]:
    """Raw (T_i, 263) features -> (B, F, 259) without contacts, zero-padded to the longest, and lengths.

    Lengths are cut down to whole units of 4 frames (the evaluator's token size)."""
    lengths = [len(c) // UNIT * UNIT for c in clips]
    if min(lengths) < UNIT:
        raise ValueError(f"a clip has fewer than {UNIT} frames")
    f = max(lengths)
    out = np.zeros((len(clips), f, clips[0].shape[-1] - 4), np.float32)
    for i, (c, n) in enumerate(zip(clips, lengths, strict=True)):
        out[i, :n] = keep_motion_dims(np.asarray(c[:n], dtype=np.float32))
    return torch.from_numpy(out), torch.tensor(lengths, dtype=torch.int64)


def _draw(data: EvalData, windows: np.ndarray, cfg: EvaluatorTrainConfig, rng: np.random.Generator) -> np.ndarray:
    """(window, start, length, caption row) per training window, cropped with probability crop_prob."""
    rows = []
    for w in windows.tolist():
        ti, _, n = (int(v) for v in data.windows[w])
        start, length = 0, n
        if rng.random() < cfg.crop_prob and n > MIN_FRAMES:
            length = UNIT * int(rng.integers(MIN_FRAMES // UNIT, n // UNIT + 1))
            start = int(rng.integers(0, n - length + 1))
        cap = data.caption_row[data.takes[ti]["captions"][int(rng.integers(len(data.takes[ti]["captions"])))]]
        rows.append((w, start, length, cap))
    return np.array(rows, dtype=np.int64).reshape(-1, 4)


def epoch_batches(data: EvalData, train: np.ndarray, cfg: EvaluatorTrainConfig, epoch: int) -> list[np.ndarray]:
    rng = np.random.default_rng([cfg.seed, epoch])
    items = _draw(data, train[rng.permutation(len(train))], cfg, rng)
    bs, group = cfg.batch_size, 16 * cfg.batch_size
    batches: list[np.ndarray] = []
    for g in range(0, len(items), group):
        chunk = items[g : g + group]
        chunk = chunk[np.argsort(chunk[:, 2], kind="stable")]
        batches.extend(chunk[i : i + bs] for i in range(0, len(chunk), bs) if len(chunk[i : i + bs]) >= 2)
    return [batches[i] for i in rng.permutation(len(batches))]


def fixed_items(data: EvalData, windows: np.ndarray, seed: int, heldout: bool = False) -> np.ndarray:
    """Full-length windows with one caption each, drawn by `seed` (validation and test figures)."""
    rng = np.random.default_rng(seed)
    rows = []
    for w in windows.tolist():
        t = data.takes[int(data.windows[w][0])]
        pool = t.get("heldout_captions", []) if heldout else t["captions"]
        if not pool:
            continue
        rows.append((w, 0, int(data.windows[w][2]), data.caption_row[pool[int(rng.integers(len(pool)))]]))
    return np.array(rows, dtype=np.int64).reshape(-1, 4)


def batch_tensors(data: EvalData, text: np.ndarray, items: np.ndarray) -> dict[str, Tensor]:
    clips = [data.window_features(int(w), int(s), int(n)) for w, s, n, _ in items]
    motion, length = collate_motion(clips)
    takes = data.windows[items[:, 0], 0]
    content, style = data.content_of[takes], data.style_of[takes]
    return {
        "motion": motion,
        "length": length,
        "text": torch.from_numpy(text[items[:, 3]]),
        "content": torch.from_numpy(content),
        "style": torch.from_numpy(style),
        "label": torch.from_numpy(content * len(data.styles) + style),
    }


def losses(net: EvaluatorNet, b: dict[str, Tensor], cfg: EvaluatorTrainConfig) -> dict[str, Tensor]:
    m, content, style = net.encode_motion(b["motion"], b["length"])
    t = net.encode_text(b["text"])
    nce = contrastive_loss(t, m, b["label"], cfg.temperature)
    ce_c = torch.nn.functional.cross_entropy(content, b["content"])
    ce_s = torch.nn.functional.cross_entropy(style, b["style"])
    return {"loss": nce + cfg.w_content * ce_c + cfg.w_style * ce_s, "nce": nce, "content": ce_c, "style": ce_s}


# ----------------------------------------------------------------------------- figures


@torch.no_grad()
def embed_items(net: EvaluatorNet, data: EvalData, text: np.ndarray, items: np.ndarray) -> dict[str, np.ndarray]:
    """Motion and text embeddings, content and style predictions of fixed items, in item order."""
    net.eval()
    order = np.argsort(items[:, 2], kind="stable")
    out: dict[str, list[np.ndarray]] = {"motion": [], "text": [], "content": [], "style": []}
    for i in range(0, len(order), 128):
        b = batch_tensors(data, text, items[order[i : i + 128]])
        m, c, s = net.encode_motion(b["motion"], b["length"])
        out["motion"].append(m.numpy())
        out["text"].append(net.encode_text(b["text"]).numpy())
        out["content"].append(c.argmax(-1).numpy())
        out["style"].append(s.argmax(-1).numpy())
    inv = np.argsort(order, kind="stable")
    return {k: np.concatenate(v)[inv] for k, v in out.items()}


def figures(net: EvaluatorNet, data: EvalData, text: np.ndarray, items: np.ndarray, repeats: int = 20) -> dict:
    """R-precision top-1/2/3 (pools of 32, mean over `repeats` shufflings), MM-Dist, content and style accuracy."""
    e = embed_items(net, data, text, items)
    takes = data.windows[items[:, 0], 0]
    out: dict[str, Any] = {"items": len(items)}
    if len(items) >= metrics.R_PRECISION_BATCH:  # else no full pool: the figure does not exist
        rp = np.mean([metrics.r_precision(e["text"], e["motion"], rng=r) for r in range(repeats)], axis=0)
        out |= {f"r_precision_top{k + 1}": round(float(rp[k]), 4) for k in range(3)}
    out["mm_dist"] = round(metrics.mm_dist(e["text"], e["motion"]), 4)
    out["content_acc"] = round(metrics.accuracy(e["content"], data.content_of[takes]), 4)
    out["style_acc"] = round(metrics.accuracy(e["style"], data.style_of[takes]), 4)
    return out


@torch.no_grad()
def validation_loss(net: EvaluatorNet, data: EvalData, text: np.ndarray, items: np.ndarray, cfg) -> dict[str, float]:
    """Mean loss terms over the fixed validation items in fixed, length-sorted batches of batch_size."""
    net.eval()
    order = items[np.argsort(items[:, 2], kind="stable")]
    # pools drawn by a fixed permutation, so each batch mixes lengths as R-precision's pools do
    order = order[np.random.default_rng(cfg.seed + 99).permutation(len(order))]
    totals: dict[str, float] = {}
    n = 0
    for i in range(0, len(order) - 1, cfg.batch_size):
        chunk = order[i : i + cfg.batch_size]
        if len(chunk) < 2:
            continue
        for k, v in losses(net, batch_tensors(data, text, chunk), cfg).items():
            totals[k] = totals.get(k, 0.0) + float(v) * len(chunk)
        n += len(chunk)
    return {k: v / max(n, 1) for k, v in totals.items()}


# ----------------------------------------------------------------------------- training


def _lr(cfg: EvaluatorTrainConfig, step: int) -> float:
    from ..train import warmup_cosine

    return warmup_cosine(step, cfg.lr, cfg.min_lr, cfg.warmup_steps, cfg.max_steps)


def train_evaluator(
    cfg: EvaluatorTrainConfig,
    out: Path | None = None,
    data: EvalData | None = None,
    text: np.ndarray | None = None,
    quiet: bool = False,
) -> Path:
    """Train, early-stop, freeze and hash the evaluator; returns the folder holding evaluator.pt."""
    t0 = time.time()
    torch.set_num_threads(cfg.threads)
    data = data or load_eval_data(resolve_data_dir(cfg))
    text = embed_all_captions(data, cfg.embedding_cache) if text is None else text
    out = out or EVAL_ROOT / "evaluator" / cfg.run_key(data.key)
    out.mkdir(parents=True, exist_ok=True)

    def log(msg: str) -> None:
        if not quiet:
            print(msg, flush=True)

    train_w, val_w, test_w = (data.split_windows(s) for s in ("train", "val", "test"))
    if len(train_w) < 2 or len(val_w) < 2:
        raise ValueError(f"{data.folder}: {len(train_w)} train and {len(val_w)} val windows; the evaluator needs both")
    val_items = fixed_items(data, val_w, cfg.seed + 1)
    log(
        f"evaluator: {len(train_w)} train windows, {len(val_w)} val, {len(test_w)} test; "
        f"{len(data.contents)} contents, {len(data.styles)} styles; data {data.key} -> {out}"
    )
    torch.manual_seed(cfg.seed)
    ncfg = cfg.network(len(data.contents), len(data.styles))
    net = EvaluatorNet(ncfg)
    # the training split's feature statistics (prepare's stats.npz), as the model's
    net.mean.copy_(torch.from_numpy(keep_motion_dims(data.mean)))
    net.std.copy_(torch.from_numpy(keep_motion_dims(data.std)))
    decay = [p for p in net.parameters() if p.dim() >= 2]
    no_decay = [p for p in net.parameters() if p.dim() < 2]
    opt = torch.optim.AdamW(
        [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": no_decay, "weight_decay": 0.0}], lr=cfg.lr
    )
    best: dict[str, Any] = {"loss": math.inf, "step": 0, "state": None}
    since_best, step, epoch = 0, 0, 0
    logf = (out / "log.jsonl").open("w")
    stopped = "max_steps"
    batches = epoch_batches(data, train_w, cfg, epoch)
    pos = 0
    window: list[float] = []
    while step < cfg.max_steps:
        if pos >= len(batches):
            epoch, pos = epoch + 1, 0
            batches = epoch_batches(data, train_w, cfg, epoch)
        net.train()
        for g in opt.param_groups:
            g["lr"] = _lr(cfg, step)
        terms = losses(net, batch_tensors(data, text, batches[pos]), cfg)
        opt.zero_grad(set_to_none=True)
        terms["loss"].backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        step, pos = step + 1, pos + 1
        window.append(terms["loss"].item())
        if step % cfg.eval_every == 0 or step == cfg.max_steps:
            val = validation_loss(net, data, text, val_items, cfg)
            improved = val["loss"] < best["loss"]
            if improved:
                best = {"loss": val["loss"], "step": step, "state": {k: v.clone() for k, v in net.state_dict().items()}}
                since_best = 0
            else:
                since_best += 1
            rec = {"step": step, "epoch": epoch, "train_loss": round(float(np.mean(window)), 5)}
            rec |= {f"val_{k}": round(v, 5) for k, v in val.items()}
            rec["elapsed_s"] = round(time.time() - t0, 1)
            logf.write(json.dumps(rec) + "\n")
            logf.flush()
            log(
                f"step {step} (epoch {epoch}): train {rec['train_loss']:.4f}, val {val['loss']:.4f} "
                f"(nce {val['nce']:.4f}, content {val['content']:.4f}, style {val['style']:.4f})"
                f"{' *' if improved else ''} {rec['elapsed_s']:.0f} s"
            )
            window = []
            if since_best >= cfg.patience:
                stopped = f"early stop: no better validation loss for {cfg.patience} validations"
                break
    logf.close()
    net.load_state_dict(best["state"])
    net.eval()
    state = net.state_dict()
    sha = weights_sha256(state)
    figs: dict[str, Any] = {"val": figures(net, data, text, val_items)}
    if len(test_w):
        figs["test"] = figures(net, data, text, fixed_items(data, test_w, cfg.seed + 2))
        held = fixed_items(data, test_w, cfg.seed + 3, heldout=True)
        if len(held) >= metrics.R_PRECISION_BATCH:
            figs["test_heldout_phrasings"] = figures(net, data, text, held)
    minutes = (time.time() - t0) / 60
    meta = {
        "sha256": sha,
        "network": ncfg.to_dict(),
        "train_config": cfg.to_dict(),
        "prepared_key": data.key,
        "contents": data.contents,
        "styles": data.styles,
        "best_step": best["step"],
        "steps": step,
        "stopped": stopped,
        "minutes": round(minutes, 2),
        "figures": figs,
    }
    tmp = out / "evaluator.pt.tmp"
    torch.save({"state": state, **meta}, tmp)
    os.replace(tmp, out / "evaluator.pt")
    (out / "evaluator.json").write_text(json.dumps(meta, indent=1) + "\n")
    t = figs.get("test", figs["val"])
    rp = "/".join(f"{t[f'r_precision_top{k}']:.3f}" for k in (1, 2, 3) if f"r_precision_top{k}" in t) or "n/a"
    log(
        f"amd train-evaluator: best step {best['step']} of {step} ({stopped}), {minutes:.1f} min, sha256 {sha[:16]}; "
        f"{'test' if 'test' in figs else 'val'}: R-precision {rp}, MM-Dist {t['mm_dist']:.3f}, "
        f"content {t['content_acc']:.3f}, style {t['style_acc']:.3f} -> {out}"
    )
    return out


# ----------------------------------------------------------------------------- the frozen evaluator


class Evaluator:
    """The frozen evaluator: raw features -> unit embeddings and class predictions; text -> unit embeddings."""

    def __init__(self, path: Path) -> None:
        blob = torch.load(path, map_location="cpu", weights_only=False)
        self.path = path
        self.meta = {k: v for k, v in blob.items() if k != "state"}
        self.net = EvaluatorNet(EvaluatorConfig(**blob["network"]))
        self.net.load_state_dict(blob["state"])
        self.net.eval()
        got = weights_sha256(self.net.state_dict())
        if got != blob["sha256"]:
            raise ValueError(f"{path}: weights sha256 {got} differs from the recorded {blob['sha256']}; retrain it")
        self.sha256: str = got
        self.contents: list[str] = blob["contents"]
        self.styles: list[str] = blob["styles"]

    @torch.no_grad()
    def motion(self, clips: list[np.ndarray], batch: int = 128) -> dict[str, np.ndarray]:
        """Raw (T_i, 263) clips -> {"emb": (N, D), "content": (N,), "style": (N,)} predicted classes."""
        order = np.argsort([len(c) for c in clips], kind="stable")
        embs, cs, ss = [], [], []
        for i in range(0, len(order), batch):
            m, length = collate_motion([clips[j] for j in order[i : i + batch]])
            e, c, s = self.net.encode_motion(m, length)
            embs.append(e.numpy())
            cs.append(c.argmax(-1).numpy())
            ss.append(s.argmax(-1).numpy())
        inv = np.argsort(order, kind="stable")
        return {
            "emb": np.concatenate(embs)[inv].astype(np.float64),
            "content": np.concatenate(cs)[inv],
            "style": np.concatenate(ss)[inv],
        }

    @torch.no_grad()
    def text(self, text_emb: np.ndarray) -> np.ndarray:
        return self.net.encode_text(torch.from_numpy(np.asarray(text_emb, np.float32))).numpy().astype(np.float64)


def load_or_train(cfg: EvaluatorTrainConfig | None = None, quiet: bool = False, **kwargs: Any) -> Evaluator:
    """The evaluator of this config and prepared data: loaded when trained before, else trained now (same weights)."""
    cfg = cfg or load_evaluator_config()
    data = kwargs.pop("data", None) or load_eval_data(resolve_data_dir(cfg))
    folder = kwargs.pop("out", None) or EVAL_ROOT / "evaluator" / cfg.run_key(data.key)
    if not (folder / "evaluator.pt").is_file():
        if not quiet:
            print(f"no evaluator at {folder}: training it (same config, same weights)", file=sys.stderr, flush=True)
        train_evaluator(cfg, folder, data=data, quiet=quiet, **kwargs)
    return Evaluator(folder / "evaluator.pt")
