// Per-seam quality readout: transition jerk and foot skating around each seam, next to the real-data
// figures of the model's manifest ("reference"), so a bad seam shows before export. A port of the
// Python reference `model_export/amd/eval/metrics.py` (`jerk_curve`, `transition_window`,
// `foot_skate_ratio`; FlowMDM's and GMD's definitions), held to `testdata/seam_metrics.json`.
//
// Joints are frames × J × 3, row-major, metres, Y up, floor at y = 0.

/** FlowMDM: transition_length = 60 frames (3 s at 20 fps), half before the seam. */
export const TRANSITION_WINDOW = 60;
/** GMD's skating thresholds: contact below 5 cm, skating above 0.5 m/s, also in a 5-frame mean. */
export const SKATE_HEIGHT_M = 0.05;
export const SKATE_SPEED_M_PER_S = 0.5;
export const SKATE_AVG_WINDOW = 5;

export interface Motion {
  readonly joints: ArrayLike<number>;
  readonly frames: number;
  readonly nJoints: number;
}

/**
 * Per-step jerk (frames − 3 entries) as FlowMDM's `calculate_jerk`: the third difference frame to
 * frame (not divided by dt; m/frame³), L1 over x, y, z, then the maximum over joints.
 */
export function jerkCurve(m: Motion, start = 0, stop = m.frames): Float64Array {
  const n = Math.max(stop - start - 3, 0);
  const out = new Float64Array(n);
  const stride = m.nJoints * 3;
  const p = m.joints;
  for (let t = 0; t < n; t++) {
    const f = (start + t) * stride;
    let worst = 0;
    for (let j = 0; j < m.nJoints; j++) {
      let l1 = 0;
      for (let k = 0; k < 3; k++) {
        const o = f + 3 * j + k;
        l1 += Math.abs(p[o + 3 * stride] - 3 * p[o + 2 * stride] + 3 * p[o + stride] - p[o]);
      }
      if (l1 > worst) worst = l1;
    }
    out[t] = worst;
  }
  return out;
}

/** Frames [start, stop) of the window centred on `seam` (the first frame of the later block). */
export function transitionWindow(seam: number, window = TRANSITION_WINDOW): [number, number] {
  const before = Math.floor(window / 2);
  return [seam - before, seam + window - before];
}

/**
 * GMD's `calculate_skating_ratio` over frames [start, stop): the share of frame steps at which a foot
 * (`feet`, the l_foot and r_foot joints) is below SKATE_HEIGHT_M in both frames and moves faster than
 * SKATE_SPEED_M_PER_S horizontally, its centred 5-step mean (zero-padded at the ends) too.
 */
export function footSkateRatio(
  m: Motion,
  feet: readonly number[],
  fps: number,
  start = 0,
  stop = m.frames,
): number {
  const steps = stop - start - 1;
  if (steps < 1) throw new RangeError('foot skating needs at least two frames');
  const stride = m.nJoints * 3;
  const p = m.joints;
  const half = Math.floor(SKATE_AVG_WINDOW / 2);
  const skating = new Uint8Array(steps);
  for (const foot of feet) {
    const speed = new Float64Array(steps);
    for (let t = 0; t < steps; t++) {
      const a = (start + t) * stride + 3 * foot;
      const b = a + stride;
      speed[t] = Math.hypot(p[b] - p[a], p[b + 2] - p[a + 2]) * fps;
    }
    for (let t = 0; t < steps; t++) {
      let sum = 0;
      for (let k = t - half; k <= t + half; k++) if (k >= 0 && k < steps) sum += speed[k];
      const a = (start + t) * stride + 3 * foot;
      const contact = p[a + 1] < SKATE_HEIGHT_M && p[a + stride + 1] < SKATE_HEIGHT_M;
      if (contact && speed[t] > SKATE_SPEED_M_PER_S && sum / SKATE_AVG_WINDOW > SKATE_SPEED_M_PER_S) {
        skating[t] = 1;
      }
    }
  }
  return skating.reduce((s, x) => s + x, 0) / steps;
}

/**
 * The manifest's real-data figures the readout compares against (absent ones are not shown):
 * `transition_jerk`, the mean over real seams of each one's peak jerk in its window (what one seam's
 * `peakJerk` compares with), and `foot_skate`, the mean skating ratio of real takes.
 */
export interface SeamReference {
  readonly transition_jerk?: number;
  readonly foot_skate?: number;
}

export interface SeamReadout {
  /** The seam's frame: the first frame of the later block. */
  readonly frame: number;
  /** Peak of the jerk curve over the transition window (FlowMDM's PJ for this one seam). */
  readonly peakJerk: number;
  /** Foot-skating ratio over the transition window. */
  readonly footSkate: number;
  /** Whether the window lay wholly inside the clip (if not, it was cut at the clip's ends). */
  readonly fullWindow: boolean;
}

/** One readout per seam (`seams`: the first frame of each later block). */
export function seamReadouts(
  m: Motion,
  seams: readonly number[],
  feet: readonly number[],
  fps: number,
): SeamReadout[] {
  return seams.map((seam) => {
    const [a, b] = transitionWindow(seam);
    const start = Math.max(a, 0);
    const stop = Math.min(b, m.frames);
    const curve = jerkCurve(m, start, stop);
    return {
      frame: seam,
      peakJerk: curve.reduce((x, y) => Math.max(x, y), 0),
      footSkate: stop - start >= 2 ? footSkateRatio(m, feet, fps, start, stop) : 0,
      fullWindow: a >= 0 && b <= m.frames,
    };
  });
}

/** The reference figures in a manifest (its "reference" member), or none. */
export function readReference(manifest: Record<string, unknown> | null): SeamReference {
  const ref = manifest?.['reference'];
  if (typeof ref !== 'object' || ref === null) return {};
  const pick = (key: string): number | undefined => {
    const v: unknown = (ref as Record<string, unknown>)[key];
    return typeof v === 'number' && Number.isFinite(v) ? v : undefined;
  };
  const out: { transition_jerk?: number; foot_skate?: number } = {};
  const jerk = pick('transition_jerk');
  const skate = pick('foot_skate');
  if (jerk !== undefined) out.transition_jerk = jerk;
  if (skate !== undefined) out.foot_skate = skate;
  return out;
}
