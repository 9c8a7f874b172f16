"""The exported model as the evaluation runs it: a batched denoiser for amd.core.timeline, and E_D.

The exported denoiser.onnx is one guided step of ONE segment (batch 1). The evaluation generates thousands of
segments, so it offers two batched callables of the same weights (amd.core.timeline.BatchDenoiser):

- "ort": the ONNX step in a loop over the batch's items, the items split between `threads` sessions (one
  thread each) that run side by side (onnxruntime releases the GIL).
- "torch": the training checkpoint's EMA denoiser (the weights export wrote to ONNX) on the whole batch at
  once, with `threads` torch threads. It is used only after a probe shows the checkpoint is the exported
  model: one guided step on random inputs (with and without previous motion) through both, max abs difference
  <= TORCH_PARITY (export's own parity bound); otherwise the command says why and runs "ort".

Measured 2026-12-13 on this machine (shipped config 192 x 4, an intermediate checkpoint, 10 DDIM steps, CPU
seconds of the process, one thread each): 32 single test segments 3.6 s through "ort" against 7.4 s through
"torch" (batched); 8 compound pairs in all four modes (48 sampler passes) 7.1 s against 8.4 s. onnxruntime's
per-item calls beat torch's batched ones at this width, so "auto" is "ort"; "torch" stays for a GPU or a wider
model. `measure_backends` repeats the measurement on any model.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.skeleton import FPS
from ..core.timeline import Conditioning, ModelShape, Sampling
from ..vocabulary import bank_array, grounded

TORCH_PARITY = 1e-4


@dataclass
class ExportedModel:
    path: Path
    manifest: dict
    version: str
    shape: ModelShape
    sampling: Sampling
    mean: np.ndarray  # (263,) float64
    std: np.ndarray
    n_music: int
    bank: np.ndarray | None = None  # vocabulary.json's int8 caption bank, when the manifest grounds prompts
    grounding: dict | None = None

    def model_text(self, raw: np.ndarray) -> np.ndarray:
        """The embeddings the networks see (amd.generate.Models.model_text)."""
        return grounded(raw, self.bank, self.grounding)


def load_exported(model_dir: Path) -> ExportedModel:
    from ..export import VOCABULARY_FILE, check_model_dir

    manifest = check_model_dir(model_dir)
    grounding = manifest.get("grounding")
    bank = bank_array(json.loads((model_dir / VOCABULARY_FILE).read_text())) if grounding else None
    d = manifest["denoiser"]
    stats = json.loads((model_dir / "stats.json").read_text())
    return ExportedModel(
        path=model_dir,
        manifest=manifest,
        version=str(manifest["version"]),
        shape=ModelShape(int(d["prev_frames"]), int(d["max_frames"]), int(d["frames_per_token"]), int(d["n_features"])),
        sampling=Sampling.from_manifest(manifest),
        mean=np.asarray(stats["mean"], dtype=np.float64),
        std=np.asarray(stats["std"], dtype=np.float64),
        n_music=int(d.get("n_music", 0)),
        bank=bank,
        grounding=grounding,
    )


def timeline_spec(
    blocks: Sequence[tuple[str, int, int]], mode: str | None = None, music: dict[str, Any] | None = None
) -> dict:
    """The timeline spec of (prompt, frames, seed) blocks joined by `mode` at every seam, dancing to `music`."""
    spec: dict[str, Any] = {
        "version": 1,
        "blocks": [{"prompt": p, "duration_s": f / FPS, "seed": int(s)} for p, f, s in blocks],
        "modes": [mode] * (len(blocks) - 1) if mode else [],
    }
    if music is not None:
        spec["music"] = music
    return spec


def resolve_model_dir(path: str | Path | None) -> Path:
    """--model: a version folder, or a models root holding current.json (default models/)."""
    from ..export import DEFAULT_OUT

    p = Path(path) if path else DEFAULT_OUT
    if (p / "manifest.json").is_file():
        return p
    current = p / "current.json"
    if current.is_file():
        return p / json.loads(current.read_text())["version"]
    raise FileNotFoundError(f"{p}: neither a model folder (manifest.json) nor a models root with current.json")


def ort_session(path: Path, threads: int = 1) -> Any:
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def music_of(cond: Conditioning, b: int, frames: int, n_music: int) -> np.ndarray:
    """Item b's music slot over its first `frames` frames (float32); zeros when the conditioning has none."""
    out = np.zeros((frames, n_music), np.float32)
    if cond.music.size:
        m = cond.music[b, :frames]
        out[: len(m)] = m
    return out


