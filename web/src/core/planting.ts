import type { Skeleton } from './skeleton';

/** plant_feet: weight of the newest step's correction in its running mean (Python's FOOT_PLANT_EMA). */
export const FOOT_PLANT_EMA = 0.75;
/** plant_feet: a foot joint at or below this height (m) is on the floor (Python's FLOOR_FULL_M)... */
export const FLOOR_FULL_M = 0.02;
/** ...and its floor contact falls linearly to 0 at this height (Python's FLOOR_NONE_M). */
export const FLOOR_NONE_M = 0.05;

/**
 * Generated features with the root moved so that feet in predicted contact or on the floor do not slide: a
 * port of `plant_feet` in `model_export/amd/core/planting.py`, whose docstring gives the rule and why.
 * For each step t → t+1 (rows t < T−1), in the root frame of t+1, foot f moves by
 * disp_f = step_t + ric_{t+1,f} − rotY(ric_{t,f}, 2·rv_t); pull = −Σ c_f disp_f / max(Σ c_f, 1) with
 * c_f = max(clamp(contact_{t,f}, 0, 1), clamp((FLOOR_NONE_M − y_f) / (FLOOR_NONE_M − FLOOR_FULL_M), 0, 1)),
 * y_f = min(ric_{t,f,y}, ric_{t+1,f,y}); delta_t = EMA·pull_t + (1 − EMA)·delta_{t−1}; root_lin_vel_t += delta_t
 * and every joint's local_vel_t += rotY(delta_t, −2·rv_t). rotY(v, a) = (x cos a + z sin a, −x sin a + z cos a).
 * Returns a new T × 263 array; tested against the "planted" features of `testdata/features_to_joints.json`.
 */
export function plantFeet(
  features: Float32Array | Float64Array,
  nFrames: number,
  skeleton: Skeleton,
): Float64Array {
  const nF = skeleton.nFeatures;
  if (features.length !== nFrames * nF) {
    throw new RangeError(
      `features has ${features.length} values, expected nFrames × ${nF} = ${nFrames * nF}`,
    );
  }
  const out = Float64Array.from(features);
  const { rootRotVel, rootLinVel, ric, localVel, footContact } = skeleton.featureSlices;
  let runX = 0;
  let runZ = 0;
  for (let t = 0; t + 1 < nFrames; t++) {
    const row = t * nF;
    const next = row + nF;
    const turn = 2 * out[row + rootRotVel[0]];
    const c = Math.cos(turn);
    const s = Math.sin(turn);
    const stepX = out[row + rootLinVel[0]];
    const stepZ = out[row + rootLinVel[0] + 1];
    let pullX = 0;
    let pullZ = 0;
    let weight = 0;
    skeleton.footJoints.forEach((joint, k) => {
      const o = ric[0] + 3 * (joint - 1); // ric has no row for the root
      const height = Math.min(out[row + o + 1], out[next + o + 1]);
      const onFloor = clamp01((FLOOR_NONE_M - height) / (FLOOR_NONE_M - FLOOR_FULL_M));
      const w = Math.max(clamp01(out[row + footContact[0] + k]), onFloor);
      const x0 = out[row + o];
      const z0 = out[row + o + 2];
      pullX += w * (stepX + out[next + o] - (x0 * c + z0 * s));
      pullZ += w * (stepZ + out[next + o + 2] - (-x0 * s + z0 * c));
      weight += w;
    });
    const norm = Math.max(weight, 1);
    runX = FOOT_PLANT_EMA * (-pullX / norm) + (1 - FOOT_PLANT_EMA) * runX;
    runZ = FOOT_PLANT_EMA * (-pullZ / norm) + (1 - FOOT_PLANT_EMA) * runZ;
    out[row + rootLinVel[0]] += runX;
    out[row + rootLinVel[0] + 1] += runZ;
    // the same step in the root frame of t: rotY(delta, −turn)
    const vx = runX * c - runZ * s;
    const vz = runX * s + runZ * c;
    for (let j = 0; j < skeleton.nJoints; j++) {
      out[row + localVel[0] + 3 * j] += vx;
      out[row + localVel[0] + 3 * j + 2] += vz;
    }
  }
  return out;
}

function clamp01(v: number): number {
  return Math.min(1, Math.max(0, v));
}
