// Joints -> HumanML3D's 263-d features, and the steps `amd prepare` takes before it (resample to 20 fps,
// the skeleton file's bone lengths, canonical placement). Port of `model_export/amd/core/features.py`
// (`resample`, `uniform_skeleton`, `canonicalize`, `facing_headings`, `joints_to_features`) and the
// helpers of `core/rotation.py` it needs, line for line, in float64. The studio needs it for one thing:
// an imported BVH becomes the model's previous motion, which must be the same kind of features the model
// was trained on. Tested against the Python pipeline's output in `testdata/bvh_import.json`.
//
// Arrays are row-major: joints T × 22 × 3 (metres, Y up), features (T-1) × 263.
import { N_FEATURES, N_JOINTS, type Skeleton } from '../core/skeleton';

/** Rest directions of the bones (facing +Z, Y up, the body's left at +X, T-pose); `REST_DIRECTIONS` in Python. */
export const REST_DIRECTIONS: readonly (readonly [number, number, number])[] = [
  [0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0], [0, -1, 0],
  [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0],
  [1, 0, 0], [-1, 0, 0], [1, 0, 0], [-1, 0, 0], [1, 0, 0], [-1, 0, 0],
]; // prettier-ignore

export const FOOT_CONTACT_THRESHOLD = 0.002; // m² per frame at 20 fps, HumanML3D's value
export const FACING_SMOOTH_SIGMA = 20; // frames, HumanML3D's smoothing of the forward direction
const LEG_BONES = [4, 7, 5, 8]; // thigh and shin bones (knees, ankles): what carries the root's height

function checkJoints(joints: Float64Array, frames: number): void {
  if (!Number.isInteger(frames) || frames < 1 || joints.length !== frames * N_JOINTS * 3) {
    throw new RangeError(
      `joints must hold frames × ${N_JOINTS} × 3 values (frames ${frames}, got ${joints.length})`,
    );
  }
}

/** Linear interpolation of positions in time from srcFps to dstFps (first frame kept). */
export function resample(joints: Float64Array, frames: number, srcFps: number, dstFps: number): Float64Array {
  checkJoints(joints, frames);
  if (Math.abs(srcFps - dstFps) < 1e-9) return Float64Array.from(joints);
  const nDst = Math.floor(((frames - 1) * dstFps) / srcFps + 1e-9) + 1;
  const stride = N_JOINTS * 3;
  const out = new Float64Array(nDst * stride);
  for (let k = 0; k < nDst; k++) {
    const pos = k * (srcFps / dstFps);
    const i0 = Math.min(Math.floor(pos), frames - 1);
    const i1 = Math.min(i0 + 1, frames - 1);
    const w = pos - i0;
    for (let c = 0; c < stride; c++) {
      out[k * stride + c] = joints[i0 * stride + c] * (1 - w) + joints[i1 * stride + c] * w;
    }
  }
  return out;
}

