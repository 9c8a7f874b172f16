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
import { encodeSpec, decodeSpec } from '../share/codec';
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

// Sixteen different prompts of a dance timeline, as a user would write them (the share link's typical case).
const PROMPTS = [
  'a person dances salsa',
  'then spins twice to the left',
  'a dancer steps side to side with the arms up',
  'someone does the moonwalk backwards',
  'a person claps above the head on the beat',
  'then jumps and lands with bent knees',
  'a dancer sways the hips slowly',
  'kicks the right leg forward, then the left',
  'a person does a slow pirouette',
  'then waves both arms like a wave',
  'hip hop bounce with shoulder rolls',
  'a dancer crouches and rises again',
  'someone turns around in small steps',
  'a person shuffles forward and back',
  'then strikes a pose with one arm raised',
  'a dancer bows to the audience',
];

describe('share link of a 16-block dance with a 120 s real-style track (Q from limits.json)', () => {
  const long = vectors.conversion.filter(
    (c) => c.music !== undefined && c.music.onset.length === LIMITS.music.onset_max_frames,
  );

  it('has 120 s real-style tracks in the vectors', () => {
    expect(long.length).toBeGreaterThanOrEqual(2);
  });

  it.each(long.map((c) => [c.name, c] as const))('fits the fragment limit: %s', async (_name, c) => {
    const music = c.music as SpecMusic;
    const total = LIMITS.total_motion_s.max;
    const duration = Math.floor((total / LIMITS.blocks.max) * 5) / 5; // the longest block of a full timeline
    const spec = {
      version: 1 as const,
      model: '4bccc635438e',
      blocks: PROMPTS.slice(0, LIMITS.blocks.max).map((prompt, i) => ({
        prompt,
        duration_s: duration,
        seed: 1000 + i,
      })),
      modes: Array.from({ length: LIMITS.blocks.max - 1 }, () => 'AMD'),
      music,
    };
    expect(validateSpec(spec, LIMITS)).toEqual([]);
    const encoded = await encodeSpec(spec);
    expect(encoded.ok).toBe(true);
    if (!encoded.ok) return;
    const longest = {
      ...spec,
      blocks: spec.blocks.map((b, i) => ({
        ...b,
        prompt: `${b.prompt} ${PROMPTS[(i + 5) % 16]} ${PROMPTS[(i + 9) % 16]}`.slice(
          0,
          LIMITS.prompt.max_code_points,
        ),
      })),
    };
    const worst = await encodeSpec(longest);
    const worstSize = worst.ok ? `${worst.fragment.length} bytes` : 'does not fit';
    console.log(
      `${c.name}: ${music.beats.length} beats, share fragment ${encoded.fragment.length} bytes of ` +
        `${LIMITS.share_fragment_bytes.encoded} (Q = ${LIMITS.music.onset_levels}); with ~200-character prompts ${worstSize}`,
    );
    const decoded = await decodeSpec(encoded.fragment);
    expect(decoded.ok && decoded.spec).toEqual(spec); // the link carries the track's analysis whole
  });
});
