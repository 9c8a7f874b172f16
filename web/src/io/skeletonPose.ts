// Joint positions -> a rigid skeleton's rotations: what both exporters (BVH, GLB) write.
//
// The skeleton is the skeleton file's hierarchy and bone lengths. Its rest offsets are the file's
// (a T-pose), except for the children of the two joints with several children (pelvis: hips and
// spine; spine3: neck and collars). The angles between those children are fixed by the capture, not
// by the T-pose (the corpus has the hip-pelvis-spine angle at 109° for Bandai, 143° for CMU, against 90°
// in the T-pose), so no rotation of the T-pose offsets puts all three children where the joints are.
// Their offsets are instead the file's lengths along the clip's mean direction in the parent's frame:
// exact for any clip whose pelvis and upper chest are rigid (every corpus take, and the imported BVH),
// the least-squares direction otherwise.
//
// Rotations, per frame:
// - a joint with several children (pelvis, spine3) gets the frame built from its "up" child (spine1,
//   neck) and its left-minus-right children (hips, collars): up exactly, across in the plane they span;
// - a joint with one child gets the swing from its child's rest direction to the child's animated
//   direction expressed in the parent's frame: the minimal rotation, so no twist is added beyond what
//   the parent already has. The twist of a bone cannot be seen in joint positions; this choice is
//   stable over time because it is continuous in the positions everywhere except where the child
//   points exactly against its rest direction in the parent's frame (a knee or elbow folded 180°, a
//   thigh straight up, an arm through the chest), which a body does not reach, unlike choices from a
//   world axis (singular whenever a limb passes that axis) or from the next bone's plane (singular
//   whenever the limb is straight, and then flipping);
// - a joint with no children (head, wrists, feet) keeps its parent's rotation.
import { N_JOINTS, type Skeleton } from '../core/skeleton';
import { rotationBetween } from './jointsToFeatures';

export interface SkeletonPose {
  readonly frames: number;
  /** 22 × 3 rest offsets from the parent, metres (see the module comment). */
  readonly offsets: Float64Array;
  /** frames × 3: the pelvis position, metres. */
  readonly root: Float64Array;
  /** frames × 22 × 9: each joint's rotation relative to its parent (the root's is global), row-major. */
  readonly local: Float64Array;
}

type Vec = [number, number, number];

function sub(a: ArrayLike<number>, ia: number, ib: number): Vec {
  return [a[ia] - a[ib], a[ia + 1] - a[ib + 1], a[ia + 2] - a[ib + 2]];
}

function norm(v: Vec): number {
  return Math.hypot(v[0], v[1], v[2]);
}

function cross(a: Vec, b: Vec): Vec {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

/** Row-major 3×3 whose columns are the orthonormal frame of (up, across), or null if degenerate. */
function frameOf(up: Vec, across: Vec): Float64Array | null {
  const nu = norm(up);
  if (nu < 1e-9) return null;
  const y: Vec = [up[0] / nu, up[1] / nu, up[2] / nu];
  const d = across[0] * y[0] + across[1] * y[1] + across[2] * y[2];
  const xr: Vec = [across[0] - d * y[0], across[1] - d * y[1], across[2] - d * y[2]];
  const nx = norm(xr);
  if (nx < 1e-9) return null;
  const x: Vec = [xr[0] / nx, xr[1] / nx, xr[2] / nx];
  const z = cross(x, y);
  return Float64Array.of(x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]);
}

/** out = a · b (or aᵀ · b), row-major 3×3. */
function mul(
  a: ArrayLike<number>,
  ai: number,
  b: ArrayLike<number>,
  bi: number,
  out: Float64Array,
  oi: number,
  transposeA = false,
): void {
  for (let r = 0; r < 3; r++) {
    for (let c = 0; c < 3; c++) {
      let s = 0;
      for (let k = 0; k < 3; k++) {
        const av = transposeA ? a[ai + 3 * k + r] : a[ai + 3 * r + k];
        s += av * b[bi + 3 * k + c];
      }
      out[oi + 3 * r + c] = s;
    }
  }
}

