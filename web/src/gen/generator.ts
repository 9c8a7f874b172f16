// The main-thread facade the UI holds (a `Generator`, types.ts): requests to the worker (browser backend)
// or to POST /api/generate (server backend), both resolving to the same clip shape, with the status line's
// figures measured here, around the whole request.
import type { FromWorker, GenerateDone, LoadDone, ToWorker } from './protocol';
import { generateOnServer } from './serverBackend';
import type { VocabularyInfo } from '../vocab/feedback';
import type { Understanding } from '../vocab/vocabulary';
import {
  GenerationError,
  type DurationSuggestion,
  type GenBackend,
  type GenerateOptions,
  type GeneratedClip,
  type Generator,
  type GenProgress,
  type LoadProgress,
  type ModelInfo,
  type SegmentEvent,
  type TimelineSpec,
} from './types';

export interface GeneratorOptions {
  /** The app's base URL (origin + base path); default: the page's, from Vite's BASE_URL. */
  base?: string;
  /** onnxruntime-web's threads; default: every core up to 4 (models.ts defaultThreads). */
  threads?: number;
  /** For tests: something that behaves like the generation worker. */
  createWorker?: () => Worker;
  backend?: GenBackend;
}

interface Pending {
  resolve: (value: unknown) => void;
  reject: (error: GenerationError) => void;
  onLoadProgress?: (p: LoadProgress) => void;
  onGenProgress?: (p: GenProgress) => void;
  onSegment?: (e: SegmentEvent) => void;
}

function pageBase(): string {
  return new URL(import.meta.env.BASE_URL, location.href).href;
}

function defaultThreads(): number {
  return Math.min(4, Math.max(1, navigator.hardwareConcurrency || 1));
}

function cancelledError(backend: GenBackend): GenerationError {
  return new GenerationError('cancelled', 'generation cancelled', backend);
}

/** What the page says when a backend fails: why, and that the other one may work. */
export function fallbackMessage(error: GenerationError): string {
  const other = error.backend === 'browser' ? 'server' : 'browser';
  const where = error.backend === 'browser' ? 'in the browser' : 'on the server';
  return error.offerOtherBackend
    ? `Generation ${where} failed: ${error.message}. Try generating ${other === 'server' ? 'on the server' : 'in the browser'}.`
    : error.message;
}

class WorkerGenerator implements Generator {
  backend: GenBackend;
  private worker: Worker | null = null;
  private readonly pending = new Map<number, Pending>();
  private nextId = 1;
  private loading: Promise<LoadDone> | null = null;
  private threadsInUse = 1;
  private running: { id: number; backend: GenBackend; abort: AbortController } | null = null;
  private readonly base: string;
  private readonly threads: number;

  constructor(private readonly options: GeneratorOptions) {
    this.backend = options.backend ?? 'browser';
    this.base = options.base ?? pageBase();
    this.threads = options.threads ?? defaultThreads();
  }

  private ensureWorker(): Worker {
    if (this.worker === null) {
      const worker =
        this.options.createWorker?.() ??
        new Worker(new URL('./worker.ts', import.meta.url), { type: 'module', name: 'amd-generation' });
      worker.onmessage = (event: MessageEvent<FromWorker>) => this.receive(event.data);
      worker.onerror = (event) => {
        const error = new GenerationError(
          'browser_failed',
          `the generation worker failed: ${event.message}`,
          'browser',
        );
        for (const p of this.pending.values()) p.reject(error);
        this.pending.clear();
        this.worker?.terminate();
        this.worker = null;
        this.loading = null;
      };
      this.worker = worker;
    }
    return this.worker;
  }

  private receive(msg: FromWorker): void {
    const p = this.pending.get(msg.id);
    if (p === undefined) return; // answered after a cancel: nobody waits for it
    switch (msg.type) {
      case 'progress':
        if ('load' in msg) p.onLoadProgress?.(msg.load);
        else p.onGenProgress?.(msg.gen);
        return;
      case 'segment':
        p.onSegment?.(msg.event);
        return;
      case 'done':
        this.pending.delete(msg.id);
        p.resolve(msg.result);
        return;
      case 'error':
        this.pending.delete(msg.id);
        p.reject(new GenerationError(msg.error.code, msg.error.message, msg.error.backend, msg.error.file));
        return;
    }
  }

  private request<T>(
    msg: ToWorker,
    hooks: Omit<Pending, 'resolve' | 'reject'> = {},
    transfer: Transferable[] = [],
  ): Promise<T> {
    const worker = this.ensureWorker();
    return new Promise<T>((resolve, reject) => {
      this.pending.set(msg.id, { resolve: resolve as (v: unknown) => void, reject, ...hooks });
      worker.postMessage(msg, transfer);
    });
  }

