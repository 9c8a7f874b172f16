import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { featuresToJoints } from './features';
import { FLOOR_NONE_M, plantFeet } from './planting';
import { N_FEATURES, N_JOINTS, parseSkeleton } from './skeleton';

// Written by the Python reference (amd.core.planting.plant_feet, in amd.vectors); read here, never edited.
const VECTORS = new URL('../../../testdata/features_to_joints.json', import.meta.url);

interface VectorCase {
  name: string;
  n_frames: number;
  features: number[][];
  planted: number[][];
}
const vectors = JSON.parse(readFileSync(VECTORS, 'utf8')) as {
  tolerance_m: number;
  skeleton: unknown;
  cases: VectorCase[];
};
const skeleton = parseSkeleton(vectors.skeleton);
const { footContact, ric, rootY } = skeleton.featureSlices;

function worst(got: Float64Array, want: number[]): number {
  expect(got.length).toBe(want.length);
  return want.reduce((m, w, i) => Math.max(m, Math.abs(got[i] - w)), 0);
}

describe('plantFeet against the Python reference vectors', () => {
  it('has a case with contact values between and beyond 0 and 1', () => {
    const graded = vectors.cases.filter((c) => c.name.endsWith('graded contacts'));
    expect(graded).toHaveLength(1);
    const contacts = graded[0].features.flatMap((row) => row.slice(footContact[0], footContact[1]));
    expect(
      contacts.some((v) => v > 0 && v < 1) && contacts.some((v) => v < 0) && contacts.some((v) => v > 1),
    ).toBe(true);
  });

  it.each(vectors.cases.map((c) => [c.name, c] as const))('reproduces case %s', (_name, c) => {
    const got = plantFeet(Float64Array.from(c.features.flat()), c.n_frames, skeleton);
    expect(worst(got, c.planted.flat())).toBeLessThanOrEqual(1e-9);
  });
});

describe('plantFeet behaviour', () => {
  const c = vectors.cases[1]; // a real take: its own contacts, 0 or 1
  const features = Float64Array.from(c.features.flat());
  const T = c.n_frames;

  /** The take with every contact channel 0, the whole body `lift` m higher. */
  function noContacts(lift: number): Float64Array {
    const out = features.slice();
    for (let t = 0; t < T; t++) {
      const row = t * N_FEATURES;
      out.fill(0, row + footContact[0], row + footContact[1]);
      out[row + rootY[0]] += lift;
      for (let k = ric[0] + 1; k < ric[1]; k += 3) out[row + k] += lift;
    }
    return out;
  }

  it('changes nothing where no foot is in contact or on the floor', () => {
    const none = noContacts(FLOOR_NONE_M + 0.05);
    expect(worst(plantFeet(none, T, skeleton), Array.from(none))).toBe(0); // -0 + 0 is 0: compare values
  });

  it('plants the feet on the floor whatever their contact channels say', () => {
    const onFloor = noContacts(0);
    expect(worst(plantFeet(onFloor, T, skeleton), Array.from(onFloor))).toBeGreaterThan(1e-3);
  });

  it('keeps a streamed prefix a prefix: the joints of frames < n depend only on feature rows < n', () => {
    const full = featuresToJoints(plantFeet(features, T, skeleton), T, skeleton);
    for (const n of [10, 31, T - 1]) {
      const prefix = featuresToJoints(
        plantFeet(features.subarray(0, n * N_FEATURES), n, skeleton),
        n,
        skeleton,
      );
      expect(Array.from(prefix)).toEqual(Array.from(full.subarray(0, n * N_JOINTS * 3)));
    }
  });
});
