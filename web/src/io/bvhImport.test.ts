import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { featuresToJoints } from '../core/features';
import { JOINT_NAMES, N_FEATURES, N_JOINTS, parseSkeleton } from '../core/skeleton';
import { BANDAI_WALK, CGSPEED_05_03, CGSPEED_TO_MIXAMO, corpusMember, renameJoints } from './corpus.fixture';
import { BvhImportError, importBvh, importBvh64, parseBvh } from './bvhImport';
import { REST_DIRECTIONS } from './jointsToFeatures';
import { FIXED_SCALES, NAMING_ORDER, NAMINGS, SIGNATURES, cgspeedFps, detectNaming } from './retarget';

// Written by the Python reference (model_export/amd/io_vectors.py through `amd vectors`); never edited.
const VECTORS = new URL('../../../testdata/bvh_import.json', import.meta.url);

interface VectorCase {
  name: string;
  file_name: string;
  text: string;
  naming: string;
  fps: number;
  source_frames: number;
  source_joints: number[][][];
  frames: number;
  joints: number[][][];
  features: number[][];
}
interface VectorFile {
  tolerance: number;
  fps: number;
  rest_directions: number[][];
  skeleton: unknown;
  cases: VectorCase[];
}

function maxAbsDiff(got: ArrayLike<number>, want: number[]): number {
  expect(got.length).toBe(want.length);
  let worst = 0;
  for (let i = 0; i < want.length; i++) worst = Math.max(worst, Math.abs(got[i] - want[i]));
  return worst;
}

const CMU_UNIT_M = FIXED_SCALES['cgspeed'];
const vectors = JSON.parse(readFileSync(VECTORS, 'utf8')) as VectorFile;
const skeleton = parseSkeleton(vectors.skeleton);

describe('importBvh against the Python pipeline (testdata/bvh_import.json)', { timeout: 60_000 }, () => {
  it('has the four namings and a tolerance', () => {
    expect(vectors.cases.map((c) => c.naming).sort()).toEqual(['bandai', 'cgspeed', 'cmu_max', 'mixamo']);
    expect(vectors.tolerance).toBeLessThanOrEqual(1e-6);
    expect(vectors.rest_directions).toEqual(REST_DIRECTIONS);
  });

  it.each(vectors.cases.map((c) => [c.name, c] as const))('reproduces %s', (_name, c) => {
    const { take, joints, frames, features } = importBvh64(c.text, c.file_name, skeleton);
    expect(take.naming).toBe(c.naming);
    expect(take.fps).toBe(c.fps);
    expect(take.frames).toBe(c.source_frames);
    expect(maxAbsDiff(take.joints, c.source_joints.flat(2))).toBeLessThanOrEqual(vectors.tolerance);
    expect(frames).toBe(c.frames);
    expect(maxAbsDiff(joints, c.joints.flat(2))).toBeLessThanOrEqual(vectors.tolerance);
    expect(maxAbsDiff(features, c.features.flat())).toBeLessThanOrEqual(vectors.tolerance);
    // the float32 result the studio hands on is the same within float32 rounding
    const imported = importBvh(c.text, c.file_name, skeleton);
    expect(imported.featureFrames).toBe(c.frames - 1);
    expect(maxAbsDiff(imported.features, c.features.flat())).toBeLessThanOrEqual(1e-4);
  });
});

