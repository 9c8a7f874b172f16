import { describe, expect, it } from 'vitest';
import { LIMITS } from '../core/limits';
import { validateSpec } from '../core/validator';
import { timelineProblems } from './problems';
import { restoreTimeline, STORAGE_KEY, TimelineStore, type KeyValueStorage } from './store';
import {
  addBlock,
  applySuggestion,
  deleteBlock,
  duplicateBlock,
  durationGrid,
  EMPTY_TIMELINE,
  firstChangedBlock,
  fromSpec,
  moveBlock,
  randomSeed,
  resetDuration,
  setDuration,
  setMode,
  setPrompt,
  setSeed,
  snapDuration,
  toSpec,
  type Timeline,
} from './timeline';

const { min, max } = LIMITS.duration_s;

function three(): Timeline {
  let t = EMPTY_TIMELINE;
  for (const [i, prompt] of ['walk forward', 'jump', 'sit down'].entries()) {
    t = addBlock(t, { prompt, seed: i + 1 });
  }
  return t;
}

class MemoryStorage implements KeyValueStorage {
  readonly map = new Map<string, string>();
  getItem(key: string): string | null {
    return this.map.get(key) ?? null;
  }
  setItem(key: string, value: string): void {
    this.map.set(key, value);
  }
}

describe('durations', () => {
  it('snap to the 0.2 s grid inside the allowed range', () => {
    expect(snapDuration(3.13)).toBe(3.2);
    expect(snapDuration(3.09)).toBe(3.0);
    expect(snapDuration(min - 5)).toBe(min);
    expect(snapDuration(max + 5)).toBe(max);
    expect(snapDuration(Number.NaN)).toBe(min);
    // Every snapped value passes the validator's step rule (no 2.2000000000000002).
    for (let d = min - 1; d < max + 1; d += 0.037) {
      const spec = toSpec(setDuration(addBlock(EMPTY_TIMELINE, { prompt: 'x', seed: 0 }), 0, d), 'm');
      expect(validateSpec(spec, LIMITS)).toEqual([]);
    }
  });

  it('has one grid point per duration class: 40 from 2.0 to 9.8 s', () => {
    const grid = durationGrid();
    expect(grid).toHaveLength(40);
    expect(grid[0]).toBe(min);
    expect(grid[grid.length - 1]).toBe(max);
  });

  it('follow the suggestion until the user sets one, and only for the prompt it was made for', () => {
    let t = addBlock(EMPTY_TIMELINE, { prompt: 'run', seed: 0 });
    const id = t.blocks[0].id;
    const probs = durationGrid().map(() => 1 / 40);
    t = applySuggestion(t, id, { prompt: 'run', seconds: 4.37, probs });
    expect(t.blocks[0].durationS).toBe(4.4);
    expect(t.blocks[0].suggestion?.probs).toHaveLength(40);
    // A late answer for a prompt the block no longer has changes nothing.
    expect(applySuggestion(t, id, { prompt: 'ru', seconds: 8, probs })).toBe(t);
    t = setDuration(t, 0, 6.5);
    expect(t.blocks[0].durationS).toBe(6.6);
    t = setPrompt(t, 0, 'run fast');
    t = applySuggestion(t, id, { prompt: 'run fast', seconds: 3, probs });
    expect(t.blocks[0].durationS).toBe(6.6); // the user's choice stands
    t = resetDuration(t, 0);
    expect(t.blocks[0].durationS).toBe(3);
    expect(t.blocks[0].durationSet).toBe(false);
  });
});

describe('timeline edits', () => {
  it('adds blocks with the default AMD seam between each pair', () => {
    const t = three();
    expect(t.blocks.map((b) => b.prompt)).toEqual(['walk forward', 'jump', 'sit down']);
    expect(t.modes).toEqual(['AMD', 'AMD']);
    expect(new Set(t.blocks.map((b) => b.id)).size).toBe(3);
    expect(validateSpec(toSpec(t, 'v1'), LIMITS)).toEqual([]);
  });

  it('stops at the block limit', () => {
    let t = EMPTY_TIMELINE;
    for (let i = 0; i < LIMITS.blocks.max + 3; i++) t = addBlock(t, { prompt: `p${i}`, seed: i });
    expect(t.blocks).toHaveLength(LIMITS.blocks.max);
    expect(duplicateBlock(t, 0)).toBe(t);
  });

  it('reorders blocks and keeps the seams at their positions', () => {
    const t = setMode(three(), 1, 'I');
    const moved = moveBlock(t, 0, 2);
    expect(moved.blocks.map((b) => b.prompt)).toEqual(['jump', 'sit down', 'walk forward']);
    expect(moved.modes).toEqual(['AMD', 'I']);
    expect(moveBlock(moved, 2, 0).blocks).toEqual(t.blocks);
    expect(moveBlock(t, 1, 1)).toBe(t);
    expect(moveBlock(t, 1, 99).blocks[2].prompt).toBe('jump'); // clamped
  });

  it('duplicates a block right after itself with a new id', () => {
    const t = duplicateBlock(three(), 1);
    expect(t.blocks.map((b) => b.prompt)).toEqual(['walk forward', 'jump', 'jump', 'sit down']);
    expect(t.blocks[2].seed).toBe(t.blocks[1].seed);
    expect(t.blocks[2].id).not.toBe(t.blocks[1].id);
    expect(t.modes).toHaveLength(3);
  });

  it('deletes a block with one of its seams', () => {
    const t = setMode(setMode(three(), 0, 'J'), 1, 'F');
    expect(deleteBlock(t, 0).modes).toEqual(['F']);
    expect(deleteBlock(t, 2).modes).toEqual(['J']);
    expect(deleteBlock(t, 1).modes).toEqual(['F']);
    expect(deleteBlock(deleteBlock(deleteBlock(t, 0), 0), 0)).toEqual(EMPTY_TIMELINE);
  });

  it('draws seeds over the whole allowed range', () => {
    expect(randomSeed(() => 0)).toBe(LIMITS.seed.min);
    expect(randomSeed(() => 1 - Number.EPSILON)).toBe(LIMITS.seed.max);
  });

  it('round-trips through a spec', () => {
    const t = setMode(three(), 0, 'F');
    const back = fromSpec(toSpec(t, 'v1'));
    expect(toSpec(back, 'v1')).toEqual(toSpec(t, 'v1'));
  });
});

