// The studio's track: what the lane draws (beats, bar lines, onset), what the spec carries (`music`, the
// contract of core/music.ts) and the audio the player plays. Pure values; the studio holds one or none.
//
// A track comes from an upload (audio attached), or from a share link (the spec's `music`: the analysis
// without the audio, which the user re-attaches by uploading the track again). A track without a
// detected beat has no `music` until the user gives its tempo: then the beats are an even grid.

import { LIMITS, type Limits } from '../core/limits';
import { MusicError, specMusicFromAnalysis, type SpecMusic } from '../core/music';
import type { TrackAnalysis } from './analyzeTrack';
import { BEATS_PER_BAR } from './beatTracker';

export interface Track {
  readonly analysis: TrackAnalysis;
  /** The spec's `music`; null while the track has no beat (the tempo field offers one). */
  readonly music: SpecMusic | null;
  /** The uploaded file decoded for playback; null for a track that came from a link. */
  readonly audio: AudioBuffer | null;
  /** The user's tempo, when the beats are the even grid it makes. */
  readonly tempoGiven: number | null;
}

/** Whether an analysis found a beat to dance to. */
export function hasBeat(a: TrackAnalysis): boolean {
  return a.tempoBpm !== null && a.beatsS.length >= 2;
}

function toMusic(a: TrackAnalysis, limits: Limits): SpecMusic | null {
  if (!hasBeat(a) || a.tempoBpm === null) return null;
  const fps = limits.music.onset_fps;
  try {
    return specMusicFromAnalysis(
      {
        tempo_bpm: a.tempoBpm,
        beats_s: a.beatsS,
        downbeats_s: a.downbeatsS,
        onset: { fps, values: a.onset },
      },
      { title: a.title },
      limits,
    );
  } catch (e) {
    if (e instanceof MusicError) return null;
    throw e;
  }
}

/** A track of a fresh analysis, with the uploaded file's audio. */
export function trackFromAnalysis(
  a: TrackAnalysis,
  audio: AudioBuffer | null,
  limits: Limits = LIMITS,
): Track {
  return { analysis: a, music: toMusic(a, limits), audio, tempoGiven: null };
}

/** An even beat grid at `bpm` from 0 over the track (within the spec's time range), every bar a downbeat. */
export function evenGrid(
  bpm: number,
  durationS: number,
  limits: Limits = LIMITS,
): { beats: number[]; downbeats: number[] } {
  const end = Math.min(durationS, limits.music.time_s.max);
  const beats: number[] = [];
  for (let k = 0; (k * 60) / bpm <= end && beats.length < limits.music.max_beats; k++)
    beats.push((k * 60) / bpm);
  return { beats, downbeats: beats.filter((_, i) => i % BEATS_PER_BAR === 0) };
}

/** The track with the user's tempo: its beats the even grid (its onset kept, for the accent channel). */
export function withTempo(track: Track, bpm: number, limits: Limits = LIMITS): Track | string {
  const { min, max } = limits.music.tempo_bpm;
  if (!Number.isFinite(bpm) || bpm < min || bpm > max)
    return `Give a tempo of ${min} to ${max} beats per minute.`;
  const grid = evenGrid(bpm, track.analysis.durationS, limits);
  const analysis: TrackAnalysis = {
    ...track.analysis,
    tempoBpm: bpm,
    beatsS: grid.beats,
    downbeatsS: grid.downbeats,
  };
  return { ...track, analysis, music: toMusic(analysis, limits), tempoGiven: bpm };
}

/** The track a share link carries: its beats and bars, no audio. */
export function trackFromSpecMusic(music: SpecMusic, limits: Limits = LIMITS): Track {
  const levels = limits.music.onset_levels;
  const fps = limits.music.onset_fps;
  const lastBeat = Math.max(0, ...music.beats, ...music.downbeats);
  const analysis: TrackAnalysis = {
    title: music.title ?? '',
    durationS: Math.max(music.onset.length / fps, lastBeat),
    tempoBpm: music.tempo_bpm,
    beatsS: music.beats,
    downbeatsS: music.downbeats,
    onset: music.onset.map((q) => q / levels),
    by: 'link',
  };
  return { analysis, music, audio: null, tempoGiven: null };
}
