/**
 * The sampler: a line-for-line port of `model_export/amd/core/sampler.py`, whose module docstring is THE
 * contract (schedule, trailing timesteps, `ddimStep`, `renoise`, `guided`, and which noise stream each
 * step draws). Arrays are flat, row-major Float64Arrays; all arithmetic is float64, in the same order as
 * the numpy reference, so the two agree to ~1e-9 on the same model. Tested against the loops Python
 * writes to `testdata/sampler.json`.
 *
 * - alphasCumprod[t] = Π_{s≤t} (1 − β_s), β_t = β_start + (β_end − β_start)·t/(T − 1); α(−1) = 1.
 * - setTimesteps(n)[i] = floor(T (n − i) / n) − 1 ("trailing": first T − 1); after the last, t_prev = −1.
 * - x_T = normals(seed, segment, 0); at loop index i = 1..steps the step noise is step 2i − 1 and the
 *   inpainting noise step 2i, each drawn only when used.
 *
 * The one difference from Python: `sample` awaits the model, so an onnxruntime-web session can be it.
 */
import { normals } from './noise';

export const NUM_TRAIN_TIMESTEPS = 1000;
export const BETA_START = 1e-4;
export const BETA_END = 0.02;

export type ModelOutput = readonly [x0Uncond: ArrayLike<number>, x0Cond: ArrayLike<number>];
/** `model(x, t)` returns (x0_uncond, x0_cond), the guided batch of two; conditioning lives in the closure. */
export type Model = (x: Float64Array, t: number) => ModelOutput | Promise<ModelOutput>;
export type Variant = 'ddim' | 'renoise';
/** Called after each step with the loop index i (1-based), t, the guided x0 prediction and the new sample. */
export type OnStep = (i: number, t: number, x0Pred: Float64Array, x: Float64Array) => void;

/** α-bar_t for t = 0..T−1 of the linear β schedule, a running product in float64. */
export function alphasCumprod(
  T: number = NUM_TRAIN_TIMESTEPS,
  betaStart: number = BETA_START,
  betaEnd: number = BETA_END,
): Float64Array {
  if (!Number.isInteger(T) || T < 2) throw new RangeError(`T must be an integer >= 2, got ${T}`);
  const out = new Float64Array(T);
  let prod = 1;
  for (let t = 0; t < T; t++) {
    const beta = betaStart + ((betaEnd - betaStart) * t) / (T - 1);
    prod *= 1 - beta;
    out[t] = prod;
  }
  return out;
}

const defaultAlphas = new Map<number, Float64Array>();
function alphasFor(T: number): Float64Array {
  let a = defaultAlphas.get(T);
  if (a === undefined) {
    a = alphasCumprod(T);
    defaultAlphas.set(T, a);
  }
  return a;
}

/** n descending integer timesteps with trailing spacing: floor(T (n − i) / n) − 1, from T − 1 down. */
export function setTimesteps(n: number, T: number = NUM_TRAIN_TIMESTEPS): number[] {
  if (!Number.isInteger(n) || n < 1 || n > T) throw new RangeError(`steps must be in 1..${T}, got ${n}`);
  return Array.from({ length: n }, (_, i) => Math.floor((T * (n - i)) / n) - 1);
}

function alpha(abar: Float64Array, t: number): number {
  return t < 0 ? 1 : abar[t];
}

/** Classifier-free guidance on the x0 prediction: x0_uncond + w (x0_cond − x0_uncond). */
export function guided(x0Uncond: ArrayLike<number>, x0Cond: ArrayLike<number>, w: number): Float64Array {
  if (x0Uncond.length !== x0Cond.length) {
    throw new RangeError(`x0Uncond has ${x0Uncond.length} values, x0Cond ${x0Cond.length}`);
  }
  const out = new Float64Array(x0Uncond.length);
  for (let k = 0; k < out.length; k++) out[k] = x0Uncond[k] + w * (x0Cond[k] - x0Uncond[k]);
  return out;
}

