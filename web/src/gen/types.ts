// The browser generation API: what the studio UI sees of generation. A `Generator` is a main-thread facade
// over a worker (browser backend: onnxruntime-web, the sampler in TypeScript) or over POST /api/generate
// (server backend); both return the same clip. The UI never touches onnxruntime (CONVENTIONS.md).
import type { SpecMusic } from '../core/music';
import type { VocabularyInfo } from '../vocab/feedback';
import type { Understanding } from '../vocab/vocabulary';

/** Where the denoiser runs. */
export type GenBackend = 'browser' | 'server';

/** Transition mode of one seam (DESIGN.md section 5). */
export type SeamMode = 'AMD' | 'J' | 'I' | 'F';

/** One prompt block of a timeline spec; frames = round(duration_s * 20). */
export interface BlockSpec {
  prompt: string;
  duration_s: number;
  seed: number;
}

/** The timeline spec as the validator (core/validator.ts) and the backend accept it; modes has one per seam. */
export interface TimelineSpec {
  version: 1;
  model: string;
  blocks: BlockSpec[];
  modes: SeamMode[];
  /** The track to dance to (core/music.ts: its analysis, not its audio); absent: no music. */
  music?: SpecMusic;
}

/** One block's frames in the clip: [start, end), 0-based frame indices of the whole clip. */
export interface ClipSegment {
  prompt: string;
  start: number;
  end: number;
}

/** A generated motion. joints: frames × 22 × 3 (metres, Y up), features: frames × 263 (un-normalised). */
export interface Clip {
  fps: number;
  frames: number;
  joints: Float32Array;
  features: Float32Array;
  segments: ClipSegment[];
}

/** The status line's figures: "24.6 s of motion in 0.84 s (browser, 2 threads)". */
export interface GenTiming {
  /** Seconds of motion in the clip (frames / fps). */
  motionS: number;
  /** Wall seconds from the generate call to the last segment (the model load is not counted). */
  wallS: number;
  backend: GenBackend;
  /** onnxruntime-web's numThreads (browser), or the server's thread count. */
  threads: number;
  /** Wall seconds per generated segment, in order (reused segments are absent). */
  perSegmentS: number[];
}

export interface GeneratedClip extends Clip {
  spec: TimelineSpec;
  timing: GenTiming;
  /**
   * The worker's handle on this result's raw segments, for partial regeneration (pass the clip as
   * `previous`); absent for server results. Reuse only saves time: a regeneration equals a fresh one.
   */
  reuseId?: number;
}

/** Sampling defaults of the model (manifest.json's "sampling"). */
export interface SamplingDefaults {
  steps: number;
  eta: number;
  w: number;
  variant: 'ddim' | 'renoise';
}

/** What `load` resolves to. `manifest` is manifest.json as served, for readouts (e.g. "reference"). */
export interface ModelInfo {
  version: string;
  manifest: Record<string, unknown>;
  sampling: SamplingDefaults;
  /** Longest segment the denoiser takes, frames (J mode refuses longer joins). */
  maxFrames: number;
  fps: number;
}

/** Download progress of the model files, summed over all files; MB = 10^6 bytes. */
export interface LoadProgress {
  /** The file being fetched (or checked) now. */
  file: string;
  loadedMB: number;
  totalMB: number;
  /** True when the bytes came from Cache Storage rather than the network. */
  fromCache: boolean;
}

/** The duration network's suggestion: seconds of the most likely class, and the 40 class probabilities. */
export interface DurationSuggestion {
  seconds: number;
  /** probs[c] is the probability of (c + 10) × 4 frames, i.e. (c + 10) × 0.2 s. */
  probs: number[];
}

/** Sampling progress of one segment (one progress bar per block). */
export interface GenProgress {
  /** The block being sampled (for a J join, its first block; for an F seam pass, the block after the seam). */
  block: number;
  /** 'unit' (or absent): the block's own sampling; 'seam': the inpainting pass of an F seam before it. */
  kind?: 'unit' | 'seam';
  step: number;
  steps: number;
}

/**
 * A segment has been sampled: `clip` holds the timeline so far (frames 0..clip.frames). Frames before
 * `finalFrames` will not change; later ones may, when the next seam (I, F) blends into them.
 */
export interface SegmentEvent {
  /** Blocks completed by this segment: [first, last] (a J join completes more than one). */
  blocks: [number, number];
  clip: Clip;
  finalFrames: number;
}

export interface GenerateOptions {
  /** Regenerate from this block on; blocks before it are taken from `previous` unchanged. Default 0. */
  fromBlock?: number;
  /** The earlier clip of the same spec prefix (required when fromBlock > 0). */
  previous?: GeneratedClip;
  /** A user's previous motion for block 0 (an imported BVH's features, frames × 263, un-normalised). */
  prevFeatures?: Float32Array;
  onSegment?: (event: SegmentEvent) => void;
  onProgress?: (progress: GenProgress) => void;
  /** Aborting rejects the promise with a GenerationError of code 'cancelled'. */
  signal?: AbortSignal;
}

/**
 * Stable error codes. `retryable` ones get a "Retry" button; `server_failed`/`browser_failed` get
 * "use the other backend". Model download: 'model_unavailable' (404, network), 'model_integrity' (a
 * sha384 mismatch: the bytes are not the manifest's).
 */
export type GenErrorCode =
  | 'model_unavailable'
  | 'model_integrity'
  | 'model_mismatch'
  | 'invalid_spec'
  | 'j_too_long'
  | 'cancelled'
  | 'browser_failed'
  | 'server_failed';

export class GenerationError extends Error {
  override name = 'GenerationError';
  readonly code: GenErrorCode;
  /** The model file concerned, for the download errors. */
  readonly file: string | undefined;
  /** Where it failed. */
  readonly backend: GenBackend;

  constructor(code: GenErrorCode, message: string, backend: GenBackend, file?: string) {
    super(message);
    this.code = code;
    this.backend = backend;
    this.file = file;
  }

  /** A download that may succeed when tried again. */
  get retryable(): boolean {
    return (
      this.code === 'model_unavailable' || this.code === 'model_integrity' || this.code === 'server_failed'
    );
  }

  /** The UI offers the other backend. */
  get offerOtherBackend(): boolean {
    return this.code !== 'cancelled' && this.code !== 'invalid_spec' && this.code !== 'j_too_long';
  }
}

/** The main-thread facade the UI holds (gen/generator.ts). */
export interface Generator {
  /** Which backend `generate` uses; may be switched at any time between calls. */
  backend: GenBackend;
  /** Fetches (or reads from Cache Storage) and checks the model files, starts the sessions. Idempotent. */
  load(onProgress?: (progress: LoadProgress) => void): Promise<ModelInfo>;
  suggestDuration(prompt: string): Promise<DurationSuggestion>;
  generate(spec: TimelineSpec, options?: GenerateOptions): Promise<GeneratedClip>;
  /** What the model makes of a valid prompt (issue 8); null: the model has no vocabulary. In the worker. */
  understand?(prompt: string): Promise<Understanding | null>;
  /** The vocabulary card and the ready timelines; null: the model has no vocabulary. */
  vocabulary?(): Promise<VocabularyInfo | null>;
  /** Cancels the running generate, if any (its promise rejects with 'cancelled'). */
  cancel(): void;
  /** Ends the worker. */
  dispose(): void;
}