/** m · v or mᵀ · v. */
function apply(m: ArrayLike<number>, mi: number, v: Vec, transpose = false): Vec {
  const out: Vec = [0, 0, 0];
  for (let r = 0; r < 3; r++) {
    out[r] = transpose
      ? m[mi + r] * v[0] + m[mi + 3 + r] * v[1] + m[mi + 6 + r] * v[2]
      : m[mi + 3 * r] * v[0] + m[mi + 3 * r + 1] * v[1] + m[mi + 3 * r + 2] * v[2];
  }
  return out;
}

interface Branch {
  readonly joint: number;
  readonly up: number;
  readonly left: readonly number[];
  readonly right: readonly number[];
}

function childrenOf(skeleton: Skeleton): number[][] {
  const children: number[][] = skeleton.names.map(() => []);
  skeleton.parents.forEach((p, j) => {
    if (p >= 0) children[p].push(j);
  });
  return children;
}

function branchOf(joint: number, kids: readonly number[], skeleton: Skeleton): Branch {
  const off = skeleton.offsets;
  const up = kids.reduce((best, c) => (off[c][1] > off[best][1] ? c : best), kids[0]);
  const rest = kids.filter((c) => c !== up);
  return {
    joint,
    up,
    left: rest.filter((c) => off[c][0] > 0),
    right: rest.filter((c) => off[c][0] < 0),
  };
}

/** The (up, across) frame of a branching joint from positions p (any layout) at index base(j). */
function branchFrame(b: Branch, p: ArrayLike<number>, base: (j: number) => number): Float64Array | null {
  const up = sub(p, base(b.up), base(b.joint));
  const across: Vec = [0, 0, 0];
  for (const [list, sign] of [
    [b.left, 1],
    [b.right, -1],
  ] as const) {
    for (const c of list) {
      const v = sub(p, base(c), base(b.joint));
      const n = norm(v);
      if (n > 1e-12) for (let k = 0; k < 3; k++) across[k] += (sign * v[k]) / n;
    }
  }
  return frameOf(up, across);
}

function checkInput(joints: ArrayLike<number>, frames: number): void {
  if (!Number.isInteger(frames) || frames < 1 || joints.length !== frames * N_JOINTS * 3) {
    throw new RangeError(
      `joints must hold frames × ${N_JOINTS} × 3 values (frames ${frames}, got ${joints.length})`,
    );
  }
  for (let i = 0; i < joints.length; i++) {
    if (!Number.isFinite(joints[i])) throw new RangeError(`joints[${i}] is not a finite number`);
  }
}

