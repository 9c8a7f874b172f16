import { describe, expect, it } from 'vitest';
import { LIMITS, stepsPerSecond } from '../core/limits';
import { barLines, cutOnBars, dancePrompt, danceStyles, danceTimeline, phraseBars } from './danceBlocks';

const STEP = LIMITS.duration_s.step;
const PER_SECOND = stepsPerSecond(LIMITS);

function grid(bpm: number, seconds: number, offsetS = 0): { beats: number[]; bars: number[] } {
  const beats: number[] = [];
  for (let t = offsetS; t <= seconds; t = offsetS + ((beats.length + 0) * 60) / bpm) beats.push(t);
  return { beats, bars: beats.filter((_, i) => i % 4 === 0) };
}

/** Every property the cut promises, for one track. */
function checkCut(bpm: number, seconds: number, offsetS: number): number[] {
  const { beats, bars } = grid(bpm, seconds, offsetS);
  const cut = cutOnBars(barLines(beats, bars), seconds);
  expect(cut.durations.length).toBeGreaterThan(0);
  expect(cut.durations.length).toBeLessThanOrEqual(LIMITS.blocks.max);
  let at = 0;
  let bar = bars.findIndex((b) => Math.round(b * PER_SECOND) > 0);
  cut.durations.forEach((d, i) => {
    expect(d).toBeGreaterThanOrEqual(LIMITS.duration_s.min);
    expect(d).toBeLessThanOrEqual(LIMITS.duration_s.max);
    expect(Math.abs(d * PER_SECOND - Math.round(d * PER_SECOND))).toBeLessThan(1e-9);
    at += d;
    bar += cut.bars[i];
    // the seam sits on the bar line that ends this block's whole bars, within half a grid step
    expect(Math.abs(at - bars[bar - 1])).toBeLessThanOrEqual(STEP / 2 + 1e-9);
  });
  expect(at).toBeLessThanOrEqual(Math.min(seconds, LIMITS.total_motion_s.max) + 1e-9);
  return cut.bars as number[];
}

describe('Dance to music cuts the timeline on bar lines', () => {
  it('120 BPM from 0: blocks of four bars, 8 s each', () => {
    const { beats, bars } = grid(120, 24);
    expect(cutOnBars(barLines(beats, bars), 24)).toEqual({ durations: [8, 8, 8], bars: [4, 4, 4] });
  });

  it('90 and 140 BPM, with and without a lead-in: whole bars on the grid, seams within 0.1 s of a bar line', () => {
    // the last bar before the end is a block of its own (2.7 s fits)
    expect(checkCut(90, 30, 0)).toEqual([2, 2, 2, 2, 2, 1]);
    expect(
      checkCut(140, 30, 0.37)
        .slice(0, -1)
        .every((n) => n === 4),
    ).toBe(true);
    checkCut(120, 30, 0.26);
    checkCut(300, 60, 0.1);
    checkCut(31, 100, 0.4);
  });

  it('stops at total_motion_s and at the block limit', () => {
    const { beats, bars } = grid(120, 300);
    const cut = cutOnBars(barLines(beats, bars), 300);
    expect(cut.durations.reduce((a, b) => a + b, 0)).toBeLessThanOrEqual(LIMITS.total_motion_s.max);
    const fast = grid(300, 300);
    expect(cutOnBars(barLines(fast.beats, fast.bars), 300).durations.length).toBe(LIMITS.blocks.max);
  });

  it('phrases are the largest power of two of bars that fits a block', () => {
    expect(phraseBars(2)).toBe(4);
    expect(phraseBars((60 / 90) * 4)).toBe(2);
    expect(phraseBars(8)).toBe(1);
  });

  it('falls back to every fourth beat without downbeats, and to nothing for a track shorter than a block', () => {
    const { beats } = grid(120, 20);
    expect(barLines(beats, [])).toEqual([0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20]);
    expect(cutOnBars([0, 0.5, 1], 1.5)).toEqual({ durations: [], bars: [] });
  });

  it('prompts come from the dance styles in the corpus captions words', () => {
    expect(dancePrompt('salsa')).toBe('a person dances salsa');
    expect(dancePrompt('lindy-hop')).toBe('a person dances lindy hop');
    expect(dancePrompt('chicken-dance')).toBe('a person does the chicken dance');
    expect(dancePrompt('neutral')).toBe('a person dances to music');
    const manifest = {
      vocabulary: {
        dance_styles: ['modern', 'salsa', 'lambada'],
        styles: { salsa: { minutes: 14.8 }, modern: { minutes: 3.9 }, lambada: { minutes: 0.3 } },
      },
    };
    expect(danceStyles(manifest)).toEqual(['salsa', 'modern', 'lambada']);
    expect(danceStyles({})).toEqual([]);
  });

  it('makes a timeline of the cut with the chosen style, durations as chosen', () => {
    const t = danceTimeline({ durations: [8, 6.4], bars: [4, 4] }, ['salsa'], () => 0.5);
    expect(t.blocks.map((b) => [b.prompt, b.durationS, b.durationSet])).toEqual([
      ['a person dances salsa', 8, true],
      ['a person dances salsa', 6.4, true],
    ]);
    expect(t.modes).toEqual([LIMITS.modes[0]]);
  });
});
