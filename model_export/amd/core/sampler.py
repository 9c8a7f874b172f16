"""The sampler: DDIM over the denoiser's x0 prediction, in diffusers' vocabulary (ported to web/src/core/sampler.ts).

THE CONTRACT

Schedule. T = 1000 training steps, beta_t = beta_start + (beta_end - beta_start) * t / (T - 1) for t = 0..T-1
(linear, 1e-4 -> 0.02), alphas_cumprod[t] = prod_{s <= t} (1 - beta_s), a running product in float64.
alpha(-1) = 1: the level "no noise left".

Timesteps ("trailing" spacing). set_timesteps(n) = [floor(T * (n - i) / n) - 1 for i = 0..n-1], integer
arithmetic: strictly descending, first T - 1 (pure noise, where an x0-predictor is trained to start), last
T // n - 1; equal to diffusers' DDIM "trailing" spacing whenever n divides T. Step i goes from t = timesteps[i]
to t_prev = timesteps[i + 1], and to t_prev = -1 after the last.

Steps, given the guided prediction x0 = guided(x0_uncond, x0_cond, w) = x0_uncond + w (x0_cond - x0_uncond):
- ddim_step (DDIM, eta): a = alpha(t), a' = alpha(t_prev), eps = (sample - sqrt(a) x0) / sqrt(1 - a),
  sigma = eta sqrt((1 - a') / (1 - a)) sqrt(1 - a / a'),
  prev = sqrt(a') x0 + sqrt(max(0, 1 - a' - sigma^2)) eps + sigma noise; t_prev = -1 returns x0 itself.
- renoise (the paper's predict-then-re-noise, q(x_t_prev | x0)): prev = sqrt(a') x0 + sqrt(1 - a') noise;
  t_prev = -1 returns x0 itself.

Loop, for n = prod(shape) elements in C order, noise from amd.core.noise.normals(seed, segment, step, n)
widened to float64, all arithmetic in float64:
- step 0 draws x_T. Without inpainting x = x_T; with it, where mask != 0, x = renoise(known, timesteps[0], x_T).
- loop index i = 1..steps (t = timesteps[i-1], t_prev as above):
  (x0_uncond, x0_cond) = model(x, t); x0 = guided(...);
  step noise = normals(seed, segment, 2i - 1, n), drawn only when used (ddim with sigma > 0, or renoise);
  x = ddim_step(x0, t, t_prev, x, eta, noise) or renoise(x0, t_prev, noise);
  with inpainting, where mask != 0: x = renoise(known, t_prev, normals(seed, segment, 2i, n)), so at the end
  (t_prev = -1) the known values are exact.
Because the noise is counter-based, a stream that is not drawn shifts nothing else.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import Literal

import numpy as np

from .noise import normals

NUM_TRAIN_TIMESTEPS = 1000
BETA_START = 1e-4
BETA_END = 0.02

# The sampling a model directory ships with (manifest.json "sampling"); the evaluator's steps x w table decides
# them, and the studio, the backend and `amd generate` all read them from the manifest, not from here.
# The shipped weights on all 352 test windows (`amd bench-sampler`), c395f5041d35 without grounding: w 1.5 is the
# best or within 0.01 of it on FID, R@3 and content accuracy at every step count; more steps lose content
# accuracy (0.793, 0.781, 0.770, 0.759 at 5, 10, 20, 50), FID and R@3 stay within 0.01: 5 steps, half 10's time.
# With grounding (9a2a7748388d) 5 and 10 steps were level (content 0.801 / 0.798). On the adaLN model 964fd01fda24
# (results/sampler_table.md) 10 steps have FID 0.035 against 5's 0.040 at w 1.5, content 0.892 / 0.884, R@3 level,
# in twice the time, and `amd evaluate` (20 repeats) took single foot skating 0.120 -> 0.115 (issue 3's limit 0.117),
# content accuracy 0.889 -> 0.895 and compound FID 0.096 -> 0.091: 10 steps (0.07 s per 6 s segment, one thread).
DEFAULT_STEPS = 10
DEFAULT_ETA = 0.0
DEFAULT_W = 1.5
DEFAULT_VARIANT: Literal["ddim", "renoise"] = "ddim"

Model = Callable[[np.ndarray, int], tuple[np.ndarray, np.ndarray]]
Variant = Literal["ddim", "renoise"]
OnStep = Callable[[int, int, np.ndarray, np.ndarray], None]


def alphas_cumprod(
    T: int = NUM_TRAIN_TIMESTEPS, beta_start: float = BETA_START, beta_end: float = BETA_END
) -> np.ndarray:
    """alpha-bar_t for t = 0..T-1 of the linear beta schedule (float64, written element by element as in TS)."""
    if T < 2:
        raise ValueError(f"T must be >= 2, got {T}")
    betas = beta_start + (beta_end - beta_start) * np.arange(T, dtype=np.float64) / (T - 1)
    return np.cumprod(1.0 - betas)


@lru_cache(maxsize=4)
def _default_alphas(T: int) -> np.ndarray:
    a = alphas_cumprod(T)
    a.setflags(write=False)
    return a


def set_timesteps(n: int, T: int = NUM_TRAIN_TIMESTEPS) -> np.ndarray:
    """n descending integer timesteps with trailing spacing: floor(T (n - i) / n) - 1, from T - 1 down."""
    if not 1 <= n <= T:
        raise ValueError(f"steps must be in 1..{T}, got {n}")
    return np.array([(T * (n - i)) // n - 1 for i in range(n)], dtype=np.int64)


def _alpha(abar: np.ndarray, t: int) -> float:
    return 1.0 if t < 0 else float(abar[t])


def guided(x0_uncond: np.ndarray, x0_cond: np.ndarray, w: float) -> np.ndarray:
    """Classifier-free guidance on the x0 prediction: x0_uncond + w (x0_cond - x0_uncond)."""
    return x0_uncond + w * (x0_cond - x0_uncond)


def ddim_step(
    x0_pred: np.ndarray,
    t: int,
    t_prev: int,
    sample: np.ndarray,
    eta: float,
    noise: np.ndarray | None = None,
    abar: np.ndarray | None = None,
) -> np.ndarray:
    """One DDIM step from level t to t_prev (-1 = clean) given the x0 prediction; noise is needed when sigma > 0."""
    if t_prev < 0:
        return x0_pred
    abar = _default_alphas(NUM_TRAIN_TIMESTEPS) if abar is None else abar
    a_t, a_prev = _alpha(abar, t), _alpha(abar, t_prev)
    eps = (sample - math.sqrt(a_t) * x0_pred) / math.sqrt(1.0 - a_t)
    sigma = eta * math.sqrt((1.0 - a_prev) / (1.0 - a_t)) * math.sqrt(1.0 - a_t / a_prev)
    prev = math.sqrt(a_prev) * x0_pred + math.sqrt(max(0.0, 1.0 - a_prev - sigma * sigma)) * eps
    if sigma > 0.0:
        if noise is None:
            raise ValueError("ddim_step with eta > 0 needs noise")
        prev = prev + sigma * noise
    return prev


def renoise(x0_pred: np.ndarray, t_prev: int, noise: np.ndarray | None, abar: np.ndarray | None = None) -> np.ndarray:
    """The paper's predict-then-re-noise step: a draw of q(x_t_prev | x0_pred); t_prev = -1 returns x0_pred."""
    if t_prev < 0:
        return x0_pred
    if noise is None:
        raise ValueError("renoise to t_prev >= 0 needs noise")
    abar = _default_alphas(NUM_TRAIN_TIMESTEPS) if abar is None else abar
    a_prev = _alpha(abar, t_prev)
    return math.sqrt(a_prev) * x0_pred + math.sqrt(1.0 - a_prev) * noise


