// "Upload music": the track's analysis from the backend (POST /api/music/analyze, the raw bytes), or,
// when no backend answers (a static host, the server down), the page's own estimate (beatTracker.ts)
// on the samples WebAudio decodes. Never throws: every refusal is a sentence for the inline message.
//
// Checked in the page before anything is sent, with limits.json's numbers: an empty file, a file over
// `audio_upload_bytes`, bytes that are no audio container the backend accepts (the same magic bytes as
// amd_server.music.sniff), and, for the page's decode, more than `audio_decoded_s` of audio.

import type { MusicAnalysis } from '../api/types';
import { LIMITS, type Limits } from '../core/limits';
import { estimateBeats, type BeatEstimate } from './beatTracker';

/** The sample rate the page decodes at (WebAudio resamples to the context's rate): librosa's default. */
export const PAGE_SAMPLE_RATE = 22050;
const SNIFF_BYTES = 12;
const MIB = 1024 * 1024;

/** What the studio keeps of an analysis, whichever side made it. */
export interface TrackAnalysis {
  readonly title: string;
  readonly durationS: number;
  readonly tempoBpm: number | null;
  readonly beatsS: readonly number[];
  readonly downbeatsS: readonly number[];
  /** Onset strength at `limits.music.onset_fps`, the largest 1. */
  readonly onset: readonly number[];
  /** Who analysed it: the backend, the page's estimate, or a share link's spec (no audio). */
  readonly by: 'server' | 'page' | 'link';
}

export type AnalyzeResult =
  | { readonly ok: true; readonly analysis: TrackAnalysis }
  | { readonly ok: false; readonly code: string; readonly message: string };

/** The container named by the first bytes (amd_server.music.sniff), or null. */
export function sniffAudio(head: Uint8Array): string | null {
  const ascii = (from: number, to: number): string => String.fromCharCode(...head.subarray(from, to));
  if (ascii(0, 4) === 'RIFF' && ascii(8, 12) === 'WAVE') return 'wav';
  if (ascii(0, 4) === 'fLaC') return 'flac';
  if (ascii(0, 4) === 'OggS') return 'ogg';
  if (ascii(0, 3) === 'ID3') return 'mp3';
  if (head.length >= 2 && head[0] === 0xff && (head[1] & 0xe0) === 0xe0) {
    const version = (head[1] >> 3) & 3;
    const layer = (head[1] >> 1) & 3;
    if (version !== 1 && layer === 1) return 'mp3';
  }
  return null;
}

function formats(limits: Limits): string {
  return Object.keys(limits.audio_formats.codecs)
    .map((c) => c.toUpperCase())
    .join(', ');
}

/** The backend's problem codes (RELIABILITY.md, amd_server.errors) in the words of this control. */
export function problemMessage(code: string, limits: Limits = LIMITS): string {
  switch (code) {
    case 'body_too_large':
      return `The file is too large: tracks may have at most ${limits.audio_upload_bytes / MIB} MiB.`;
    case 'unsupported_media':
      return (
        `This is not a track the studio can read: it takes ${formats(limits)} with ` +
        `${limits.audio_formats.channels.min} to ${limits.audio_formats.channels.max} channels.`
      );
    case 'audio_too_long':
      return `The track is too long: it may last at most ${limits.audio_decoded_s / 60} minutes.`;
    case 'decode_failed':
      return 'The track could not be decoded: the file is damaged or not what it claims to be.';
    case 'decode_timeout':
      return `Analysing the track took longer than ${limits.decode.deadline_s} s; try a shorter or simpler file.`;
    case 'rate_limited':
      return 'Too many uploads from this address; wait a minute and try again.';
    case 'queue_full':
    case 'shutting_down':
      return 'The server is busy; try again in a few seconds.';
    case 'empty':
      return 'The file is empty.';
    case 'silent':
      return 'The track is silent: there is nothing to dance to.';
    default:
      return `The track could not be analysed (${code}).`;
  }
}

function fail(code: string, limits: Limits): AnalyzeResult {
  return { ok: false, code, message: problemMessage(code, limits) };
}

