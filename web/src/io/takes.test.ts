import { describe, expect, it } from 'vitest';
import { parseSkeleton } from '../core/skeleton';
import { skeletonFile } from '../core/skeleton.fixture';
import { DataError, parseTakes } from './takes';

const skeleton = parseSkeleton(skeletonFile());
const row = (v: number): number[] => new Array<number>(263).fill(v);
const take = (over: Record<string, unknown> = {}): Record<string, unknown> => ({
  id: 'walk_001',
  caption: 'a person walks forward',
  source: 'bandai',
  fps: 20,
  n_frames: 2,
  features: [row(0.5), row(0.25)],
  ...over,
});

describe('parseTakes', () => {
  it('packs each take into one row-major Float64Array', () => {
    const [t] = parseTakes({ takes: [take()] }, skeleton);
    expect(t.id).toBe('walk_001');
    expect(t.nFrames).toBe(2);
    expect(t.features).toBeInstanceOf(Float64Array);
    expect(t.features.length).toBe(2 * 263);
    expect(t.features[262]).toBe(0.5);
    expect(t.features[263]).toBe(0.25);
  });

  it.each([
    ['a row of 262 numbers', take({ features: [row(0), row(0).slice(1)] }), /features row 1 must have 263/],
    ['a frame count that disagrees', take({ n_frames: 3 }), /must have n_frames = 3 rows/],
    [
      'a NaN',
      take({ features: [row(0), [...row(0).slice(1), null]] }),
      /features\[1\]\[262\] is not a finite/,
    ],
    ['no caption', take({ caption: undefined }), /\(walk_001\): "caption" must be a string/],
  ])('rejects a take with %s', (_what, bad, message) => {
    expect(() => parseTakes({ takes: [bad] }, skeleton)).toThrow(DataError);
    expect(() => parseTakes({ takes: [bad] }, skeleton)).toThrow(message);
  });

  it('rejects a file without a takes list', () => {
    expect(() => parseTakes([], skeleton)).toThrow(/expected \{"takes": \[\.\.\.\]\}/);
  });
});
