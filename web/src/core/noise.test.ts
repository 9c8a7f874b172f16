import { existsSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import { bits, normals, threefry2x32 } from './noise';

// Written by the Python reference (amd.core.noise); read here, never edited.
const VECTORS = new URL('../../../testdata/noise.json', import.meta.url);

interface Stream {
  seed: number;
  segment: number;
  step: number;
  n: number;
  bits: number[];
  normals: number[];
}
interface VectorFile {
  tolerance: { bits: number; normals: number };
  kat: { ctr: [number, number]; key: [number, number]; out: [number, number] }[];
  streams: Stream[];
}

// Random123's kat_vectors, threefry2x32_20: counter, key, expected output.
const KAT: [[number, number], [number, number], [number, number]][] = [
  [
    [0x00000000, 0x00000000],
    [0x00000000, 0x00000000],
    [0x6b200159, 0x99ba4efe],
  ],
  [
    [0xffffffff, 0xffffffff],
    [0xffffffff, 0xffffffff],
    [0x1cb996fc, 0xbb002be7],
  ],
  [
    [0x243f6a88, 0x85a308d3],
    [0x13198a2e, 0x03707344],
    [0xc4923a9c, 0x483df7a0],
  ],
];

describe('threefry2x32_20', () => {
  it.each(KAT)('matches Random123 known answer for ctr %j key %j', (ctr, key, want) => {
    expect(threefry2x32(ctr[0], ctr[1], key[0], key[1])).toEqual(want);
  });
});

describe('seeded noise', () => {
  it('interleaves the two words of counter (step, k) and refuses words outside uint32', () => {
    const b = bits(12345, 3, 7, 5);
    for (let k = 0; k < 3; k++) {
      const [x0, x1] = threefry2x32(7, k, 12345, 3);
      expect(b[2 * k]).toBe(x0);
      if (2 * k + 1 < 5) expect(b[2 * k + 1]).toBe(x1);
    }
    expect(() => normals(-1, 0, 0, 4)).toThrow(RangeError);
    expect(() => normals(0, 2 ** 32, 0, 4)).toThrow(RangeError);
    expect(() => normals(0, 0, 0.5, 4)).toThrow(RangeError);
  });

  it('draws a prefix of any longer draw', () => {
    const long = normals(9, 2, 5, 101);
    for (const n of [0, 1, 2, 7, 100])
      expect(Array.from(normals(9, 2, 5, n))).toEqual(Array.from(long.subarray(0, n)));
  });
});

const vectors: VectorFile | null = existsSync(VECTORS)
  ? (JSON.parse(readFileSync(VECTORS, 'utf8')) as VectorFile)
  : null;

describe('noise against the Python reference vectors', () => {
  if (vectors === null) {
    it('finds testdata/noise.json', () => {
      throw new Error(
        `${fileURLToPath(VECTORS)} is missing: the Python side writes it (\`amd vectors --out testdata\`)`,
      );
    });
    return;
  }

  it('has exact integers and a normals tolerance of at most 1e-6', () => {
    expect(vectors.tolerance.bits).toBe(0);
    expect(vectors.tolerance.normals).toBeGreaterThan(0);
    expect(vectors.tolerance.normals).toBeLessThanOrEqual(1e-6);
    expect(vectors.kat.map((c) => [c.ctr, c.key, c.out])).toEqual(KAT);
  });

  it.each(
    vectors.streams.map((s) => [`seed ${s.seed} segment ${s.segment} step ${s.step} n ${s.n}`, s] as const),
  )('reproduces stream %s', (_name, s) => {
    expect(Array.from(bits(s.seed, s.segment, s.step, s.n))).toEqual(s.bits);
    const z = normals(s.seed, s.segment, s.step, s.n);
    expect(z.length).toBe(s.normals.length);
    let worst = 0;
    s.normals.forEach((want, i) => {
      worst = Math.max(worst, Math.abs(z[i] - want));
    });
    expect(worst).toBeLessThanOrEqual(vectors.tolerance.normals);
  });
});