/** The backend's answer as the studio keeps it. */
export function fromServer(a: MusicAnalysis, title: string): TrackAnalysis {
  return {
    title,
    durationS: a.duration_s,
    tempoBpm: a.tempo_bpm,
    beatsS: a.beats_s,
    downbeatsS: a.downbeats_s,
    onset: a.onset.values,
    by: 'server',
  };
}

/** The page's estimate as the studio keeps it. */
export function fromEstimate(e: BeatEstimate, title: string): TrackAnalysis {
  return {
    title,
    durationS: e.durationS,
    tempoBpm: e.tempoBpm,
    beatsS: e.beatsS,
    downbeatsS: e.downbeatsS,
    onset: e.onset,
    by: 'page',
  };
}

/** Silence: no onset anywhere (the backend's tempo null with an all-zero envelope). */
export function isSilent(a: TrackAnalysis): boolean {
  return a.durationS <= 0 || !a.onset.some((v) => v > 0);
}

/** The mono mix of decoded channels. */
export function mixdown(channels: readonly Float32Array[]): Float32Array {
  const n = channels[0]?.length ?? 0;
  const out = new Float32Array(n);
  for (const c of channels) for (let i = 0; i < n; i++) out[i] += c[i] / channels.length;
  return out;
}

/** The page's side: WebAudio decodes (and resamples to PAGE_SAMPLE_RATE), beatTracker counts. */
export async function analyzeInPage(
  bytes: ArrayBuffer,
  title: string,
  limits: Limits = LIMITS,
): Promise<AnalyzeResult> {
  let buffer: AudioBuffer;
  try {
    const context = new OfflineAudioContext(1, 1, PAGE_SAMPLE_RATE);
    buffer = await context.decodeAudioData(bytes);
  } catch {
    return fail('decode_failed', limits);
  }
  if (buffer.length === 0) return fail('empty', limits);
  if (buffer.duration > limits.audio_decoded_s) return fail('audio_too_long', limits);
  const channels = Array.from({ length: buffer.numberOfChannels }, (_, c) => buffer.getChannelData(c));
  const estimate = estimateBeats(
    mixdown(channels),
    buffer.sampleRate,
    limits.music.tempo_bpm,
    limits.music.onset_fps,
  );
  if (estimate.noBeat === 'silent') return fail('silent', limits);
  return { ok: true, analysis: fromEstimate(estimate, title) };
}

/** Whether a failed request means "no backend here" (then the page analyses), not a refusal. */
function noBackend(status: number): boolean {
  return status === 404 || status === 405 || status >= 500;
}

/** The whole upload: checks, the backend, else the page. `fetchFn` is the test's seam. */
export async function analyzeTrack(
  file: Blob & { readonly name?: string },
  limits: Limits = LIMITS,
  fetchFn: typeof fetch = (input, init) => fetch(input, init),
): Promise<AnalyzeResult> {
  const title = (file.name ?? '').slice(0, limits.music.title_max_code_points);
  if (file.size === 0) return fail('empty', limits);
  if (file.size > limits.audio_upload_bytes) return fail('body_too_large', limits);
  const bytes = await file.arrayBuffer();
  if (sniffAudio(new Uint8Array(bytes, 0, Math.min(SNIFF_BYTES, bytes.byteLength))) === null) {
    return fail('unsupported_media', limits);
  }
  let response: Response | null = null;
  try {
    response = await fetchFn('/api/music/analyze', {
      method: 'POST',
      headers: { 'Content-Type': file.type.startsWith('audio/') ? file.type : 'application/octet-stream' },
      body: bytes,
    });
  } catch {
    // no server at all: the page analyses
  }
  if (response !== null && response.ok) {
    let body: MusicAnalysis;
    try {
      body = (await response.json()) as MusicAnalysis;
    } catch {
      return analyzeInPage(bytes, title, limits);
    }
    const analysis = fromServer(body, title);
    return isSilent(analysis) ? fail('silent', limits) : { ok: true, analysis };
  }
  if (response === null || noBackend(response.status)) return analyzeInPage(bytes, title, limits);
  let code = `HTTP ${response.status}`;
  try {
    const problem = (await response.json()) as { code?: unknown };
    if (typeof problem.code === 'string') code = problem.code;
  } catch {
    // not problem+json: the status names it
  }
  return fail(code, limits);
}
