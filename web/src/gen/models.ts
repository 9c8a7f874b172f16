// The three networks in onnxruntime-web (`/wasm` build): the text encoder, the duration network E_D and
// the denoiser step, built from the checked bytes of modelFiles.ts. The worker is their only user; the UI
// never touches onnxruntime (CONVENTIONS.md).
import * as ort from 'onnxruntime-web/wasm';
import { parseSkeleton, type Skeleton } from '../core/skeleton';
import type { ModelOutput } from '../core/sampler';
import { PromptEmbedder, EMBEDDING_DIM } from '../text/embed';
import { PromptTokenizer } from '../text/tokenizer';
import { type Grounding, parseVocabulary, type Vocabulary } from '../vocab/vocabulary';
import type { ModelFileBytes, ModelFileName, ModelsIndex } from './modelFiles';
import { GenerationError, type DurationSuggestion, type SamplingDefaults } from './types';

/** E_D's classes: class c is (c + MIN_UNITS) units of UNIT_FRAMES frames (amd.model.duration). */
export const DURATION_UNIT_FRAMES = 4;
export const DURATION_MIN_UNITS = 10;

/**
 * Points onnxruntime-web at the runtime copied to /ort/ (vite.config.ts) and sets the thread count
 * explicitly: threads need a cross-origin isolated context, without one onnxruntime would warn and use one.
 * Must run before the first session is created. Returns the thread count in effect.
 */
export function configureOrt(ortBase: string, threads: number): number {
  const isolated = (globalThis as { crossOriginIsolated?: boolean }).crossOriginIsolated === true;
  const n = isolated ? Math.max(1, Math.floor(threads)) : 1;
  ort.env.wasm.wasmPaths = ortBase;
  ort.env.wasm.numThreads = n;
  ort.env.wasm.proxy = false; // already off the main thread: this is the worker
  return n;
}

/** The threads to ask for: every core up to 4 (two-core machines gain 1.5-1.9x, FACTS.md section 12). */
export function defaultThreads(): number {
  const cores = (globalThis as { navigator?: { hardwareConcurrency?: number } }).navigator
    ?.hardwareConcurrency;
  return Math.min(4, Math.max(1, cores ?? 1));
}

export interface DenoiserShape {
  prevFrames: number;
  maxFrames: number;
  nMusic: number;
  nFeatures: number;
  textDim: number;
  framesPerToken: number;
}

function isRecord(v: unknown): v is Record<string, unknown> {
  return typeof v === 'object' && v !== null && !Array.isArray(v);
}

function mismatch(what: string): never {
  throw new GenerationError('model_mismatch', `manifest.json: ${what}`, 'browser', 'manifest.json');
}

function wholeNumber(rec: Record<string, unknown>, key: string, at: string): number {
  const v = rec[key];
  if (typeof v !== 'number' || !Number.isInteger(v) || v < 0) mismatch(`${at}.${key} must be an integer`);
  return v;
}

/** The denoiser's sizes and the sampling defaults, from the manifest as exported (amd.export). */
export function readManifest(manifest: Record<string, unknown>): {
  denoiser: DenoiserShape;
  sampling: SamplingDefaults;
} {
  const d = manifest['denoiser'];
  if (!isRecord(d)) mismatch('no "denoiser" config');
  const denoiser: DenoiserShape = {
    prevFrames: wholeNumber(d, 'prev_frames', 'denoiser'),
    maxFrames: wholeNumber(d, 'max_frames', 'denoiser'),
    nMusic: wholeNumber(d, 'n_music', 'denoiser'),
    nFeatures: wholeNumber(d, 'n_features', 'denoiser'),
    textDim: wholeNumber(d, 'text_dim', 'denoiser'),
    framesPerToken: wholeNumber(d, 'frames_per_token', 'denoiser'),
  };
  if (denoiser.textDim !== EMBEDDING_DIM)
    mismatch(`denoiser.text_dim ${denoiser.textDim}, expected ${EMBEDDING_DIM}`);
  const s = manifest['sampling'];
  if (!isRecord(s)) mismatch('no "sampling" defaults');
  const variant = s['variant'];
  if (variant !== 'ddim' && variant !== 'renoise') mismatch('sampling.variant must be "ddim" or "renoise"');
  const steps = wholeNumber(s, 'steps', 'sampling');
  const eta = s['eta'];
  const w = s['w'];
  if (typeof eta !== 'number' || typeof w !== 'number')
    mismatch('sampling.eta and sampling.w must be numbers');
  return { denoiser, sampling: { steps, eta, w, variant } };
}