function medianOf(values: Float64Array): number {
  const v = Float64Array.from(values).sort();
  const n = v.length;
  return n % 2 === 1 ? v[(n - 1) / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

/** Median over frames of each bone's length (22), pelvis 0. */
export function boneLengthsMedian(
  joints: Float64Array,
  frames: number,
  parents: readonly number[],
): Float64Array {
  const lengths = new Float64Array(N_JOINTS);
  const per = new Float64Array(frames);
  for (let j = 1; j < N_JOINTS; j++) {
    const p = parents[j];
    for (let t = 0; t < frames; t++) {
      const o = t * N_JOINTS * 3;
      per[t] = Math.hypot(
        joints[o + 3 * j] - joints[o + 3 * p],
        joints[o + 3 * j + 1] - joints[o + 3 * p + 1],
        joints[o + 3 * j + 2] - joints[o + 3 * p + 2],
      );
    }
    lengths[j] = medianOf(per);
  }
  return lengths;
}

/** The skeleton file's bone lengths (norms of its rest offsets). */
export function skeletonBoneLengths(skeleton: Skeleton): Float64Array {
  return Float64Array.from(skeleton.offsets, ([x, y, z]) => Math.hypot(x, y, z));
}

/**
 * Re-pose joints on bones of the given lengths: same bone directions, root path scaled by the leg
 * length ratio (HumanML3D's `uniform_skeleton`), so every clip plays on the one body of the skeleton file.
 */
export function uniformSkeleton(
  joints: Float64Array,
  frames: number,
  lengths: Float64Array,
  parents: readonly number[],
): Float64Array {
  checkJoints(joints, frames);
  const src = boneLengthsMedian(joints, frames, parents);
  let num = 0;
  let den = 0;
  for (const b of LEG_BONES) {
    num += lengths[b];
    den += src[b];
  }
  const scale = num / Math.max(den, 1e-9);
  const out = new Float64Array(joints.length);
  for (let t = 0; t < frames; t++) {
    const o = t * N_JOINTS * 3;
    for (let c = 0; c < 3; c++) out[o + c] = joints[o + c] * scale;
    for (let j = 1; j < N_JOINTS; j++) {
      const p = parents[j];
      const bx = joints[o + 3 * j] - joints[o + 3 * p];
      const by = joints[o + 3 * j + 1] - joints[o + 3 * p + 1];
      const bz = joints[o + 3 * j + 2] - joints[o + 3 * p + 2];
      const n = Math.hypot(bx, by, bz);
      const [dx, dy, dz] = n > 1e-9 ? [bx / n, by / n, bz / n] : REST_DIRECTIONS[j];
      out[o + 3 * j] = out[o + 3 * p] + lengths[j] * dx;
      out[o + 3 * j + 1] = out[o + 3 * p + 1] + lengths[j] * dy;
      out[o + 3 * j + 2] = out[o + 3 * p + 2] + lengths[j] * dz;
    }
  }
  return out;
}

/** Gaussian smoothing of rows (n × width) with edge rows repeated: scipy's mode='nearest', truncate 4. */
export function gaussianFilterNearest(
  x: Float64Array,
  n: number,
  width: number,
  sigma: number,
): Float64Array {
  const radius = Math.trunc(4 * sigma + 0.5);
  const kernel = new Float64Array(2 * radius + 1);
  let sum = 0;
  for (let i = -radius; i <= radius; i++) {
    kernel[i + radius] = Math.exp(-0.5 * (i / sigma) ** 2);
    sum += kernel[i + radius];
  }
  for (let i = 0; i < kernel.length; i++) kernel[i] /= sum;
  const out = new Float64Array(n * width);
  // Accumulated kernel tap by kernel tap, as the Python loop does, so the sums round the same way.
  for (let k = 0; k < kernel.length; k++) {
    const w = kernel[k];
    for (let i = 0; i < n; i++) {
      const src = Math.min(Math.max(i + k - radius, 0), n - 1);
      for (let c = 0; c < width; c++) out[i * width + c] += w * x[src * width + c];
    }
  }
  return out;
}

/** Heading per frame (radians, 0 = facing +Z, positive towards +X) from hips and shoulders, smoothed. */
export function facingHeadings(joints: Float64Array, frames: number, skeleton: Skeleton): Float64Array {
  const [lHip, rHip, lShoulder, rShoulder] = skeleton.faceJoints;
  const forward = new Float64Array(frames * 3);
  for (let t = 0; t < frames; t++) {
    const o = t * N_JOINTS * 3;
    const across = (c: number): number =>
      joints[o + 3 * rHip + c] -
      joints[o + 3 * lHip + c] +
      (joints[o + 3 * rShoulder + c] - joints[o + 3 * lShoulder + c]);
    forward[3 * t] = across(2); // +Y × across
    forward[3 * t + 2] = -across(0);
  }
  const smooth = gaussianFilterNearest(forward, frames, 3, FACING_SMOOTH_SIGMA);
  const out = new Float64Array(frames);
  for (let t = 0; t < frames; t++) out[t] = Math.atan2(smooth[3 * t], smooth[3 * t + 2]);
  return out;
}

/** Rotate (x, z) about +Y by `angle`: +Z turns towards +X (Python's `rotate_y`). */
function rotY(x: number, z: number, c: number, s: number): [number, number] {
  return [x * c + z * s, -x * s + z * c];
}

/** Lowest joint on the floor, the first frame's root at the XZ origin, its (smoothed) facing +Z. */
export function canonicalize(joints: Float64Array, frames: number, skeleton: Skeleton): Float64Array {
  checkJoints(joints, frames);
  const j = Float64Array.from(joints);
  let minY = Infinity;
  for (let i = 1; i < j.length; i += 3) minY = Math.min(minY, j[i]);
  const x0 = j[0];
  const z0 = j[2];
  for (let i = 0; i < j.length; i += 3) {
    j[i] -= x0;
    j[i + 1] -= minY;
    j[i + 2] -= z0;
  }
  const heading0 = facingHeadings(j, frames, skeleton)[0];
  const c = Math.cos(-heading0);
  const s = Math.sin(-heading0);
  for (let i = 0; i < j.length; i += 3) [j[i], j[i + 2]] = rotY(j[i], j[i + 2], c, s);
  return j;
}

/** Wrap angles to [-π, π) (Python's floor modulo). */
function wrapAngle(a: number): number {
  const period = 2 * Math.PI;
  const m = (a + Math.PI) % period;
  return (m < 0 ? m + period : m) - Math.PI;
}

/** The minimal rotation (row-major 3×3) turning unit u onto unit v (Python's `rotation_between`). */
export function rotationBetween(u: readonly number[], v: readonly number[], out: Float64Array, at = 0): void {
  let w = 1 + u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
  let ax = u[1] * v[2] - u[2] * v[1];
  let ay = u[2] * v[0] - u[0] * v[2];
  let az = u[0] * v[1] - u[1] * v[0];
  if (w < 1e-9) {
    // Opposite directions: any axis perpendicular to u; take one away from u's largest component.
    const h = Math.abs(u[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0];
    ax = u[1] * h[2] - u[2] * h[1];
    ay = u[2] * h[0] - u[0] * h[2];
    az = u[0] * h[1] - u[1] * h[0];
    const n = Math.hypot(ax, ay, az);
    ax /= n;
    ay /= n;
    az /= n;
    w = 0;
  }
  quaternionToMatrix(w, ax, ay, az, out, at);
}

/** (w, x, y, z), normalised here, to a row-major 3×3 at out[at..at+9). */
export function quaternionToMatrix(
  w: number,
  x: number,
  y: number,
  z: number,
  out: Float64Array,
  at = 0,
): void {
  const n = Math.hypot(w, x, y, z);
  w /= n;
  x /= n;
  y /= n;
  z /= n;
  out[at] = 1 - 2 * (y * y + z * z);
  out[at + 1] = 2 * (x * y - w * z);
  out[at + 2] = 2 * (x * z + w * y);
  out[at + 3] = 2 * (x * y + w * z);
  out[at + 4] = 1 - 2 * (x * x + z * z);
  out[at + 5] = 2 * (y * z - w * x);
  out[at + 6] = 2 * (x * z - w * y);
  out[at + 7] = 2 * (y * z + w * x);
  out[at + 8] = 1 - 2 * (x * x + y * y);
}

/**
 * (T, 22, 3) canonicalised joints in metres -> ((T-1) × 263) features, float64 (Python's
 * `joints_to_features`; the slices come from the skeleton file and are checked by parseSkeleton).
 */
export function jointsToFeatures(joints: Float64Array, frames: number, skeleton: Skeleton): Float64Array {
  checkJoints(joints, frames);
  if (frames < 2) throw new RangeError(`joints_to_features needs at least 2 frames, got ${frames}`);
  const parents = skeleton.parents;
  const sl = skeleton.featureSlices;
  const S = N_JOINTS * 3;
  const heading = facingHeadings(joints, frames, skeleton);
  const phi = heading.map((h) => -h);
  const nOut = frames - 1;
  const f = new Float64Array(nOut * N_FEATURES);
  const glob = new Float64Array(N_JOINTS * 9);
  const dir = [0, 0, 0];
  for (let t = 0; t < nOut; t++) {
    const row = t * N_FEATURES;
    const o = t * S;
    const o1 = (t + 1) * S;
    f[row + sl.rootRotVel[0]] = wrapAngle(phi[t + 1] - phi[t]) / 2;
    const c1 = Math.cos(phi[t + 1]);
    const s1 = Math.sin(phi[t + 1]);
    const [vx, vz] = rotY(joints[o1] - joints[o], joints[o1 + 2] - joints[o + 2], c1, s1);
    f[row + sl.rootLinVel[0]] = vx;
    f[row + sl.rootLinVel[0] + 1] = vz;
    f[row + sl.rootY[0]] = joints[o + 1];
    const c = Math.cos(phi[t]);
    const s = Math.sin(phi[t]);
    for (let j = 1; j < N_JOINTS; j++) {
      const k = row + sl.ric[0] + 3 * (j - 1);
      const [x, z] = rotY(joints[o + 3 * j] - joints[o], joints[o + 3 * j + 2] - joints[o + 2], c, s);
      f[k] = x;
      f[k + 1] = joints[o + 3 * j + 1];
      f[k + 2] = z;
    }
    // Local rotations: each bone's global rotation is the minimal one from its rest direction; the
    // pelvis's is the facing (root frame -> world is a rotation by -phi). Local = parentᵀ · own.
    const cr = Math.cos(-phi[t]);
    const sr = Math.sin(-phi[t]);
    glob.set([cr, 0, sr, 0, 1, 0, -sr, 0, cr], 0);
    for (let j = 1; j < N_JOINTS; j++) {
      const p = parents[j];
      const bx = joints[o + 3 * j] - joints[o + 3 * p];
      const by = joints[o + 3 * j + 1] - joints[o + 3 * p + 1];
      const bz = joints[o + 3 * j + 2] - joints[o + 3 * p + 2];
      const n = Math.hypot(bx, by, bz);
      const rest = REST_DIRECTIONS[j];
      if (n > 1e-9) {
        const m = Math.max(n, 1e-12);
        dir[0] = bx / m;
        dir[1] = by / m;
        dir[2] = bz / m;
      } else {
        [dir[0], dir[1], dir[2]] = rest;
      }
      rotationBetween(rest, dir, glob, 9 * j);
      const k = row + sl.rot6d[0] + 6 * (j - 1);
      // local = Gpᵀ · Gj; 6-D = its first column then its second column
      for (let col = 0; col < 2; col++) {
        for (let r = 0; r < 3; r++) {
          let sum = 0;
          for (let q = 0; q < 3; q++) sum += glob[9 * p + 3 * q + r] * glob[9 * j + 3 * q + col];
          f[k + 3 * col + r] = sum;
        }
      }
    }
    for (let j = 0; j < N_JOINTS; j++) {
      const k = row + sl.localVel[0] + 3 * j;
      const [x, z] = rotY(
        joints[o1 + 3 * j] - joints[o + 3 * j],
        joints[o1 + 3 * j + 2] - joints[o + 3 * j + 2],
        c,
        s,
      );
      f[k] = x;
      f[k + 1] = joints[o1 + 3 * j + 1] - joints[o + 3 * j + 1];
      f[k + 2] = z;
    }
    skeleton.footJoints.forEach((j, i) => {
      let d2 = 0;
      for (let q = 0; q < 3; q++) d2 += (joints[o1 + 3 * j + q] - joints[o + 3 * j + q]) ** 2;
      f[row + sl.footContact[0] + i] = d2 < FOOT_CONTACT_THRESHOLD ? 1 : 0;
    });
  }
  return f;
}