/** Solve the skeleton's rotations from joint positions (frames × 22 × 3, metres); see the module comment. */
export function solvePose(joints: ArrayLike<number>, frames: number, skeleton: Skeleton): SkeletonPose {
  checkInput(joints, frames);
  const parents = skeleton.parents;
  const children = childrenOf(skeleton);
  const S = N_JOINTS * 3;
  const lengths = skeleton.offsets.map((o) => Math.hypot(o[0], o[1], o[2]));

  const branches = children.flatMap((kids, j) => (kids.length >= 2 ? [branchOf(j, kids, skeleton)] : []));
  const restOffsets = Float64Array.from(skeleton.offsets.flat());
  const offsets = Float64Array.from(restOffsets);

  // Pass 1: the rotation of each branching joint, R = F(t) · F0ᵀ, and its children's mean directions.
  const branchRot = new Map<number, Float64Array>(); // joint -> frames × 9
  for (const b of branches) {
    // The rest frame from the skeleton file's offsets: children at their offsets, the joint at the origin.
    const restPositions = new Float64Array(3 * (N_JOINTS + 1));
    restPositions.set(restOffsets);
    const f0 =
      branchFrame(b, restPositions, (j) => (j === b.joint ? 3 * N_JOINTS : 3 * j)) ??
      Float64Array.of(1, 0, 0, 0, 1, 0, 0, 0, 1);
    const rot = new Float64Array(frames * 9);
    const sums = new Map<number, Vec>(children[b.joint].map((c) => [c, [0, 0, 0]]));
    let previous = Float64Array.of(1, 0, 0, 0, 1, 0, 0, 0, 1);
    for (let t = 0; t < frames; t++) {
      const f = branchFrame(b, joints, (j) => t * S + 3 * j);
      if (f !== null) {
        mul(f, 0, transposed(f0), 0, rot, 9 * t);
      } else {
        rot.set(previous, 9 * t); // a collapsed pelvis or chest keeps the last orientation it had
      }
      previous = rot.slice(9 * t, 9 * t + 9);
      for (const c of children[b.joint]) {
        const v = sub(joints, t * S + 3 * c, t * S + 3 * b.joint);
        const n = norm(v);
        if (n < 1e-12) continue;
        const local = apply(rot, 9 * t, [v[0] / n, v[1] / n, v[2] / n], true);
        const acc = sums.get(c);
        if (acc) for (let k = 0; k < 3; k++) acc[k] += local[k];
      }
    }
    branchRot.set(b.joint, rot);
    for (const [c, acc] of sums) {
      const n = norm(acc);
      if (n > 1e-9) for (let k = 0; k < 3; k++) offsets[3 * c + k] = (lengths[c] * acc[k]) / n;
    }
  }

  // Pass 2: globals top-down, locals = parentᵀ · own.
  const local = new Float64Array(frames * N_JOINTS * 9);
  const root = new Float64Array(frames * 3);
  const glob = new Float64Array(N_JOINTS * 9);
  const swing = new Float64Array(9);
  const fk = new Float64Array(S); // this frame's joint positions as the solved skeleton puts them
  for (let t = 0; t < frames; t++) {
    for (let k = 0; k < 3; k++) {
      root[3 * t + k] = joints[t * S + k];
      fk[k] = joints[t * S + k];
    }
    for (let j = 0; j < N_JOINTS; j++) {
      const p = parents[j];
      const lo = (t * N_JOINTS + j) * 9;
      place(j); // its parent's rotation is final: put the joint where the skeleton has it
      const own = branchRot.get(j);
      if (own !== undefined) {
        glob.set(own.subarray(9 * t, 9 * t + 9), 9 * j);
        if (p < 0) local.set(glob.subarray(9 * j, 9 * j + 9), lo);
        else mul(glob, 9 * p, glob, 9 * j, local, lo, true);
        continue;
      }
      if (p < 0) throw new RangeError('the root must have several children (the pelvis)');
      const kids = children[j];
      let haveSwing = false;
      if (kids.length === 1) {
        // Aim from where the skeleton put this joint at where the child really is: on a clip whose
        // pelvis or chest is not rigid, a hip or collar that could not be placed exactly then does not
        // carry its offset down the limb.
        const c = kids[0];
        const v: Vec = [0, 0, 0];
        for (let k = 0; k < 3; k++) v[k] = joints[t * S + 3 * c + k] - fk[3 * j + k];
        const n = norm(v);
        const o: Vec = [offsets[3 * c], offsets[3 * c + 1], offsets[3 * c + 2]];
        const no = norm(o);
        if (n > 1e-9 && no > 1e-12) {
          const target = apply(glob, 9 * p, [v[0] / n, v[1] / n, v[2] / n], true);
          rotationBetween([o[0] / no, o[1] / no, o[2] / no], target, swing);
          local.set(swing, lo);
          haveSwing = true;
        }
      }
      if (!haveSwing) {
        // A leaf, or a bone of zero length this frame: keep the previous frame's local rotation.
        if (t > 0) local.copyWithin(lo, lo - N_JOINTS * 9, lo - N_JOINTS * 9 + 9);
        else local.set([1, 0, 0, 0, 1, 0, 0, 0, 1], lo);
      }
      mul(glob, 9 * p, local, lo, glob, 9 * j);
    }
  }
  return { frames, offsets, root, local };

  /** fk[j] = fk[parent] + G_parent · offset_j (the root is placed at the clip's root). */
  function place(j: number): void {
    const p = parents[j];
    if (p < 0) return;
    const v = apply(glob, 9 * p, [offsets[3 * j], offsets[3 * j + 1], offsets[3 * j + 2]]);
    for (let k = 0; k < 3; k++) fk[3 * j + k] = fk[3 * p + k] + v[k];
  }
}