def sample(
    model: Model,
    shape: tuple[int, ...],
    steps: int,
    eta: float,
    w: float,
    seed: int,
    segment: int,
    variant: Variant = "ddim",
    known: np.ndarray | None = None,
    mask: np.ndarray | None = None,
    *,
    T: int = NUM_TRAIN_TIMESTEPS,
    on_step: OnStep | None = None,
) -> np.ndarray:
    """The whole seeded loop of the contract above; returns the clean sample (float64, `shape`).

    `model(x, t)` returns (x0_uncond, x0_cond) for the guided batch of two; the caller closes over the
    conditioning. `on_step(i, t, x0_pred, x)` is called after each step (progress, intermediates, cancel).
    """

    # One loop for both: this is sample_batch over a batch of one (its item equals this call bit for bit).
    def batched(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        x0_uncond, x0_cond = model(x[0], t)
        return np.asarray(x0_uncond)[None], np.asarray(x0_cond)[None]

    def step_cb(i: int, t: int, x0_pred: np.ndarray, x: np.ndarray) -> None:
        if on_step is not None:
            on_step(i, t, x0_pred[0], x[0])

    out = sample_batch(
        batched,
        (1, *(int(s) for s in shape)),
        steps,
        eta,
        w,
        [seed],
        [segment],
        variant,
        None if known is None else np.asarray(known)[None],
        None if mask is None else np.asarray(mask)[None],
        T=T,
        on_step=step_cb,
    )
    return out[0]


BatchModel = Callable[[np.ndarray, int], tuple[np.ndarray, np.ndarray]]


def sample_batch(
    model: BatchModel,
    shape: tuple[int, ...],
    steps: int,
    eta: float,
    w: float,
    seeds: Sequence[int],
    segments: Sequence[int],
    variant: Variant = "ddim",
    known: np.ndarray | None = None,
    mask: np.ndarray | None = None,
    *,
    T: int = NUM_TRAIN_TIMESTEPS,
    on_step: OnStep | None = None,
) -> np.ndarray:
    """`sample` for B = shape[0] items at once, through one model call per step.

    Item b draws its noise as `sample(..., seed=seeds[b], segment=segments[b])` draws it for shape[1:] (so its
    draws are exactly that call's), and every other operation is elementwise, so item b of the result equals
    `sample(model_b, shape[1:], ..., seeds[b], segments[b], variant, known[b], mask[b])` bit for bit whenever
    item b of `model(x, t)` equals `model_b(x[b], t)`. `known` and `mask` are (B, ...) or None.
    A shorter item padded on the trailing end of its first axis gets the same draws on its valid prefix,
    because normals(..., n) is a prefix of normals(..., m > n) (amd.core.noise).
    """
    if variant not in ("ddim", "renoise"):
        raise ValueError(f"variant must be 'ddim' or 'renoise', got {variant!r}")
    if (known is None) != (mask is None):
        raise ValueError("inpainting needs both known and mask")
    shape = tuple(int(s) for s in shape)
    if len(shape) < 1 or len(seeds) != shape[0] or len(segments) != shape[0]:
        raise ValueError(f"shape {shape} needs one seed and one segment per item, got {len(seeds)}, {len(segments)}")
    item_shape = shape[1:]
    n = math.prod(item_shape)
    abar = _default_alphas(T)
    timesteps = [int(t) for t in set_timesteps(steps, T)]

    def draw(step: int) -> np.ndarray:
        out = np.empty(shape, dtype=np.float64)
        for b, (seed, segment) in enumerate(zip(seeds, segments, strict=True)):
            out[b] = normals(int(seed), int(segment), step, n).astype(np.float64).reshape(item_shape)
        return out

    keep: np.ndarray | None = None
    known64: np.ndarray | None = None
    x = draw(0)
    if known is not None and mask is not None:
        known64 = np.broadcast_to(np.asarray(known, dtype=np.float64), shape)
        keep = np.broadcast_to(np.asarray(mask) != 0, shape)
        x = np.where(keep, renoise(known64, timesteps[0], x, abar), x)

    for i in range(1, steps + 1):
        t = timesteps[i - 1]
        t_prev = timesteps[i] if i < steps else -1
        x0_uncond, x0_cond = model(x, t)
        x0_pred = guided(np.asarray(x0_uncond, dtype=np.float64), np.asarray(x0_cond, dtype=np.float64), w)
        if variant == "renoise":
            x = renoise(x0_pred, t_prev, draw(2 * i - 1) if t_prev >= 0 else None, abar)
        else:
            x = ddim_step(x0_pred, t, t_prev, x, eta, draw(2 * i - 1) if eta > 0 and t_prev >= 0 else None, abar)
        if keep is not None and known64 is not None:
            x = np.where(keep, renoise(known64, t_prev, draw(2 * i) if t_prev >= 0 else None, abar), x)
        if on_step is not None:
            on_step(i, t, x0_pred, x)
    return x
