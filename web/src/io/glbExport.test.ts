import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { AnimationMixer, LoopOnce, Vector3, type Object3D } from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { describe, expect, it } from 'vitest';
import { N_JOINTS, parseSkeleton } from '../core/skeleton';
import { importBvh } from './bvhImport';
import { BANDAI_WALK, corpusMember } from './corpus.fixture';
import { exportGlb } from './glbExport';
import { exportJointNames } from './retarget';
import { maxJointError, poseJoints, solvePose } from './skeletonPose';

// The Khronos glTF validator (npm gltf-validator, compiled from Dart; it ships no types).
interface ValidationReport {
  issues: {
    numErrors: number;
    numWarnings: number;
    numInfos: number;
    messages: { code: string; message: string; severity: number; pointer?: string }[];
  };
  info?: { animationCount?: number; totalVertexCount?: number; hasSkins?: boolean };
}
const validator = createRequire(import.meta.url)('gltf-validator') as {
  version(): string;
  validateBytes(data: Uint8Array, options?: { maxIssues?: number }): Promise<ValidationReport>;
};

const SKELETON = new URL('../../../testdata/skeleton.json', import.meta.url);
const skeleton = parseSkeleton(JSON.parse(readFileSync(SKELETON, 'utf8')));

/** Joint world positions per frame as three.js's GLTFLoader + AnimationMixer play the file. */
async function threeJoints(glb: Uint8Array, fps: number): Promise<{ joints: Float64Array; frames: number }> {
  const buffer = glb.buffer.slice(glb.byteOffset, glb.byteOffset + glb.byteLength) as ArrayBuffer;
  const gltf = await new GLTFLoader().parseAsync(buffer, '');
  const nodes = exportJointNames().map((n) => {
    const o = gltf.scene.getObjectByName(n);
    if (o === undefined) throw new Error(`no node ${n}`);
    return o;
  });
  const clip = gltf.animations[0];
  const mixer = new AnimationMixer(gltf.scene);
  const action = mixer.clipAction(clip);
  action.setLoop(LoopOnce, 1);
  action.clampWhenFinished = true;
  action.play();
  const frames = Math.round(clip.duration * fps) + 1;
  const out = new Float64Array(frames * N_JOINTS * 3);
  const v = new Vector3();
  for (let t = 0; t < frames; t++) {
    mixer.setTime(t / fps);
    gltf.scene.updateMatrixWorld(true);
    nodes.forEach((o: Object3D, j) => {
      o.getWorldPosition(v);
      out.set([v.x, v.y, v.z], (t * N_JOINTS + j) * 3);
    });
  }
  return { joints: out, frames };
}

describe('exportGlb', { timeout: 120_000 }, () => {
  const clip = importBvh(corpusMember(...BANDAI_WALK), 'dataset-1_walk_normal_001.bvh', skeleton);
  const glb = exportGlb(clip.joints, clip.frames, skeleton);

  it('passes the Khronos glTF validator with 0 errors (and 0 warnings)', async () => {
    const report = await validator.validateBytes(glb, { maxIssues: 100 });
    const summary = report.issues.messages.map(
      (m) => `${m.severity} ${m.code} ${m.pointer ?? ''}: ${m.message}`,
    );
    console.log(
      `gltf-validator ${validator.version()}: ${report.issues.numErrors} errors, ${report.issues.numWarnings} warnings, ` +
        `${report.issues.numInfos} infos; ${glb.length} bytes for ${clip.frames} frames` +
        (summary.length > 0 ? `\n${summary.join('\n')}` : ''),
    );
    expect(report.issues.numErrors).toBe(0);
    expect(report.issues.numWarnings).toBe(0);
    expect(report.info?.animationCount).toBe(1);
    expect(report.info?.hasSkins).toBe(true);
  });

  it('is a GLB: magic, version 2, length, a JSON chunk then a BIN chunk', () => {
    const dv = new DataView(glb.buffer, glb.byteOffset, glb.byteLength);
    expect(dv.getUint32(0, true)).toBe(0x46546c67);
    expect(dv.getUint32(4, true)).toBe(2);
    expect(dv.getUint32(8, true)).toBe(glb.length);
    expect(dv.getUint32(16, true)).toBe(0x4e4f534a);
    const jsonLength = dv.getUint32(12, true);
    expect(dv.getUint32(20 + jsonLength + 4, true)).toBe(0x004e4942);
    const json = JSON.parse(new TextDecoder().decode(glb.subarray(20, 20 + jsonLength))) as {
      skins: { joints: number[] }[];
      animations: { channels: { target: { path: string } }[] }[];
      accessors: { min?: number[]; max?: number[] }[];
      meshes: { primitives: { attributes: { POSITION: number } }[] }[];
    };
    // the mannequin stands on the floor in its bind pose, about as tall as a person
    const bounds = json.accessors[json.meshes[0].primitives[0].attributes.POSITION];
    expect(bounds.min?.[1]).toBeCloseTo(-0.04, 1);
    expect(bounds.max?.[1]).toBeGreaterThan(1.5);
    expect(bounds.max?.[1]).toBeLessThan(2.0);
    expect(json.skins[0].joints).toHaveLength(N_JOINTS);
    const paths = json.animations[0].channels.map((c) => c.target.path);
    expect(paths.filter((p) => p === 'rotation')).toHaveLength(N_JOINTS);
    expect(paths.filter((p) => p === 'translation')).toHaveLength(1);
  });

  it('plays back in three.js GLTFLoader onto the clip within 1 cm (in fact float32 rounding)', async () => {
    const back = await threeJoints(glb, 20);
    expect(back.frames).toBe(clip.frames);
    const err = maxJointError(back.joints, clip.joints);
    console.log(
      `GLB through GLTFLoader: joint error max ${(err * 1000).toFixed(4)} mm over ${clip.frames} frames`,
    );
    expect(err).toBeLessThan(0.01);
    expect(err).toBeLessThan(1e-4);
    // and it plays the same pose as the BVH export (both are solvePose's)
    expect(
      maxJointError(back.joints, poseJoints(solvePose(clip.joints, clip.frames, skeleton), skeleton)),
    ).toBeLessThan(1e-4);
  });

  it('refuses a joints array of the wrong size', () => {
    expect(() => exportGlb(new Float32Array(10), 2, skeleton)).toThrow(/frames × 22 × 3/);
  });
});
