import { readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { AnimationMixer, LoopOnce, Vector3, type Bone } from 'three';
import { BVHLoader } from 'three/examples/jsm/loaders/BVHLoader.js';
import { expect, maxAbsDiff, test } from '../fixtures';

test.setTimeout(240_000);

// The Khronos glTF validator (npm gltf-validator, compiled from Dart; it ships no types).
const validator = createRequire(import.meta.url)('gltf-validator') as {
  validateBytes(
    data: Uint8Array,
    options?: { maxIssues?: number },
  ): Promise<{
    issues: { numErrors: number; messages: { code: string; message: string; severity: number }[] };
  }>;
};

// The exporter names the 22 joints as Mixamo does (testdata/bvh_namings.json), in the skeleton file's order.
const root = new URL('../../', import.meta.url);
const jointNames = (
  JSON.parse(readFileSync(new URL('testdata/skeleton.json', root), 'utf8')) as { names: string[] }
).names;
const mixamo = (
  JSON.parse(readFileSync(new URL('testdata/bvh_namings.json', root), 'utf8')) as {
    namings: { mixamo: Record<string, [string, number][]> };
  }
).namings.mixamo;
const BVH_NAMES = jointNames.map((n) => mixamo[n][0][0]);
const CM = 100;

/** World positions (metres) of the 22 joints per frame as three.js's BVHLoader + AnimationMixer play the file. */
function bvhJoints(text: string, frames: number, fps: number): number[] {
  const { skeleton, clip } = new BVHLoader().parse(text);
  const byName = new Map(skeleton.bones.map((b) => [b.name, b]));
  const bones = BVH_NAMES.map((n) => byName.get(n)).filter((b): b is Bone => b !== undefined);
  expect(bones).toHaveLength(BVH_NAMES.length);
  const mixer = new AnimationMixer(bones[0]);
  const action = mixer.clipAction(clip);
  action.setLoop(LoopOnce, 1);
  action.clampWhenFinished = true;
  action.play();
  const out: number[] = [];
  const v = new Vector3();
  for (let t = 0; t < frames; t++) {
    mixer.setTime(t / fps);
    bones[0].updateMatrixWorld(true);
    for (const b of bones) {
      b.getWorldPosition(v);
      out.push(v.x / CM, v.y / CM, v.z / CM);
    }
  }
  return out;
}

test('exports BVH, GLB and JSON that validate, and continues an imported BVH', async ({ studio, page }) => {
  await studio.open();
  await studio.buildTimeline(['a person waves with both hands', 'a person turns around']);
  const joints = await studio.generate();
  const frames = joints.length / 66;
  let bvh: Buffer = Buffer.alloc(0);

  await test.step('BVH re-imports through three.js BVHLoader within 1 cm of the exported pose', async () => {
    const file = await studio.download(page.getByRole('button', { name: 'Export BVH' }));
    expect(file.name).toBe('amd-clip.bvh');
    bvh = file.bytes;
    const loaded = bvhJoints(bvh.toString('utf8'), frames, 20);
    // The pose on the skeleton file's bones is what a BVH can hold (a generated clip's bones may stretch).
    expect(maxAbsDiff(loaded, await studio.exportPose())).toBeLessThan(0.01);
  });

  await test.step('GLB passes the Khronos validator with 0 errors', async () => {
    const file = await studio.download(page.getByRole('button', { name: 'Export GLB' }));
    expect(file.name).toBe('amd-clip.glb');
    const report = await validator.validateBytes(new Uint8Array(file.bytes), { maxIssues: 100 });
    expect(report.issues.messages.filter((m) => m.severity === 0)).toEqual([]);
    expect(report.issues.numErrors).toBe(0);
  });

  await test.step('JSON holds the spec, the joints and the features', async () => {
    const file = await studio.download(page.getByRole('button', { name: 'Export JSON' }));
    const doc = JSON.parse(file.bytes.toString('utf8')) as {
      spec: { blocks: { prompt: string }[] };
      frames: number;
      joints: number[][][];
      features: number[][];
    };
    expect(doc.spec.blocks.map((b) => b.prompt)).toEqual([
      'a person waves with both hands',
      'a person turns around',
    ]);
    expect(doc.frames).toBe(frames);
    expect(doc.joints.flat(2)).toEqual(joints);
    expect(doc.features).toHaveLength(frames);
    expect(doc.features[0]).toHaveLength(263);
  });

  await test.step('an imported BVH becomes the motion the first prompt continues from', async () => {
    await page
      .getByTestId('import-bvh-file')
      .setInputFiles({ name: 'mine.bvh', mimeType: 'text/plain', buffer: bvh });
    await expect(page.getByTestId('import-summary')).toContainText('Block 1 continues from mine.bvh');
    await expect(studio.take).toHaveValue('imported');
    const continued = await studio.generate();
    expect((await studio.events()).at(-1)?.blocks).toEqual([0, 1]);
    expect(continued).toHaveLength(joints.length);
    expect(maxAbsDiff(continued, joints)).toBeGreaterThan(1e-3);
  });

  await test.step('a corrupt BVH is refused beside the import, the timeline stays', async () => {
    await page.getByTestId('import-bvh-file').setInputFiles({
      name: 'broken.bvh',
      mimeType: 'text/plain',
      buffer: Buffer.from('HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n'),
    });
    await expect(page.getByTestId('import-error')).toContainText('broken.bvh');
    await expect(studio.prompt(2)).toHaveValue('a person turns around');
  });

  expect(studio.problems).toEqual([]);
});
