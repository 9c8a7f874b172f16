"""`amd bench-sampler`: steps x guidance w against quality and time -> results/sampler_table.md.

Quality: on one fixed subset of the test windows (same windows, captions and noise seeds in every cell), the
exported model generates every window's caption at the window's length as a one-block timeline with
Sampling(steps, eta = the manifest's, w, variant = the manifest's); FID against the whole real test set and
R-precision top-3 (pools of 32) in the frozen evaluator's space, as `amd evaluate` measures them, plus the
content accuracy. The batched denoiser is the one `amd evaluate` uses (the same weights; see
amd.eval.generation).

Time per segment: ONE segment of SEGMENT_FRAMES frames through the exported denoiser.onnx in onnxruntime on
the CPU with one thread (the studio's per-segment cost before WASM's factor), the whole seeded sampler loop
(amd.core.sampler.sample: steps guided calls plus the numpy steps); median of TIME_RUNS runs after a warm-up.
The guidance weight does not change the work, so the time is measured once per step count.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..core.sampler import sample
from ..core.timeline import Sampling
from . import metrics
from .evaluate import FPS, RESULTS, setup, single_items, spec_of
from .generation import ExportedModel, ort_session

SEGMENT_FRAMES = 120  # 6 s: a typical studio block
TIME_RUNS = 5


def time_per_segment(model: ExportedModel, steps: int, runs: int = TIME_RUNS) -> float:
    """Median seconds of one seeded guided sampling loop of a SEGMENT_FRAMES-frame segment, ORT, 1 thread."""
    s = ort_session(model.path / "denoiser.onnx", threads=1)
    f = min(SEGMENT_FRAMES, model.shape.max_frames)
    p, d = model.shape.prev_frames, model.shape.n_features
    g = np.random.default_rng(0)
    text = g.normal(size=(1, 384)).astype(np.float32)
    text /= np.linalg.norm(text)
    feeds = {
        "prev_motion": np.zeros((1, p, d), np.float32),
        "prev_mask": np.zeros((1, p), np.float32),
        "text_prev": np.zeros((1, 384), np.float32),
        "text_cur": text,
        "length": np.array([f], dtype=np.int64),
        "music": np.zeros((1, f, model.n_music), np.float32),
        "music_mask": np.zeros((1, f), np.float32),
    }

    def step(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        u, c = s.run(["x0_uncond", "x0_cond"], {"x_t": x[None].astype(np.float32), "t": np.array([t]), **feeds})
        return u[0], c[0]

    sm = model.sampling
    sample(step, (f, d), steps, sm.eta, sm.w, 0, 0, sm.variant)  # warm-up
    times = []
    for r in range(runs):
        t0 = time.perf_counter()
        sample(step, (f, d), steps, sm.eta, sm.w, r + 1, 0, sm.variant)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_sampler(
    model_dir: str | Path | None = None,
    out: str | Path | None = None,
    steps_list: tuple[int, ...] = (5, 10, 20, 50),
    w_list: tuple[float, ...] = (1.5, 2.5, 4.0),
    items: int = 128,
    backend: str = "auto",
    threads: int = 2,
    checkpoint: str | Path | None = None,
    evaluator_config: str | Path | None = None,
    data_dir: str | Path | None = None,
    embedding_cache: str = "",
    seed: int = 0,
    log: Any = None,
    evaluator_dir: str | Path | None = None,
) -> list[dict]:
    say = log or (lambda s: print(s, flush=True))
    t_start = time.perf_counter()
    ctx = setup(
        model_dir, backend, threads, checkpoint, evaluator_config, data_dir, embedding_cache, say, evaluator_dir
    )
    data, ev = ctx.data, ctx.evaluator
    test_w = data.split_windows("test")
    n = min(items, len(test_w)) // metrics.R_PRECISION_BATCH * metrics.R_PRECISION_BATCH
    if n == 0:
        raise ValueError(f"{data.folder}: {len(test_w)} test windows, fewer than one R-precision pool")
    rng = np.random.default_rng([seed, 5000])
    windows = np.sort(rng.choice(test_w, n, replace=False))
    subset = single_items(data, windows, np.random.default_rng([seed, 5001]), heldout=False)
    seeds = rng.integers(0, 2**31, size=(n, 1))
    reference = ev.motion([data.window_features(w) for w in test_w.tolist()])["emb"]
    text = ev.text(ctx.text_of([it.prompts[0] for it in subset]))
    gt = ev.motion([it.features for it in subset])
    base = ctx.model.sampling
    rows = [
        {
            "steps": "real",
            "w": "",
            "fid": metrics.fid(reference, gt["emb"]),
            "r_precision_top3": float(np.mean([metrics.r_precision(text, gt["emb"], rng=k)[2] for k in range(10)])),
            "content_acc": metrics.accuracy(gt["content"], np.array([it.content[0] for it in subset])),
            "seconds_per_segment": None,
        }
    ]

    specs = [spec_of(it, s, None) for it, s in zip(subset, seeds, strict=True)]
    for steps in steps_list:
        t_seg = time_per_segment(ctx.model, steps)
        for w in w_list:
            t0 = time.perf_counter()
            gen = ctx.generator(replace(base, steps=steps, w=w))
            feats = [gen.features(tl) for tl in gen.timelines(specs)]
            m = ev.motion(feats)
            rows.append(
                {
                    "steps": steps,
                    "w": w,
                    "fid": metrics.fid(reference, m["emb"]),
                    "r_precision_top3": float(
                        np.mean([metrics.r_precision(text, m["emb"], rng=k)[2] for k in range(10)])
                    ),
                    "content_acc": metrics.accuracy(m["content"], np.array([it.content[0] for it in subset])),
                    "seconds_per_segment": t_seg,
                }
            )
            r = rows[-1]
            say(
                f"steps {steps:>3} w {w:>4}: FID {r['fid']:.3f}, R@3 {r['r_precision_top3']:.3f}, content "
                f"{r['content_acc']:.3f}; {t_seg:.3f} s per {SEGMENT_FRAMES}-frame segment (ORT, 1 thread); "
                f"quality run {time.perf_counter() - t0:.0f} s"
            )
    md = render(rows, ctx, n, base, seed, time.perf_counter() - t_start)
    out_dir = Path(out) if out else RESULTS
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "sampler_table.md").write_text(md)
    say(md)
    say(f"amd bench-sampler: {len(rows) - 1} cells in {(time.perf_counter() - t_start) / 60:.1f} min -> "
        f"{out_dir / 'sampler_table.md'}")  # fmt: skip
    return rows


def render(rows: list[dict], ctx: Any, n: int, base: Sampling, seed: int, seconds: float) -> str:
    m = ctx.model
    lines = [
        "# Sampler: steps x guidance w against quality and time (`amd bench-sampler`)",
        "",
        f"Model **{m.version}** (training step {m.manifest.get('step')}); evaluator sha256 "
        f"`{ctx.evaluator.sha256[:16]}`; eta {base.eta}, variant {base.variant} (the manifest's).",
        f"Quality: one fixed subset of {n} test windows (seed {seed}: the same windows, captions and noise in every "
        "cell), each generated at its own length as a one-block timeline; FID against all real test windows, "
        "R-precision top-3 in pools of 32 (mean of 10 poolings), content accuracy of the evaluator's head.",
        f"Time: one {SEGMENT_FRAMES}-frame ({SEGMENT_FRAMES / FPS:.0f} s) segment, the whole guided sampling loop "
        f"through denoiser.onnx in onnxruntime on this machine's CPU with 1 thread, median of {TIME_RUNS} runs "
        "(the WASM build in the studio is slower by FACTS.md section 12's factor).",
        f"Run: {seconds / 60:.1f} min.",
        "",
        "| steps | w | FID ↓ | R@3 ↑ | content ↑ | s / segment (ORT, 1 thread) |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        t = "–" if r["seconds_per_segment"] is None else f"{r['seconds_per_segment']:.3f}"
        lines.append(
            f"| {r['steps']} | {r['w']} | {r['fid']:.3f} | {r['r_precision_top3']:.3f} | {r['content_acc']:.3f} | {t} |"
        )
    lines.append("")
    return "\n".join(lines)


def main_bench_sampler(args: Any) -> int:
    bench_sampler(
        args.model,
        args.out,
        tuple(int(v) for v in args.steps.split(",")),
        tuple(float(v) for v in args.w.split(",")),
        items=args.items,
        backend=args.backend,
        threads=args.threads,
        checkpoint=args.checkpoint,
        evaluator_config=args.evaluator_config,
        data_dir=args.data_dir,
    )
    return 0
