// Joint positions -> a binary glTF 2.0 (GLB): a skinned mannequin on the skeleton file's bones and the
// clip as one animation (the root's translation, every joint's rotation, sampled at the clip's rate).
//
// Written by hand rather than with three.js's GLTFExporter: the exporter produces binary output through
// FileReader, a browser API that Node (where the tests and the validator run) lacks, and it would need a
// three.js SkinnedMesh scene built first only to be taken apart again. The format is small: one JSON
// chunk, one binary chunk, a handful of accessors.
//
// The rotations are `solvePose`'s (skeletonPose.ts), the same ones the BVH export writes, so both files
// play the same motion. glTF's conventions match the studio's: metres, Y up, the model facing +Z.
// The mannequin: a box along every bone, a head, hands and toes, each skinned wholly to the joint that
// moves it (rigid segments, like a wooden artist's mannequin), in a bind pose standing on the floor.
import { N_JOINTS, type Skeleton } from '../core/skeleton';
import { exportJointNames } from './retarget';
import { matrixToQuaternion, solvePose, type SkeletonPose } from './skeletonPose';

const GLB_MAGIC = 0x46546c67; // "glTF"
const CHUNK_JSON = 0x4e4f534a; // "JSON"
const CHUNK_BIN = 0x004e4942; // "BIN\0"
const FLOAT = 5126;
const UNSIGNED_SHORT = 5123;
const ARRAY_BUFFER = 34962;
const ELEMENT_ARRAY_BUFFER = 34963;

// Segment thickness (metres) by the name of the joint a bone ends at; the rest are limbs.
const WIDTH_M: readonly (readonly [RegExp, number])[] = [
  [/^spine|^neck$/, 0.15],
  [/_hip$/, 0.11],
  [/_collar$/, 0.08],
  [/_(knee|ankle)$/, 0.09],
];
const LIMB_WIDTH_M = 0.07;
// Extra segments beyond the leaves: [joint name pattern, length along its rest direction, width].
const LEAF_SEGMENTS: readonly (readonly [RegExp, number, number])[] = [
  [/^head$/, 0.22, 0.17],
  [/_wrist$/, 0.09, 0.07],
  [/_foot$/, 0.06, 0.08],
];

type Vec = [number, number, number];

interface MeshData {
  positions: number[];
  normals: number[];
  joints: number[];
  weights: number[];
  indices: number[];
}

/** A box from a to b (width w), all 24 vertices weighted to `joint`; flat normals. */
function addBox(mesh: MeshData, a: Vec, b: Vec, w: number, joint: number): void {
  const d: Vec = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
  const len = Math.hypot(...d);
  if (len < 1e-9) return; // a zero-length bone has no box
  const ax: Vec = [d[0] / len, d[1] / len, d[2] / len];
  // Two axes across the bone: start from the world axis least aligned with it.
  const ref: Vec = Math.abs(ax[1]) < 0.9 ? [0, 1, 0] : [0, 0, 1];
  const u = normalise(cross(ax, ref));
  const v = cross(ax, u);
  const h = w / 2;
  // The 6 faces as (normal, two in-face axes); vertices at centre ± half extents.
  const centre: Vec = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2];
  const half: [Vec, number][] = [
    [ax, len / 2],
    [u, h],
    [v, h],
  ];
  for (let f = 0; f < 3; f++) {
    for (const sign of [1, -1]) {
      const [n, dn] = half[f];
      const [p, dp] = half[(f + 1) % 3];
      const [q, dq] = half[(f + 2) % 3];
      const base = mesh.positions.length / 3;
      for (const [sp, sq] of [
        [-1, -1],
        [1, -1],
        [1, 1],
        [-1, 1],
      ]) {
        for (let k = 0; k < 3; k++) {
          mesh.positions.push(centre[k] + sign * n[k] * dn + sp * p[k] * dp + sq * q[k] * dq);
          mesh.normals.push(sign * n[k]);
        }
        mesh.joints.push(joint, 0, 0, 0);
        mesh.weights.push(1, 0, 0, 0);
      }
      // Counter-clockwise seen from outside: p × q = n, so flip the winding on the negative face.
      const quad = sign > 0 ? [0, 1, 2, 0, 2, 3] : [0, 2, 1, 0, 3, 2];
      for (const i of quad) mesh.indices.push(base + i);
    }
  }
}

function cross(a: Vec, b: Vec): Vec {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}

function normalise(a: Vec): Vec {
  const n = Math.hypot(...a);
  return [a[0] / n, a[1] / n, a[2] / n];
}

/** Bind-pose world positions of the joints: the pose's offsets with no rotation, feet on the floor. */
function bindPositions(pose: SkeletonPose, skeleton: Skeleton): Vec[] {
  const out: Vec[] = [];
  for (let j = 0; j < N_JOINTS; j++) {
    const p = skeleton.parents[j];
    const o: Vec = [pose.offsets[3 * j], pose.offsets[3 * j + 1], pose.offsets[3 * j + 2]];
    out.push(p < 0 ? [0, 0, 0] : [out[p][0] + o[0], out[p][1] + o[1], out[p][2] + o[2]]);
  }
  const floor = Math.min(...out.map((q) => q[1]));
  return out.map((q) => [q[0], q[1] - floor, q[2]]);
}

