// One studio session's generation state: the model load, the run in progress (per-block progress,
// cancel), the last clip and its status line, and the backend switch with its fallback offer. A plain
// class over a `Generator` (gen/types.ts), read by React through subscribe/getSnapshot; the clip
// itself goes to the viewer through `onClip`, never through React state per frame.
//
// Re-generation is incremental: the first block whose prompt, duration, seed or seam changed since the
// last clip (`firstChangedBlock`) and everything after it are generated again; the blocks before it
// are handed over from the last clip unchanged (`fromBlock` + `previous`).

import { statusLine } from '../gen/statusLine';
import {
  GenerationError,
  type Clip,
  type GenBackend,
  type GeneratedClip,
  type Generator,
  type LoadProgress,
  type ModelInfo,
  type TimelineSpec,
} from '../gen/types';
import type { VocabularyInfo } from '../vocab/feedback';
import type { Understanding } from '../vocab/vocabulary';
import { firstChangedBlock } from './timeline';

export type ModelState =
  | { readonly state: 'loading'; readonly progress: LoadProgress | null }
  | { readonly state: 'ready'; readonly info: ModelInfo }
  | { readonly state: 'failed'; readonly message: string; readonly retryable: boolean };

export interface RunProblem {
  readonly message: string;
  /** The other backend, when trying it might help. */
  readonly other: GenBackend | null;
  readonly retryable: boolean;
}

export interface SessionSnapshot {
  readonly backend: GenBackend;
  readonly model: ModelState;
  readonly generating: boolean;
  /** Per block of the spec being generated (or last generated): 0..1 sampled. */
  readonly progress: readonly number[];
  readonly status: string | null;
  readonly problem: RunProblem | null;
  /** The last complete clip. */
  readonly clip: GeneratedClip | null;
}

/** What the viewer is told: a new clip from frame 0 (`fresh`), or more frames of the one it plays. */
export interface ClipUpdate {
  readonly clip: Clip;
  readonly fresh: boolean;
  /** The whole timeline has been generated. */
  readonly complete: boolean;
}

type Listener = () => void;

/** A test sees when the viewer got each segment, to check that playback starts before the end. */
export interface SessionEvent {
  readonly kind: 'segment' | 'done';
  readonly blocks: readonly [number, number];
  readonly frames: number;
  readonly at: number;
}

function otherBackend(b: GenBackend): GenBackend {
  return b === 'browser' ? 'server' : 'browser';
}

function describeError(e: unknown): string {
  return e instanceof Error ? e.message : String(e);
}

export class GenerationSession {
  private snapshot: SessionSnapshot;
  private readonly listeners = new Set<Listener>();
  private readonly clipListeners = new Set<(update: ClipUpdate) => void>();
  private abort: AbortController | null = null;
  private lastPrev: Float32Array | null = null;
  private runs = 0;
  private loading: Promise<ModelInfo | null> | null = null;
  readonly events: SessionEvent[] = [];

  constructor(
    private readonly generator: Generator,
    private readonly now: () => number = () => performance.now(),
  ) {
    this.snapshot = {
      backend: generator.backend,
      model: { state: 'loading', progress: null },
      generating: false,
      progress: [],
      status: null,
      problem: null,
      clip: null,
    };
  }

  readonly getSnapshot = (): SessionSnapshot => this.snapshot;

  readonly subscribe = (listener: Listener): (() => void) => {
    this.listeners.add(listener);
    return () => this.listeners.delete(listener);
  };

  /** Receives every clip update (streamed segments, finished clips, a stored clip shown as is). */
  onClip(listener: (update: ClipUpdate) => void): () => void {
    this.clipListeners.add(listener);
    return () => this.clipListeners.delete(listener);
  }

  get model(): ModelInfo | null {
    return this.snapshot.model.state === 'ready' ? this.snapshot.model.info : null;
  }

  /** Loads the model (again, after a failure); resolves to null when it failed (the snapshot says why). */
  load(): Promise<ModelInfo | null> {
    if (this.loading !== null) return this.loading;
    if (this.snapshot.model.state === 'ready') return Promise.resolve(this.snapshot.model.info);
    this.set({ model: { state: 'loading', progress: null } });
    this.loading = this.generator
      .load((progress) => this.set({ model: { state: 'loading', progress } }))
      .then(
        (info) => {
          this.set({ model: { state: 'ready', info } });
          return info;
        },
        (e: unknown) => {
          const retryable = e instanceof GenerationError ? e.retryable : true;
          this.set({ model: { state: 'failed', message: describeError(e), retryable } });
          return null;
        },
      )
      .finally(() => {
        this.loading = null;
      });
    return this.loading;
  }

