// "Dance to music": the timeline cut on the track's bar lines. Pure; the studio applies the result as
// one undoable edit.
//
// Cutting: the seams between blocks sit on downbeats (bar lines). Each seam is the downbeat's time
// snapped to the duration grid (limits.json duration_s.step, 0.2 s) *as an absolute position*, so the
// rounding never accumulates: a seam is at most half a step (0.1 s, two frames at 20 fps) from its bar
// line, and each block's duration is a whole number of steps. Every block spans whole bars, a phrase
// of them: the largest power of two of bars whose typical length fits duration_s.max (8 s at 120 BPM
// = 4 bars; 5.3 s at 90 BPM = 2 bars); where bars are irregular the nearest count of bars whose
// snapped duration fits [min, max] is taken. The first block also holds the lead-in before
// the first bar line. The timeline ends on the last bar line that keeps within the track, the block
// limit and total_motion_s; a remainder shorter than duration_s.min is left without motion.

import { LIMITS, stepsPerSecond, type Limits } from '../core/limits';
import { addBlock, EMPTY_TIMELINE, randomSeed, setDuration, type Timeline } from '../timeline/timeline';
import { BEATS_PER_BAR } from './beatTracker';

export interface DanceCut {
  /** Block durations in seconds, each on the duration grid and within its limits. */
  readonly durations: readonly number[];
  /** Bars per block (the count of bar lines each block spans). */
  readonly bars: readonly number[];
}

/** The bar lines to cut on: the downbeats, or every BEATS_PER_BAR-th beat when there are none. */
export function barLines(beatsS: readonly number[], downbeatsS: readonly number[]): number[] {
  const lines = downbeatsS.length >= 2 ? [...downbeatsS] : beatsS.filter((_, i) => i % BEATS_PER_BAR === 0);
  return lines.filter((t) => Number.isFinite(t) && t >= 0).sort((a, b) => a - b);
}

function median(values: readonly number[]): number {
  const s = [...values].sort((a, b) => a - b);
  const h = s.length >> 1;
  return s.length % 2 ? s[h] : (s[h - 1] + s[h]) / 2;
}

/** Bars per block: the largest power of two whose length (at the typical bar) fits duration_s.max. */
export function phraseBars(barS: number, limits: Limits = LIMITS): number {
  let bars = 1;
  while (2 * bars * barS <= limits.duration_s.max) bars *= 2;
  return bars;
}

/** The cut of a track ending at `endS` whose bar lines are `lines` (seconds, ascending). */
export function cutOnBars(lines: readonly number[], endS: number, limits: Limits = LIMITS): DanceCut {
  const perSecond = stepsPerSecond(limits);
  const lo = Math.round(limits.duration_s.min * perSecond);
  const hi = Math.round(limits.duration_s.max * perSecond);
  const budget = Math.floor(Math.min(endS, limits.total_motion_s.max) * perSecond + 1e-9);
  // Bar lines as grid steps; one that snaps to 0 is the start itself.
  const steps = lines
    .map((t) => Math.round(t * perSecond))
    .filter((s, i, a) => s > 0 && s <= budget && s !== a[i - 1]);
  if (steps.length === 0) return { durations: [], bars: [] };
  const gaps = steps.slice(1).map((s, i) => s - steps[i]);
  const phrase = phraseBars(gaps.length > 0 ? median(gaps) / perSecond : steps[0] / perSecond, limits);
  const durations: number[] = [];
  const bars: number[] = [];
  let at = 0; // the current seam, in steps
  let next = 0; // index of the first bar line after it
  while (durations.length < limits.blocks.max && next < steps.length) {
    // The bar counts that give a duration within the limits, the phrase length first, then the nearest.
    const fits: number[] = [];
    for (let n = 1; next + n - 1 < steps.length; n++) {
      const d = steps[next + n - 1] - at;
      if (d > hi) break;
      if (d >= lo) fits.push(n);
    }
    if (fits.length === 0) break;
    const n = fits.reduce((best, c) => (Math.abs(c - phrase) < Math.abs(best - phrase) ? c : best));
    const end = steps[next + n - 1];
    durations.push((end - at) / perSecond);
    bars.push(n);
    at = end;
    next += n;
  }
  return { durations, bars };
}

/** A dance prompt for one of the card's dance styles, in the corpus captions' words. */
export function dancePrompt(style: string): string {
  if (style === 'neutral' || style === '') return 'a person dances to music';
  const words = style.replaceAll('-', ' ');
  if (style.endsWith('-dance')) return `a person does the ${words}`;
  return `a person dances ${words}`;
}

/** The styles to offer: the card's dance styles (manifest.vocabulary.dance_styles), most minutes first. */
export function danceStyles(manifest: Record<string, unknown> | null): string[] {
  const vocabulary = manifest?.['vocabulary'];
  if (typeof vocabulary !== 'object' || vocabulary === null) return [];
  const v = vocabulary as { dance_styles?: unknown; styles?: unknown };
  if (!Array.isArray(v.dance_styles)) return [];
  const styles = v.dance_styles.filter((s): s is string => typeof s === 'string');
  const minutes = (s: string): number => {
    const entry = (v.styles as Record<string, { minutes?: unknown }> | undefined)?.[s];
    return typeof entry?.minutes === 'number' ? entry.minutes : 0;
  };
  return styles.sort((a, b) => minutes(b) - minutes(a) || a.localeCompare(b));
}

/**
 * The timeline of a cut: one block per entry, the prompt of `styles[i % styles.length]` (one style, or
 * a cycle through several), durations as cut (they count as chosen: the suggestion network does not
 * move them off the bars), fresh seeds, the default transition.
 */
export function danceTimeline(
  cut: DanceCut,
  styles: readonly string[],
  random: () => number,
  limits: Limits = LIMITS,
): Timeline {
  let t = EMPTY_TIMELINE;
  cut.durations.forEach((d, i) => {
    const style = styles.length > 0 ? styles[i % styles.length] : '';
    t = addBlock(t, { prompt: dancePrompt(style), seed: randomSeed(random, limits) }, limits);
    t = setDuration(t, i, d, limits);
  });
  return t;
}