// The machine is shared with training: a tar + xz read can take seconds.
describe('importBvh on whole corpus files (../shared/data)', { timeout: 60_000 }, () => {
  it('reads a Bandai take: 30 -> 20 fps, centimetres, canonical, on the skeleton file', () => {
    const text = corpusMember(...BANDAI_WALK);
    const parsed = parseBvh(text, 'walk.bvh');
    const out = importBvh(text, 'dataset-1_walk_normal_001.bvh', skeleton);
    expect(out.naming).toBe('bandai');
    expect(out.source.fps).toBe(30);
    expect(out.frames).toBe(Math.floor(((parsed.nFrames - 1) * 20) / 30) + 1);
    expect(out.features.length).toBe((out.frames - 1) * N_FEATURES);
    expect(out.warnings).toEqual(['resampled from 30 fps to 20 fps']);
    // on the floor, first root at the XZ origin, bones of the skeleton file's lengths
    let minY = Infinity;
    for (let i = 1; i < out.joints.length; i += 3) minY = Math.min(minY, out.joints[i]);
    expect(Math.abs(minY)).toBeLessThan(1e-6);
    expect(Math.abs(out.joints[0]) + Math.abs(out.joints[2])).toBeLessThan(1e-6);
    const pelvisHeight = out.joints[1];
    expect(pelvisHeight).toBeGreaterThan(0.8);
    expect(pelvisHeight).toBeLessThan(1.1);
    for (let j = 1; j < N_JOINTS; j++) {
      const p = skeleton.parents[j];
      const t = Math.floor(out.frames / 2) * N_JOINTS * 3;
      const len = Math.hypot(
        out.joints[t + 3 * j] - out.joints[t + 3 * p],
        out.joints[t + 3 * j + 1] - out.joints[t + 3 * p + 1],
        out.joints[t + 3 * j + 2] - out.joints[t + 3 * p + 2],
      );
      expect(Math.abs(len - Math.hypot(...skeleton.offsets[j]))).toBeLessThan(1e-5);
    }
  });

  it('gives features that featuresToJoints turns back into its joints within 1 mm (the studio recovery)', () => {
    const out = importBvh(corpusMember(...BANDAI_WALK), 'dataset-1_walk_normal_001.bvh', skeleton);
    const back = featuresToJoints(out.features, out.featureFrames, skeleton);
    let worst = 0;
    for (let i = 0; i < back.length; i++) worst = Math.max(worst, Math.abs(back[i] - out.joints[i]));
    expect(worst).toBeLessThan(1e-3);
  });

  it('reads cgspeed 05_03: T-pose dropped, true 120 fps, CMU units', () => {
    const text = corpusMember(...CGSPEED_05_03);
    const parsed = parseBvh(text, '05_03.bvh');
    const out = importBvh(text, '05_03.bvh', skeleton);
    expect(out.naming).toBe('cgspeed');
    expect(out.source.frames).toBe(parsed.nFrames - 1);
    expect(out.source.fps).toBe(120);
    expect(out.warnings).toContain('dropped frame 0 (the T-pose cgspeed adds)');
    expect(out.frames).toBe(Math.floor(((parsed.nFrames - 2) * 20) / 120) + 1);
  });

  it('reads the same take as a 60 Hz one when its name says subject 60 (the stated 120 fps is wrong there)', () => {
    const text = corpusMember(...CGSPEED_05_03);
    const out = importBvh(text, '60_04.bvh', skeleton);
    expect(out.source.fps).toBe(60);
    expect(out.warnings).toContain("read at the take's true 60 fps, not the 120 fps the file states");
  });

  it('reads a Mixamo-named file (cgspeed renamed, "mixamorig:" prefix), units guessed from the legs', () => {
    const text = renameJoints(corpusMember(...CGSPEED_05_03), CGSPEED_TO_MIXAMO, 'mixamorig:');
    expect(text).toContain('JOINT mixamorig:Spine2');
    const out = importBvh(text, 'character.bvh', skeleton);
    expect(out.naming).toBe('mixamo');
    expect(out.source.unit).toBe('CMU units');
    expect(out.warnings).toContain('units taken as CMU units (from the leg length)');
    // Without cgspeed's T-pose row, the source legs (mapped alike by both tables) are the cgspeed
    // reading's; after canonicalize they differ by the facing, which the differently mapped collars move.
    const lines = text.split('\n');
    const ft = lines.findIndex((l) => l.startsWith('Frame Time'));
    const frames = Number(lines[ft - 1].split(':')[1]);
    lines[ft - 1] = `Frames: ${frames - 1}`;
    lines.splice(ft + 1, 1);
    const noTPose = importBvh64(lines.join('\n'), 'character.bvh', skeleton).take;
    const cg = importBvh64(corpusMember(...CGSPEED_05_03), '05_03.bvh', skeleton).take;
    expect(noTPose.frames).toBe(cg.frames);
    let worst = 0;
    for (let t = 0; t < cg.frames; t++) {
      for (const j of [0, 1, 2, 4, 5, 7, 8, 10, 11]) {
        for (let c = 0; c < 3; c++) {
          const i = (t * N_JOINTS + j) * 3 + c;
          worst = Math.max(worst, Math.abs(noTPose.joints[i] - cg.joints[i]));
        }
      }
    }
    expect(worst).toBeLessThan(1e-5);
  });

  it('reads Mixamo in centimetres and metres alike (unit detection)', () => {
    const cmu = renameJoints(corpusMember(...CGSPEED_05_03), CGSPEED_TO_MIXAMO);
    const cm = scaleBvh(cmu, CMU_UNIT_M * 100);
    const inCm = importBvh(cm, 'a.bvh', skeleton);
    expect(inCm.source.unit).toBe('centimetres');
    const inM = importBvh(scaleBvh(cmu, CMU_UNIT_M), 'b.bvh', skeleton);
    expect(inM.source.unit).toBe('metres');
    expect(maxAbsDiff(inM.joints, Array.from(inCm.joints))).toBeLessThan(1e-5);
  });
});