/** One DDIM step from level t to tPrev (−1 = clean) given the x0 prediction; noise is needed when σ > 0. */
export function ddimStep(
  x0Pred: Float64Array,
  t: number,
  tPrev: number,
  sample: Float64Array,
  eta: number,
  noise: ArrayLike<number> | null = null,
  abar: Float64Array = alphasFor(NUM_TRAIN_TIMESTEPS),
): Float64Array {
  if (tPrev < 0) return x0Pred;
  const aT = alpha(abar, t);
  const aPrev = alpha(abar, tPrev);
  const sqrtAT = Math.sqrt(aT);
  const sqrtOneMinusAT = Math.sqrt(1 - aT);
  const sigma = eta * Math.sqrt((1 - aPrev) / (1 - aT)) * Math.sqrt(1 - aT / aPrev);
  const cX0 = Math.sqrt(aPrev);
  const cEps = Math.sqrt(Math.max(0, 1 - aPrev - sigma * sigma));
  if (sigma > 0 && noise === null) throw new Error('ddimStep with eta > 0 needs noise');
  const prev = new Float64Array(x0Pred.length);
  for (let k = 0; k < prev.length; k++) {
    const eps = (sample[k] - sqrtAT * x0Pred[k]) / sqrtOneMinusAT;
    prev[k] = cX0 * x0Pred[k] + cEps * eps;
    if (sigma > 0 && noise !== null) prev[k] = prev[k] + sigma * noise[k];
  }
  return prev;
}

/** The paper's predict-then-re-noise step: a draw of q(x_tPrev | x0Pred); tPrev = −1 returns x0Pred. */
export function renoise(
  x0Pred: Float64Array,
  tPrev: number,
  noise: ArrayLike<number> | null,
  abar: Float64Array = alphasFor(NUM_TRAIN_TIMESTEPS),
): Float64Array {
  if (tPrev < 0) return x0Pred;
  if (noise === null) throw new Error('renoise to tPrev >= 0 needs noise');
  const aPrev = alpha(abar, tPrev);
  const cX0 = Math.sqrt(aPrev);
  const cNoise = Math.sqrt(1 - aPrev);
  const out = new Float64Array(x0Pred.length);
  for (let k = 0; k < out.length; k++) out[k] = cX0 * x0Pred[k] + cNoise * noise[k];
  return out;
}

export interface SampleOptions {
  /** e.g. [frames, features]; the sample is their product of values, row-major. */
  shape: readonly number[];
  steps: number;
  eta: number;
  w: number;
  seed: number;
  segment: number;
  variant?: Variant;
  /** Inpainting: values to keep where mask ≠ 0 (both or neither, each of the sample's length). */
  known?: ArrayLike<number>;
  mask?: ArrayLike<number>;
  T?: number;
  onStep?: OnStep;
}

/** The whole seeded loop of the contract; resolves to the clean sample (float64, row-major). */
export async function sample(model: Model, options: SampleOptions): Promise<Float64Array> {
  const { shape, steps, eta, w, seed, segment, known, mask, onStep } = options;
  const variant = options.variant ?? 'ddim';
  const T = options.T ?? NUM_TRAIN_TIMESTEPS;
  if ((known === undefined) !== (mask === undefined)) throw new Error('inpainting needs both known and mask');
  const n = shape.reduce((a, b) => a * b, 1);
  const abar = alphasFor(T);
  const timesteps = setTimesteps(steps, T);

  const draw = (step: number): Float64Array => Float64Array.from(normals(seed, segment, step, n));
  // Where the known values replace the sample: x = where(mask, replacement, x).
  const keepKnown = (x: Float64Array, replacement: Float64Array): Float64Array => {
    if (mask === undefined) return x;
    const out = Float64Array.from(x);
    for (let k = 0; k < n; k++) if (mask[k] !== 0) out[k] = replacement[k];
    return out;
  };

  let known64: Float64Array | null = null;
  if (known !== undefined && mask !== undefined) {
    if (known.length !== n || mask.length !== n) {
      throw new RangeError(`known and mask need ${n} values, got ${known.length} and ${mask.length}`);
    }
    known64 = Float64Array.from(known);
  }
  let x = draw(0);
  if (known64 !== null) x = keepKnown(x, renoise(known64, timesteps[0], x, abar));

  for (let i = 1; i <= steps; i++) {
    const t = timesteps[i - 1];
    const tPrev = i < steps ? timesteps[i] : -1;
    const [x0Uncond, x0Cond] = await model(x, t);
    if (x0Uncond.length !== n || x0Cond.length !== n) {
      throw new RangeError(`model returned ${x0Uncond.length} and ${x0Cond.length} values, expected ${n}`);
    }
    const x0Pred = guided(x0Uncond, x0Cond, w);
    if (variant === 'renoise') {
      x = renoise(x0Pred, tPrev, tPrev >= 0 ? draw(2 * i - 1) : null, abar);
    } else {
      x = ddimStep(x0Pred, t, tPrev, x, eta, eta > 0 && tPrev >= 0 ? draw(2 * i - 1) : null, abar);
    }
    if (known64 !== null) x = keepKnown(x, renoise(known64, tPrev, tPrev >= 0 ? draw(2 * i) : null, abar));
    onStep?.(i, t, x0Pred, x);
  }
  return x;
}
