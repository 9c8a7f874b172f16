import { readFileSync } from 'node:fs';
import { AnimationMixer, LoopOnce, Vector3, type Bone } from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
import { describe, expect, it } from 'vitest';
import { JOINT_NAMES, N_JOINTS, parseSkeleton, type Skeleton } from '../core/skeleton';
import { exportBvh, matrixToEuler, rotationOrders, unwrapEuler } from './bvhExport';
import { BANDAI_WALK, CGSPEED_05_03, corpusMember } from './corpus.fixture';
import { importBvh, parseBvh, bvhGlobalPositions } from './bvhImport';
import { quaternionToMatrix } from './jointsToFeatures';
import { exportJointNames } from './retarget';
import { maxJointError, poseJoints, solvePose } from './skeletonPose';

const SKELETON = new URL('../../../testdata/skeleton.json', import.meta.url);
const skeleton = parseSkeleton(JSON.parse(readFileSync(SKELETON, 'utf8')));

/** World positions (metres) of the 22 joints per frame, as three.js's BVHLoader + AnimationMixer play the file. */
export function threeJoints(
  text: string,
  fps: number,
  unitsPerMetre = 100,
): { joints: Float64Array; frames: number } {
  const { skeleton: bvh, clip } = new BVHLoader().parse(text);
  const byName = new Map(bvh.bones.map((b) => [b.name, b]));
  const bones: Bone[] = exportJointNames().map((n) => {
    const b = byName.get(n);
    if (b === undefined) throw new Error(`BVHLoader has no bone ${n}`);
    return b;
  });
  const rootBone = bones[0];
  const mixer = new AnimationMixer(rootBone);
  const action = mixer.clipAction(clip);
  action.setLoop(LoopOnce, 1);
  action.clampWhenFinished = true;
  action.play();
  const frames = Math.round(clip.duration * fps) + 1;
  const out = new Float64Array(frames * N_JOINTS * 3);
  const v = new Vector3();
  for (let t = 0; t < frames; t++) {
    mixer.setTime(t / fps);
    rootBone.updateMatrixWorld(true);
    bones.forEach((b, j) => {
      b.getWorldPosition(v);
      out.set([v.x / unitsPerMetre, v.y / unitsPerMetre, v.z / unitsPerMetre], (t * N_JOINTS + j) * 3);
    });
  }
  return { joints: out, frames };
}

/** A clip on the skeleton file's rest offsets with smooth random local rotations (twist included). */
function syntheticClip(sk: Skeleton, frames: number, seed = 1): Float64Array {
  let s = seed;
  const rand = (): number => {
    s = (s * 1664525 + 1013904223) % 4294967296;
    return s / 4294967296 - 0.5;
  };
  const params = JOINT_NAMES.map(() => Array.from({ length: 9 }, rand));
  const out = new Float64Array(frames * N_JOINTS * 3);
  const glob = new Float64Array(N_JOINTS * 9);
  const local = new Float64Array(9);
  for (let t = 0; t < frames; t++) {
    for (let j = 0; j < N_JOINTS; j++) {
      const p = params[j];
      // axis-angle wobbling in time; up to ~70° per joint, the pelvis turns round more than once
      const ang = j === 0 ? 0.08 * t : 1.2 * Math.sin(0.11 * t * (1 + p[0]) + 3 * p[1]) * (0.5 + p[2]);
      const ax = [p[3] + 0.2 * Math.sin(0.05 * t), p[4] + (j === 0 ? 5 : 0), p[5]];
      const an = Math.hypot(ax[0], ax[1], ax[2]);
      const h = ang / 2;
      quaternionToMatrix(
        Math.cos(h),
        (Math.sin(h) * ax[0]) / an,
        (Math.sin(h) * ax[1]) / an,
        (Math.sin(h) * ax[2]) / an,
        local,
      );
      const par = sk.parents[j];
      const o = (t * N_JOINTS + j) * 3;
      if (par < 0) {
        glob.set(local, 0);
        out.set([0.6 * Math.sin(0.03 * t), 0.95 + 0.05 * Math.sin(0.4 * t), 0.04 * t], o);
        continue;
      }
      for (let r = 0; r < 3; r++) {
        for (let c = 0; c < 3; c++) {
          let sum = 0;
          for (let k = 0; k < 3; k++) sum += glob[9 * par + 3 * r + k] * local[3 * k + c];
          glob[9 * j + 3 * r + c] = sum;
        }
      }
      const off = sk.offsets[j];
      const po = (t * N_JOINTS + par) * 3;
      for (let r = 0; r < 3; r++) {
        out[o + r] =
          out[po + r] +
          glob[9 * par + 3 * r] * off[0] +
          glob[9 * par + 3 * r + 1] * off[1] +
          glob[9 * par + 3 * r + 2] * off[2];
      }
    }
  }
  return out;
}