/** The same BVH with every OFFSET and position channel multiplied by `k` (a change of units). */
function scaleBvh(text: string, k: number): string {
  const m = parseBvh(text, 'x.bvh');
  const isPos = m.channels.flat().map((c) => c.endsWith('position'));
  const lines = text.split('\n');
  const motion = lines.findIndex((l) => l.trim() === 'MOTION');
  const head = lines
    .slice(0, motion)
    .map((l) =>
      l.replace(/^(\s*OFFSET)\s+(\S+)\s+(\S+)\s+(\S+)/, (_s, o: string, x: string, y: string, z: string) =>
        [o, ...[x, y, z].map((v) => String(Number(v) * k))].join(' '),
      ),
    );
  const rows = lines.slice(motion + 3).map((l) =>
    l.trim() === ''
      ? l
      : l
          .trim()
          .split(/\s+/)
          .map((v, i) => (isPos[i] ? String(Number(v) * k) : v))
          .join(' '),
  );
  return [...head, ...lines.slice(motion, motion + 3), ...rows].join('\n');
}

describe('importBvh refuses bad files with a message naming the cause', { timeout: 60_000 }, () => {
  const good = (): string => corpusMember(...CGSPEED_05_03);

  it('an unsupported skeleton lists the missing joints', () => {
    const text = renameJoints(good(), { LeftFoot: 'LeftAnkleX', Head: 'Skull' });
    let err: unknown;
    try {
      importBvh(text, 'odd.bvh', skeleton);
    } catch (e) {
      err = e;
    }
    expect(err).toBeInstanceOf(BvhImportError);
    const e = err as BvhImportError;
    expect(e.kind).toBe('unsupported_skeleton');
    expect(e.missingJoints).toEqual(['l_ankle (LeftFoot)', 'head (Head)']);
    expect(e.message).toContain('target joints not found: l_ankle (LeftFoot), head (Head)');
  });

  it.each([
    [
      'a truncated file',
      (t: string) => t.slice(0, Math.floor(t.length * 0.6)),
      'corrupt',
      /truncated|values, expected/,
    ],
    ['no MOTION', (t: string) => t.replace('MOTION', 'MOTON'), 'corrupt', /no MOTION section/],
    [
      'a letter in a frame',
      (t: string) => t.replace(/(\nFrame Time:[^\n]*\n[^\n]*?) (\S+)/, '$1 x1.5'),
      'corrupt',
      /line 1\d\d: frame 0: "x1.5" is not a number/,
    ],
    ['an unbalanced brace', (t: string) => t.replace('{', ''), 'corrupt', /line \d+: /],
    [
      'a NaN',
      (t: string) => t.replace(/(\nFrame Time:[^\n]*\n[^\n]*?) (\S+)/, '$1 nan'),
      'corrupt',
      /NaN or infinite/,
    ],
    ['not a BVH at all', () => '\u0089PNG\r\n\u001a\n binary', 'corrupt', /no MOTION/],
    ['an empty file', () => '', 'corrupt', /no MOTION/],
  ])('%s', (_name, mangle, kind, message) => {
    let err: unknown;
    try {
      importBvh(mangle(good()), '05_03.bvh', skeleton);
    } catch (e) {
      err = e;
    }
    expect(err).toBeInstanceOf(BvhImportError);
    expect((err as BvhImportError).kind).toBe(kind);
    expect((err as BvhImportError).message).toMatch(message);
    expect((err as BvhImportError).message.startsWith('05_03.bvh: ')).toBe(true);
  });

  it('gives the line of the bad row', () => {
    const text = good();
    const lines = text.split('\n');
    const bad = lines.findIndex((l) => l.startsWith('Frame Time')) + 5; // frame 4's row, 0-based
    lines[bad] = lines[bad].split(' ').slice(0, 10).join(' ');
    let err: unknown;
    try {
      importBvh(lines.join('\n'), '05_03.bvh', skeleton);
    } catch (e) {
      err = e;
    }
    expect((err as BvhImportError).line).toBe(bad + 1);
    expect((err as BvhImportError).message).toMatch(
      new RegExp(`line ${bad + 1}: frame 4 has \\d+ values, expected 96`),
    );
  });

  it('reads a file with a byte-order mark and CRLF line ends as the same file', () => {
    const text = good();
    const crlf = `\uFEFF${text.replaceAll('\n', '\r\n')}`;
    expect(importBvh(crlf, '05_03.bvh', skeleton).joints).toEqual(
      importBvh(text, '05_03.bvh', skeleton).joints,
    );
  });

  it('a file whose legs fit no unit', () => {
    const text = scaleBvh(renameJoints(good(), CGSPEED_TO_MIXAMO), 1000);
    expect(() => importBvh(text, 'huge.bvh', skeleton)).toThrow(/cannot tell the units/);
  });
});

