// The skeleton file (`skeleton.json`, written by the Python reference `amd.core.skeleton`): the one
// description of the body and of the 263-d feature layout that Python and TypeScript both read.
// `parseSkeleton` checks it against the layout the ports assume, so a mismatched file fails on load
// with a message that says which field is wrong rather than as a garbled pose later.

/** The 22 SMPL-order joints every part of the contract assumes (names and parent table). */
export const JOINT_NAMES = [
  'pelvis',
  'l_hip',
  'r_hip',
  'spine1',
  'l_knee',
  'r_knee',
  'spine2',
  'l_ankle',
  'r_ankle',
  'spine3',
  'l_foot',
  'r_foot',
  'neck',
  'l_collar',
  'r_collar',
  'head',
  'l_shoulder',
  'r_shoulder',
  'l_elbow',
  'r_elbow',
  'l_wrist',
  'r_wrist',
] as const;

export const N_JOINTS = JOINT_NAMES.length;
export const N_FEATURES = 263;

/** Half-open [start, end) index ranges of one feature frame. */
export type Slice = readonly [start: number, end: number];

export interface FeatureSlices {
  readonly rootRotVel: Slice;
  readonly rootLinVel: Slice;
  readonly rootY: Slice;
  readonly ric: Slice;
  readonly rot6d: Slice;
  readonly localVel: Slice;
  readonly footContact: Slice;
}

export interface Skeleton {
  readonly names: readonly string[];
  /** Parent index per joint, -1 for the root; a parent always comes before its child. */
  readonly parents: readonly number[];
  /** Rest offsets from the parent, metres, Y up. */
  readonly offsets: readonly (readonly [number, number, number])[];
  readonly fps: number;
  readonly nJoints: number;
  readonly nFeatures: number;
  readonly featureSlices: FeatureSlices;
  /** l_ankle, l_foot, r_ankle, r_foot: the joints of the foot-contact features, in their order. */
  readonly footJoints: readonly number[];
  /** l_hip, r_hip, l_shoulder, r_shoulder: the joints that give the facing. */
  readonly faceJoints: readonly number[];
  /** (parent, child) pairs, one per non-root joint, in joint order. */
  readonly bones: readonly (readonly [parent: number, child: number])[];
}

// File key → field, and the layout the ports assume (HumanML3D's, for 22 joints).
const SLICE_LAYOUT: readonly (readonly [string, keyof FeatureSlices, number])[] = [
  ['root_rot_vel', 'rootRotVel', 1],
  ['root_lin_vel', 'rootLinVel', 2],
  ['root_y', 'rootY', 1],
  ['ric', 'ric', 3 * (N_JOINTS - 1)],
  ['rot6d', 'rot6d', 6 * (N_JOINTS - 1)],
  ['local_vel', 'localVel', 3 * N_JOINTS],
  ['foot_contact', 'footContact', 4],
];

export class SkeletonError extends Error {
  override name = 'SkeletonError';
}

function fail(message: string): never {
  throw new SkeletonError(`skeleton file: ${message}`);
}

function isRecord(v: unknown): v is Record<string, unknown> {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

function intArray(v: unknown, field: string, length?: number): number[] {
  if (!Array.isArray(v) || !v.every((x) => Number.isInteger(x))) {
    fail(`"${field}" must be an array of integers`);
  }
  if (length !== undefined && v.length !== length) {
    fail(`"${field}" has ${v.length} entries, expected ${length}`);
  }
  return v as number[];
}

/** Validates a parsed skeleton file and returns it with typed, camel-cased fields. */
export function parseSkeleton(data: unknown): Skeleton {
  if (!isRecord(data)) fail('expected a JSON object');

  const names = data['names'];
  if (!Array.isArray(names) || !names.every((n) => typeof n === 'string')) {
    fail('"names" must be an array of strings');
  }
  if (names.length !== N_JOINTS) fail(`"names" has ${names.length} joints, expected ${N_JOINTS}`);
  JOINT_NAMES.forEach((expected, j) => {
    if (names[j] !== expected) fail(`joint ${j} is "${names[j]}", expected "${expected}"`);
  });

  const parents = intArray(data['parents'], 'parents', N_JOINTS);
  parents.forEach((p, j) => {
    if (j === 0 ? p !== -1 : p < 0 || p >= j) {
      fail(`parent of joint ${j} (${names[j]}) is ${p}; the root's must be -1, others an earlier joint`);
    }
  });

  const offsetsRaw = data['offsets'];
  if (
    !Array.isArray(offsetsRaw) ||
    offsetsRaw.length !== N_JOINTS ||
    !offsetsRaw.every(
      (o) =>
        Array.isArray(o) && o.length === 3 && o.every((x) => typeof x === 'number' && Number.isFinite(x)),
    )
  ) {
    fail(`"offsets" must be ${N_JOINTS} [x, y, z] triples of finite numbers (metres)`);
  }
  const offsets = (offsetsRaw as number[][]).map((o) => [o[0], o[1], o[2]] as const);

  const fps = data['fps'];
  if (typeof fps !== 'number' || !(fps > 0)) fail('"fps" must be a positive number');

  const nFeatures = data['n_features'];
  if (nFeatures !== N_FEATURES) fail(`"n_features" is ${String(nFeatures)}, expected ${N_FEATURES}`);

  const slicesRaw = data['feature_slices'];
  if (!isRecord(slicesRaw)) fail('"feature_slices" must be an object');
  const slices: Partial<Record<keyof FeatureSlices, Slice>> = {};
  let next = 0;
  for (const [key, field, width] of SLICE_LAYOUT) {
    const s = intArray(slicesRaw[key], `feature_slices.${key}`, 2);
    if (s[0] !== next || s[1] !== next + width) {
      fail(`feature_slices.${key} is [${s.join(', ')}], expected [${next}, ${next + width}]`);
    }
    slices[field] = [s[0], s[1]];
    next += width;
  }
  if (next !== N_FEATURES) fail(`feature slices cover ${next} features, expected ${N_FEATURES}`);

  const footJoints = intArray(data['foot_joints'], 'foot_joints', 4);
  const faceJoints = intArray(data['face_joints'], 'face_joints', 4);
  for (const j of [...footJoints, ...faceJoints]) {
    if (j < 0 || j >= N_JOINTS) fail(`joint index ${j} in foot_joints/face_joints is out of range`);
  }

  return {
    names: [...names],
    parents: [...parents],
    offsets,
    fps,
    nJoints: N_JOINTS,
    nFeatures: N_FEATURES,
    featureSlices: slices as FeatureSlices,
    footJoints: [...footJoints],
    faceJoints: [...faceJoints],
    bones: parents.slice(1).map((p, i) => [p, i + 1] as const),
  };
}
