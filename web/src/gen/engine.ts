// Generation in the browser: model loading, duration suggestions and timelines, as the worker runs them.
// Kept free of worker globals so that it runs in Node under vitest too (engine.test.ts, on the tiny model).
// Timeline semantics are core/timeline.ts (the port of the Python contract); this file feeds it the
// networks of models.ts and turns its normalised output into features and joints.
import { featuresToJoints } from '../core/features';
import type { ModelOutput } from '../core/sampler';
import {
  generateTimeline,
  normalise,
  textsNeeded,
  toFeatures,
  TimelineError,
  type Conditioning,
  type ModelShape,
  type Timeline,
} from '../core/timeline';
import { fetchModelFiles, fetchModelsIndex, type FetchFn, type ModelCache } from './modelFiles';
import { buildModels, configureOrt, type LoadedModels, type SegmentCondition } from './models';
import { ground } from '../vocab/vocabulary';
import {
  GenerationError,
  type Clip,
  type DurationSuggestion,
  type GenProgress,
  type LoadProgress,
  type ModelInfo,
  type SegmentEvent,
  type TimelineSpec,
} from './types';

const MB = 1e6;
const KEPT_TIMELINES = 8; // raw segments kept for partial regeneration, most recent first

export interface EngineLoadOptions {
  /** The page's origin + base path: GET {base}api/models. */
  base: string;
  /** Where onnxruntime-web's runtime files are (…/ort/). */
  ortBase: string;
  threads: number;
  fetchFn: FetchFn;
  cache: ModelCache | null;
  onProgress?: (p: LoadProgress) => void;
}

export interface EngineGenerateOptions {
  fromBlock?: number;
  /** The id of an earlier result of this engine whose raw segments may be reused. */
  previousId?: number;
  /** The user's previous motion (un-normalised features, frames × 263). */
  prevFeatures?: Float32Array;
  onSegment?: (event: SegmentEvent) => void;
  onProgress?: (p: GenProgress) => void;
  /** Polled before every denoiser step; true stops the generation with 'cancelled'. */
  cancelled?: () => boolean;
  /** Lets queued messages (a cancel) in between steps; the worker passes a macrotask yield. */
  yieldToEvents?: () => Promise<void>;
}

export interface EngineResult {
  id: number;
  clip: Clip;
  /** Wall seconds of the sampler passes, in order. */
  perSegmentS: number[];
  reusedUnits: number;
}

/** The Clip of clip frames [0, frames) of a timeline (normalised, frames × D). */
function clipOf(
  models: LoadedModels,
  normalised: Float64Array,
  frames: number,
  spec: TimelineSpec,
  lastBlock: number,
): Clip {
  const features = toFeatures(normalised, models.stats.mean, models.stats.std, models.skeleton);
  const joints = featuresToJoints(features, frames, models.skeleton);
  const segments: Clip['segments'] = [];
  let start = 0;
  for (let i = 0; i <= lastBlock; i++) {
    const f = Math.round(spec.blocks[i].duration_s * models.skeleton.fps);
    segments.push({ prompt: spec.blocks[i].prompt, start, end: start + f });
    start += f;
  }
  return {
    fps: models.skeleton.fps,
    frames,
    joints: Float32Array.from(joints),
    features: Float32Array.from(features),
    segments,
  };
}

/**
 * One run of each network before the first request: onnxruntime-web plans its kernels and grows its
 * memory on a session's first run (FACTS.md section 12: up to 70 ms), which would otherwise land in the
 * first clip's status line.
 */
async function warmUp(m: LoadedModels): Promise<void> {
  const embedding = await m.embedder.embed('a person walks forward');
  await m.duration.suggest(embedding, m.skeleton.fps);
  const { prevFrames, nFeatures, framesPerToken } = m.denoiser.shape;
  const frames = 10 * framesPerToken;
  await m.denoiser.run(new Float64Array(frames * nFeatures), 999, {
    frames,
    textCur: embedding,
    textPrev: new Float32Array(embedding.length),
    prevMotion: new Float32Array(prevFrames * nFeatures),
    prevMask: new Float32Array(prevFrames),
  });
}

export class GenerationEngine {
  private models: LoadedModels | null = null;
  private threads = 1;
  private readonly embeddings = new Map<string, Float32Array>();
  private readonly timelines = new Map<number, Timeline>();
  private nextId = 1;

  get loaded(): LoadedModels | null {
    return this.models;
  }

  get threadCount(): number {
    return this.threads;
  }

  async load(options: EngineLoadOptions): Promise<ModelInfo> {
    if (this.models === null) {
      this.threads = configureOrt(options.ortBase, options.threads);
      const index = await fetchModelsIndex(options.base, options.fetchFn);
      const files = await fetchModelFiles(index, {
        base: options.base,
        cache: options.cache,
        fetchFn: options.fetchFn,
        onProgress: (p) =>
          options.onProgress?.({
            file: p.file,
            loadedMB: p.loaded / MB,
            totalMB: p.total / MB,
            fromCache: p.fromCache,
          }),
      });
      const models = await buildModels(index, files);
      await warmUp(models);
      this.models = models;
    }
    return this.info(this.models);
  }

