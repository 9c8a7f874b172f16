// The prompt timeline as a plain value and the edits a user makes to it. Pure: every edit returns a new
// timeline and leaves its input alone, so undo/redo (`store.ts`) is a list of values. React renders it,
// `toSpec` turns it into the generation spec that `core/validator.ts` checks and the model consumes.
//
// Seams are positions, not block properties: `modes[j]` is the transition between blocks j and j + 1,
// and stays between the same two positions when blocks are reordered (a user who asked for an I seam
// "after the second block" keeps it there).

import { LIMITS, stepsPerSecond, type Limits } from '../core/limits';
import type { SpecMusic } from '../core/music';
import { SPEC_VERSION } from '../core/validator';

/** What the duration network said for one prompt: its argmax and its distribution over the grid. */
export interface DurationSuggestion {
  /** The prompt it was computed for; a suggestion for an older prompt is stale. */
  readonly prompt: string;
  readonly seconds: number;
  /** One probability per duration step from `duration_s.min` (the network's classes). */
  readonly probs: readonly number[];
}

export interface Block {
  /** Stable across edits and reorders (React keys, drag and drop); unique within a timeline. */
  readonly id: number;
  readonly prompt: string;
  readonly durationS: number;
  readonly seed: number;
  /** The user chose the duration: a new suggestion no longer moves it. */
  readonly durationSet: boolean;
  readonly suggestion: DurationSuggestion | null;
}

export interface Timeline {
  readonly blocks: readonly Block[];
  /** One per seam: blocks.length - 1 entries, each one of `limits.modes`. */
  readonly modes: readonly string[];
}

/** The spec of `core/validator.ts` (the generation contract), as sent to the model or the server. */
export interface Spec {
  version: number;
  model: string;
  blocks: { prompt: string; duration_s: number; seed: number }[];
  modes: string[];
  /** The track the timeline dances to (its analysis, not its audio); absent: no music. */
  music?: SpecMusic;
}

export const EMPTY_TIMELINE: Timeline = { blocks: [], modes: [] };

/** The default transition: the first mode of limits.json ("AMD"). */
export function defaultMode(limits: Limits = LIMITS): string {
  return limits.modes[0];
}

/** `seconds` on the duration grid: rounded to the nearest step and clamped to the allowed range. */
export function snapDuration(seconds: number, limits: Limits = LIMITS): number {
  const perSecond = stepsPerSecond(limits);
  const lo = Math.round(limits.duration_s.min * perSecond);
  const hi = Math.round(limits.duration_s.max * perSecond);
  const steps = Number.isFinite(seconds) ? Math.round(seconds * perSecond) : lo;
  // Dividing whole steps gives the shortest decimal (2.2, not 2.2000000000000002).
  return Math.min(Math.max(steps, lo), hi) / perSecond;
}

/** The grid's durations, shortest first: where the band's probabilities sit. */
export function durationGrid(limits: Limits = LIMITS): number[] {
  const perSecond = stepsPerSecond(limits);
  const lo = Math.round(limits.duration_s.min * perSecond);
  const hi = Math.round(limits.duration_s.max * perSecond);
  return Array.from({ length: hi - lo + 1 }, (_, i) => (lo + i) / perSecond);
}

/** A duration before the network has answered: the middle of the range. */
export function initialDuration(limits: Limits = LIMITS): number {
  return snapDuration((limits.duration_s.min + limits.duration_s.max) / 2, limits);
}

/** A uniformly random seed in the allowed range; `random` returns [0, 1) as Math.random does. */
export function randomSeed(random: () => number, limits: Limits = LIMITS): number {
  const span = limits.seed.max - limits.seed.min + 1;
  return limits.seed.min + Math.floor(random() * span);
}

function nextId(t: Timeline): number {
  return t.blocks.reduce((m, b) => Math.max(m, b.id), 0) + 1;
}

