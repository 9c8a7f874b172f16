// The worker's message protocol (CONVENTIONS.md: load, suggestDuration, generate, cancel in; progress,
// segment, done, error out; issue 8 adds understand and vocabulary, answered with done). Every request carries an id; every answer names the request it belongs to.
import type {
  Clip,
  DurationSuggestion,
  GenBackend,
  GenErrorCode,
  GenProgress,
  LoadProgress,
  ModelInfo,
  SegmentEvent,
  TimelineSpec,
} from './types';
import type { VocabularyInfo } from '../vocab/feedback';
import type { Understanding } from '../vocab/vocabulary';

export type ToWorker =
  | { type: 'load'; id: number; base: string; ortBase: string; threads: number }
  | { type: 'suggestDuration'; id: number; prompt: string }
  | {
      type: 'generate';
      id: number;
      spec: TimelineSpec;
      fromBlock?: number;
      previousId?: number;
      prevFeatures?: Float32Array;
    }
  /** What the model makes of a prompt (done: Understanding, or null when the model has no vocabulary). */
  | { type: 'understand'; id: number; prompt: string }
  /** The vocabulary card and ready timelines (done: VocabularyInfo, or null). */
  | { type: 'vocabulary'; id: number }
  /** Cancels the generate request `id`. */
  | { type: 'cancel'; id: number };

export interface LoadDone {
  info: ModelInfo;
  threads: number;
}

export interface GenerateDone {
  clip: Clip;
  reuseId: number;
  perSegmentS: number[];
  reusedUnits: number;
}

export interface WireError {
  code: GenErrorCode;
  message: string;
  backend: GenBackend;
  file?: string;
}

export type FromWorker =
  | { type: 'progress'; id: number; load: LoadProgress }
  | { type: 'progress'; id: number; gen: GenProgress }
  | { type: 'segment'; id: number; event: SegmentEvent }
  | {
      type: 'done';
      id: number;
      result: LoadDone | DurationSuggestion | GenerateDone | Understanding | VocabularyInfo | null;
    }
  | { type: 'error'; id: number; error: WireError };

/** The typed arrays of a clip, to transfer rather than copy. */
export function clipTransfer(clip: Clip): ArrayBuffer[] {
  return [clip.joints.buffer as ArrayBuffer, clip.features.buffer as ArrayBuffer];
}