function buildMesh(skeleton: Skeleton, bind: Vec[]): MeshData {
  const mesh: MeshData = { positions: [], normals: [], joints: [], weights: [], indices: [] };
  for (let j = 1; j < N_JOINTS; j++) {
    const p = skeleton.parents[j];
    const name = skeleton.names[j];
    const w = WIDTH_M.find(([re]) => re.test(name))?.[1] ?? LIMB_WIDTH_M;
    addBox(mesh, bind[p], bind[j], w, p);
  }
  for (let j = 0; j < N_JOINTS; j++) {
    const leaf = LEAF_SEGMENTS.find(([re]) => re.test(skeleton.names[j]));
    if (leaf === undefined) continue;
    const [ox, oy, oz] = skeleton.offsets[j];
    const n = Math.hypot(ox, oy, oz);
    const d: Vec = n > 1e-9 ? [ox / n, oy / n, oz / n] : [0, 1, 0];
    const end: Vec = [bind[j][0] + d[0] * leaf[1], bind[j][1] + d[1] * leaf[1], bind[j][2] + d[2] * leaf[1]];
    addBox(mesh, bind[j], end, leaf[2], j);
  }
  return mesh;
}

/** Appends typed data to the binary chunk at a 4-byte boundary; returns its bufferView index. */
class BinaryWriter {
  readonly parts: Uint8Array[] = [];
  readonly views: Record<string, unknown>[] = [];
  length = 0;

  add(data: Float32Array | Uint16Array, target?: number): number {
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    const view: Record<string, unknown> = { buffer: 0, byteOffset: this.length, byteLength: bytes.length };
    if (target !== undefined) view['target'] = target;
    this.parts.push(bytes);
    this.length += bytes.length;
    const pad = (4 - (this.length % 4)) % 4;
    if (pad > 0) {
      this.parts.push(new Uint8Array(pad));
      this.length += pad;
    }
    this.views.push(view);
    return this.views.length - 1;
  }

  bytes(): Uint8Array {
    const out = new Uint8Array(this.length);
    let at = 0;
    for (const p of this.parts) {
      out.set(p, at);
      at += p.length;
    }
    return out;
  }
}

function minMax(data: ArrayLike<number>, width: number): { min: number[]; max: number[] } {
  const min = new Array<number>(width).fill(Infinity);
  const max = new Array<number>(width).fill(-Infinity);
  for (let i = 0; i < data.length; i++) {
    const c = i % width;
    // Math.fround: the bounds must equal the stored float32 values exactly
    min[c] = Math.min(min[c], Math.fround(data[i]));
    max[c] = Math.max(max[c], Math.fround(data[i]));
  }
  return { min, max };
}

