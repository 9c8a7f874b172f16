import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import {
  footSkateRatio,
  jerkCurve,
  readReference,
  seamReadouts,
  transitionWindow,
  type Motion,
} from './seamMetrics';

const J = 22;
const FEET = [10, 11];

/** A still body standing 1 m up (no contact), with `place(t, j)` giving a joint's offset. */
function motion(frames: number, place: (t: number, j: number) => [number, number, number]): Motion {
  const joints = new Float64Array(frames * J * 3);
  for (let t = 0; t < frames; t++) {
    for (let j = 0; j < J; j++) {
      const [x, y, z] = place(t, j);
      joints.set([x, 1 + y, z], (t * J + j) * 3);
    }
  }
  return { joints, frames, nJoints: J };
}

describe('jerkCurve', () => {
  it('is the third difference, L1 over x y z, max over joints', () => {
    // x = t³ for joint 3 and 2·t³ in y and z for joint 5: third differences 6 and 12 + 12.
    const m = motion(10, (t, j) =>
      j === 3 ? [t ** 3, 0, 0] : j === 5 ? [0, 2 * t ** 3, -2 * t ** 3] : [0, 0, 0],
    );
    const curve = jerkCurve(m);
    expect(curve).toHaveLength(7);
    for (const v of curve) expect(v).toBeCloseTo(24, 9);
    expect(jerkCurve(m, 2, 5)).toHaveLength(0);
  });
});

describe('footSkateRatio', () => {
  it('counts steps where a foot on the floor slides faster than 0.5 m/s', () => {
    const frames = 21; // 20 steps
    // The left foot on the floor slides 0.1 m/frame (2 m/s) over its first 10 frames, then stands.
    const m = motion(frames, (t, j) => (j === 10 ? [0.1 * Math.min(t, 9), -0.99, 0] : [0, 0, 0]));
    expect(footSkateRatio(m, FEET, 20)).toBeCloseTo(9 / 20, 12);
    // The same slide 10 cm up is not in contact.
    const lifted = motion(frames, (t, j) => (j === 10 ? [0.1 * Math.min(t, 9), -0.9, 0] : [0, 0, 0]));
    expect(footSkateRatio(lifted, FEET, 20)).toBe(0);
    // 1 cm/frame (0.2 m/s) is walking in place, not skating.
    const slow = motion(frames, (t, j) => (j === 11 ? [0.01 * t, -0.99, 0] : [0, 0, 0]));
    expect(footSkateRatio(slow, FEET, 20)).toBe(0);
  });

  it('needs the 5-step mean above the threshold too: a single fast step is no skate', () => {
    // One step of 0.1 m: speed 2 m/s, but the 5-step mean is 0.4 m/s.
    const m = motion(11, (t, j) => (j === 10 ? [t >= 5 ? 0.1 : 0, -0.99, 0] : [0, 0, 0]));
    expect(footSkateRatio(m, FEET, 20)).toBe(0);
    const twice = motion(11, (t, j) =>
      j === 10 ? [t >= 6 ? 0.26 : t >= 5 ? 0.13 : 0, -0.99, 0] : [0, 0, 0],
    );
    expect(footSkateRatio(twice, FEET, 20)).toBeCloseTo(2 / 10, 12);
  });
});

describe('seamReadouts', () => {
  it('measure a 60-frame window centred on each seam', () => {
    expect(transitionWindow(100)).toEqual([70, 130]);
    // A jump of 10 cm in x for every joint at frame 80: third differences 0.1, -0.2, 0.1 around it.
    const m = motion(160, (t) => [t >= 80 ? 0.1 : 0, 0, 0]);
    const [atJump, quiet] = seamReadouts(m, [80, 140], FEET, 20);
    expect(atJump.peakJerk).toBeCloseTo(0.2, 12);
    expect(atJump.fullWindow).toBe(true);
    expect(quiet.peakJerk).toBe(0);
    expect(quiet.fullWindow).toBe(false); // 110..170 runs past the clip's 160 frames
  });

  it('reads the reference figures of a manifest, ignoring what is missing or not a number', () => {
    expect(readReference({ reference: { transition_jerk: 0.05, foot_skate: 0.1, auj: 1 } })).toEqual({
      transition_jerk: 0.05,
      foot_skate: 0.1,
    });
    expect(readReference({ reference: { transition_jerk: 'x' } })).toEqual({});
    expect(readReference({})).toEqual({});
    expect(readReference(null)).toEqual({});
  });
});

// Written by the Python reference (`amd vectors`, amd.eval.metrics); read here, never edited.
interface SeamVectors {
  tolerance: number;
  window: number;
  skate_joints: number[];
  fps: number;
  n_joints: number;
  cases: {
    name: string;
    frames: number;
    joints: number[];
    seams: number[];
    jerk_curve: number[];
    foot_skate: number;
    readouts: {
      frame: number;
      start: number;
      stop: number;
      full_window: boolean;
      peak_jerk: number;
      foot_skate: number;
    }[];
  }[];
}

describe('the port against testdata/seam_metrics.json', () => {
  const vectors = JSON.parse(
    readFileSync(new URL('../../../testdata/seam_metrics.json', import.meta.url), 'utf8'),
  ) as SeamVectors;

  it('uses the same window and feet as Python', () => {
    expect(transitionWindow(100, vectors.window)).toEqual(transitionWindow(100));
    expect(vectors.cases.length).toBeGreaterThanOrEqual(3);
  });

  for (const c of vectors.cases) {
    it(`matches ${c.name}`, () => {
      const m: Motion = { joints: c.joints, frames: c.frames, nJoints: vectors.n_joints };
      const tol = vectors.tolerance;
      const curve = jerkCurve(m);
      expect(curve).toHaveLength(c.jerk_curve.length);
      curve.forEach((v, i) => expect(Math.abs(v - c.jerk_curve[i])).toBeLessThanOrEqual(tol));
      expect(
        Math.abs(footSkateRatio(m, vectors.skate_joints, vectors.fps) - c.foot_skate),
      ).toBeLessThanOrEqual(tol);
      const readouts = seamReadouts(m, c.seams, vectors.skate_joints, vectors.fps);
      readouts.forEach((r, i) => {
        const want = c.readouts[i];
        expect(r.frame).toBe(want.frame);
        expect(r.fullWindow).toBe(want.full_window);
        expect(Math.abs(r.peakJerk - want.peak_jerk)).toBeLessThanOrEqual(tol);
        expect(Math.abs(r.footSkate - want.foot_skate)).toBeLessThanOrEqual(tol);
      });
    });
  }
});
