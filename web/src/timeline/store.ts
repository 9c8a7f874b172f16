// The timeline the studio edits: the present value, undo/redo history, and local-storage persistence.
// React reads it through `subscribe`/`getSnapshot` (useSyncExternalStore). Edits are the pure
// functions of `timeline.ts`; this class only decides what becomes an undo step.
//
// Typing into a prompt is one undo step per burst, not per key: consecutive edits with the same
// `coalesce` key within COALESCE_MS replace the last step instead of adding one.

import { LIMITS, type Limits } from '../core/limits';
import { EMPTY_TIMELINE, type Block, type DurationSuggestion, type Timeline } from './timeline';

const COALESCE_MS = 1000;
const HISTORY_STEPS = 100; // undo depth; older steps are dropped
export const STORAGE_KEY = 'amd-studio.timeline';
const STORAGE_VERSION = 1;

/** The part of Web Storage the store uses (localStorage in the page, a Map in tests). */
export interface KeyValueStorage {
  getItem(key: string): string | null;
  setItem(key: string, value: string): void;
}

export interface TimelineSnapshot {
  readonly timeline: Timeline;
  readonly canUndo: boolean;
  readonly canRedo: boolean;
}

type Listener = () => void;

export class TimelineStore {
  private past: Timeline[] = [];
  private future: Timeline[] = [];
  private lastKey: string | null = null;
  private lastAt = 0;
  private snapshot: TimelineSnapshot;
  private readonly listeners = new Set<Listener>();

  constructor(
    initial: Timeline = EMPTY_TIMELINE,
    private readonly storage: KeyValueStorage | null = null,
    private readonly now: () => number = Date.now,
  ) {
    this.snapshot = { timeline: initial, canUndo: false, canRedo: false };
  }

  get timeline(): Timeline {
    return this.snapshot.timeline;
  }

  readonly getSnapshot = (): TimelineSnapshot => this.snapshot;

  readonly subscribe = (listener: Listener): (() => void) => {
    this.listeners.add(listener);
    return () => this.listeners.delete(listener);
  };

  /**
   * Applies `edit` as one undo step (or merges it into the last one, see `coalesce`). An edit that
   * returns its input unchanged records nothing.
   */
  apply(edit: (t: Timeline) => Timeline, coalesce: string | null = null): void {
    const prev = this.snapshot.timeline;
    const next = edit(prev);
    if (next === prev) return;
    const at = this.now();
    const merge = coalesce !== null && coalesce === this.lastKey && at - this.lastAt < COALESCE_MS;
    if (!merge) {
      this.past.push(prev);
      if (this.past.length > HISTORY_STEPS) this.past.shift();
    }
    this.future = [];
    this.lastKey = coalesce;
    this.lastAt = at;
    this.commit(next);
  }

  /**
   * Changes the present without an undo step: for what the app learns rather than what the user did
   * (the duration network's suggestion). Undo then returns to the state before the user's last edit.
   */
  amend(edit: (t: Timeline) => Timeline): void {
    const next = edit(this.snapshot.timeline);
    if (next !== this.snapshot.timeline) this.commit(next);
  }

  /** Replaces the whole timeline (a shared link, a stored clip) as one undo step. */
  replace(t: Timeline): void {
    this.apply(() => t);
  }

  undo(): void {
    const prev = this.past.pop();
    if (prev === undefined) return;
    this.future.push(this.snapshot.timeline);
    this.lastKey = null;
    this.commit(prev);
  }

  redo(): void {
    const next = this.future.pop();
    if (next === undefined) return;
    this.past.push(this.snapshot.timeline);
    this.lastKey = null;
    this.commit(next);
  }

  private commit(timeline: Timeline): void {
    this.snapshot = { timeline, canUndo: this.past.length > 0, canRedo: this.future.length > 0 };
    this.save(timeline);
    for (const listener of this.listeners) listener();
  }

  private save(timeline: Timeline): void {
    if (this.storage === null) return;
    try {
      this.storage.setItem(STORAGE_KEY, JSON.stringify({ version: STORAGE_VERSION, ...timeline }));
    } catch {
      // Full or disabled storage (private mode): the timeline still works, it just won't survive a reload.
    }
  }
}

export type Restored =
  | { readonly ok: true; readonly timeline: Timeline }
  | { readonly ok: false; readonly timeline: Timeline; readonly message: string };

function isRecord(v: unknown): v is Record<string, unknown> {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

function readSuggestion(v: unknown): DurationSuggestion | null | undefined {
  if (v === null) return null;
  if (!isRecord(v)) return undefined;
  const { prompt, seconds, probs } = v;
  if (typeof prompt !== 'string' || typeof seconds !== 'number' || !Number.isFinite(seconds))
    return undefined;
  if (!Array.isArray(probs) || !probs.every((p) => typeof p === 'number' && Number.isFinite(p))) {
    return undefined;
  }
  return { prompt, seconds, probs: probs as number[] };
}

function readBlock(v: unknown): Block | undefined {
  if (!isRecord(v)) return undefined;
  const { id, prompt, durationS, seed, durationSet } = v;
  if (!Number.isSafeInteger(id) || typeof prompt !== 'string' || typeof durationSet !== 'boolean') {
    return undefined;
  }
  if (typeof durationS !== 'number' || !Number.isFinite(durationS) || !Number.isSafeInteger(seed)) {
    return undefined;
  }
  const suggestion = readSuggestion(v['suggestion']);
  if (suggestion === undefined) return undefined;
  return { id: id as number, prompt, durationS, seed: seed as number, durationSet, suggestion };
}

/**
 * The timeline saved in `storage`, checked for its shape (not for the limits: a saved prompt that is
 * too long is the user's work and comes back with its inline message). Nothing saved: the empty
 * timeline. Anything unreadable: the empty timeline and a message; never an exception.
 */
export function restoreTimeline(storage: KeyValueStorage | null, limits: Limits = LIMITS): Restored {
  const corrupt = (why: string): Restored => ({
    ok: false,
    timeline: EMPTY_TIMELINE,
    message: `The timeline saved in this browser could not be read (${why}); starting with an empty one.`,
  });
  let raw: string | null;
  try {
    raw = storage === null ? null : storage.getItem(STORAGE_KEY);
  } catch {
    return corrupt('storage is not accessible');
  }
  if (raw === null) return { ok: true, timeline: EMPTY_TIMELINE };
  let doc: unknown;
  try {
    doc = JSON.parse(raw);
  } catch {
    return corrupt('not JSON');
  }
  if (!isRecord(doc) || doc['version'] !== STORAGE_VERSION) return corrupt('unknown format');
  const { blocks: rawBlocks, modes: rawModes } = doc;
  if (!Array.isArray(rawBlocks) || !Array.isArray(rawModes)) return corrupt('unknown format');
  const blocks = rawBlocks.map(readBlock);
  if (!blocks.every((b) => b !== undefined)) return corrupt('a block is malformed');
  if (new Set(blocks.map((b) => b.id)).size !== blocks.length) return corrupt('duplicate block ids');
  const modes = rawModes as unknown[];
  if (modes.length !== Math.max(blocks.length - 1, 0) || !modes.every((m) => typeof m === 'string')) {
    return corrupt('the transitions do not match the blocks');
  }
  // A mode this studio does not know cannot be shown in its menu; the seam falls back to the default.
  const known = modes.map((m) => (limits.modes.includes(m) ? m : limits.modes[0]));
  return { ok: true, timeline: { blocks, modes: known } };
}
