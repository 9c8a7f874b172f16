import { existsSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import { alphasCumprod, guided, type Model, sample, setTimesteps, type Variant } from './sampler';

// Written by the Python reference (amd.core.sampler, through amd.vectors); read here, never edited.
const VECTORS = new URL('../../../testdata/sampler.json', import.meta.url);

interface VectorCase {
  name: string;
  variant: Variant;
  steps: number;
  eta: number;
  w: number;
  seed: number;
  segment: number;
  inpaint: boolean;
  record_steps: boolean;
  timesteps: number[];
  known?: number[];
  mask?: number[];
  x0_preds?: number[][];
  samples?: number[][];
  sample: number[];
}
interface VectorFile {
  tolerance: number;
  schedule_tolerance: number;
  T: number;
  beta_start: number;
  beta_end: number;
  alphas_cumprod: number[];
  model: string;
  shape: number[];
  c: number[];
  cases: VectorCase[];
}

/** The vectors' tiny fixed model, as amd.vectors._toy_model: softsign of an affine map of x, c and t. */
function toyModel(c: readonly number[], T: number): Model {
  const s = (z: number): number => z / (1 + Math.abs(z));
  return (x, t) => {
    const uncond = new Float64Array(x.length);
    const cond = new Float64Array(x.length);
    for (let k = 0; k < x.length; k++) {
      uncond[k] = s(0.9 * x[k] + (0.1 * t) / T);
      cond[k] = s(0.9 * x[k] + 0.3 * c[k] + (0.1 * t) / T);
    }
    return [uncond, cond];
  };
}

function maxAbsError(got: ArrayLike<number>, want: readonly number[]): number {
  expect(got.length).toBe(want.length);
  let worst = 0;
  want.forEach((w, i) => {
    worst = Math.max(worst, Math.abs(got[i] - w));
  });
  return worst;
}

describe('sampler building blocks', () => {
  it('spaces timesteps trailing, from T - 1 down', () => {
    expect(setTimesteps(10)).toEqual([999, 899, 799, 699, 599, 499, 399, 299, 199, 99]);
    expect(setTimesteps(3)).toEqual([999, 665, 332]);
    expect(setTimesteps(1000).at(-1)).toBe(0);
    expect(() => setTimesteps(0)).toThrow(RangeError);
  });

  it('guides with w = 1 to the conditional and w = 0 to the unconditional', () => {
    const u = [0.1, -2, 3.5];
    const c = [1, 0.25, -7];
    expect(maxAbsError(guided(u, c, 1), c)).toBeLessThanOrEqual(1e-15);
    expect(Array.from(guided(u, c, 0))).toEqual(u);
  });

  it('ends inpainting exactly on the known values', async () => {
    const shape = [8, 4];
    const known = Array.from({ length: 32 }, (_, k) => Math.sin(k));
    const mask = Array.from({ length: 32 }, (_, k) => (k < 8 ? 1 : 0));
    const c = Array.from({ length: 32 }, (_, k) => Math.cos(k));
    const x = await sample(toyModel(c, 1000), {
      shape,
      steps: 5,
      eta: 1,
      w: 2,
      seed: 1,
      segment: 0,
      known,
      mask,
    });
    expect(Array.from(x.subarray(0, 8))).toEqual(known.slice(0, 8));
  });
});

const vectors: VectorFile | null = existsSync(VECTORS)
  ? (JSON.parse(readFileSync(VECTORS, 'utf8')) as VectorFile)
  : null;

describe('sampler against the Python reference vectors', () => {
  if (vectors === null) {
    it('finds testdata/sampler.json', () => {
      throw new Error(
        `${fileURLToPath(VECTORS)} is missing: the Python side writes it (\`amd vectors --out testdata\`)`,
      );
    });
    return;
  }

  it('has cases, a tolerance of at most 1e-6 and the same schedule', () => {
    expect(vectors.cases.length).toBeGreaterThan(0);
    expect(vectors.tolerance).toBeGreaterThan(0);
    expect(vectors.tolerance).toBeLessThanOrEqual(1e-6);
    const abar = alphasCumprod(vectors.T, vectors.beta_start, vectors.beta_end);
    expect(maxAbsError(abar, vectors.alphas_cumprod)).toBeLessThanOrEqual(vectors.schedule_tolerance);
  });

  it.each(vectors.cases.map((c) => [c.name, c] as const))(
    'reproduces the whole loop: %s',
    async (_name, c) => {
      expect(setTimesteps(c.steps, vectors.T)).toEqual(c.timesteps);
      const x0Preds: Float64Array[] = [];
      const samples: Float64Array[] = [];
      const got = await sample(toyModel(vectors.c, vectors.T), {
        shape: vectors.shape,
        steps: c.steps,
        eta: c.eta,
        w: c.w,
        seed: c.seed,
        segment: c.segment,
        variant: c.variant,
        T: vectors.T,
        ...(c.known !== undefined && c.mask !== undefined ? { known: c.known, mask: c.mask } : {}),
        onStep: (_i, _t, x0Pred, x) => {
          x0Preds.push(x0Pred);
          samples.push(x);
        },
      });
      // Step by step first, so a broken port shows the first step where it leaves the reference.
      c.x0_preds?.forEach((want, i) => {
        expect(maxAbsError(x0Preds[i], want), `x0_pred of step ${i + 1}`).toBeLessThanOrEqual(
          vectors.tolerance,
        );
      });
      c.samples?.forEach((want, i) => {
        expect(maxAbsError(samples[i], want), `sample after step ${i + 1}`).toBeLessThanOrEqual(
          vectors.tolerance,
        );
      });
      expect(maxAbsError(got, c.sample)).toBeLessThanOrEqual(vectors.tolerance);
      if (c.known !== undefined && c.mask !== undefined) {
        const known = c.known;
        c.mask.forEach((m, k) => {
          if (m !== 0) expect(got[k]).toBe(known[k]);
        });
      }
    },
  );
});