const CM = 0.01;

describe('exportBvh re-imports through three.js BVHLoader within 1 cm', { timeout: 120_000 }, () => {
  it('a Bandai take (walk) read through importBvh: exact up to float rounding', () => {
    const clip = importBvh(corpusMember(...BANDAI_WALK), 'dataset-1_walk_normal_001.bvh', skeleton);
    const back = threeJoints(exportBvh(clip.joints, clip.frames, skeleton), 20);
    expect(back.frames).toBe(clip.frames);
    const err = maxJointError(back.joints, clip.joints);
    console.log(
      `Bandai walk: ${clip.frames} frames, BVHLoader joint error max ${(err * 1000).toFixed(4)} mm`,
    );
    expect(err).toBeLessThan(CM);
    expect(err).toBeLessThan(1e-4); // its pelvis and chest are rigid and its bones the skeleton file's
  });

  it('a cgspeed take (05_03 dance): the file is exact to the solved skeleton; hips and collars bend', () => {
    const clip = importBvh(corpusMember(...CGSPEED_05_03), '05_03.bvh', skeleton);
    const pose = solvePose(clip.joints, clip.frames, skeleton);
    const back = threeJoints(exportBvh(clip.joints, clip.frames, skeleton), 20);
    expect(maxJointError(back.joints, poseJoints(pose, skeleton))).toBeLessThan(1e-4);
    // CMU's lower back and clavicles move the hips and collars against the pelvis and chest, which one
    // rotation per rigid pelvis/chest cannot follow; every other joint is aimed back onto the clip.
    const perJoint = JOINT_NAMES.map((_, j) => {
      let worst = 0;
      for (let t = 0; t < clip.frames; t++) {
        const o = (t * N_JOINTS + j) * 3;
        worst = Math.max(
          worst,
          Math.hypot(
            back.joints[o] - clip.joints[o],
            back.joints[o + 1] - clip.joints[o + 1],
            back.joints[o + 2] - clip.joints[o + 2],
          ),
        );
      }
      return worst;
    });
    console.log(
      `cgspeed 05_03: BVHLoader joint error max per joint (mm): ${JOINT_NAMES.map((n, j) => `${n} ${(perJoint[j] * 1000).toFixed(1)}`).join(', ')}`,
    );
    JOINT_NAMES.forEach((name, j) => {
      expect(perJoint[j]).toBeLessThan(/_(hip|collar)$/.test(name) ? 2 * CM : CM);
    });
  });

  it('imports back through importBvh (Mixamo names, centimetres) onto the same joints', () => {
    const clip = importBvh(corpusMember(...BANDAI_WALK), 'dataset-1_walk_normal_001.bvh', skeleton);
    const again = importBvh(exportBvh(clip.joints, clip.frames, skeleton), 'studio.bvh', skeleton);
    expect(again.naming).toBe('mixamo');
    expect(again.source.unit).toBe('centimetres');
    expect(again.frames).toBe(clip.frames);
    const err = maxJointError(again.joints, clip.joints);
    console.log(`export -> importBvh round trip: joint error max ${(err * 1000).toFixed(4)} mm`);
    expect(err).toBeLessThan(1e-3);
    let worst = 0;
    for (let i = 0; i < clip.features.length; i++)
      worst = Math.max(worst, Math.abs(again.features[i] - clip.features[i]));
    expect(worst).toBeLessThan(1e-2); // features of the same motion (contacts are 0/1 and did not flip)
  });

  it('a synthetic clip with twist, a full turn of the pelvis and a travelling root', () => {
    const frames = 120;
    const joints = syntheticClip(skeleton, frames);
    const text = exportBvh(Float32Array.from(joints), frames, skeleton, 30);
    const back = threeJoints(text, 30);
    expect(back.frames).toBe(frames);
    const err = maxJointError(back.joints, joints);
    console.log(`synthetic: ${frames} frames, BVHLoader joint error max ${(err * 1000).toFixed(4)} mm`);
    expect(err).toBeLessThan(1e-4);
  });

  it('reads back the same through the Python-compatible reader (position channels replace OFFSETs)', () => {
    const frames = 40;
    const joints = syntheticClip(skeleton, frames, 7);
    const m = parseBvh(exportBvh(joints, frames, skeleton), 'x.bvh');
    const pos = bvhGlobalPositions(m);
    const mine = new Float64Array(frames * N_JOINTS * 3);
    for (let t = 0; t < frames; t++) {
      exportJointNames().forEach((name, j) => {
        const src = m.names.indexOf(name);
        for (let c = 0; c < 3; c++)
          mine[(t * N_JOINTS + j) * 3 + c] = pos[(t * m.names.length + src) * 3 + c] / 100;
      });
    }
    expect(maxJointError(mine, joints)).toBeLessThan(1e-4);
  });

  it('a generated-like clip whose bones stretch: the error is the stretch, and poseJoints predicts the file', () => {
    const frames = 30;
    const joints = syntheticClip(skeleton, frames, 3);
    for (let i = 0; i < joints.length; i++) joints[i] += 0.01 * Math.sin(i * 12.9898); // ±1 cm noise
    const pose = solvePose(joints, frames, skeleton);
    const back = threeJoints(exportBvh(joints, frames, skeleton), 20);
    expect(maxJointError(back.joints, poseJoints(pose, skeleton))).toBeLessThan(1e-4);
    const fitError = maxJointError(poseJoints(pose, skeleton), joints);
    expect(fitError).toBeGreaterThan(0.005);
    expect(fitError).toBeLessThan(0.1);
  });
});

