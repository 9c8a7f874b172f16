import { existsSync, readFileSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import { describe, expect, it } from 'vitest';
import {
  BEAT_ALIGN_SIGMA,
  ENVELOPE_SIGMA_FRAMES,
  KINEMATIC_BEAT_SIGMA,
  FPS,
  MIN_BEAT_GAP_FRAMES,
  MIN_BEATS,
  N_CHANNELS,
  PULSE_SIGMA_FRAMES,
  SMOOTH_TRUNCATE,
  beatAlignScore,
  beatChannels,
  gaussianSmooth,
  kinematicBeats,
  musicBeatSignal,
  tempoBpm,
} from './beats';

// Written by the Python reference (amd.core.beats); read here, never edited.
const VECTORS = new URL('../../../testdata/beats.json', import.meta.url);

interface Expected {
  beats: number[];
  channels: number[];
  mask: number[];
}
interface MusicCase extends Expected {
  name: string;
  beat_times: number[];
  downbeats: number[] | null;
  onset_strength: number[];
  n_frames: number;
  tempo_bpm: number;
}
interface BuilderCase extends Expected {
  name: string;
  beat_frames: number[];
  envelope: number[];
  n_frames: number;
}
interface SmoothCase {
  name: string;
  x: number[];
  sigma: number;
  y: number[];
}
interface KinematicCase {
  name: string;
  n_frames: number;
  joints: number[];
  beats: number[];
}
interface AlignCase {
  name: string;
  music_beats: number[];
  dance_beats: number[];
  bas: number;
}
interface VectorFile {
  tolerance: number;
  constants: Record<string, number>;
  music: MusicCase[];
  builder: BuilderCase[];
  smooth: SmoothCase[];
  kinematic: KinematicCase[];
  align: AlignCase[];
}

const vectors: VectorFile | null = existsSync(VECTORS)
  ? (JSON.parse(readFileSync(VECTORS, 'utf8')) as VectorFile)
  : null;

function maxAbsError(got: ArrayLike<number>, want: number[]): number {
  expect(got.length).toBe(want.length);
  let worst = 0;
  want.forEach((w, i) => {
    worst = Math.max(worst, Math.abs(got[i] - w));
  });
  return worst;
}

describe('beat signal against the Python reference vectors', () => {
  if (vectors === null) {
    it('finds testdata/beats.json', () => {
      throw new Error(
        `${fileURLToPath(VECTORS)} is missing: run \`amd vectors --out testdata\`, then rerun vitest`,
      );
    });
    return;
  }
  const tol = vectors.tolerance;

  it('has the same constants and a tolerance', () => {
    expect(vectors.constants).toEqual({
      fps: FPS,
      n_channels: N_CHANNELS,
      min_beats: MIN_BEATS,
      min_beat_gap_frames: MIN_BEAT_GAP_FRAMES,
      pulse_sigma_frames: PULSE_SIGMA_FRAMES,
      envelope_sigma_frames: ENVELOPE_SIGMA_FRAMES,
      smooth_truncate: SMOOTH_TRUNCATE,
      kinematic_beat_sigma: KINEMATIC_BEAT_SIGMA,
      beat_align_sigma: BEAT_ALIGN_SIGMA,
    });
    expect(tol).toBeGreaterThan(0);
    expect(tol).toBeLessThanOrEqual(1e-6);
    expect(vectors.music.length).toBeGreaterThan(4);
  });

  it.each(vectors.music.map((c) => [c.name, c] as const))('musicBeatSignal: %s', (_name, c) => {
    const s = musicBeatSignal(c.beat_times, c.onset_strength, c.n_frames, c.downbeats);
    expect(maxAbsError(s.beats, c.beats)).toBeLessThanOrEqual(tol);
    expect(maxAbsError(s.channels, c.channels)).toBeLessThanOrEqual(tol);
    expect(maxAbsError(s.mask, c.mask)).toBeLessThanOrEqual(tol);
    expect(Math.abs(tempoBpm(s.beats) - c.tempo_bpm)).toBeLessThanOrEqual(tol * Math.max(1, c.tempo_bpm));
  });

  it.each(vectors.builder.map((c) => [c.name, c] as const))('beatChannels: %s', (_name, c) => {
    const s = beatChannels(c.beat_frames, c.envelope, c.n_frames);
    expect(maxAbsError(s.beats, c.beats)).toBeLessThanOrEqual(tol);
    expect(maxAbsError(s.channels, c.channels)).toBeLessThanOrEqual(tol);
    expect(maxAbsError(s.mask, c.mask)).toBeLessThanOrEqual(tol);
  });

  it.each(vectors.smooth.map((c) => [c.name, c] as const))('gaussianSmooth: %s', (_name, c) => {
    expect(maxAbsError(gaussianSmooth(c.x, c.sigma), c.y)).toBeLessThanOrEqual(tol);
  });

  it('has kinematic cases with beats and without', () => {
    expect(vectors.kinematic.some((c) => c.beats.length > 2)).toBe(true);
    expect(vectors.kinematic.some((c) => c.beats.length === 0)).toBe(true);
  });

  it.each(vectors.kinematic.map((c) => [c.name, c] as const))('kinematicBeats: %s', (_name, c) => {
    expect(Array.from(kinematicBeats(c.joints, c.n_frames))).toEqual(c.beats);
    expect(Array.from(kinematicBeats(Float32Array.from(c.joints), c.n_frames))).toEqual(c.beats);
  });

  it.each(vectors.align.map((c) => [c.name, c] as const))('beatAlignScore: %s', (_name, c) => {
    expect(Math.abs(beatAlignScore(c.music_beats, c.dance_beats) - c.bas)).toBeLessThanOrEqual(tol);
  });
});

describe('beat signal behaviour', () => {
  it('puts phase 0 and a unit pulse on every beat of a click track', () => {
    const times = Array.from({ length: 8 }, (_, k) => 0.5 * k); // 120 BPM, beats every 10 frames
    const onset = new Float64Array(80);
    times.forEach((t) => (onset[Math.round(t * FPS)] = 1));
    const s = musicBeatSignal(times, onset, 80);
    for (const t of times) {
      const f = Math.round(t * FPS);
      expect(s.channels[f * N_CHANNELS + 1]).toBeCloseTo(1, 12);
      expect(s.channels[f * N_CHANNELS + 2]).toBe(1);
    }
    expect(tempoBpm(s.beats)).toBeCloseTo(120, 9);
    expect(Array.from(s.mask).every((m) => m === 1)).toBe(true);
  });

  it('leaves the slot silent and masked without a tempo, and refuses bad input', () => {
    for (const times of [[], [1.2]]) {
      const s = musicBeatSignal(times, [1, 1, 1], 12);
      expect(s.channels.length).toBe(12 * N_CHANNELS);
      expect(Array.from(s.channels).every((v) => v === 0)).toBe(true);
      expect(Array.from(s.mask).every((m) => m === 0)).toBe(true);
    }
    expect(() => musicBeatSignal([0.1, Number.NaN], [], 4)).toThrow(RangeError);
    expect(() => beatChannels([1, 5], [0, 0], 3)).toThrow(RangeError);
  });
});