def music_mask_of(cond: Conditioning, b: int, frames: int) -> np.ndarray:
    out = np.zeros(frames, np.float32)
    if cond.music_mask.size:
        m = cond.music_mask[b, :frames]
        out[: len(m)] = m
    return out


class OrtDenoiser:
    """BatchDenoiser over the exported step: item by item, the items split between `threads` sessions."""

    name = "ort"

    def __init__(self, model: ExportedModel, threads: int = 1) -> None:
        self.model = model
        self.threads = max(1, threads)
        self.sessions = [ort_session(model.path / "denoiser.onnx") for _ in range(self.threads)]
        self.pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None

    def _run(self, k: int, x: np.ndarray, t: int, cond: Conditioning, items: list[int]) -> list[tuple]:
        s, out = self.sessions[k], []
        for b in items:
            n = int(cond.length[b])
            feeds = {
                "x_t": x[b : b + 1, :n].astype(np.float32),
                "t": np.array([t], dtype=np.int64),
                "prev_motion": cond.prev_motion[b : b + 1].astype(np.float32),
                "prev_mask": cond.prev_mask[b : b + 1].astype(np.float32),
                "text_prev": cond.text_prev[b : b + 1].astype(np.float32),
                "text_cur": cond.text_cur[b : b + 1].astype(np.float32),
                "length": np.array([n], dtype=np.int64),
                "music": music_of(cond, b, n, self.model.n_music)[None],
                "music_mask": music_mask_of(cond, b, n)[None],
            }
            u, c = s.run(["x0_uncond", "x0_cond"], feeds)
            out.append((b, u[0], c[0]))
        return out

    def __call__(self, x: np.ndarray, t: int, cond: Conditioning) -> tuple[np.ndarray, np.ndarray]:
        b = len(x)
        x0u, x0c = np.zeros(x.shape), np.zeros(x.shape)
        parts = [list(range(k, b, self.threads)) for k in range(self.threads)]
        if self.pool is None:
            results = [self._run(0, x, t, cond, parts[0])]
        else:
            futures = [self.pool.submit(self._run, k, x, t, cond, p) for k, p in enumerate(parts) if p]
            results = [f.result() for f in futures]
        for res in results:
            for i, u, c in res:
                n = len(u)
                x0u[i, :n], x0c[i, :n] = u, c
        return x0u, x0c


class TorchDenoiser:
    """BatchDenoiser over the checkpoint's EMA weights, the guidance batch of two built as the export does."""

    name = "torch"

    def __init__(self, checkpoint_dir: Path, threads: int = 1, chunk: int = 64) -> None:
        import torch

        from ..model.denoiser import Denoiser, DenoiserConfig

        torch.set_num_threads(max(1, threads))
        ckpt = torch.load(checkpoint_dir / "ckpt.pt", map_location="cpu", weights_only=False)
        self.net = Denoiser(DenoiserConfig(**ckpt["denoiser"]))
        self.net.load_state_dict(ckpt["ema"])
        self.net.eval()
        self.chunk = chunk
        self.step = ckpt.get("step")

    def __call__(self, x: np.ndarray, t: int, cond: Conditioning) -> tuple[np.ndarray, np.ndarray]:
        import torch

        outs_u, outs_c = [], []
        with torch.no_grad():
            for s in range(0, len(x), self.chunk):
                sl = slice(s, s + self.chunk)
                b = len(x[sl])

                def two(a: np.ndarray, sl: slice = sl) -> torch.Tensor:
                    v = torch.from_numpy(np.asarray(a[sl], dtype=np.float32))
                    return torch.cat([v, v], dim=0)

                f = x.shape[1]
                text = torch.from_numpy(np.asarray(cond.text_cur[sl], dtype=np.float32))
                mask = torch.from_numpy(np.stack([music_mask_of(cond, i, f) for i in range(len(x))])[sl])
                x0 = self.net(
                    two(x),
                    torch.full((2 * b,), int(t), dtype=torch.int64),
                    two(cond.prev_motion),
                    two(cond.prev_mask),
                    two(cond.text_prev),
                    torch.cat([torch.zeros_like(text), text], dim=0),
                    torch.from_numpy(np.concatenate([cond.length[sl], cond.length[sl]]).astype(np.int64)),
                    two(np.stack([music_of(cond, i, f, self.net.cfg.n_music) for i in range(len(x))])),
                    torch.cat([torch.zeros_like(mask), mask], dim=0),  # the uncond half has no music (export)
                ).numpy()
                outs_u.append(x0[:b])
                outs_c.append(x0[b:])
        return np.concatenate(outs_u).astype(np.float64), np.concatenate(outs_c).astype(np.float64)


