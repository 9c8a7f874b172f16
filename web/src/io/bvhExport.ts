// Joint positions -> a BVH file on the skeleton file's hierarchy, for Blender, MotionBuilder, three.js.
//
// Rotations come from `solvePose` (skeletonPose.ts: swing-only rotations on the skeleton file's bones,
// stable twist; the reasons are there). The file is the plainest BVH every importer reads:
// - HIERARCHY with the 22 joints under Mixamo's names (`exportJointNames`: tools that retarget Mixamo
//   rigs recognise them, and the studio's own import reads the file back), the pelvis (Hips) as ROOT with OFFSET 0
//   (importers disagree on whether a root's position channels add to its OFFSET or replace it; with
//   OFFSET 0 both readings agree), End Site blocks on the five leaves (head, wrists, toes) so that
//   Blender can give every leaf bone a length;
// - the ROOT with `Xposition Yposition Zposition` and three rotations, every other joint with three
//   rotations, degrees, intrinsic in the listed order (`Zrotation Yrotation Xrotation`: R = Rz·Ry·Rx),
//   each joint's order chosen so that its Euler angles do not lock in ordinary motion
//   (`rotationOrders`; per-joint orders as in CMU's 3ds-Max files, which Blender imports);
// - centimetres (as the corpus, Mixamo and MotionBuilder files), Y up, facing +Z;
// - LF line endings, tabs, fixed-point numbers (no exponents).
// Euler angles are unwrapped over time (each frame picks, of the two equivalent Euler solutions and
// their 360° turns, the one nearest the previous frame), so curves in an editor have no 360° jumps.
import type { Skeleton } from '../core/skeleton';
import { exportJointNames } from './retarget';
import { solvePose, type SkeletonPose } from './skeletonPose';

export interface BvhExportOptions {
  /** File units per metre (default 100: centimetres). */
  readonly unitsPerMetre?: number;
}

const CENTIMETRES = 100;
// End Site lengths (metres), along the leaf's own rest direction: crown of the head above the skull
// base, the hand beyond the wrist, the toe tip beyond the ball of the foot.
const END_SITE_M: readonly (readonly [RegExp, number])[] = [
  [/head$/, 0.15],
  [/wrist$/, 0.08],
  [/foot$/, 0.05],
];
const DEFAULT_END_SITE_M = 0.05;

const RAD = 180 / Math.PI;

const AXIS_INDEX: Record<string, number> = { X: 0, Y: 1, Z: 2 };

/**
 * Intrinsic Euler angles (radians) of a row-major rotation for a Tait–Bryan `order` such as "ZYX":
 * R = R_first(a) · R_second(b) · R_third(c), returned as [a, b, c].
 */
export function matrixToEuler(m: ArrayLike<number>, order: string, at = 0): [number, number, number] {
  const i = AXIS_INDEX[order[0]];
  const j = AXIS_INDEX[order[1]];
  const k = AXIS_INDEX[order[2]];
  const s = (j - i + 3) % 3 === 1 ? 1 : -1; // +1 for XYZ, YZX, ZXY; -1 for ZYX, XZY, YXZ
  const e = (r: number, c: number): number => m[at + 3 * r + c];
  const sb = s * e(i, k);
  const b = Math.asin(Math.max(-1, Math.min(1, sb)));
  if (Math.abs(sb) < 1 - 1e-12) {
    return [Math.atan2(-s * e(j, k), e(k, k)), b, Math.atan2(-s * e(i, j), e(i, i))];
  }
  // Gimbal lock (middle angle ±90°): only one combination of the outer two is defined; put it on the first.
  return [Math.atan2(s * e(k, j), e(j, j)), b, 0];
}

/**
 * The rotation order of each joint. Euler angles lock when the middle angle reaches ±90°, so the middle
 * axis is the one that stays small: for a bone, its own axis (the twist, which the swing-only solution
 * keeps near zero), i.e. Y for the spine, neck and legs (Z Y X), X for the arms (Z X Y, as in the 3ds-Max
 * CMU files) and Z for the ankle-to-toe bone (Y Z X); for the root, whose big rotation is the heading
 * about Y, Y first (Y X Z), so a turning walk never passes through a lock at ±90° of heading.
 */
export function rotationOrders(skeleton: Skeleton): string[] {
  const children: number[][] = skeleton.names.map(() => []);
  skeleton.parents.forEach((p, j) => {
    if (p >= 0) children[p].push(j);
  });
  return skeleton.names.map((_, j) => {
    if (skeleton.parents[j] < 0) return 'YXZ';
    const [x, y, z] = children[j].length === 1 ? skeleton.offsets[children[j][0]] : skeleton.offsets[j];
    const ax = Math.abs(x);
    const ay = Math.abs(y);
    const az = Math.abs(z);
    if (ax >= ay && ax >= az) return 'ZXY';
    if (az > ay) return 'YZX';
    return 'ZYX';
  });
}

function nearestTurn(angle: number, reference: number): number {
  return angle + 2 * Math.PI * Math.round((reference - angle) / (2 * Math.PI));
}

