import type { Skeleton } from './skeleton';

/**
 * HumanML3D 263-d features → joint positions.
 *
 * Port of the Python reference `features_to_joints` in `model_export/amd/core/features.py`
 * (HumanML3D's `recover_from_ric`): integrate the root's heading and XZ velocity, then place the
 * root-relative joints (`ric`) around the root with the facing put back. Tested against the vectors
 * Python writes to `testdata/features_to_joints.json`.
 *
 * - `features`: T × 263, row-major. rv[t] = F[t, root_rot_vel] is half the heading change t → t+1.
 * - heading φ_t = 2·Σ_{k<t} rv[k] (accumulated in float64); Rinv_t rotates by −φ_t about +Y:
 *   Rinv_t(v) = (v.x·cos φ_t − v.z·sin φ_t, v.y, v.x·sin φ_t + v.z·cos φ_t).
 * - root: r[0].xz = 0; r[t].xz = r[t−1].xz + Rinv_t((F[t−1, lin.x], 0, F[t−1, lin.z])).xz;
 *   r[t].y = F[t, root_y].
 * - joint j ≥ 1: Rinv_t(F[t, ric_j]) plus r[t] in X and Z only (heights are absolute).
 *
 * Returns T × J × 3, row-major, metres. Allocates nothing but the output.
 */
export function featuresToJoints(
  features: Float32Array | Float64Array,
  nFrames: number,
  skeleton: Skeleton,
): Float64Array {
  const nF = skeleton.nFeatures;
  const nJ = skeleton.nJoints;
  if (!Number.isInteger(nFrames) || nFrames < 0) {
    throw new RangeError(`nFrames must be a non-negative integer, got ${nFrames}`);
  }
  if (features.length !== nFrames * nF) {
    throw new RangeError(
      `features has ${features.length} values, expected nFrames × ${nF} = ${nFrames * nF}`,
    );
  }
  const rotVel = skeleton.featureSlices.rootRotVel[0];
  const linVel = skeleton.featureSlices.rootLinVel[0];
  const rootY = skeleton.featureSlices.rootY[0];
  const ric = skeleton.featureSlices.ric[0];

  const out = new Float64Array(nFrames * nJ * 3);
  let halfHeading = 0; // Σ_{k<t} rv[k]
  let rootX = 0;
  let rootZ = 0;
  for (let t = 0; t < nFrames; t++) {
    const row = t * nF;
    if (t > 0) halfHeading += features[row - nF + rotVel];
    const phi = 2 * halfHeading;
    const c = Math.cos(phi);
    const s = Math.sin(phi);
    if (t > 0) {
      const vx = features[row - nF + linVel];
      const vz = features[row - nF + linVel + 1];
      rootX += vx * c - vz * s;
      rootZ += vx * s + vz * c;
    }
    const base = t * nJ * 3;
    out[base] = rootX;
    out[base + 1] = features[row + rootY];
    out[base + 2] = rootZ;
    for (let j = 1; j < nJ; j++) {
      const f = row + ric + 3 * (j - 1);
      const x = features[f];
      const z = features[f + 2];
      const o = base + 3 * j;
      out[o] = x * c - z * s + rootX;
      out[o + 1] = features[f + 1];
      out[o + 2] = x * s + z * c + rootZ;
    }
  }
  return out;
}
