// The TS timeline against the Python reference's vectors (testdata/timeline.json, `amd vectors`): the toy
// denoiser of the vector file's "model" re-implemented here, every case's units, raw segments and clip.
import { readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import { N_CHANNELS } from './beats';
import { NUM_TRAIN_TIMESTEPS } from './sampler';
import {
  F_SEGMENT_BASE,
  JOIN_TEXT,
  MIN_BLOCK_FRAMES,
  SEAM_HALF,
  SEAM_BRIDGE_FRAMES,
  TimelineError,
  generateTimeline,
  planUnits,
  fBridgeEdges,
  seamBlend,
  seamInterpolate,
  textsNeeded,
  type Conditioning,
  type ModelShape,
  type Sampling,
  type Timeline,
  type TimelineSpecLike,
  type UnitDone,
} from './timeline';

interface Case {
  name: string;
  spec: TimelineSpecLike;
  sampling: Sampling;
  texts_needed: string[];
  prev?: { frames: number; values: number[] };
  previous?: string;
  from_block?: number;
  error?: { code: string; message: string };
  expect?: {
    units: {
      first: number;
      last: number;
      frames: number;
      text: string;
      seed: number;
      segment: number;
      mode: string | null;
    }[];
    reused: number;
    segments: { prompt: string; start: number; end: number }[];
    frames: number;
    raw: number[][];
    clip: number[];
  };
}

interface Vectors {
  tolerance: number;
  shape: { prev_frames: number; max_frames: number; frames_per_token: number; n_features: number };
  text_dim: number;
  constants: {
    fps: number;
    join_text: string;
    seam_half: number;
    seam_bridge_frames: number;
    f_segment_base: number;
    min_block_frames: number;
  };
  texts: Record<string, number[]>;
  cases: Case[];
}

const root = fileURLToPath(new URL('../../../', import.meta.url));
const vectors = JSON.parse(readFileSync(`${root}testdata/timeline.json`, 'utf8')) as Vectors;
const shape: ModelShape = {
  prevFrames: vectors.shape.prev_frames,
  maxFrames: vectors.shape.max_frames,
  framesPerToken: vectors.shape.frames_per_token,
  nFeatures: vectors.shape.n_features,
};
const texts = new Map(Object.entries(vectors.texts));

const softsign = (z: number): number => z / (1 + Math.abs(z));

/** The vector file's toy model, one item, in the numpy expression's order of operations. */
function toyDenoiser(x: Float64Array, t: number, c: Conditioning): [Float64Array, Float64Array] {
  const d = shape.nFeatures;
  const p = shape.prevFrames;
  const e = c.textCur.length;
  const frames = x.length / d;
  let maskSum = 0;
  let has = 0;
  for (let i = 0; i < p; i++) {
    maskSum += c.prevMask[i];
    has = Math.max(has, c.prevMask[i]);
  }
  const m = new Float64Array(d);
  for (let k = 0; k < d; k++) {
    let s = 0;
    for (let i = 0; i < p; i++) s += c.prevMask[i] * c.prevMotion[i * d + k];
    m[k] = s / Math.max(1, maskSum);
  }
  const uncond = new Float64Array(x.length);
  const cond = new Float64Array(x.length);
  for (let f = 0; f < Math.min(frames, c.length); f++) {
    for (let k = 0; k < d; k++) {
      const base =
        0.9 * x[f * d + k] +
        0.25 * m[k] +
        0.2 * has * c.textPrev[k % e] +
        (0.1 * t) / NUM_TRAIN_TIMESTEPS +
        (0.05 * f) / c.length +
        0.15 * c.musicMask[f] * c.music[f * N_CHANNELS + (k % N_CHANNELS)];
      uncond[f * d + k] = softsign(base);
      cond[f * d + k] = softsign(base + 0.3 * c.textCur[k % e]);
    }
  }
  return [uncond, cond];
}

function maxAbsDiff(a: ArrayLike<number>, b: ArrayLike<number>): number {
  expect(a.length).toBe(b.length);
  let worst = 0;
  for (let k = 0; k < a.length; k++) worst = Math.max(worst, Math.abs(a[k] - b[k]));
  return worst;
}

describe('timeline constants', () => {
  it('equal the Python reference', () => {
    const c = vectors.constants;
    expect(JOIN_TEXT).toBe(c.join_text);
    expect(SEAM_HALF).toBe(c.seam_half);
    expect(F_SEGMENT_BASE).toBe(c.f_segment_base);
    expect(MIN_BLOCK_FRAMES).toBe(c.min_block_frames);
    expect(SEAM_BRIDGE_FRAMES).toBe(c.seam_bridge_frames);
  });
});

describe('seamBlend and seamInterpolate', () => {
  const b = SEAM_BRIDGE_FRAMES;
  it('keep a straight line through the seam', () => {
    const line = Float64Array.from({ length: 3 + b + 2 }, (_, k) => 0.3 * k - 1);
    const out = seamBlend(line.subarray(0, 3), line.subarray(3), 1);
    expect(maxAbsDiff(out, line.subarray(3, 3 + b))).toBeLessThan(1e-12);
  });
  it('bridge a jump without overshoot, with a third difference of at most 60 / (B + 1)^3', () => {
    const jump = Float64Array.from({ length: 3 + b + 2 }, (_, k) => (k < 3 ? 0 : 1));
    const bridged = jump.slice();
    bridged.set(seamBlend(jump.subarray(0, 3), jump.subarray(3), 1), 3);
    for (let k = 0; k + 3 < bridged.length; k++) {
      const third = bridged[k + 3] - 3 * bridged[k + 2] + 3 * bridged[k + 1] - bridged[k];
      expect(Math.abs(third)).toBeLessThan(60 / (b + 1) ** 3);
    }
    for (let k = 1; k < bridged.length; k++) expect(bridged[k]).toBeGreaterThanOrEqual(bridged[k - 1]);
  });
  it('refuse a head too short to bridge', () => {
    expect(() => seamBlend(new Float64Array(3), new Float64Array(2), 1)).toThrow('>= 3 after');
  });
  it('bridge an F window that starts 2 frames into the clip from those 2 frames', () => {
    const early = Float64Array.from({ length: 60 }, (_, k) => (k >= 2 && k < 22 ? 1 : 0));
    fBridgeEdges(early, 12, 10, 60, 1);
    expect(Array.from(early.subarray(0, 2))).toEqual([0, 0]);
    expect(early[2]).toBeGreaterThan(0);
    expect(early[4]).toBeGreaterThan(early[2]);
    expect(early[4]).toBeLessThan(1);
  });
  it('puts n frames on the line between the two anchors, ends excluded', () => {
    const out = seamInterpolate(Float64Array.of(0), Float64Array.of(11), 10);
    expect(Array.from(out)).toEqual([1, 2, 3, 4, 5, 6, 7, 8, 9, 10]);
  });
});

describe('generateTimeline against testdata/timeline.json', () => {
  const results = new Map<string, Timeline>();

  for (const c of vectors.cases) {
    it(c.name, async () => {
      expect(textsNeeded(c.spec)).toEqual(c.texts_needed);
      const prev = c.prev === undefined ? null : Float64Array.from(c.prev.values);
      const previous = c.previous === undefined ? null : (results.get(c.previous) ?? null);
      if (c.previous !== undefined) expect(previous).not.toBeNull();
      const streamed: UnitDone[] = [];
      const run = generateTimeline(toyDenoiser, shape, c.sampling, c.spec, texts, {
        prev,
        previous,
        fromBlock: c.from_block ?? null,
        onUnit: (u) => streamed.push(u),
      });
      if (c.error !== undefined) {
        await expect(run).rejects.toThrow(TimelineError);
        await run.catch((e: unknown) => {
          expect((e as TimelineError).code).toBe(c.error?.code);
          expect((e as TimelineError).message).toBe(c.error?.message);
        });
        return;
      }
      const want = c.expect;
      if (want === undefined) throw new Error(`case ${c.name} has neither expect nor error`);
      const r = await run;
      results.set(c.name, r);
      expect(r.units).toEqual(want.units);
      expect(r.reused).toBe(want.reused);
      expect(r.segments).toEqual(want.segments);
      expect(r.frames).toBe(want.frames);
      expect(r.raw).toHaveLength(want.raw.length);
      r.raw.forEach((raw, u) => expect(maxAbsDiff(raw, want.raw[u])).toBeLessThanOrEqual(vectors.tolerance));
      expect(maxAbsDiff(r.clip, want.clip)).toBeLessThanOrEqual(vectors.tolerance);

      // Streaming: one event per unit, in order; what an event calls final never changes afterwards.
      expect(streamed.map((s) => s.unit)).toEqual(want.units.map((_, u) => u));
      const d = shape.nFeatures;
      for (const s of streamed) {
        expect(s.clip.length).toBe(s.end * d);
        expect(Array.from(s.clip.subarray(0, s.finalFrames * d))).toEqual(
          Array.from(r.clip.subarray(0, s.finalFrames * d)),
        );
      }
      expect(streamed.at(-1)?.finalFrames).toBe(r.frames);
      expect(streamed.filter((s) => s.reused)).toHaveLength(r.reused);
    });
  }
});

describe('music in the vectors', () => {
  it('has cases with music, one of them a partial regeneration, and a model that reads it', () => {
    const music = vectors.cases.filter((c) => c.spec.music !== undefined);
    expect(music.length).toBeGreaterThanOrEqual(4);
    expect(music.some((c) => c.previous !== undefined)).toBe(true);
    expect((vectors as unknown as { model: string }).model).toContain('music_mask_f music_f');
  });
});

describe('planUnits', () => {
  it('refuses a block the model cannot take, naming it', () => {
    const spec = { blocks: [{ prompt: 'walk', duration_s: 0.4, seed: 1 }], modes: [] };
    expect(() => planUnits(spec, shape)).toThrow(/block 1 lasts 0.4 s/);
  });
});