/** Of the two Euler solutions of one rotation and their 360° turns, the one nearest `previous`. */
export function unwrapEuler(
  e: readonly [number, number, number],
  previous: readonly [number, number, number],
): [number, number, number] {
  let best: [number, number, number] = [e[0], e[1], e[2]];
  let bestDistance = Infinity;
  for (const c of [
    [e[0], e[1], e[2]],
    [e[0] + Math.PI, Math.PI - e[1], e[2] + Math.PI],
  ]) {
    const u: [number, number, number] = [
      nearestTurn(c[0], previous[0]),
      nearestTurn(c[1], previous[1]),
      nearestTurn(c[2], previous[2]),
    ];
    const d = (u[0] - previous[0]) ** 2 + (u[1] - previous[1]) ** 2 + (u[2] - previous[2]) ** 2;
    if (d < bestDistance) {
      bestDistance = d;
      best = u;
    }
  }
  return best;
}

/** Fixed-point text of a number (no exponent, no "-0"). */
function num(v: number, decimals: number): string {
  const s = v.toFixed(decimals);
  return /^-0\.?0*$/.test(s) ? s.slice(1) : s;
}

function endSiteLength(name: string): number {
  return END_SITE_M.find(([re]) => re.test(name))?.[1] ?? DEFAULT_END_SITE_M;
}

/** The BVH text of a solved pose (see `exportBvh`). */
export function poseToBvh(
  pose: SkeletonPose,
  skeleton: Skeleton,
  fps: number,
  options: BvhExportOptions = {},
): string {
  const k = options.unitsPerMetre ?? CENTIMETRES;
  const { frames, offsets, root, local } = pose;
  const n = skeleton.names.length;
  const children: number[][] = skeleton.names.map(() => []);
  skeleton.parents.forEach((p, j) => {
    if (p >= 0) children[p].push(j);
  });

  const orders = rotationOrders(skeleton);
  const names = exportJointNames();
  const out: string[] = ['HIERARCHY'];
  const order: number[] = []; // joints in the order their channels appear (depth first)
  const write = (j: number, depth: number): void => {
    const tab = '\t'.repeat(depth);
    const rot = orders[j]
      .split('')
      .map((a) => `${a}rotation`)
      .join(' ');
    const off = j === 0 ? [0, 0, 0] : [offsets[3 * j], offsets[3 * j + 1], offsets[3 * j + 2]];
    out.push(`${tab}${j === 0 ? 'ROOT' : 'JOINT'} ${names[j]}`, `${tab}{`);
    out.push(`${tab}\tOFFSET ${off.map((v) => num(v * k, 6)).join(' ')}`);
    out.push(
      j === 0 ? `${tab}\tCHANNELS 6 Xposition Yposition Zposition ${rot}` : `${tab}\tCHANNELS 3 ${rot}`,
    );
    order.push(j);
    if (children[j].length === 0) {
      const [ox, oy, oz] = skeleton.offsets[j];
      const len = Math.hypot(ox, oy, oz);
      const d = len > 1e-9 ? [ox / len, oy / len, oz / len] : [0, 1, 0];
      const e = endSiteLength(skeleton.names[j]);
      out.push(
        `${tab}\tEnd Site`,
        `${tab}\t{`,
        `${tab}\t\tOFFSET ${d.map((v) => num(v * e * k, 6)).join(' ')}`,
        `${tab}\t}`,
      );
    }
    for (const c of children[j]) write(c, depth + 1);
    out.push(`${tab}}`);
  };
  write(0, 0);
  out.push('MOTION', `Frames: ${frames}`, `Frame Time: ${num(1 / fps, 7)}`);

  const previous = Array.from({ length: n }, (): [number, number, number] => [0, 0, 0]);
  const row: string[] = [];
  for (let t = 0; t < frames; t++) {
    row.length = 0;
    for (let c = 0; c < 3; c++) row.push(num(root[3 * t + c] * k, 5));
    for (const j of order) {
      const e = unwrapEuler(matrixToEuler(local, orders[j], (t * n + j) * 9), previous[j]);
      previous[j] = e;
      for (const a of e) row.push(num(a * RAD, 5));
    }
    out.push(row.join(' '));
  }
  return `${out.join('\n')}\n`;
}

/**
 * A clip's joints (frames × 22 × 3, metres, Y up: what features_to_joints returns) as BVH text on the
 * skeleton file's hierarchy and bone lengths, rotations solved from the positions, `fps` frames a second.
 * The file reproduces the joints exactly where the clip's bones have the skeleton file's lengths (any
 * imported or corpus take); a generated clip whose bones stretch is fitted by direction, so its joints
 * move by how much the bones stretch (`maxJointError(poseJoints(solvePose(…)), joints)` measures it).
 */
export function exportBvh(
  joints: Float32Array | Float64Array,
  frames: number,
  skeleton: Skeleton,
  fps: number = skeleton.fps,
  options: BvhExportOptions = {},
): string {
  if (!(fps > 0)) throw new RangeError(`fps must be positive, got ${fps}`);
  return poseToBvh(solvePose(joints, frames, skeleton), skeleton, fps, options);
}
