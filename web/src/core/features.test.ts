import { existsSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import { featuresToJoints } from './features';
import { N_FEATURES, N_JOINTS, parseSkeleton } from './skeleton';
import { skeletonFile } from './skeleton.fixture';

// Written by the Python reference (amd.core.features.features_to_joints); read here, never edited.
const VECTORS = new URL('../../../testdata/features_to_joints.json', import.meta.url);

interface VectorCase {
  name: string;
  n_frames: number;
  features: number[][];
  joints: number[][][];
}
interface VectorFile {
  tolerance_m: number;
  skeleton: unknown;
  cases: VectorCase[];
}

const vectors: VectorFile | null = existsSync(VECTORS)
  ? (JSON.parse(readFileSync(VECTORS, 'utf8')) as VectorFile)
  : null;

function maxAbsError(got: Float64Array, want: number[][][]): number {
  const flat = want.flat(2);
  expect(got.length).toBe(flat.length);
  let worst = 0;
  flat.forEach((w, i) => {
    worst = Math.max(worst, Math.abs(got[i] - w));
  });
  return worst;
}

describe('featuresToJoints against the Python reference vectors', () => {
  if (vectors === null) {
    it('finds testdata/features_to_joints.json', () => {
      throw new Error(
        `${fileURLToPath(VECTORS)} is missing: the Python side writes it (golden vectors of ` +
          'amd.core.features.features_to_joints); generate the test vectors, then rerun vitest',
      );
    });
    return;
  }
  const skeleton = parseSkeleton(vectors.skeleton);

  it('has cases and a tolerance', () => {
    expect(vectors.cases.length).toBeGreaterThan(0);
    expect(vectors.tolerance_m).toBeGreaterThan(0);
    expect(vectors.tolerance_m).toBeLessThanOrEqual(1e-3);
  });

  it.each(vectors.cases.map((c) => [c.name, c] as const))(
    'reproduces case %s within tolerance_m',
    (_name, c) => {
      expect(c.features.length).toBe(c.n_frames);
      const features = Float64Array.from(c.features.flat());
      const joints = featuresToJoints(features, c.n_frames, skeleton);
      expect(maxAbsError(joints, c.joints)).toBeLessThanOrEqual(vectors.tolerance_m);
      // float32 input (what the model emits) stays within the same tolerance
      const joints32 = featuresToJoints(Float32Array.from(features), c.n_frames, skeleton);
      expect(maxAbsError(joints32, c.joints)).toBeLessThanOrEqual(Math.max(vectors.tolerance_m, 1e-4));
    },
  );
});

describe('featuresToJoints behaviour', () => {
  const skeleton = parseSkeleton(skeletonFile());
  const ROT_VEL = 0;
  const LIN_X = 1;
  const LIN_Z = 2;
  const ROOT_Y = 3;
  const ric = (j: number): number => 4 + 3 * (j - 1);
  const joint = (out: Float64Array, t: number, j: number): [number, number, number] => {
    const o = (t * N_JOINTS + j) * 3;
    return [out[o], out[o + 1], out[o + 2]];
  };

  it('puts every joint above the origin when all velocities and offsets are zero', () => {
    const T = 5;
    const f = new Float64Array(T * N_FEATURES);
    for (let t = 0; t < T; t++) {
      f[t * N_FEATURES + ROOT_Y] = 0.9;
      for (let j = 1; j < N_JOINTS; j++) f[t * N_FEATURES + ric(j) + 1] = 0.05 * j;
    }
    const out = featuresToJoints(f, T, skeleton);
    expect(out.length).toBe(T * N_JOINTS * 3);
    for (let t = 0; t < T; t++) {
      expect(joint(out, t, 0)).toEqual([0, 0.9, 0]);
      for (let j = 1; j < N_JOINTS; j++) {
        const [x, y, z] = joint(out, t, j);
        expect(x).toBe(0);
        expect(z).toBe(0);
        expect(y).toBeCloseTo(0.05 * j, 15);
      }
    }
  });

  it('walks straight along +Z when the heading does not change', () => {
    const T = 11;
    const f = new Float64Array(T * N_FEATURES);
    for (let t = 0; t < T; t++) {
      f[t * N_FEATURES + LIN_Z] = 0.05;
      f[t * N_FEATURES + ROOT_Y] = 0.9;
    }
    const out = featuresToJoints(f, T, skeleton);
    const [x, y, z] = joint(out, 10, 0);
    expect(x).toBe(0);
    expect(y).toBe(0.9);
    expect(z).toBeCloseTo(0.5, 12);
  });

  it('turns the root a full circle in 40 frames with rv = π/40', () => {
    const T = 41;
    const step = 0.05;
    const f = new Float64Array(T * N_FEATURES);
    for (let t = 0; t < T; t++) {
      f[t * N_FEATURES + ROT_VEL] = Math.PI / 40;
      f[t * N_FEATURES + LIN_Z] = step;
      f[t * N_FEATURES + ric(1)] = 0.1; // l_hip 10 cm to the body's +X
    }
    const out = featuresToJoints(f, T, skeleton);
    // 40 equal steps, each turned a further 2π/40: a closed regular 40-gon back at the origin.
    const [x40, , z40] = joint(out, 40, 0);
    expect(Math.hypot(x40, z40)).toBeLessThan(1e-12);
    // Half way round the root is one diameter away: side / sin(π/40).
    const [x20, , z20] = joint(out, 20, 0);
    expect(Math.hypot(x20, z20)).toBeCloseTo(step / Math.sin(Math.PI / 40), 12);
    // Frame 1's step is already turned by φ_1 = π/20.
    const [x1, , z1] = joint(out, 1, 0);
    expect(x1).toBeCloseTo(-step * Math.sin(Math.PI / 20), 15);
    expect(z1).toBeCloseTo(step * Math.cos(Math.PI / 20), 15);
    // At frame 10 the heading is π/2: the body's +X now points along world +Z.
    const [rx, , rz] = joint(out, 10, 0);
    const [hx, , hz] = joint(out, 10, 1);
    expect(hx - rx).toBeCloseTo(0, 15);
    expect(hz - rz).toBeCloseTo(0.1, 15);
    // At frame 40 the facing is back to the start.
    const [ex, , ez] = joint(out, 40, 1);
    expect(ex - x40).toBeCloseTo(0.1, 12);
    expect(ez - z40).toBeCloseTo(0, 12);
  });

  it('matches a hand-computed two-frame case', () => {
    const f = new Float64Array(2 * N_FEATURES);
    f[ROT_VEL] = Math.PI / 4; // φ_1 = π/2
    f[LIN_X] = 0.2;
    f[LIN_Z] = 0.1;
    f[ROOT_Y] = 1;
    f[N_FEATURES + ROOT_Y] = 0.95;
    f[N_FEATURES + ric(3)] = 0.01; // spine1, in the root frame
    f[N_FEATURES + ric(3) + 1] = 1.1;
    f[N_FEATURES + ric(3) + 2] = 0.02;
    const out = featuresToJoints(f, 2, skeleton);
    // Rinv_1 rotates by −π/2: (x, z) → (−z, x).
    const root = joint(out, 1, 0);
    expect(root[0]).toBeCloseTo(-0.1, 15);
    expect(root[1]).toBe(0.95);
    expect(root[2]).toBeCloseTo(0.2, 15);
    const spine = joint(out, 1, 3);
    expect(spine[0]).toBeCloseTo(-0.1 - 0.02, 15);
    expect(spine[1]).toBe(1.1);
    expect(spine[2]).toBeCloseTo(0.2 + 0.01, 15);
  });

  it('rejects features whose length is not nFrames × 263', () => {
    expect(() => featuresToJoints(new Float64Array(262), 1, skeleton)).toThrow(/expected nFrames/);
    expect(featuresToJoints(new Float64Array(0), 0, skeleton).length).toBe(0);
  });
});