  load(onProgress?: (progress: LoadProgress) => void): Promise<ModelInfo> {
    if (this.loading === null) {
      const id = this.nextId++;
      const ortBase = new URL('ort/', this.base).href;
      this.loading = this.request<LoadDone>(
        { type: 'load', id, base: this.base, ortBase, threads: this.threads },
        onProgress !== undefined ? { onLoadProgress: onProgress } : {},
      );
      // A failed load is forgotten, so that "Retry" loads again.
      this.loading.catch(() => {
        this.loading = null;
      });
    }
    return this.loading.then((done) => {
      this.threadsInUse = done.threads;
      return done.info;
    });
  }

  async suggestDuration(prompt: string): Promise<DurationSuggestion> {
    await this.load();
    return this.request<DurationSuggestion>({ type: 'suggestDuration', id: this.nextId++, prompt });
  }

  // Prompt feedback runs in the worker whichever backend generates: it needs only the text encoder and
  // vocabulary.json, which the page loads either way.
  async understand(prompt: string): Promise<Understanding | null> {
    await this.load();
    return this.request<Understanding | null>({ type: 'understand', id: this.nextId++, prompt });
  }

  async vocabulary(): Promise<VocabularyInfo | null> {
    await this.load();
    return this.request<VocabularyInfo | null>({ type: 'vocabulary', id: this.nextId++ });
  }

  async generate(spec: TimelineSpec, options: GenerateOptions = {}): Promise<GeneratedClip> {
    this.cancel(); // one run at a time: a new one supersedes the last
    const backend = this.backend;
    const abort = new AbortController();
    const id = this.nextId++;
    this.running = { id, backend, abort };
    const onAbort = () => this.cancel();
    if (options.signal?.aborted === true) throw cancelledError(backend);
    options.signal?.addEventListener('abort', onAbort, { once: true });
    const t0 = performance.now();
    try {
      if (backend === 'server') {
        const served = await generateOnServer(this.base, spec, options, abort.signal);
        return served;
      }
      await this.load();
      if (abort.signal.aborted) throw cancelledError(backend);
      const previous = options.previous;
      const msg: ToWorker = {
        type: 'generate',
        id,
        spec,
        ...(options.fromBlock !== undefined ? { fromBlock: options.fromBlock } : {}),
        ...(previous?.reuseId !== undefined ? { previousId: previous.reuseId } : {}),
        ...(options.prevFeatures !== undefined
          ? { prevFeatures: Float32Array.from(options.prevFeatures) }
          : {}),
      };
      const done = await this.request<GenerateDone>(msg, {
        ...(options.onProgress !== undefined ? { onGenProgress: options.onProgress } : {}),
        ...(options.onSegment !== undefined ? { onSegment: options.onSegment } : {}),
      });
      const wallS = (performance.now() - t0) / 1000;
      return {
        ...done.clip,
        spec,
        reuseId: done.reuseId,
        timing: {
          motionS: done.clip.frames / done.clip.fps,
          wallS,
          backend: 'browser',
          threads: this.threadsInUse,
          perSegmentS: done.perSegmentS,
        },
      };
    } finally {
      options.signal?.removeEventListener('abort', onAbort);
      this.finished(id);
    }
  }

  // A run that was cancelled meanwhile is no longer `running` (and a newer run may be).
  private finished(id: number): void {
    if (this.running?.id === id) this.running = null;
  }

  cancel(): void {
    const run = this.running;
    if (run === null) return;
    this.running = null;
    run.abort.abort();
    if (run.backend === 'browser' && this.worker !== null) {
      this.worker.postMessage({ type: 'cancel', id: run.id } satisfies ToWorker);
      const p = this.pending.get(run.id);
      if (p !== undefined) {
        // The worker stops at its next step; the caller hears now.
        this.pending.delete(run.id);
        p.reject(cancelledError('browser'));
      }
    }
  }

  dispose(): void {
    this.cancel();
    const error = new GenerationError('cancelled', 'the generator was disposed', 'browser');
    for (const p of this.pending.values()) p.reject(error);
    this.pending.clear();
    this.worker?.terminate();
    this.worker = null;
    this.loading = null;
  }
}

/** The studio's generator: browser generation in a worker, or the server, behind one interface. */
export function createGenerator(options: GeneratorOptions = {}): Generator {
  return new WorkerGenerator(options);
}
