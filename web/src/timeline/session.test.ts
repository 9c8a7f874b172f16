import { describe, expect, it } from 'vitest';
import {
  GenerationError,
  type Clip,
  type GenBackend,
  type GeneratedClip,
  type GenerateOptions,
  type Generator,
  type ModelInfo,
  type TimelineSpec,
} from '../gen/types';
import { GenerationSession, type ClipUpdate } from './session';

const J3 = 22 * 3;
const INFO: ModelInfo = {
  version: 'fake1',
  manifest: {},
  sampling: { steps: 2, eta: 0, w: 2.5, variant: 'ddim' },
  maxFrames: 196,
  fps: 20,
};

/**
 * A stand-in for gen/generator.ts with the same contract: block k's joints are a function of its
 * prompt, seed and index only (AMD keeps earlier blocks), streamed one segment per block.
 */
class FakeGenerator implements Generator {
  backend: GenBackend = 'browser';
  calls: { fromBlock: number; previous: boolean; prev: boolean }[] = [];
  failNext: GenerationError | null = null;
  loadFailures = 0;
  /** Resolved by the test to let a segment through; null: run freely. */
  gate: (() => Promise<void>) | null = null;

  load(): Promise<ModelInfo> {
    if (this.loadFailures > 0) {
      this.loadFailures -= 1;
      return Promise.reject(
        new GenerationError('model_integrity', 'denoiser.onnx: sha384 mismatch', 'browser', 'denoiser.onnx'),
      );
    }
    return Promise.resolve(INFO);
  }
  suggestDuration(): Promise<{ seconds: number; probs: number[] }> {
    return Promise.resolve({ seconds: 3, probs: [] });
  }
  async generate(spec: TimelineSpec, options: GenerateOptions = {}): Promise<GeneratedClip> {
    const from = options.fromBlock ?? 0;
    this.calls.push({
      fromBlock: from,
      previous: options.previous !== undefined,
      prev: options.prevFeatures !== undefined,
    });
    if (this.failNext !== null) {
      const e = this.failNext;
      this.failNext = null;
      throw e;
    }
    const frames = spec.blocks.map((b) => Math.round(b.duration_s * 20));
    const total = frames.reduce((a, b) => a + b, 0);
    const joints = new Float32Array(total * J3);
    const segments = [];
    let start = 0;
    for (const [k, b] of spec.blocks.entries()) {
      if (k < from && options.previous !== undefined) {
        joints.set(options.previous.joints.subarray(start * J3, (start + frames[k]) * J3), start * J3);
      } else {
        if (this.gate !== null) await this.gate();
        if (options.signal?.aborted === true)
          throw new GenerationError('cancelled', 'cancelled', this.backend);
        joints.fill(b.seed + k / 10 + b.prompt.length / 1000, start * J3, (start + frames[k]) * J3);
        options.onProgress?.({ block: k, step: 1, steps: 2 });
        const clip: Clip = {
          fps: 20,
          frames: start + frames[k],
          joints: joints.slice(0, (start + frames[k]) * J3),
          features: new Float32Array(0),
          segments: [],
        };
        options.onSegment?.({ blocks: [k, k], clip, finalFrames: clip.frames });
      }
      segments.push({ prompt: b.prompt, start, end: start + frames[k] });
      start += frames[k];
    }
    return {
      fps: 20,
      frames: total,
      joints,
      features: new Float32Array(total * 263),
      segments,
      spec,
      timing: { motionS: total / 20, wallS: 0.5, backend: this.backend, threads: 2, perSegmentS: [] },
    };
  }
  cancel(): void {}
  dispose(): void {}
}

function spec(seeds: number[], modes?: ('AMD' | 'I')[]): TimelineSpec {
  return {
    version: 1,
    model: 'fake1',
    blocks: seeds.map((seed, i) => ({ prompt: `prompt ${i}`, duration_s: 2 + i, seed })),
    modes: modes ?? seeds.slice(1).map(() => 'AMD'),
  };
}

function recorder(session: GenerationSession): ClipUpdate[] {
  const updates: ClipUpdate[] = [];
  session.onClip((u) => updates.push(u));
  return updates;
}

