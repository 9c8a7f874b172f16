/**
 * The music condition of a timeline spec: a port of `model_export/amd/core/music.py`, whose module docstring
 * is THE contract (the spec's optional `music`, its conversion from POST /api/music/analyze's answer, the
 * signal and its per-pass slices). Its checks are `musicViolations` in validator.ts. Every number comes from
 * limits.json "music". Held to testdata/music.json (music.test.ts).
 */
import { musicBeatSignal, N_CHANNELS, type BeatSignal } from './beats';
import { LIMITS, type Limits } from './limits';
import { isControlOrSurrogate } from './validator';

/** The spec's `music` member (rule 1): times in seconds, the accent per frame as integers 0..Q. */
export interface SpecMusic {
  title?: string;
  tempo_bpm: number;
  beats: number[];
  downbeats: number[];
  onset: number[];
}

/** The answer of POST /api/music/analyze, as far as the conversion reads it. */
export interface MusicAnalysisLike {
  tempo_bpm: number | null;
  beats_s: readonly number[];
  downbeats_s: readonly number[];
  onset: { fps: number; values: readonly number[] };
}

/** An analysis that cannot become a spec's music; `code` is stable ("no_tempo", "tempo_out_of_range", ...). */
export class MusicError extends Error {
  override name = 'MusicError';
  constructor(
    readonly code: string,
    message: string,
  ) {
    super(message);
  }
}

function roundTime(t: number, scale: number): number {
  return Math.floor(t * scale + 0.5) / scale;
}

function analysisTimes(v: unknown, name: string, most: number, limits: Limits): number[] {
  if (!Array.isArray(v) || !v.every((x) => typeof x === 'number' && Number.isFinite(x))) {
    throw new MusicError('invalid_analysis', `the analysis's ${name} must be a list of finite seconds`);
  }
  const rule = limits.music;
  const scale = 10 ** rule.time_decimals;
  const kept = (v as number[])
    .map((x) => roundTime(x, scale))
    .filter((r) => rule.time_s.min <= r && r <= rule.time_s.max);
  return kept.sort((a, b) => a - b).slice(0, most);
}

/** Rule 3's onset: floor(Q max(v, 0) / top + 0.5); all 0 when top <= 0 or a value is not finite. */
export function quantiseOnset(values: readonly number[], levels: number): number[] {
  const top = values.length ? Math.max(...values) : 0;
  if (!values.every(Number.isFinite) || !(top > 0)) return values.map(() => 0);
  return values.map((v) => Math.floor((levels * Math.max(v, 0)) / top + 0.5));
}

/** A file name as a spec title: control characters and lone surrogates dropped, cut to the limit. */
export function cleanTitle(title: string, limits: Limits = LIMITS): string {
  const kept = Array.from(title).filter((ch) => !isControlOrSurrogate(ch.codePointAt(0) ?? 0));
  return kept.slice(0, limits.music.title_max_code_points).join('');
}

export interface FromAnalysisOptions {
  title?: string;
  /** The user's tempo for a track without a detected beat (or to override the analysis's). */
  tempoBpm?: number;
}

/** Rule 3: the spec's `music` from POST /api/music/analyze's JSON; throws MusicError when it cannot be one. */
export function specMusicFromAnalysis(
  analysis: MusicAnalysisLike,
  options: FromAnalysisOptions = {},
  limits: Limits = LIMITS,
): SpecMusic {
  const rule = limits.music;
  const onset = analysis.onset as MusicAnalysisLike['onset'] | undefined;
  if (onset === undefined || !Array.isArray(onset.values)) {
    throw new MusicError('invalid_analysis', 'the analysis has no "onset": {"fps", "values"}');
  }
  if (onset.fps !== rule.onset_fps) {
    throw new MusicError('invalid_analysis', `the onset must be sampled at ${rule.onset_fps} fps`);
  }
  const values = onset.values.slice(0, rule.onset_max_frames);
  if (!values.every((v) => typeof v === 'number')) {
    throw new MusicError('invalid_analysis', 'the onset values must be numbers');
  }
  const tempo = options.tempoBpm ?? analysis.tempo_bpm;
  const { min, max } = rule.tempo_bpm;
  if (tempo === null) {
    throw new MusicError('no_tempo', 'no beat was found in the track: give its tempo in beats per minute');
  }
  if (typeof tempo !== 'number' || !(min <= tempo && tempo <= max)) {
    throw new MusicError('tempo_out_of_range', `the tempo must be ${min}-${max} beats per minute`);
  }
  const music: SpecMusic = {
    ...(options.title !== undefined ? { title: cleanTitle(options.title, limits) } : {}),
    tempo_bpm: tempo,
    beats: analysisTimes(analysis.beats_s, 'beats_s', rule.max_beats, limits),
    downbeats: analysisTimes(analysis.downbeats_s, 'downbeats_s', rule.max_downbeats, limits),
    onset: quantiseOnset(values, rule.onset_levels),
  };
  return music;
}

/** Rule 4: the beat signal of a (valid) spec music over its onset frames; null without music. */
export function musicSignal(music: SpecMusic | null | undefined, limits: Limits = LIMITS): BeatSignal | null {
  if (music === null || music === undefined) return null;
  const levels = limits.music.onset_levels;
  const onset = music.onset.map((v) => v / levels);
  return musicBeatSignal(music.beats, onset, onset.length, music.downbeats);
}

/** The music inputs of one denoiser pass: channels (frames × 4, frame-major) and mask (frames). */
export interface MusicWindow {
  music: Float64Array;
  mask: Float64Array;
}

/** Rule 5: the slice of the pass over clip frames [start, start + frames); zeros and mask 0 past the track. */
export function musicWindow(signal: BeatSignal | null, start: number, frames: number): MusicWindow {
  const music = new Float64Array(frames * N_CHANNELS);
  const mask = new Float64Array(frames);
  if (signal !== null) {
    const a = Math.max(start, 0);
    const b = Math.min(start + frames, signal.mask.length);
    if (b > a) {
      music.set(signal.channels.subarray(a * N_CHANNELS, b * N_CHANNELS), (a - start) * N_CHANNELS);
      mask.set(signal.mask.subarray(a, b), a - start);
    }
  }
  return { music, mask };
}

/** Whether two timelines feed the slot alike (partial regeneration reuses raw segments only then). */
export function sameSignal(a: BeatSignal | null, b: BeatSignal | null): boolean {
  if (a === null || b === null) return a === b;
  const eq = (p: Float64Array, q: Float64Array): boolean =>
    p.length === q.length && p.every((v, k) => v === q[k]);
  return eq(a.channels, b.channels) && eq(a.mask, b.mask);
}