  private info(m: LoadedModels): ModelInfo {
    return {
      version: m.version,
      manifest: m.manifest,
      sampling: m.sampling,
      maxFrames: m.denoiser.shape.maxFrames,
      fps: m.skeleton.fps,
    };
  }

  private need(): LoadedModels {
    if (this.models === null)
      throw new GenerationError('browser_failed', 'the model is not loaded yet', 'browser');
    return this.models;
  }

  /** The embedding the networks see: MiniLM's, grounded in the caption bank where the manifest says so. */
  private async embed(text: string): Promise<Float32Array> {
    let v = this.embeddings.get(text);
    if (v === undefined) {
      const m = this.need();
      const raw = await m.embedder.embed(text);
      v = m.grounding === null ? raw : ground(m.grounding.vocabulary, raw, m.grounding.params);
      this.embeddings.set(text, v);
    }
    return v;
  }

  async suggestDuration(prompt: string): Promise<DurationSuggestion> {
    const m = this.need();
    return m.duration.suggest(await this.embed(prompt), m.skeleton.fps);
  }

  async generate(spec: TimelineSpec, options: EngineGenerateOptions = {}): Promise<EngineResult> {
    const m = this.need();
    const d = m.skeleton.nFeatures;
    const shape: ModelShape = {
      prevFrames: m.denoiser.shape.prevFrames,
      maxFrames: m.denoiser.shape.maxFrames,
      framesPerToken: m.denoiser.shape.framesPerToken,
      nFeatures: d,
    };
    if (spec.model !== m.version) {
      throw new GenerationError(
        'model_mismatch',
        `the timeline was made with model ${spec.model}, this page runs ${m.version}`,
        'browser',
      );
    }
    const texts = new Map<string, Float32Array>();
    for (const t of textsNeeded(spec)) texts.set(t, await this.embed(t));

    let prev: Float64Array | null = null;
    if (options.prevFeatures !== undefined) {
      if (options.prevFeatures.length === 0 || options.prevFeatures.length % d !== 0) {
        throw new GenerationError(
          'invalid_spec',
          `previous motion must be frames × ${d} features`,
          'browser',
        );
      }
      prev = normalise(options.prevFeatures, m.stats.mean, m.stats.std);
    }
    const previous =
      options.previousId === undefined ? null : (this.timelines.get(options.previousId) ?? null);

    // The conditioning is the same for every step of a pass: convert it to float32 once.
    const feeds = new WeakMap<Conditioning, SegmentCondition>();
    const cancelled = options.cancelled ?? (() => false);
    const throwIfCancelled = (): void => {
      if (cancelled()) throw new GenerationError('cancelled', 'generation cancelled', 'browser');
    };
    const denoise = async (x: Float64Array, t: number, c: Conditioning): Promise<ModelOutput> => {
      await options.yieldToEvents?.();
      throwIfCancelled();
      let feed = feeds.get(c);
      if (feed === undefined) {
        feed = {
          frames: c.length,
          textCur: Float32Array.from(c.textCur),
          textPrev: Float32Array.from(c.textPrev),
          prevMotion: Float32Array.from(c.prevMotion),
          prevMask: Float32Array.from(c.prevMask),
          music: Float32Array.from(c.music),
          musicMask: Float32Array.from(c.musicMask),
        };
        feeds.set(c, feed);
      }
      return m.denoiser.run(x, t, feed);
    };

    let timeline: Timeline;
    try {
      timeline = await generateTimeline(denoise, shape, m.sampling, spec, texts, {
        prev,
        previous,
        fromBlock: options.fromBlock ?? null,
        checkCancel: throwIfCancelled,
        onStep: (p) =>
          options.onProgress?.({ block: p.block, kind: p.kind, step: p.step, steps: m.sampling.steps }),
        onUnit: (u) => {
          if (options.onSegment === undefined) return;
          const clip = clipOf(m, u.clip, u.end, spec, u.blocks[1]);
          options.onSegment({ blocks: u.blocks, clip, finalFrames: u.finalFrames });
        },
      });
    } catch (e) {
      if (e instanceof TimelineError) {
        throw new GenerationError(
          e.code === 'j_too_long' ? 'j_too_long' : 'invalid_spec',
          e.message,
          'browser',
        );
      }
      throw e;
    }
    const id = this.nextId++;
    this.timelines.set(id, timeline);
    for (const key of this.timelines.keys()) {
      if (this.timelines.size <= KEPT_TIMELINES) break;
      this.timelines.delete(key); // Map keeps insertion order: the oldest go first
    }
    return {
      id,
      clip: clipOf(m, timeline.clip, timeline.frames, spec, spec.blocks.length - 1),
      perSegmentS: timeline.seconds,
      reusedUnits: timeline.reused,
    };
  }
}
