import { readFileSync } from 'node:fs';
import { describe, expect, it } from 'vitest';
import { LIMITS, parseLimits } from './limits';
import {
  MusicError,
  musicSignal,
  musicWindow,
  quantiseOnset,
  sameSignal,
  specMusicFromAnalysis,
  type MusicAnalysisLike,
  type SpecMusic,
} from './music';
import { validateSpec } from './validator';

// Written by the Python reference (amd.core.music, `amd vectors`); read here, never edited.
const VECTORS = new URL('../../../testdata/music.json', import.meta.url);
const LIMITS_FILE = new URL('../../../limits.json', import.meta.url);

interface ConversionCase {
  name: string;
  analysis: MusicAnalysisLike;
  options: { title?: string; tempo_bpm?: number };
  music?: SpecMusic;
  error?: string;
}
interface SignalCase {
  name: string;
  music: SpecMusic;
  channels: number[];
  mask: number[];
  windows: { start: number; frames: number; music: number[]; mask: number[] }[];
}
interface VectorFile {
  tolerance: number;
  conversion: ConversionCase[];
  signal: SignalCase[];
}

const vectors = JSON.parse(readFileSync(VECTORS, 'utf8')) as VectorFile;

function maxAbsError(got: ArrayLike<number>, want: number[]): number {
  expect(got.length).toBe(want.length);
  let worst = 0;
  for (let k = 0; k < want.length; k++) worst = Math.max(worst, Math.abs(got[k] - want[k]));
  return worst;
}

function convert(c: ConversionCase): SpecMusic {
  return specMusicFromAnalysis(c.analysis, {
    ...(c.options.title !== undefined ? { title: c.options.title } : {}),
    ...(c.options.tempo_bpm !== undefined ? { tempoBpm: c.options.tempo_bpm } : {}),
  });
}

describe('specMusicFromAnalysis against testdata/music.json', () => {
  it('has cases that convert and cases that are refused', () => {
    expect(vectors.conversion.some((c) => c.music !== undefined)).toBe(true);
    expect(vectors.conversion.some((c) => c.error !== undefined)).toBe(true);
  });

  it.each(vectors.conversion.map((c) => [c.name, c] as const))('%s', (_name, c) => {
    if (c.error !== undefined) {
      expect(() => convert(c)).toThrow(MusicError);
      try {
        convert(c);
      } catch (e) {
        expect((e as MusicError).code).toBe(c.error);
      }
      return;
    }
    const got = convert(c);
    expect(got).toEqual(c.music); // exact: integers and times rounded to 1 ms by the same float operations
    expect(
      validateSpec(
        {
          version: 1,
          model: 'm',
          blocks: [{ prompt: 'dance', duration_s: 2, seed: 0 }],
          modes: [],
          music: got,
        },
        LIMITS,
      ),
    ).toEqual([]);
  });

  it('reads Q from limits.json: a file with onset_levels 10 quantises to 0..10', () => {
    const doc = JSON.parse(readFileSync(LIMITS_FILE, 'utf8')) as { music: { onset_levels: number } };
    doc.music.onset_levels = 10;
    const small = parseLimits(doc);
    const analysis = {
      tempo_bpm: 120,
      beats_s: [],
      downbeats_s: [],
      onset: { fps: 20, values: [0, 0.5, 1, 2] },
    };
    expect(specMusicFromAnalysis(analysis, {}, small).onset).toEqual([0, 3, 5, 10]);
    expect(specMusicFromAnalysis(analysis).onset).toEqual([0, 25, 50, 100]);
    expect(quantiseOnset([1, Number.NaN], 10)).toEqual([0, 0]);
  });
});

describe('musicSignal and musicWindow against testdata/music.json', () => {
  it.each(vectors.signal.map((c) => [c.name, c] as const))('%s', (_name, c) => {
    const s = musicSignal(c.music);
    expect(s).not.toBeNull();
    if (s === null) return;
    expect(maxAbsError(s.channels, c.channels)).toBeLessThanOrEqual(vectors.tolerance);
    expect(maxAbsError(s.mask, c.mask)).toBe(0);
    for (const w of c.windows) {
      const got = musicWindow(s, w.start, w.frames);
      expect(maxAbsError(got.music, w.music)).toBeLessThanOrEqual(vectors.tolerance);
      expect(maxAbsError(got.mask, w.mask)).toBe(0);
    }
  });

  it('no music: null signal, zero windows; signals compare by value', () => {
    expect(musicSignal(undefined)).toBeNull();
    const w = musicWindow(null, 3, 5);
    expect(Array.from(w.mask)).toEqual([0, 0, 0, 0, 0]);
    expect(w.music.every((v) => v === 0)).toBe(true);
    const a = musicSignal(vectors.signal[0].music);
    const b = musicSignal(structuredClone(vectors.signal[0].music));
    expect(sameSignal(a, b)).toBe(true);
    expect(sameSignal(a, null)).toBe(false);
    expect(sameSignal(a, musicSignal(vectors.signal[1].music))).toBe(false);
  });
});