describe('firstChangedBlock', () => {
  const base = toSpec(three(), 'v1');
  it('is 0 for a first generation or another model, null when nothing changed', () => {
    expect(firstChangedBlock(null, base)).toBe(0);
    expect(firstChangedBlock(base, { ...base, model: 'v2' })).toBe(0);
    expect(firstChangedBlock(base, structuredClone(base))).toBeNull();
  });
  it('is the re-rolled block, so the blocks before it are kept', () => {
    const t = setSeed(three(), 1, 99);
    expect(firstChangedBlock(base, toSpec(t, 'v1'))).toBe(1);
    expect(firstChangedBlock(base, toSpec(setPrompt(three(), 2, 'wave'), 'v1'))).toBe(2);
  });
  it('starts at the block before a changed seam, and before a J seam', () => {
    expect(firstChangedBlock(base, toSpec(setMode(three(), 1, 'I'), 'v1'))).toBe(1);
    const joined = toSpec(setMode(three(), 0, 'J'), 'v1');
    expect(
      firstChangedBlock(joined, {
        ...joined,
        blocks: joined.blocks.map((b, i) => (i === 1 ? { ...b, seed: 5 } : b)),
      }),
    ).toBe(0);
  });
  it('handles blocks added or removed at the end', () => {
    const four = toSpec(addBlock(three(), { prompt: 'wave', seed: 7 }), 'v1');
    expect(firstChangedBlock(base, four)).toBe(3);
    expect(firstChangedBlock(four, base)).toBe(2);
  });
});

