import { describe, expect, it } from 'vitest';
import { LIMITS } from '../core/limits';
import { validateSpec } from '../core/validator';
import { firstChangedBlock, type Spec } from '../timeline/timeline';
import type { TrackAnalysis } from './analyzeTrack';
import { evenGrid, hasBeat, trackFromAnalysis, trackFromSpecMusic, withTempo } from './track';

const ANALYSIS: TrackAnalysis = {
  title: 'song.wav',
  durationS: 10,
  tempoBpm: 120,
  beatsS: [0, 0.5, 1.0004, 1.5],
  downbeatsS: [0],
  onset: [0.5, 1, 0, 0.25],
  by: 'server',
};

const spec = (music: unknown): unknown => ({
  version: 1,
  model: 'm',
  blocks: [{ prompt: 'a person dances salsa', duration_s: 8, seed: 1 }],
  modes: [],
  music,
});

describe('the studio track', () => {
  it("carries the contract's music (times to 1 ms, onset quantised), valid for the validator", () => {
    const t = trackFromAnalysis(ANALYSIS, null);
    expect(t.music).toEqual({
      title: 'song.wav',
      tempo_bpm: 120,
      beats: [0, 0.5, 1, 1.5],
      downbeats: [0],
      onset: [50, 100, 0, 25],
    });
    expect(validateSpec(spec(t.music), LIMITS)).toEqual([]);
  });

  it('has no music without a beat until the user gives a tempo, then an even grid', () => {
    const none = trackFromAnalysis({ ...ANALYSIS, tempoBpm: null, beatsS: [], downbeatsS: [] }, null);
    expect(hasBeat(none.analysis)).toBe(false);
    expect(none.music).toBeNull();
    expect(withTempo(none, LIMITS.music.tempo_bpm.max + 1)).toMatch(/tempo of/);
    const given = withTempo(none, 90);
    if (typeof given === 'string') throw new Error(given);
    expect(given.tempoGiven).toBe(90);
    expect(given.music?.beats.slice(0, 3)).toEqual([0, 0.667, 1.333]);
    expect(given.music?.downbeats.slice(0, 2)).toEqual([0, 2.667]);
    expect(validateSpec(spec(given.music), LIMITS)).toEqual([]);
  });

  it('keeps an even grid within the spec time range', () => {
    const { beats, downbeats } = evenGrid(120, 1000);
    expect(beats.at(-1)).toBeLessThanOrEqual(LIMITS.music.time_s.max);
    expect(beats.length).toBeLessThanOrEqual(LIMITS.music.max_beats);
    expect(downbeats).toEqual(beats.filter((_, i) => i % 4 === 0));
  });

  it('a link track shows the same beats and onset, without audio, and gives back the same music', () => {
    const t = trackFromAnalysis(ANALYSIS, null);
    if (t.music === null) throw new Error('no music');
    const linked = trackFromSpecMusic(t.music);
    expect(linked.audio).toBeNull();
    expect(linked.analysis.by).toBe('link');
    expect(linked.analysis.beatsS).toEqual(t.music.beats);
    expect(linked.analysis.onset).toEqual([0.5, 1, 0, 0.25]);
    expect(linked.music).toEqual(t.music);
  });

  it('another track, or none, regenerates the timeline from its first block', () => {
    const t = trackFromAnalysis(ANALYSIS, null);
    if (t.music === null) throw new Error('no music');
    const plain = spec(undefined) as Spec;
    delete plain.music;
    const dancing: Spec = { ...plain, music: t.music };
    expect(firstChangedBlock(plain, { ...plain })).toBeNull();
    expect(firstChangedBlock(dancing, { ...dancing, music: { ...t.music } })).toBeNull();
    expect(firstChangedBlock(plain, dancing)).toBe(0);
    expect(firstChangedBlock(dancing, plain)).toBe(0);
    expect(firstChangedBlock(dancing, { ...dancing, music: { ...t.music, tempo_bpm: 121 } })).toBe(0);
  });
});