  setBackend(backend: GenBackend): void {
    this.generator.backend = backend;
    this.set({ backend, problem: null });
  }

  suggestDuration(prompt: string): ReturnType<Generator['suggestDuration']> {
    return this.generator.suggestDuration(prompt);
  }

  /** Prompt feedback (issue 8); null when the generator or the model has none. */
  understand(prompt: string): Promise<Understanding | null> {
    return this.generator.understand?.(prompt) ?? Promise.resolve(null);
  }

  /** The vocabulary card and ready timelines; null when the generator or the model has none. */
  vocabulary(): Promise<VocabularyInfo | null> {
    return this.generator.vocabulary?.() ?? Promise.resolve(null);
  }

  /**
   * Generates `spec` (already validated) from its first changed block; resolves to the clip, or null
   * when it was cancelled or failed (the snapshot's `problem` says why). A run in progress is
   * cancelled first. `prevFeatures`: an imported take the first block continues from.
   */
  async generate(
    spec: TimelineSpec,
    prevFeatures: Float32Array | null = null,
  ): Promise<GeneratedClip | null> {
    this.cancel();
    const last = this.snapshot.clip;
    let from = prevFeatures !== this.lastPrev ? 0 : firstChangedBlock(last?.spec ?? null, spec);
    if (from === null) {
      if (last !== null) this.emit({ clip: last, fresh: false, complete: true });
      return last;
    }
    if (last === null) from = 0;
    const abort = new AbortController();
    this.abort = abort;
    const run = ++this.runs;
    const progress: number[] = spec.blocks.map((_, i) => (i < from ? 1 : 0));
    this.set({ generating: true, progress: [...progress], problem: null });
    const fresh = from === 0;
    let first = true;
    try {
      const clip = await this.generator.generate(spec, {
        fromBlock: from,
        ...(from > 0 && last !== null ? { previous: last } : {}),
        ...(prevFeatures !== null ? { prevFeatures } : {}),
        signal: abort.signal,
        onProgress: (p) => {
          if (abort.signal.aborted) return;
          progress[p.block] = p.steps > 0 ? p.step / p.steps : 0;
          this.set({ progress: [...progress] });
        },
        onSegment: (event) => {
          if (abort.signal.aborted) return;
          for (let b = event.blocks[0]; b <= event.blocks[1]; b++) progress[b] = 1;
          this.events.push({
            kind: 'segment',
            blocks: event.blocks,
            frames: event.clip.frames,
            at: this.now(),
          });
          this.emit({ clip: event.clip, fresh: fresh && first, complete: false });
          first = false;
          this.set({ progress: [...progress] });
        },
      });
      if (abort.signal.aborted) return null;
      this.lastPrev = prevFeatures;
      this.events.push({
        kind: 'done',
        blocks: [from, spec.blocks.length - 1],
        frames: clip.frames,
        at: this.now(),
      });
      this.emit({ clip, fresh: fresh && first, complete: true });
      this.set({ generating: false, clip, status: statusLine(clip.timing), progress: progress.map(() => 1) });
      return clip;
    } catch (e) {
      if (run !== this.runs) return null; // superseded by a newer run
      if (e instanceof GenerationError && e.code === 'cancelled') {
        this.set({
          generating: false,
          problem: { message: 'Generation cancelled.', other: null, retryable: true },
        });
        return null;
      }
      const backend = this.snapshot.backend;
      const offer = e instanceof GenerationError ? e.offerOtherBackend : true;
      this.set({
        generating: false,
        problem: {
          message: `Generation failed (${backend}): ${describeError(e)}`,
          other: offer ? otherBackend(backend) : null,
          retryable: e instanceof GenerationError ? e.retryable : true,
        },
      });
      return null;
    } finally {
      if (this.abort === abort) this.abort = null;
    }
  }

  /** Stops the run in progress, if any; the clip shown so far stays. */
  cancel(): void {
    if (this.abort === null) return;
    this.abort.abort();
    this.abort = null;
    this.generator.cancel();
    this.set({
      generating: false,
      problem: { message: 'Generation cancelled.', other: null, retryable: true },
    });
  }

  /** Shows a clip that was not generated here (a stored clip of a short link); later edits regenerate. */
  showClip(clip: Clip): void {
    this.emit({ clip, fresh: true, complete: true });
  }

  dispose(): void {
    this.cancel();
    this.generator.dispose();
  }

  private emit(update: ClipUpdate): void {
    for (const listener of this.clipListeners) listener(update);
  }

  private set(change: Partial<SessionSnapshot>): void {
    this.snapshot = { ...this.snapshot, ...change };
    for (const listener of this.listeners) listener();
  }
}
