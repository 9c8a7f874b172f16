// Test hook for the Playwright generation checks (e2e/tests/generation.spec.ts): `window.__amdGen`
// drives a Generator of its own, created on first use, so a test measures the browser generation itself
// without the UI. The app imports this module; nothing runs until a test calls it.
import { statusLine } from './statusLine';
import { createGenerator } from './generator';
import type {
  GenBackend,
  GeneratedClip,
  Generator,
  LoadProgress,
  ModelInfo,
  SegmentEvent,
  TimelineSpec,
} from './types';

export interface GenTestResult {
  frames: number;
  fps: number;
  joints: number[];
  segments: GeneratedClip['segments'];
  status: string;
  timing: GeneratedClip['timing'];
  /** performance.now() of each streamed segment and of the end, with the frames each had. */
  segmentTimes: { at: number; frames: number; blocks: [number, number] }[];
  doneAt: number;
}

export interface AmdGenTestHook {
  load(): Promise<{ info: ModelInfo; progress: LoadProgress[] }>;
  /** Loads and reports the failure's code and file instead of throwing (null when it loaded). */
  loadError(): Promise<{ code: string; file: string | null; retryable: boolean; message: string } | null>;
  generate(spec: TimelineSpec, backend?: GenBackend): Promise<GenTestResult>;
  /** Forgets the generator (and its worker): the next call starts from scratch, as a fresh page would. */
  reset(): void;
}

declare global {
  interface Window {
    __amdGen?: AmdGenTestHook;
  }
}

let generator: Generator | null = null;
function current(): Generator {
  generator ??= createGenerator();
  return generator;
}

window.__amdGen = {
  async load() {
    const progress: LoadProgress[] = [];
    const info = await current().load((p) => progress.push(p));
    return { info, progress };
  },
  async loadError() {
    try {
      await current().load();
      return null;
    } catch (e) {
      const err = e as { code?: string; file?: string; retryable?: boolean; message?: string };
      return {
        code: err.code ?? 'unknown',
        file: err.file ?? null,
        retryable: err.retryable ?? false,
        message: err.message ?? String(e),
      };
    }
  },
  async generate(spec, backend = 'browser') {
    const g = current();
    g.backend = backend;
    const segmentTimes: GenTestResult['segmentTimes'] = [];
    const clip = await g.generate(spec, {
      onSegment: (e: SegmentEvent) =>
        segmentTimes.push({ at: performance.now(), frames: e.clip.frames, blocks: e.blocks }),
    });
    return {
      frames: clip.frames,
      fps: clip.fps,
      joints: Array.from(clip.joints),
      segments: clip.segments,
      status: statusLine(clip.timing),
      timing: clip.timing,
      segmentTimes,
      doneAt: performance.now(),
    };
  },
  reset() {
    generator?.dispose();
    generator = null;
  },
};