/** The GLB bytes of a solved pose (see `exportGlb`). */
export function poseToGlb(pose: SkeletonPose, skeleton: Skeleton, fps: number): Uint8Array {
  const { frames, root, local } = pose;
  const bind = bindPositions(pose, skeleton);
  const mesh = buildMesh(skeleton, bind);
  const bin = new BinaryWriter();
  const accessors: Record<string, unknown>[] = [];
  const accessor = (
    data: Float32Array | Uint16Array,
    type: string,
    width: number,
    target?: number,
    bounds = false,
  ): number => {
    const view = bin.add(data, target);
    const a: Record<string, unknown> = {
      bufferView: view,
      componentType: data instanceof Float32Array ? FLOAT : UNSIGNED_SHORT,
      count: data.length / width,
      type,
    };
    if (bounds) Object.assign(a, minMax(data, width));
    accessors.push(a);
    return accessors.length - 1;
  };

  const position = accessor(Float32Array.from(mesh.positions), 'VEC3', 3, ARRAY_BUFFER, true);
  const normal = accessor(Float32Array.from(mesh.normals), 'VEC3', 3, ARRAY_BUFFER);
  const joints = accessor(Uint16Array.from(mesh.joints), 'VEC4', 4, ARRAY_BUFFER);
  const weights = accessor(Float32Array.from(mesh.weights), 'VEC4', 4, ARRAY_BUFFER);
  const indices = accessor(Uint16Array.from(mesh.indices), 'SCALAR', 1, ELEMENT_ARRAY_BUFFER);

  // Inverse bind matrices: the bind pose has no rotations, so each is a translation by -position.
  const ibm = new Float32Array(N_JOINTS * 16);
  for (let j = 0; j < N_JOINTS; j++) {
    ibm.set([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, -bind[j][0], -bind[j][1], -bind[j][2], 1], 16 * j);
  }
  const inverseBind = accessor(ibm, 'MAT4', 16);

  // Animation: key times, the root's translation, each joint's rotation (sign kept continuous so that
  // interpolation between keys takes the short way round).
  const times = Float32Array.from({ length: frames }, (_, t) => t / fps);
  const input = accessor(times, 'SCALAR', 1, undefined, true);
  const translation = accessor(Float32Array.from(root), 'VEC3', 3);
  const rotationOutputs: number[] = [];
  for (let j = 0; j < N_JOINTS; j++) {
    const q = new Float32Array(frames * 4);
    let prev: [number, number, number, number] = [0, 0, 0, 1];
    for (let t = 0; t < frames; t++) {
      let r = matrixToQuaternion(local, (t * N_JOINTS + j) * 9);
      if (r[0] * prev[0] + r[1] * prev[1] + r[2] * prev[2] + r[3] * prev[3] < 0)
        r = [-r[0], -r[1], -r[2], -r[3]];
      q.set(r, 4 * t);
      prev = r;
    }
    rotationOutputs.push(accessor(q, 'VEC4', 4));
  }

  // Node 0: the mannequin (skinned meshes ignore their node's transform, so it sits at the scene root);
  // nodes 1..22: the joints, in skeleton order.
  const children: number[][] = skeleton.names.map(() => []);
  skeleton.parents.forEach((p, j) => {
    if (p >= 0) children[p].push(j);
  });
  const jointNode = (j: number): number => j + 1;
  const names = exportJointNames(); // Mixamo's, as the BVH export's
  const nodes: Record<string, unknown>[] = [{ name: 'mannequin', mesh: 0, skin: 0 }];
  for (let j = 0; j < N_JOINTS; j++) {
    const p = skeleton.parents[j];
    const t = p < 0 ? bind[j] : [bind[j][0] - bind[p][0], bind[j][1] - bind[p][1], bind[j][2] - bind[p][2]];
    const node: Record<string, unknown> = { name: names[j], translation: t.map(Math.fround) };
    if (children[j].length > 0) node['children'] = children[j].map(jointNode);
    nodes.push(node);
  }
  const rootJoint = skeleton.parents.indexOf(-1);

  const samplers = [
    { input, output: translation, interpolation: 'LINEAR' },
    ...rotationOutputs.map((output) => ({ input, output, interpolation: 'LINEAR' })),
  ];
  const channels = [
    { sampler: 0, target: { node: jointNode(rootJoint), path: 'translation' } },
    ...rotationOutputs.map((_, j) => ({ sampler: j + 1, target: { node: jointNode(j), path: 'rotation' } })),
  ];

  const binary = bin.bytes();
  const gltf = {
    asset: { version: '2.0', generator: 'AMD Studio glbExport' },
    scene: 0,
    scenes: [{ name: 'clip', nodes: [0, jointNode(rootJoint)] }],
    nodes,
    meshes: [
      {
        name: 'mannequin',
        primitives: [
          {
            attributes: { POSITION: position, NORMAL: normal, JOINTS_0: joints, WEIGHTS_0: weights },
            indices,
            material: 0,
          },
        ],
      },
    ],
    materials: [
      {
        name: 'wood',
        pbrMetallicRoughness: {
          baseColorFactor: [0.8, 0.62, 0.42, 1],
          metallicFactor: 0,
          roughnessFactor: 0.8,
        },
      },
    ],
    skins: [
      {
        name: 'skeleton',
        inverseBindMatrices: inverseBind,
        joints: skeleton.names.map((_, j) => jointNode(j)),
        skeleton: jointNode(rootJoint),
      },
    ],
    animations: [{ name: 'clip', samplers, channels }],
    buffers: [{ byteLength: binary.length }],
    bufferViews: bin.views,
    accessors,
  };
  return packGlb(gltf, binary);
}

function packGlb(gltf: unknown, binary: Uint8Array): Uint8Array {
  const json = new TextEncoder().encode(JSON.stringify(gltf));
  const jsonPadded = Math.ceil(json.length / 4) * 4;
  const binPadded = Math.ceil(binary.length / 4) * 4;
  const total = 12 + 8 + jsonPadded + 8 + binPadded;
  const out = new Uint8Array(total);
  const dv = new DataView(out.buffer);
  dv.setUint32(0, GLB_MAGIC, true);
  dv.setUint32(4, 2, true);
  dv.setUint32(8, total, true);
  dv.setUint32(12, jsonPadded, true);
  dv.setUint32(16, CHUNK_JSON, true);
  out.set(json, 20);
  out.fill(0x20, 20 + json.length, 20 + jsonPadded); // the JSON chunk is padded with spaces
  const binAt = 20 + jsonPadded;
  dv.setUint32(binAt, binPadded, true);
  dv.setUint32(binAt + 4, CHUNK_BIN, true);
  out.set(binary, binAt + 8);
  return out;
}

/**
 * A clip's joints (frames × 22 × 3, metres, Y up) as a GLB: a skinned mannequin on the skeleton file's
 * bones and the clip's animation, rotations solved from the positions as for the BVH export.
 */
export function exportGlb(
  joints: Float32Array | Float64Array,
  frames: number,
  skeleton: Skeleton,
  fps: number = skeleton.fps,
): Uint8Array {
  if (!(fps > 0)) throw new RangeError(`fps must be positive, got ${fps}`);
  return poseToGlb(solvePose(joints, frames, skeleton), skeleton, fps);
}