describe('exportBvh writes a plain BVH (what Blender and MotionBuilder read)', () => {
  const frames = 25;
  const text = exportBvh(syntheticClip(skeleton, frames), frames, skeleton);
  const lines = text.split('\n');

  it('has HIERARCHY, one ROOT, 21 JOINTs, 5 End Sites, MOTION, Frames and a 20 fps Frame Time', () => {
    expect(lines[0]).toBe('HIERARCHY');
    expect(lines[1]).toBe('ROOT Hips');
    expect(lines.filter((l) => /^\s*JOINT \w+$/.test(l))).toHaveLength(21);
    expect(lines.filter((l) => l.trim() === 'End Site')).toHaveLength(5);
    const motion = lines.indexOf('MOTION');
    expect(lines[motion + 1]).toBe(`Frames: ${frames}`);
    expect(lines[motion + 2]).toBe('Frame Time: 0.0500000');
    expect(lines.slice(motion + 3, -1)).toHaveLength(frames);
    expect(text.endsWith('\n')).toBe(true);
    expect(text).not.toContain('\r');
    // braces balance
    expect(lines.filter((l) => l.trim() === '{').length).toBe(lines.filter((l) => l.trim() === '}').length);
  });

  it('has 6 channels on the root and 3 elsewhere, each joint in its own lock-free rotation order', () => {
    const channels = lines.filter((l) => l.trim().startsWith('CHANNELS')).map((l) => l.trim());
    expect(channels).toHaveLength(22);
    expect(channels[0]).toBe('CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation');
    const order = Object.fromEntries(JOINT_NAMES.map((n, j) => [n, rotationOrders(skeleton)[j]]));
    expect(order).toMatchObject({ pelvis: 'YXZ', l_hip: 'ZYX', l_knee: 'ZYX', spine1: 'ZYX', neck: 'ZYX' });
    expect(order).toMatchObject({ l_ankle: 'YZX', l_collar: 'ZXY', l_shoulder: 'ZXY', r_elbow: 'ZXY' });
    const byExportName = Object.fromEntries(exportJointNames().map((n, j) => [n, order[JOINT_NAMES[j]]]));
    const m = parseBvh(text, 'x.bvh');
    m.names.forEach((name, j) => {
      const want = byExportName[name].split('').map((a) => `${a}rotation`);
      expect(m.channels[j].filter((c) => c.endsWith('rotation'))).toEqual(want);
    });
  });

  it('has fixed-point numbers only, 69 per frame, root OFFSET 0, leaf End Sites of non-zero length', () => {
    const motion = lines.indexOf('MOTION');
    for (const row of lines.slice(motion + 3, -1)) {
      const values = row.split(' ');
      expect(values).toHaveLength(6 + 21 * 3);
      for (const v of values) expect(v).toMatch(/^-?\d+\.\d+$/);
    }
    expect(lines[3]).toBe('\tOFFSET 0.000000 0.000000 0.000000');
    const m = parseBvh(text, 'x.bvh');
    expect(m.names).toEqual(expect.arrayContaining(exportJointNames()));
    lines.forEach((l, i) => {
      if (l.trim() === 'End Site') {
        const o = lines[i + 2].trim().split(' ').slice(1).map(Number);
        expect(Math.hypot(o[0], o[1], o[2])).toBeGreaterThan(1);
      }
    });
  });

  it('keeps Euler curves continuous (no 360° or lock jumps) through a pelvis that turns twice', () => {
    const n = 200;
    const m = parseBvh(exportBvh(syntheticClip(skeleton, n), n, skeleton), 'x.bvh');
    const nc = m.frames.length / n;
    let worst = 0;
    for (let t = 1; t < n; t++) {
      for (let c = 3; c < nc; c++)
        worst = Math.max(worst, Math.abs(m.frames[t * nc + c] - m.frames[(t - 1) * nc + c]));
    }
    console.log(`largest Euler step between frames: ${worst.toFixed(2)}°`);
    expect(worst).toBeLessThan(30);
  });
});