describe('TimelineStore', () => {
  it('undoes and redoes edits, one step per typing burst', () => {
    let clock = 0;
    const store = new TimelineStore(EMPTY_TIMELINE, null, () => clock);
    store.apply((t) => addBlock(t, { seed: 1 }));
    for (const text of ['w', 'wa', 'wal', 'walk']) {
      clock += 100;
      store.apply((t) => setPrompt(t, 0, text), 'prompt:1');
    }
    clock += 5000;
    store.apply((t) => setPrompt(t, 0, 'walk on'), 'prompt:1'); // a later burst: a step of its own
    expect(store.timeline.blocks[0].prompt).toBe('walk on');
    store.undo();
    expect(store.timeline.blocks[0].prompt).toBe('walk');
    store.undo();
    expect(store.timeline.blocks[0].prompt).toBe('');
    expect(store.getSnapshot().canUndo).toBe(true);
    store.undo();
    expect(store.timeline).toEqual(EMPTY_TIMELINE);
    expect(store.getSnapshot().canUndo).toBe(false);
    store.redo();
    store.redo();
    expect(store.timeline.blocks[0].prompt).toBe('walk');
    // A new edit drops the redo steps.
    store.apply((t) => setSeed(t, 0, 3));
    expect(store.getSnapshot().canRedo).toBe(false);
  });

  it('notifies subscribers, and records nothing for an edit that changes nothing', () => {
    const store = new TimelineStore();
    let calls = 0;
    store.subscribe(() => (calls += 1));
    store.apply((t) => deleteBlock(t, 0));
    expect(calls).toBe(0);
    expect(store.getSnapshot().canUndo).toBe(false);
    store.apply((t) => addBlock(t, { seed: 1 }));
    expect(calls).toBe(1);
  });

  it('amends without an undo step (the network suggestion)', () => {
    const store = new TimelineStore();
    store.apply((t) => addBlock(t, { prompt: 'run', seed: 1 }));
    const id = store.timeline.blocks[0].id;
    store.amend((t) => applySuggestion(t, id, { prompt: 'run', seconds: 3, probs: [] }));
    expect(store.timeline.blocks[0].durationS).toBe(3);
    store.undo();
    expect(store.timeline).toEqual(EMPTY_TIMELINE);
  });

  it('survives a reload through storage', () => {
    const storage = new MemoryStorage();
    const store = new TimelineStore(EMPTY_TIMELINE, storage);
    store.apply(() => setMode(three(), 1, 'F'));
    const restored = restoreTimeline(storage);
    expect(restored).toEqual({ ok: true, timeline: store.timeline });
  });

  it('restores a corrupt store as an empty timeline with a message, never an exception', () => {
    expect(restoreTimeline(new MemoryStorage())).toEqual({ ok: true, timeline: EMPTY_TIMELINE });
    const good = JSON.stringify({ version: 1, ...three() });
    const cases = [
      '{not json',
      'null',
      '[]',
      JSON.stringify({ version: 99, blocks: [], modes: [] }),
      JSON.stringify({ version: 1, blocks: {}, modes: [] }),
      good.replace('"seed":1', '"seed":"1"'),
      good.replace('"prompt":"jump"', '"prompt":7'),
      good.replace('"durationS":6', '"durationS":null'),
      good.replace(/"modes":\[[^\]]*\]/, '"modes":["AMD"]'),
      good.replace(/"id":2/, '"id":1'),
      good.replace('"suggestion":null', '"suggestion":{"prompt":"x","seconds":1,"probs":["a"]}'),
    ];
    for (const raw of cases) {
      const storage = new MemoryStorage();
      storage.setItem(STORAGE_KEY, raw);
      const restored = restoreTimeline(storage);
      expect(restored.ok, raw).toBe(false);
      expect(restored.timeline).toEqual(EMPTY_TIMELINE);
      if (!restored.ok) expect(restored.message).toMatch(/could not be read/);
    }
    const throwing: KeyValueStorage = {
      getItem: () => {
        throw new Error('SecurityError');
      },
      setItem: () => undefined,
    };
    expect(restoreTimeline(throwing).ok).toBe(false);
    // The checks above really differ from the good file.
    const storage = new MemoryStorage();
    storage.setItem(STORAGE_KEY, good);
    expect(restoreTimeline(storage).ok).toBe(true);
  });

  it('keeps a saved prompt that breaks a limit, with its message, and replaces an unknown mode', () => {
    const storage = new MemoryStorage();
    const long = 'x'.repeat(LIMITS.prompt.max_code_points + 1);
    const t = setPrompt(three(), 1, long);
    storage.setItem(STORAGE_KEY, JSON.stringify({ version: 1, ...t, modes: ['X', 'I'] }));
    const restored = restoreTimeline(storage);
    expect(restored.ok).toBe(true);
    expect(restored.timeline.blocks[1].prompt).toBe(long);
    expect(restored.timeline.modes).toEqual(['AMD', 'I']);
    const problems = timelineProblems(restored.timeline, 'v1');
    expect(problems.ok).toBe(false);
    expect(problems.blocks[1].prompt).toMatch(/at most \d+ characters/);
    expect(problems.blocks[0]).toEqual({});
  });

  it('does not crash when storage refuses to save', () => {
    const full: KeyValueStorage = {
      getItem: () => null,
      setItem: () => {
        throw new Error('QuotaExceededError');
      },
    };
    const store = new TimelineStore(EMPTY_TIMELINE, full);
    store.apply((t) => addBlock(t, { seed: 1 }));
    expect(store.timeline.blocks).toHaveLength(1);
  });
});

describe('timelineProblems', () => {
  it('puts each message next to its cause', () => {
    let t = three();
    t = setPrompt(t, 0, '   ');
    t = setPrompt(t, 2, 'tab\there');
    t = setSeed(t, 1, LIMITS.seed.max + 1);
    t = setMode(t, 1, 'X');
    const p = timelineProblems(t, 'v1');
    expect(p.ok).toBe(false);
    expect(p.blocks[0].prompt).toMatch(/^Write a prompt/);
    expect(p.blocks[1].seed).toMatch(/^Seeds go from 0 to/);
    expect(p.blocks[2].prompt).toMatch(/control character/);
    expect(p.seams).toEqual([undefined, expect.stringMatching(/^Choose a transition: AMD, J, I, F/)]);
    expect(p.timeline).toBeNull();
    expect(timelineProblems(EMPTY_TIMELINE, 'v1').timeline).toMatch(/Add a prompt/);
  });

  it('flags a timeline that is too long in total, as a whole', () => {
    let t = EMPTY_TIMELINE;
    for (let i = 0; i < LIMITS.blocks.max; i++)
      t = setDuration(addBlock(t, { prompt: 'walk', seed: i }), i, max);
    const p = timelineProblems(t, 'v1');
    expect(p.timeline).toMatch(/add up to more than \d+ s/);
    expect(p.blocks.every((b) => Object.keys(b).length === 0)).toBe(true);
  });
});