describe('naming tables', () => {
  it('come from the Python tables and cover the 22 joints in order', () => {
    expect(NAMING_ORDER).toEqual(['bandai', 'asf', 'cmu_max', 'cgspeed', 'mixamo']);
    for (const naming of NAMING_ORDER) {
      expect(Object.keys(NAMINGS[naming])).toEqual([...JOINT_NAMES]);
      for (const src of Object.values(NAMINGS[naming])) {
        expect(src.reduce((s, [, w]) => s + w, 0)).toBeCloseTo(1, 12);
      }
    }
    expect(SIGNATURES['cgspeed']).toEqual(['LHipJoint', 'RHipJoint', 'LowerBack']);
  });

  it('tell cgspeed from Mixamo by the CMU hip bones, and strip prefixes', () => {
    const cg = parseBvh(corpusMember(...CGSPEED_05_03), '05_03.bvh').names;
    expect(detectNaming(cg)).toBe('cgspeed');
    expect(detectNaming(cg.map((n) => `mixamorig:${n}`))).toBe('cgspeed');
    expect(detectNaming(cg.map((n) => CGSPEED_TO_MIXAMO[n] ?? n))).toBe('mixamo');
  });

  it('gives CMU subjects 60, 61 and take 143_35 their 60 Hz', () => {
    expect(cgspeedFps('05_03.bvh')).toBe(120);
    expect(cgspeedFps('cgspeed-bvh/60_04.bvh')).toBe(60);
    expect(cgspeedFps('61_10.bvh')).toBe(60);
    expect(cgspeedFps('143_35.bvh')).toBe(60);
    expect(cgspeedFps('143_34.bvh')).toBe(120);
  });
});
