// The generation worker: onnxruntime-web and the sampler loop, off the main thread. It answers the
// messages of protocol.ts with the GenerationEngine (engine.ts); segments are posted as soon as they are
// sampled, so the page plays the first while later ones sample.
import { GenerationEngine } from './engine';
import { fetchNoStore, openModelCache } from './modelCache';
import { clipTransfer, type FromWorker, type ToWorker, type WireError } from './protocol';
import { GenerationError } from './types';
import { PromptFeedback } from '../vocab/feedback';

const engine = new GenerationEngine();
let feedback: PromptFeedback | null = null;

/** Prompt feedback over the loaded model's vocabulary; null when the model has none. */
function promptFeedback(): PromptFeedback | null {
  const m = engine.loaded;
  if (m === null) throw new GenerationError('browser_failed', 'the model is not loaded yet', 'browser');
  if (m.vocabulary === null) return null;
  if (feedback?.vocabulary !== m.vocabulary) {
    feedback = new PromptFeedback(m.vocabulary, (text) => m.embedder.embed(text));
  }
  return feedback;
}
const cancelled = new Set<number>();
// Requests run one at a time, in order: the sessions are not re-entrant. Cancels bypass the queue.
let queue: Promise<void> = Promise.resolve();

function post(message: FromWorker, transfer: Transferable[] = []): void {
  postMessage(message, { transfer });
}

// onnxruntime-web's run() resolves as a microtask, so a tight loop of steps never lets a message in;
// a MessageChannel round trip is a macrotask without setTimeout's 4 ms clamp.
const channel = new MessageChannel();
const waiting: (() => void)[] = [];
channel.port1.onmessage = () => waiting.shift()?.();
function yieldToEvents(): Promise<void> {
  return new Promise((resolve) => {
    waiting.push(resolve);
    channel.port2.postMessage(null);
  });
}

function wire(e: unknown): WireError {
  if (e instanceof GenerationError) {
    return {
      code: e.code,
      message: e.message,
      backend: 'browser',
      ...(e.file !== undefined ? { file: e.file } : {}),
    };
  }
  return { code: 'browser_failed', message: e instanceof Error ? e.message : String(e), backend: 'browser' };
}

async function handle(msg: ToWorker): Promise<void> {
  switch (msg.type) {
    case 'load': {
      const info = await engine.load({
        base: msg.base,
        ortBase: msg.ortBase,
        threads: msg.threads,
        fetchFn: fetchNoStore,
        cache: await openModelCache(),
        onProgress: (load) => post({ type: 'progress', id: msg.id, load }),
      });
      post({ type: 'done', id: msg.id, result: { info, threads: engine.threadCount } });
      return;
    }
    case 'suggestDuration': {
      post({ type: 'done', id: msg.id, result: await engine.suggestDuration(msg.prompt) });
      return;
    }
    case 'generate': {
      const result = await engine.generate(msg.spec, {
        ...(msg.fromBlock !== undefined ? { fromBlock: msg.fromBlock } : {}),
        ...(msg.previousId !== undefined ? { previousId: msg.previousId } : {}),
        ...(msg.prevFeatures !== undefined ? { prevFeatures: msg.prevFeatures } : {}),
        cancelled: () => cancelled.has(msg.id),
        yieldToEvents,
        onProgress: (gen) => post({ type: 'progress', id: msg.id, gen }),
        onSegment: (event) => post({ type: 'segment', id: msg.id, event }, clipTransfer(event.clip)),
      });
      post(
        {
          type: 'done',
          id: msg.id,
          result: {
            clip: result.clip,
            reuseId: result.id,
            perSegmentS: result.perSegmentS,
            reusedUnits: result.reusedUnits,
          },
        },
        clipTransfer(result.clip),
      );
      return;
    }
    case 'understand': {
      const f = promptFeedback();
      post({ type: 'done', id: msg.id, result: f === null ? null : await f.understand(msg.prompt) });
      return;
    }
    case 'vocabulary': {
      post({ type: 'done', id: msg.id, result: promptFeedback()?.info() ?? null });
      return;
    }
    case 'cancel':
      return;
  }
}

onmessage = (event: MessageEvent<ToWorker>) => {
  const msg = event.data;
  if (msg.type === 'cancel') {
    cancelled.add(msg.id);
    return;
  }
  queue = queue.then(async () => {
    try {
      if (cancelled.has(msg.id)) throw new GenerationError('cancelled', 'generation cancelled', 'browser');
      await handle(msg);
    } catch (e) {
      post({ type: 'error', id: msg.id, error: wire(e) });
    } finally {
      cancelled.delete(msg.id);
    }
  });
};