function updateBlock(t: Timeline, index: number, change: (b: Block) => Block): Timeline {
  if (index < 0 || index >= t.blocks.length) return t;
  const blocks = t.blocks.slice();
  blocks[index] = change(blocks[index]);
  return { ...t, blocks };
}

/** Whether another block may be added within the block limit. */
export function canAdd(t: Timeline, limits: Limits = LIMITS): boolean {
  return t.blocks.length < limits.blocks.max;
}

/** Appends a block (or inserts it at `at`); the new seam gets the default mode. */
export function addBlock(
  t: Timeline,
  init: { prompt?: string; seed: number; at?: number },
  limits: Limits = LIMITS,
): Timeline {
  if (!canAdd(t, limits)) return t;
  const at = Math.min(Math.max(init.at ?? t.blocks.length, 0), t.blocks.length);
  const block: Block = {
    id: nextId(t),
    prompt: init.prompt ?? '',
    durationS: initialDuration(limits),
    seed: init.seed,
    durationSet: false,
    suggestion: null,
  };
  const blocks = [...t.blocks.slice(0, at), block, ...t.blocks.slice(at)];
  const modes = t.blocks.length === 0 ? [] : [...t.modes];
  if (t.blocks.length > 0) modes.splice(Math.min(at, modes.length), 0, defaultMode(limits));
  return { blocks, modes };
}

/** A copy of block `index` right after it (same prompt, duration and seed: the same motion). */
export function duplicateBlock(t: Timeline, index: number, limits: Limits = LIMITS): Timeline {
  if (!canAdd(t, limits) || index < 0 || index >= t.blocks.length) return t;
  const copy: Block = { ...t.blocks[index], id: nextId(t) };
  const blocks = [...t.blocks.slice(0, index + 1), copy, ...t.blocks.slice(index + 1)];
  const modes = [...t.modes];
  modes.splice(index, 0, defaultMode(limits));
  return { blocks, modes };
}

/** Removes block `index` and one of its seams (the one before it, or after it for the first block). */
export function deleteBlock(t: Timeline, index: number): Timeline {
  if (index < 0 || index >= t.blocks.length) return t;
  const blocks = t.blocks.filter((_, i) => i !== index);
  const modes = [...t.modes];
  if (modes.length > 0) modes.splice(Math.max(index - 1, 0), 1);
  return { blocks, modes };
}

/** Moves block `from` to position `to` (both indices into the current order); seams stay in place. */
export function moveBlock(t: Timeline, from: number, to: number): Timeline {
  const n = t.blocks.length;
  if (from < 0 || from >= n) return t;
  const target = Math.min(Math.max(to, 0), n - 1);
  if (target === from) return t;
  const blocks = t.blocks.slice();
  const [moved] = blocks.splice(from, 1);
  blocks.splice(target, 0, moved);
  return { ...t, blocks };
}

export function setPrompt(t: Timeline, index: number, prompt: string): Timeline {
  return updateBlock(t, index, (b) => ({ ...b, prompt }));
}

/** The user's duration, snapped to the grid; from now on suggestions leave it alone. */
export function setDuration(t: Timeline, index: number, seconds: number, limits: Limits = LIMITS): Timeline {
  return updateBlock(t, index, (b) => ({
    ...b,
    durationS: snapDuration(seconds, limits),
    durationSet: true,
  }));
}

/** Back to the network's suggestion (when there is one) and to following it. */
export function resetDuration(t: Timeline, index: number, limits: Limits = LIMITS): Timeline {
  return updateBlock(t, index, (b) => ({
    ...b,
    durationSet: false,
    durationS: b.suggestion !== null ? snapDuration(b.suggestion.seconds, limits) : b.durationS,
  }));
}

export function setSeed(t: Timeline, index: number, seed: number): Timeline {
  return updateBlock(t, index, (b) => ({ ...b, seed }));
}

export function setMode(t: Timeline, seam: number, mode: string): Timeline {
  if (seam < 0 || seam >= t.modes.length) return t;
  const modes = t.modes.slice();
  modes[seam] = mode;
  return { ...t, modes };
}