describe('Euler helpers', () => {
  it('matrixToEuler inverts every Tait-Bryan order, gimbal lock included', () => {
    const R = (axis: string, a: number): number[] => {
      const c = Math.cos(a);
      const s = Math.sin(a);
      if (axis === 'X') return [1, 0, 0, 0, c, -s, 0, s, c];
      if (axis === 'Y') return [c, 0, s, 0, 1, 0, -s, 0, c];
      return [c, -s, 0, s, c, 0, 0, 0, 1];
    };
    const mul = (a: number[], b: number[]): number[] =>
      Array.from({ length: 9 }, (_, i) =>
        [0, 1, 2].reduce((s, k) => s + a[3 * Math.floor(i / 3) + k] * b[3 * k + (i % 3)], 0),
      );
    for (const order of ['XYZ', 'XZY', 'YXZ', 'YZX', 'ZXY', 'ZYX']) {
      for (const [a, b, c] of [
        [0.3, -0.4, 1.2],
        [-2.9, 1.1, -0.2],
        [1, Math.PI / 2, 0.5],
        [1, -Math.PI / 2, -0.5],
      ]) {
        const m = mul(mul(R(order[0], a), R(order[1], b)), R(order[2], c));
        const [ea, eb, ec] = matrixToEuler(m, order);
        const back = mul(mul(R(order[0], ea), R(order[1], eb)), R(order[2], ec));
        back.forEach((v, i) => expect(v).toBeCloseTo(m[i], 9));
      }
    }
  });

  it('unwrapEuler picks the equivalent angles nearest the previous frame', () => {
    expect(unwrapEuler([-Math.PI + 0.01, 0, 0], [Math.PI - 0.01, 0, 0])[0]).toBeCloseTo(Math.PI + 0.01, 12);
    const [z, y, x] = unwrapEuler([0.1, 0.2, 0.3], [0.1 + Math.PI, Math.PI - 0.2, 0.3 + Math.PI]);
    expect([z, y, x].map((v) => Number(v.toFixed(9)))).toEqual([
      Number((0.1 + Math.PI).toFixed(9)),
      Number((Math.PI - 0.2).toFixed(9)),
      Number((0.3 + Math.PI).toFixed(9)),
    ]);
  });
});