/** stats.json: per-feature mean and std of the training split (features = x * std + mean). */
export interface Stats {
  mean: Float64Array;
  std: Float64Array;
}

export function parseStats(data: unknown, nFeatures: number): Stats {
  if (!isRecord(data)) mismatch('stats.json is not an object');
  const read = (key: 'mean' | 'std'): Float64Array => {
    const v = data[key];
    if (
      !Array.isArray(v) ||
      v.length !== nFeatures ||
      !v.every((x) => typeof x === 'number' && Number.isFinite(x))
    ) {
      throw new GenerationError(
        'model_mismatch',
        `stats.json: "${key}" must be ${nFeatures} finite numbers`,
        'browser',
      );
    }
    return Float64Array.from(v as number[]);
  };
  return { mean: read('mean'), std: read('std') };
}

/** Conditioning of one segment, in the normalised feature space (amd.export's denoiser inputs). */
export interface SegmentCondition {
  frames: number;
  textCur: Float32Array;
  textPrev: Float32Array;
  /** prevFrames × nFeatures, right-aligned; rows with prevMask 0 are ignored. */
  prevMotion: Float32Array;
  prevMask: Float32Array;
  /** frames × nMusic (the beat signal of the pass's frames) and frames; absent: zeros, mask 0 (no music). */
  music?: Float32Array;
  musicMask?: Float32Array;
}

export class DenoiserStep {
  private constructor(
    private readonly session: ort.InferenceSession,
    readonly shape: DenoiserShape,
  ) {}

  static async create(bytes: Uint8Array, shape: DenoiserShape): Promise<DenoiserStep> {
    return new DenoiserStep(await createSession(bytes, 'denoiser.onnx'), shape);
  }

  /** One guided step: (x0_uncond, x0_cond) for x_t (frames × nFeatures) at timestep t. */
  async run(x: Float64Array, t: number, c: SegmentCondition): Promise<ModelOutput> {
    const { nFeatures, prevFrames, nMusic, textDim } = this.shape;
    const F = c.frames;
    const out = await this.session.run({
      x_t: new ort.Tensor('float32', Float32Array.from(x), [1, F, nFeatures]),
      t: new ort.Tensor('int64', BigInt64Array.of(BigInt(t)), [1]),
      prev_motion: new ort.Tensor('float32', c.prevMotion, [1, prevFrames, nFeatures]),
      prev_mask: new ort.Tensor('float32', c.prevMask, [1, prevFrames]),
      text_prev: new ort.Tensor('float32', c.textPrev, [1, textDim]),
      text_cur: new ort.Tensor('float32', c.textCur, [1, textDim]),
      length: new ort.Tensor('int64', BigInt64Array.of(BigInt(F)), [1]),
      music: new ort.Tensor('float32', c.music ?? new Float32Array(F * nMusic), [1, F, nMusic]),
      music_mask: new ort.Tensor('float32', c.musicMask ?? new Float32Array(F), [1, F]),
    });
    return [float32Output(out, 'x0_uncond'), float32Output(out, 'x0_cond')];
  }
}

export class DurationNet {
  private constructor(private readonly session: ort.InferenceSession) {}

  static async create(bytes: Uint8Array): Promise<DurationNet> {
    return new DurationNet(await createSession(bytes, 'duration.onnx'));
  }

  /** E_D's softmax over the classes and the seconds of the most likely one. */
  async suggest(embedding: Float32Array, fps: number): Promise<DurationSuggestion> {
    const out = await this.session.run({ text: new ort.Tensor('float32', embedding, [1, embedding.length]) });
    const logits = float32Output(out, 'logits');
    return durationFromLogits(logits, fps);
  }
}

/** Softmax in float64 (max-subtracted) and the argmax class's seconds. */
export function durationFromLogits(logits: ArrayLike<number>, fps: number): DurationSuggestion {
  let max = -Infinity;
  let best = 0;
  for (let c = 0; c < logits.length; c++) {
    if (logits[c] > max) {
      max = logits[c];
      best = c;
    }
  }
  const exp = Array.from(logits, (z) => Math.exp(z - max));
  const sum = exp.reduce((a, b) => a + b, 0);
  const frames = (best + DURATION_MIN_UNITS) * DURATION_UNIT_FRAMES;
  return { seconds: frames / fps, probs: exp.map((e) => e / sum) };
}

function float32Output(out: ort.InferenceSession.ReturnType, name: string): Float32Array {
  const t = out[name] as ort.Tensor | undefined;
  if (t?.type !== 'float32')
    throw new GenerationError('model_mismatch', `no float32 output "${name}"`, 'browser');
  return t.data as Float32Array;
}