function transposed(m: Float64Array): Float64Array {
  return Float64Array.of(m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]);
}

/** Forward kinematics of a pose: the joint positions (frames × 22 × 3, metres) it reproduces. */
export function poseJoints(pose: SkeletonPose, skeleton: Skeleton): Float64Array {
  const { frames, offsets, root, local } = pose;
  const out = new Float64Array(frames * N_JOINTS * 3);
  const glob = new Float64Array(N_JOINTS * 9);
  for (let t = 0; t < frames; t++) {
    for (let j = 0; j < N_JOINTS; j++) {
      const p = skeleton.parents[j];
      const lo = (t * N_JOINTS + j) * 9;
      const o = (t * N_JOINTS + j) * 3;
      if (p < 0) {
        glob.set(local.subarray(lo, lo + 9), 9 * j);
        for (let k = 0; k < 3; k++) out[o + k] = root[3 * t + k];
        continue;
      }
      mul(glob, 9 * p, local, lo, glob, 9 * j);
      const v = apply(glob, 9 * p, [offsets[3 * j], offsets[3 * j + 1], offsets[3 * j + 2]]);
      const po = (t * N_JOINTS + p) * 3;
      for (let k = 0; k < 3; k++) out[o + k] = out[po + k] + v[k];
    }
  }
  return out;
}

/** Largest distance (metres) between two joint arrays of the same shape. */
export function maxJointError(a: ArrayLike<number>, b: ArrayLike<number>): number {
  if (a.length !== b.length) throw new RangeError(`joint arrays differ in size: ${a.length} vs ${b.length}`);
  let worst = 0;
  for (let i = 0; i < a.length; i += 3) {
    worst = Math.max(worst, Math.hypot(a[i] - b[i], a[i + 1] - b[i + 1], a[i + 2] - b[i + 2]));
  }
  return worst;
}

/** Unit quaternion (x, y, z, w) of a row-major rotation matrix (Shepperd's method). */
export function matrixToQuaternion(m: ArrayLike<number>, at = 0): [number, number, number, number] {
  const m00 = m[at];
  const m01 = m[at + 1];
  const m02 = m[at + 2];
  const m10 = m[at + 3];
  const m11 = m[at + 4];
  const m12 = m[at + 5];
  const m20 = m[at + 6];
  const m21 = m[at + 7];
  const m22 = m[at + 8];
  const tr = m00 + m11 + m22;
  let x: number;
  let y: number;
  let z: number;
  let w: number;
  if (tr > 0) {
    const s = 2 * Math.sqrt(tr + 1);
    w = s / 4;
    x = (m21 - m12) / s;
    y = (m02 - m20) / s;
    z = (m10 - m01) / s;
  } else if (m00 > m11 && m00 > m22) {
    const s = 2 * Math.sqrt(1 + m00 - m11 - m22);
    w = (m21 - m12) / s;
    x = s / 4;
    y = (m01 + m10) / s;
    z = (m02 + m20) / s;
  } else if (m11 > m22) {
    const s = 2 * Math.sqrt(1 + m11 - m00 - m22);
    w = (m02 - m20) / s;
    x = (m01 + m10) / s;
    y = s / 4;
    z = (m12 + m21) / s;
  } else {
    const s = 2 * Math.sqrt(1 + m22 - m00 - m11);
    w = (m10 - m01) / s;
    x = (m02 + m20) / s;
    y = (m12 + m21) / s;
    z = s / 4;
  }
  const n = Math.hypot(x, y, z, w);
  return [x / n, y / n, z / n, w / n];
}
