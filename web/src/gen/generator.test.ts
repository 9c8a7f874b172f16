/// <reference lib="dom" />
/// <reference types="vite/client" />
// DOM types for the facade under test (this file is type-checked with the Node config of the tests).
// The facade over the worker, with a scripted stand-in for the worker (the real one runs in a browser;
// e2e/tests/generation.spec.ts drives it there): request ids, progress, streamed segments, load retry,
// cancel, timing.
import { describe, expect, it } from 'vitest';
import { createGenerator } from './generator';
import type { FromWorker, ToWorker } from './protocol';
import { GenerationError, type Clip, type TimelineSpec } from './types';

const spec: TimelineSpec = {
  version: 1,
  model: 'v1',
  blocks: [
    { prompt: 'walk', duration_s: 2.0, seed: 1 },
    { prompt: 'run', duration_s: 2.0, seed: 2 },
  ],
  modes: ['AMD'],
};

function clip(frames: number): Clip {
  return {
    fps: 20,
    frames,
    joints: new Float32Array(frames * 66),
    features: new Float32Array(frames * 263),
    segments: [],
  };
}

/** A worker whose answers the test scripts: `reply(msg)` returns the messages to send back. */
class ScriptedWorker {
  onmessage: ((e: MessageEvent<FromWorker>) => void) | null = null;
  onerror: ((e: ErrorEvent) => void) | null = null;
  readonly received: ToWorker[] = [];
  constructor(private readonly reply: (msg: ToWorker, n: number) => FromWorker[]) {}
  postMessage(msg: ToWorker): void {
    this.received.push(msg);
    const out = this.reply(msg, this.received.filter((m) => m.type === msg.type).length);
    setTimeout(() => {
      for (const m of out) this.onmessage?.({ data: m } as MessageEvent<FromWorker>);
    }, 1);
  }
  terminate(): void {}
}

const info = {
  version: 'v1',
  manifest: {},
  sampling: { steps: 10, eta: 0, w: 2.5, variant: 'ddim' as const },
  maxFrames: 196,
  fps: 20,
};

function generator(reply: (msg: ToWorker, n: number) => FromWorker[]) {
  const worker = new ScriptedWorker(reply);
  const g = createGenerator({
    base: 'http://h/',
    threads: 2,
    createWorker: () => worker as unknown as Worker, // the parts the facade uses
  });
  return { g, worker };
}

describe('createGenerator (browser backend)', () => {
  it('a failed load is retried by calling load again; progress reaches the caller', async () => {
    const { g, worker } = generator((msg, n) => {
      if (msg.type !== 'load') return [];
      if (n === 1) {
        return [
          {
            type: 'error',
            id: msg.id,
            error: { code: 'model_unavailable', message: '404', backend: 'browser', file: 'stats.json' },
          },
        ];
      }
      return [
        {
          type: 'progress',
          id: msg.id,
          load: { file: 'stats.json', loadedMB: 1, totalMB: 2, fromCache: false },
        },
        { type: 'done', id: msg.id, result: { info, threads: 2 } },
      ];
    });
    const failure = await g.load().catch((e: unknown) => e);
    expect(failure).toBeInstanceOf(GenerationError);
    expect((failure as GenerationError).retryable).toBe(true);
    expect((failure as GenerationError).file).toBe('stats.json');
    const seen: number[] = [];
    await expect(g.load((p) => seen.push(p.loadedMB))).resolves.toEqual(info);
    expect(seen).toEqual([1]);
    expect(worker.received.filter((m) => m.type === 'load')).toHaveLength(2);
    expect(worker.received[0]).toMatchObject({ base: 'http://h/', ortBase: 'http://h/ort/', threads: 2 });
  });

  it('streams segments, then resolves to the clip with the status line figures', async () => {
    const { g, worker } = generator((msg) => {
      if (msg.type === 'load') return [{ type: 'done', id: msg.id, result: { info, threads: 2 } }];
      if (msg.type !== 'generate') return [];
      return [
        { type: 'progress', id: msg.id, gen: { block: 0, kind: 'unit', step: 1, steps: 10 } },
        { type: 'segment', id: msg.id, event: { blocks: [0, 0], clip: clip(40), finalFrames: 40 } },
        {
          type: 'done',
          id: msg.id,
          result: { clip: clip(80), reuseId: 7, perSegmentS: [0.1, 0.2], reusedUnits: 0 },
        },
      ];
    });
    const segments: number[] = [];
    const first = await g.generate(spec, { onSegment: (e) => segments.push(e.clip.frames) });
    expect(segments).toEqual([40]);
    expect(first.timing).toMatchObject({
      motionS: 4,
      backend: 'browser',
      threads: 2,
      perSegmentS: [0.1, 0.2],
    });
    expect(first.timing.wallS).toBeGreaterThan(0);
    expect(first.reuseId).toBe(7);
    // Partial regeneration hands the worker the earlier result's handle.
    await g.generate(spec, { fromBlock: 1, previous: first });
    expect(worker.received.at(-1)).toMatchObject({ type: 'generate', fromBlock: 1, previousId: 7 });
  });

  it('cancel rejects the running generate at once and tells the worker', async () => {
    const { g, worker } = generator((msg) => {
      if (msg.type === 'load') return [{ type: 'done', id: msg.id, result: { info, threads: 2 } }];
      return []; // the generate never finishes by itself
    });
    await g.load();
    const abort = new AbortController();
    const run = g.generate(spec, { signal: abort.signal });
    await new Promise((r) => setTimeout(r, 5));
    abort.abort();
    await expect(run).rejects.toMatchObject({ code: 'cancelled' });
    const gen = worker.received.find((m) => m.type === 'generate');
    expect(worker.received.at(-1)).toEqual({ type: 'cancel', id: gen?.id });
  });
});