async function createSession(bytes: Uint8Array, file: ModelFileName): Promise<ort.InferenceSession> {
  try {
    return await ort.InferenceSession.create(bytes, {
      executionProviders: ['wasm'],
      graphOptimizationLevel: 'all',
    });
  } catch (e) {
    throw new GenerationError(
      'model_mismatch',
      `${file}: onnxruntime-web refused it (${String(e)})`,
      'browser',
      file,
    );
  }
}

/** Everything the worker needs to generate, built from the checked files. */
export interface LoadedModels {
  version: string;
  manifest: Record<string, unknown>;
  sampling: SamplingDefaults;
  skeleton: Skeleton;
  stats: Stats;
  embedder: PromptEmbedder;
  duration: DurationNet;
  denoiser: DenoiserStep;
  /** What the model knows (vocabulary.json), or null: an older export, or a file that does not parse. */
  vocabulary: Vocabulary | null;
  /** The manifest's "grounding" with the vocabulary it needs, or null: the networks see MiniLM's embedding. */
  grounding: { vocabulary: Vocabulary; params: Grounding } | null;
}

/** manifest.grounding (amd.export.check_grounding's rules), or null when the manifest has none. */
export function readGrounding(manifest: Record<string, unknown>): Grounding | null {
  const g = manifest['grounding'];
  if (g === undefined) return null;
  if (!isRecord(g)) mismatch('"grounding" must be an object');
  const { nearest, temperature, keep } = g;
  if (
    typeof nearest !== 'number' ||
    !Number.isInteger(nearest) ||
    nearest < 1 ||
    typeof temperature !== 'number' ||
    !(temperature > 0) ||
    typeof keep !== 'number' ||
    !(keep >= 0 && keep <= 1)
  )
    mismatch('grounding must be {nearest: integer >= 1, temperature: > 0, keep: 0..1}');
  return { nearest, temperature, keep };
}

// Prompt feedback is an aid, not a need: a vocabulary that does not parse leaves generation working and
// shows no badge (rather than a wrong one). Its bytes were hash-checked like every other file's.
function readVocabulary(bytes: Uint8Array | undefined): Vocabulary | null {
  if (bytes === undefined) return null;
  try {
    return parseVocabulary(JSON.parse(new TextDecoder().decode(bytes)));
  } catch {
    return null;
  }
}

function json(bytes: Uint8Array, file: ModelFileName): unknown {
  try {
    return JSON.parse(new TextDecoder().decode(bytes));
  } catch {
    throw new GenerationError('model_mismatch', `${file} is not JSON`, 'browser', file);
  }
}

export async function buildModels(index: ModelsIndex, files: ModelFileBytes): Promise<LoadedModels> {
  const { denoiser: shape, sampling } = readManifest(index.manifest);
  let skeleton: Skeleton;
  try {
    skeleton = parseSkeleton(json(files['skeleton.json'], 'skeleton.json'));
  } catch (e) {
    if (e instanceof GenerationError) throw e;
    throw new GenerationError('model_mismatch', String(e), 'browser', 'skeleton.json');
  }
  if (shape.nFeatures !== skeleton.nFeatures)
    mismatch(`denoiser.n_features ${shape.nFeatures}, skeleton ${skeleton.nFeatures}`);
  const stats = parseStats(json(files['stats.json'], 'stats.json'), skeleton.nFeatures);
  let tokenizer: PromptTokenizer;
  try {
    tokenizer = new PromptTokenizer(json(files['tokenizer.json'], 'tokenizer.json'));
  } catch (e) {
    if (e instanceof GenerationError) throw e;
    throw new GenerationError('model_mismatch', String(e), 'browser', 'tokenizer.json');
  }
  const text = await createSession(files['text_encoder.onnx'], 'text_encoder.onnx');
  const [duration, denoiser] = [
    await DurationNet.create(files['duration.onnx']),
    await DenoiserStep.create(files['denoiser.onnx'], shape),
  ];
  const vocabulary = readVocabulary(files['vocabulary.json']);
  const params = readGrounding(index.manifest);
  // grounding is part of what the networks see: without its bank the clip would differ from the server's
  if (params !== null && vocabulary === null)
    throw new GenerationError(
      'model_mismatch',
      'the manifest grounds prompts in vocabulary.json, which is missing or does not parse',
      'browser',
      'vocabulary.json',
    );
  return {
    version: index.version,
    manifest: index.manifest,
    sampling,
    skeleton,
    stats,
    embedder: new PromptEmbedder(text, tokenizer),
    duration,
    denoiser,
    vocabulary,
    grounding: params === null || vocabulary === null ? null : { vocabulary, params },
  };
}