/**
 * Records the network's suggestion for block `id` if the block still has that prompt, and moves the
 * duration to it unless the user set one. Keyed by id, not index: the answer may arrive after a reorder.
 */
export function applySuggestion(
  t: Timeline,
  id: number,
  suggestion: DurationSuggestion,
  limits: Limits = LIMITS,
): Timeline {
  const index = t.blocks.findIndex((b) => b.id === id);
  if (index < 0 || t.blocks[index].prompt !== suggestion.prompt) return t;
  return updateBlock(t, index, (b) => ({
    ...b,
    suggestion,
    durationS: b.durationSet ? b.durationS : snapDuration(suggestion.seconds, limits),
  }));
}

/** The generation spec for `model` (the model version the clip is made with). */
export function toSpec(t: Timeline, model: string): Spec {
  return {
    version: SPEC_VERSION,
    model,
    blocks: t.blocks.map((b) => ({ prompt: b.prompt, duration_s: b.durationS, seed: b.seed })),
    modes: [...t.modes],
  };
}

/** A timeline holding `spec`'s blocks (a shared link, a stored clip); durations count as chosen. */
export function fromSpec(spec: Spec): Timeline {
  return {
    blocks: spec.blocks.map((b, i) => ({
      id: i + 1,
      prompt: b.prompt,
      durationS: b.duration_s,
      seed: b.seed,
      durationSet: true,
      suggestion: null,
    })),
    modes: [...spec.modes],
  };
}

/** The mode whose seam blend leaves the earlier block bit-identical (the contract's AMD). */
const ONE_SIDED_MODE = 'AMD';

function sameBlock(a: Spec['blocks'][number], b: Spec['blocks'][number]): boolean {
  return a.prompt === b.prompt && a.duration_s === b.duration_s && a.seed === b.seed;
}

/**
 * The first block that must be generated again when `next` replaces the clip made from `prev`, or
 * null when nothing changed. A changed block k regenerates k and after; a changed seam j (between
 * blocks j and j + 1) regenerates from j when I, F or J is involved (they edit both sides of it)
 * and from j + 1 between AMD and AMD (or a new seam of AMD); a J seam ties its two
 * blocks into one generation, so the start moves back over J seams. `prev` null: everything.
 */
export function firstChangedBlock(prev: Spec | null, next: Spec): number | null {
  // Another track (or none) feeds every block's music slot: everything is generated again.
  if (prev === null || prev.model !== next.model) return 0;
  if (JSON.stringify(prev.music ?? null) !== JSON.stringify(next.music ?? null)) return 0;
  let first: number | null = null;
  const n = Math.max(prev.blocks.length, next.blocks.length);
  for (let k = 0; k < n; k++) {
    const a = prev.blocks.at(k);
    const b = next.blocks.at(k);
    const was = k > 0 ? prev.modes.at(k - 1) : undefined;
    const now = k > 0 ? next.modes.at(k - 1) : undefined;
    if (was !== now) {
      // AMD's seam blend touches only the later block's head; every other mode edits both sides.
      first = [was, now].some((m) => m !== undefined && m !== ONE_SIDED_MODE) ? k - 1 : k;
      break;
    }
    if (a === undefined || b === undefined || !sameBlock(a, b)) {
      first = k;
      break;
    }
  }
  if (first === null) return null;
  if (first >= next.blocks.length) {
    // Only blocks were removed from the end: the kept ones are unchanged, but the clip is shorter.
    first = Math.max(next.blocks.length - 1, 0);
  }
  while (first > 0 && next.modes[first - 1] === 'J') first -= 1;
  return first;
}

/** Frames of each block in the clip: round(duration_s × fps) (the contract's rule). */
export function blockFrames(spec: Spec, fps: number): number[] {
  return spec.blocks.map((b) => Math.round(b.duration_s * fps));
}