describe('GenerationSession', () => {
  it('streams one update per segment, the first fresh, then the finished clip and its status line', async () => {
    const session = new GenerationSession(new FakeGenerator());
    await session.load();
    const updates = recorder(session);
    const clip = await session.generate(spec([1, 2, 3]));
    expect(clip?.frames).toBe(40 + 60 + 80);
    expect(updates.map((u) => [u.clip.frames, u.fresh, u.complete])).toEqual([
      [40, true, false],
      [100, false, false],
      [180, false, false],
      [180, false, true],
    ]);
    const snap = session.getSnapshot();
    expect(snap.status).toBe('9.0 s of motion in 0.50 s (browser, 2 threads)');
    expect(snap.progress).toEqual([1, 1, 1]);
    expect(snap.generating).toBe(false);
    expect(session.events.map((e) => e.kind)).toEqual(['segment', 'segment', 'segment', 'done']);
  });

  it('re-rolling the middle block regenerates it and after, keeping the first bit for bit', async () => {
    const gen = new FakeGenerator();
    const session = new GenerationSession(gen);
    await session.load();
    const before = await session.generate(spec([1, 2, 3]));
    const after = await session.generate(spec([1, 9, 3]));
    expect(gen.calls.at(-1)).toEqual({ fromBlock: 1, previous: true, prev: false });
    if (before === null || after === null) throw new Error('no clip');
    expect(after.joints.subarray(0, 40 * J3)).toEqual(before.joints.subarray(0, 40 * J3));
    expect(after.joints[40 * J3]).not.toBe(before.joints[40 * J3]);
    // Nothing changed: no generation at all.
    const calls = gen.calls.length;
    expect(await session.generate(spec([1, 9, 3]))).toBe(after);
    expect(gen.calls.length).toBe(calls);
    // A seam switched to I regenerates from the block before it; an imported take from block 0.
    await session.generate(spec([1, 9, 3], ['AMD', 'I']));
    expect(gen.calls.at(-1)?.fromBlock).toBe(1);
    await session.generate(spec([1, 9, 3], ['AMD', 'I']), new Float32Array(263));
    expect(gen.calls.at(-1)).toEqual({ fromBlock: 0, previous: false, prev: true });
  });

  it('cancels a run, keeping the last complete clip', async () => {
    const gen = new FakeGenerator();
    const session = new GenerationSession(gen);
    await session.load();
    const first = await session.generate(spec([1]));
    let release: () => void = () => undefined;
    gen.gate = () => new Promise<void>((r) => (release = r));
    const running = session.generate(spec([5, 6]));
    await Promise.resolve();
    expect(session.getSnapshot().generating).toBe(true);
    session.cancel();
    release();
    expect(await running).toBeNull();
    const snap = session.getSnapshot();
    expect(snap.generating).toBe(false);
    expect(snap.clip).toBe(first);
    expect(snap.problem?.message).toBe('Generation cancelled.');
  });

  it('offers the other backend when one fails, and not for a refused spec', async () => {
    const gen = new FakeGenerator();
    const session = new GenerationSession(gen);
    await session.load();
    gen.failNext = new GenerationError('browser_failed', 'wasm out of memory', 'browser');
    expect(await session.generate(spec([1]))).toBeNull();
    expect(session.getSnapshot().problem).toMatchObject({
      message: 'Generation failed (browser): wasm out of memory',
      other: 'server',
    });
    session.setBackend('server');
    expect(gen.backend).toBe('server');
    expect(session.getSnapshot().problem).toBeNull();
    expect(await session.generate(spec([1]))).not.toBeNull();
    gen.failNext = new GenerationError('j_too_long', 'blocks 1-2 joined are too long', 'server');
    await session.generate(spec([2]));
    expect(session.getSnapshot().problem?.other).toBeNull();
  });

  it('reports a failed model download as retryable, and loads on retry', async () => {
    const gen = new FakeGenerator();
    gen.loadFailures = 1;
    const session = new GenerationSession(gen);
    expect(await session.load()).toBeNull();
    expect(session.getSnapshot().model).toEqual({
      state: 'failed',
      message: 'denoiser.onnx: sha384 mismatch',
      retryable: true,
    });
    expect(await session.load()).toEqual(INFO);
    expect(session.model?.version).toBe('fake1');
  });
});
