import { existsSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import { JOINT_NAMES, N_FEATURES, parseSkeleton, SkeletonError } from './skeleton';
import { SMPL_PARENTS, skeletonFile } from './skeleton.fixture';

// Written by the Python reference (amd.core.skeleton.Skeleton.save); read here, never edited.
const SKELETON_FILE = new URL('../../../testdata/skeleton.json', import.meta.url);

describe('the skeleton file Python writes', () => {
  it('parses and describes the 22 SMPL joints and the 263-d layout', () => {
    if (!existsSync(SKELETON_FILE)) {
      throw new Error(
        `${fileURLToPath(SKELETON_FILE)} is missing: the Python side writes it ` +
          '(amd.core.skeleton.Skeleton.save); generate the test vectors, then rerun vitest',
      );
    }
    const skeleton = parseSkeleton(JSON.parse(readFileSync(SKELETON_FILE, 'utf8')));
    expect(skeleton.names).toEqual(JOINT_NAMES);
    expect(skeleton.parents).toEqual(SMPL_PARENTS);
    expect(skeleton.fps).toBe(20);
    expect(skeleton.nFeatures).toBe(N_FEATURES);
    expect(skeleton.featureSlices.ric).toEqual([4, 67]);
    expect(skeleton.featureSlices.footContact).toEqual([259, 263]);
    expect(skeleton.footJoints).toEqual([7, 10, 8, 11]);
    expect(skeleton.faceJoints).toEqual([1, 2, 16, 17]);
    // Rest bones of a person: the root has no offset, every other bone is 2 cm to 60 cm long.
    expect(skeleton.offsets[0]).toEqual([0, 0, 0]);
    for (const [x, y, z] of skeleton.offsets.slice(1)) {
      const length = Math.hypot(x, y, z);
      expect(length).toBeGreaterThan(0.02);
      expect(length).toBeLessThan(0.6);
    }
  });
});

describe('parseSkeleton', () => {
  it('exposes typed fields and one bone per non-root joint', () => {
    const s = parseSkeleton(skeletonFile());
    expect(s.nJoints).toBe(22);
    expect(s.featureSlices).toEqual({
      rootRotVel: [0, 1],
      rootLinVel: [1, 3],
      rootY: [3, 4],
      ric: [4, 67],
      rot6d: [67, 193],
      localVel: [193, 259],
      footContact: [259, 263],
    });
    expect(s.bones).toHaveLength(21);
    expect(s.bones[0]).toEqual([0, 1]);
    expect(s.bones[20]).toEqual([19, 21]);
  });

  const broken: [string, (f: Record<string, unknown>) => void, RegExp][] = [
    ['21 names', (f) => (f['names'] as string[]).pop(), /"names" has 21 joints, expected 22/],
    [
      'joints out of order',
      (f) => ((f['names'] as string[])[1] = 'r_hip'),
      /joint 1 is "r_hip", expected "l_hip"/,
    ],
    [
      'a parent after its child',
      (f) => ((f['parents'] as number[])[4] = 7),
      /parent of joint 4 \(l_knee\) is 7/,
    ],
    ['a root with a parent', (f) => ((f['parents'] as number[])[0] = 0), /parent of joint 0/],
    ['262 features', (f) => (f['n_features'] = 262), /"n_features" is 262, expected 263/],
    [
      'a shifted slice',
      (f) => ((f['feature_slices'] as Record<string, number[]>)['ric'] = [4, 66]),
      /feature_slices\.ric is \[4, 66\], expected \[4, 67\]/,
    ],
    [
      'a missing slice',
      (f) => delete (f['feature_slices'] as Record<string, unknown>)['local_vel'],
      /feature_slices\.local_vel/,
    ],
    ['a bad offset', (f) => ((f['offsets'] as unknown[])[3] = [0, 1]), /"offsets" must be 22/],
    ['no fps', (f) => delete f['fps'], /"fps" must be a positive number/],
  ];
  it.each(broken)('rejects a file with %s', (_what, breakIt, message) => {
    const file = skeletonFile();
    breakIt(file);
    expect(() => parseSkeleton(file)).toThrow(SkeletonError);
    expect(() => parseSkeleton(file)).toThrow(message);
  });

  it('rejects what is not an object', () => {
    expect(() => parseSkeleton([])).toThrow(/expected a JSON object/);
  });
});