def _probe(model: ExportedModel, seed: int = 0) -> tuple[np.ndarray, int, Conditioning]:
    g = np.random.default_rng(seed)
    p, d = model.shape.prev_frames, model.shape.n_features
    lengths = np.array([min(96, model.shape.max_frames), min(48, model.shape.max_frames)], dtype=np.int64)
    f = int(lengths.max())
    text = g.normal(size=(2, 384))
    text /= np.linalg.norm(text, axis=1, keepdims=True)
    prev_mask = np.zeros((2, p))
    prev_mask[1] = 1.0
    # item 0 carries music on its first 64 frames, item 1 none: both backends must read the slot alike
    music = np.zeros((2, f, model.n_music))
    music_mask = np.zeros((2, f))
    music[0, :64], music_mask[0, :64] = g.uniform(-1, 1, size=(64, model.n_music)), 1.0
    cond = Conditioning(
        g.normal(size=(2, p, d)), prev_mask, text[::-1].copy() * prev_mask[:, :1], text, lengths, music, music_mask
    )
    return g.normal(size=(2, f, d)), 500, cond


def parity(a: Any, b: Any, model: ExportedModel) -> float:
    """Max abs difference of two BatchDenoisers' outputs on the probe (valid frames only)."""
    x, t, cond = _probe(model)
    ua, ca = a(x, t, cond)
    ub, cb = b(x, t, cond)
    worst = 0.0
    for i, n in enumerate(cond.length.tolist()):
        worst = max(worst, float(np.abs(ua[i, :n] - ub[i, :n]).max()), float(np.abs(ca[i, :n] - cb[i, :n]).max()))
    return worst


def make_denoiser(
    model: ExportedModel, backend: str, threads: int, checkpoint: Path | None, log: Any = print
) -> OrtDenoiser | TorchDenoiser:
    """The batched denoiser to evaluate with: "ort"/"auto", or "torch" only when the checkpoint is proven to be the
    export (raises otherwise, naming the difference)."""
    ort_d = OrtDenoiser(model, threads)
    if backend in ("ort", "auto"):  # auto: the faster one measured here (module docstring)
        log(f"denoiser: onnxruntime, {threads} sessions of one thread")
        return ort_d
    if backend != "torch":
        raise ValueError(f"unknown backend {backend!r}: use auto, ort or torch")
    if checkpoint is None or not (checkpoint / "ckpt.pt").is_file():
        raise FileNotFoundError(f"--backend torch needs the training checkpoint: none at {checkpoint}")
    torch_d = TorchDenoiser(checkpoint, threads)
    diff = parity(ort_d, torch_d, model)
    if diff > TORCH_PARITY:
        raise ValueError(
            f"the checkpoint at {checkpoint} (step {torch_d.step}) is not the exported model {model.version}: max abs "
            f"difference {diff:.2e} > {TORCH_PARITY}; give --checkpoint the run it was exported from, or use ort"
        )
    log(f"denoiser: torch ({threads} threads), checkpoint {checkpoint} = export {model.version} (max diff {diff:.1e})")
    return torch_d


def measure_backends(model: ExportedModel, checkpoint: Path | None, threads: int, batch: int = 32) -> dict:
    """Seconds per segment-step of each backend on one batch of `batch` 96-frame items (median of 3 calls)."""
    g = np.random.default_rng(1)
    p, d = model.shape.prev_frames, model.shape.n_features
    f = min(96, model.shape.max_frames)
    text = g.normal(size=(batch, 384))
    cond = Conditioning(
        np.zeros((batch, p, d)), np.zeros((batch, p)), np.zeros((batch, 384)), text, np.full(batch, f, np.int64)
    )
    x = g.normal(size=(batch, f, d))
    out: dict[str, float] = {}
    backends: list[Any] = [OrtDenoiser(model, threads)]
    if checkpoint is not None and (checkpoint / "ckpt.pt").is_file():
        backends.append(TorchDenoiser(checkpoint, threads))
    for den in backends:
        den(x[:2], 500, Conditioning(*(np.asarray(a)[:2] for a in vars(cond).values())))
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            den(x, 500, cond)
            times.append(time.perf_counter() - t0)
        out[den.name] = float(np.median(times)) / batch
    return out


class DurationModel:
    """duration.onnx: caption embeddings -> predicted classes (argmax of the logits)."""

    def __init__(self, model: ExportedModel) -> None:
        self.session = ort_session(model.path / "duration.onnx")

    def predict(self, text: np.ndarray) -> np.ndarray:
        out = []
        for i in range(0, len(text), 256):
            (logits,) = self.session.run(["logits"], {"text": np.asarray(text[i : i + 256], dtype=np.float32)})
            out.append(np.argmax(logits, axis=1))
        return np.concatenate(out) if out else np.zeros(0, np.int64)
