/**
 * The timeline: a spec of prompt blocks and seam modes -> one continuous motion. A line-for-line port of
 * `model_export/amd/core/timeline.py`, whose module docstring is THE contract (units, conditioning, the
 * raw segments, assembly with seam_blend / seam_interpolate / F's inpainting pass, partial regeneration).
 * Everything is in the model's normalised feature space until `toFeatures`. Arrays are flat row-major
 * Float64Arrays (frames × D); arithmetic is float64 in the numpy reference's order. Tested against
 * `testdata/timeline.json` (timeline.test.ts).
 *
 * The one difference from Python: `generateTimeline` assembles incrementally, so that each unit can be
 * streamed as soon as it is sampled. Python samples every unit, then applies the seams in order u = 1, 2, …
 * Here, unit u's seam is applied right after unit u is sampled. The result is the same bit for bit: seam u
 * reads and writes only frames of units u−1 and u (I: s−H−1..s+H, F: s−La..s+Lb, within both units since
 * every unit has ≥ MIN_BLOCK_FRAMES and La, Lb ≤ their frames), which later seams and later units have not
 * touched yet in either order, and the raw segments that condition later units are never modified.
 * Batching across timelines (Python's `generate_timelines`) has no counterpart: the browser runs one.
 *
 * Music (step 3): the spec's optional `music` (core/music.ts) gives the beat signal of the whole track; every
 * pass over clip frames [a, a + L) (each unit, F's inpainting pass) gets its window (`musicWindow`: zeros and
 * mask 0 past the track, and everywhere without music), and partial regeneration reuses nothing when the
 * signal differs.
 */
import type { BeatSignal } from './beats';
import { plantFeet } from './planting';
import { musicSignal, musicWindow, sameSignal, type SpecMusic } from './music';
import { sample, type ModelOutput, type OnStep, type Variant } from './sampler';
import type { Skeleton } from './skeleton';

export const FPS = 20;
export const MODES = ['AMD', 'J', 'I', 'F'] as const;
export type Mode = (typeof MODES)[number];
export const JOIN_TEXT = ', then ';
export const SEAM_WINDOW_S = 0.5;
export const SEAM_WINDOW_FRAMES = Math.round(SEAM_WINDOW_S * FPS); // 10
export const SEAM_HALF = Math.floor(SEAM_WINDOW_FRAMES / 2); // H = 5
export const SEAM_BRIDGE_FRAMES = 6; // B: the frames AMD's seam bridges (step 6)
export const F_WINDOW_FRACTION = 0.1; // of the two units' duration; fHalfWindow rounds it in integers
export const F_SEGMENT_BASE = 65536; // noise segment of F's pass at seam j: F_SEGMENT_BASE + j
export const MIN_BLOCK_FRAMES = 2 * SEAM_HALF + 2;

/** A timeline that cannot be generated; `code` is stable ("invalid_spec", "j_too_long", "invalid_prev_motion"). */
export class TimelineError extends Error {
  override name = 'TimelineError';
  constructor(
    readonly code: string,
    message: string,
  ) {
    super(message);
  }
}

export interface ModelShape {
  prevFrames: number;
  maxFrames: number;
  framesPerToken: number;
  nFeatures: number;
}

export interface Sampling {
  steps: number;
  eta: number;
  w: number;
  variant: Variant;
}

export interface BlockSpec {
  prompt: string;
  duration_s: number;
  seed: number;
}

export interface TimelineSpecLike {
  blocks: readonly BlockSpec[];
  modes: readonly string[];
  music?: SpecMusic | null;
}

/** The denoiser's inputs besides x_t and t, for one item (float64). */
export interface Conditioning {
  prevMotion: Float64Array; // P × D
  prevMask: Float64Array; // P
  textPrev: Float64Array; // E
  textCur: Float64Array; // E
  length: number; // frames
  music: Float64Array; // length × 4, frame-major: the beat signal of the pass's clip frames (zeros: none)
  musicMask: Float64Array; // length
}

/** denoise(x_t (frames × D), t, conditioning) -> (x0_uncond, x0_cond). */
export type Denoise = (x: Float64Array, t: number, cond: Conditioning) => ModelOutput | Promise<ModelOutput>;

export interface Unit {
  first: number;
  last: number;
  frames: number;
  text: string;
  seed: number;
  segment: number;
  mode: string | null;
}

export interface Segment {
  prompt: string;
  start: number;
  end: number;
}

export interface Timeline {
  spec: TimelineSpecLike;
  units: Unit[];
  raw: Float64Array[]; // frames × D per unit: the sampler's outputs
  clip: Float64Array; // T × D, the assembled clip
  frames: number; // T
  segments: Segment[];
  prev: Float64Array | null; // the user's previous motion (normalised), if any
  prevFrames: number; // its frame count
  shape: ModelShape;
  sampling: Sampling;
  reused: number; // leading units taken from the earlier timeline
  seconds: number[]; // per sampler pass
  music: BeatSignal | null; // the spec's music signal (step 3), null without music
}

// ----------------------------------------------------------------------------- plan

export function blockFrames(durationS: number): number {
  return Math.round(durationS * FPS);
}

/** The spec's units (step 2); throws TimelineError "invalid_spec" or "j_too_long". */
export function planUnits(spec: TimelineSpecLike, shape: ModelShape): Unit[] {
  const { blocks, modes } = spec;
  if (blocks.length === 0)
    throw new TimelineError('invalid_spec', 'the timeline has no blocks: add a prompt');
  if (modes.length !== blocks.length - 1) {
    throw new TimelineError(
      'invalid_spec',
      `${blocks.length} blocks need ${blocks.length - 1} seam modes, got ${modes.length}`,
    );
  }
  modes.forEach((m, j) => {
    if (!(MODES as readonly string[]).includes(m)) {
      throw new TimelineError(
        'invalid_spec',
        `seam ${j + 1} has mode '${m}': use one of ${MODES.join(', ')}`,
      );
    }
  });
  const frames = blocks.map((b) => blockFrames(b.duration_s));
  frames.forEach((f, i) => {
    if (f % shape.framesPerToken || f < MIN_BLOCK_FRAMES || f > shape.maxFrames) {
      throw new TimelineError(
        'invalid_spec',
        `block ${i + 1} lasts ${blocks[i].duration_s} s (${f} frames): the model takes ` +
          `${MIN_BLOCK_FRAMES}..${shape.maxFrames} frames in steps of ${shape.framesPerToken}`,
      );
    }
  });
  const units: Unit[] = [];
  let first = 0;
  for (let i = 0; i < blocks.length; i++) {
    if (i + 1 < blocks.length && modes[i] === 'J') continue;
    const total = frames.slice(first, i + 1).reduce((a, b) => a + b, 0);
    if (total > shape.maxFrames) {
      throw new TimelineError(
        'j_too_long',
        `blocks ${first + 1}-${i + 1} joined by J last ${(total / FPS).toFixed(1)} s (${total} frames), more than the ` +
          `model's ${(shape.maxFrames / FPS).toFixed(1)} s (${shape.maxFrames} frames): shorten them or use ` +
          'another mode for one of their seams',
      );
    }
    const prompts = blocks.slice(first, i + 1).map((b) => b.prompt);
    units.push({
      first,
      last: i,
      frames: total,
      text: prompts.join(JOIN_TEXT),
      seed: blocks[first].seed,
      segment: first,
      mode: first === 0 ? null : modes[first - 1],
    });
    first = i + 1;
  }
  return units;
}

/** Every string the timeline embeds: each prompt, each J unit's joined text, each F seam's joined text. */
export function textsNeeded(spec: TimelineSpecLike): string[] {
  const { blocks, modes } = spec;
  const out = blocks.map((b) => b.prompt);
  let run: string[] = [];
  blocks.forEach((b, i) => {
    run.push(b.prompt);
    if (i + 1 < blocks.length && modes[i] === 'J') return;
    if (run.length > 1) out.push(run.join(JOIN_TEXT));
    run = [];
  });
  modes.forEach((m, j) => {
    if (m === 'F') out.push(blocks[j].prompt + JOIN_TEXT + blocks[j + 1].prompt);
  });
  return [...new Set(out)];
}

export function segmentsOf(spec: TimelineSpecLike): Segment[] {
  let start = 0;
  return spec.blocks.map((b) => {
    const f = blockFrames(b.duration_s);
    const seg = { prompt: b.prompt, start, end: start + f };
    start += f;
    return seg;
  });
}

// ----------------------------------------------------------------------------- seams

/** H0, H1, H2, G0, G1, G2 of step 6 at x: value, slope and curvature at 0 (H) and at 1 (G). */
function quinticBasis(x: number): [number, number, number, number, number, number] {
  const x2 = x * x;
  const x3 = x2 * x;
  const x4 = x3 * x;
  const x5 = x4 * x;
  return [
    1 - 10 * x3 + 15 * x4 - 6 * x5,
    x - 6 * x3 + 8 * x4 - 3 * x5,
    0.5 * (x2 - 3 * x3 + 3 * x4 - x5),
    10 * x3 - 15 * x4 + 6 * x5,
    -4 * x3 + 7 * x4 - 3 * x5,
    0.5 * (x3 - 2 * x4 + x5),
  ];
}

/**
 * The one-sided seam (step 6): the new segment's first b = frames(head) - 2 frames bridged from the previous
 * motion's last state to the new segment's own; `before`: the last 1..3 frames before the seam (more are
 * ignored), `head`: the first b + 2 frames from the seam (b = SEAM_BRIDGE_FRAMES at an AMD seam); both
 * row-major with d values a frame. Returns the b new frames.
 */
export function seamBlend(before: Float64Array, head: Float64Array, d: number): Float64Array {
  const b = head.length / d - 2;
  const nBefore = before.length / d;
  if (b < 1 || nBefore < 1) {
    throw new RangeError(
      `seamBlend needs >= 1 frame before and >= 3 after, got ${nBefore}, ${head.length / d}`,
    );
  }
  const n = b + 1;
  const basis = Array.from({ length: b }, (_, k) => quinticBasis((k + 1) / n));
  const last = (nBefore - 1) * d;
  const out = new Float64Array(b * d);
  for (let c = 0; c < d; c++) {
    const p0 = before[last + c];
    const v0 = nBefore >= 2 ? before[last + c] - before[last - d + c] : 0;
    const a0 = nBefore >= 3 ? before[last + c] - 2.0 * before[last - d + c] + before[last - 2 * d + c] : 0;
    const q0 = head[(b - 1) * d + c];
    const p1 = head[b * d + c];
    const q2 = head[(b + 1) * d + c];
    const v1 = 0.5 * (q2 - q0);
    const a1 = q2 - 2.0 * p1 + q0;
    for (let k = 0; k < b; k++) {
      const [h0, h1, h2, g0, g1, g2] = basis[k];
      out[k * d + c] = h0 * p0 + h1 * n * v0 + h2 * n * n * a0 + g0 * p1 + g1 * n * v1 + g2 * n * n * a1;
    }
  }
  return out;
}

/** I's seam (step 7): n frames on the straight line from a to b (one frame each), both ends excluded. */
export function seamInterpolate(
  a: Float64Array,
  b: Float64Array,
  n: number = SEAM_WINDOW_FRAMES,
): Float64Array {
  const d = a.length;
  const out = new Float64Array(n * d);
  for (let k = 0; k < n; k++) {
    const s = (k + 1) / (n + 1);
    for (let c = 0; c < d; c++) out[k * d + c] = (1.0 - s) * a[c] + s * b[c];
  }
  return out;
}

/** hf of F's window (2 hf frames centred on the seam ~ F_WINDOW_FRACTION of the two units), integers only. */
export function fHalfWindow(framesA: number, framesB: number): number {
  return Math.max(1, Math.floor((framesA + framesB + 10) / 20));
}

/** The frames of `a` (row-major, d values a frame) in reverse order. */
function reversedFrames(a: Float64Array, d: number): Float64Array {
  const n = a.length / d;
  const out = new Float64Array(a.length);
  for (let k = 0; k < n; k++) out.set(a.subarray((n - 1 - k) * d, (n - k) * d), k * d);
  return out;
}

/**
 * F's window [s-hf, s+hf) joined to the kept frames either side, in place (step 5): each edge's bf = min(B, hf - 1)
 * frames bridged like an AMD seam, the right one in reverse time from the frames before `end` (unit u's end: the
 * next unit is not placed yet).
 */
export function fBridgeEdges(clip: Float64Array, s: number, hf: number, end: number, d: number): void {
  const bf = Math.min(SEAM_BRIDGE_FRAMES, hf - 1);
  if (bf < 1) return;
  const a = s - hf;
  const e = s + hf;
  const before = clip.subarray(Math.max(a - 3, 0) * d, a * d); // a >= 1: the first block has >= 12 frames
  clip.set(seamBlend(before, clip.subarray(a * d, (a + bf + 2) * d), d), a * d);
  const after = reversedFrames(clip.subarray(e * d, Math.min(e + 3, end) * d), d);
  const tail = reversedFrames(clip.subarray((e - bf - 2) * d, e * d), d);
  clip.set(reversedFrames(seamBlend(after, tail, d), d), (e - bf) * d);
}

/** L: the most frames of each side an F pass sees (two sides fit the denoiser). */
export function fContext(shape: ModelShape): number {
  const k = shape.framesPerToken;
  return Math.floor(Math.floor(shape.maxFrames / 2) / k) * k;
}

// ----------------------------------------------------------------------------- sampling

/** Step 4: a unit's pass samples one token past its frames where the model has room, and keeps `frames`. */
export function sampledFrames(frames: number, shape: ModelShape): number {
  const more = frames + shape.framesPerToken;
  return more <= shape.maxFrames ? more : frames;
}

/** The last min(n, p) frames of `frames` (n × d) right-aligned in p rows, and their mask. */
function rightAligned(frames: Float64Array | null, p: number, d: number): [Float64Array, Float64Array] {
  const motion = new Float64Array(p * d);
  const mask = new Float64Array(p);
  const n = frames === null ? 0 : frames.length / d;
  if (frames !== null && n && p) {
    const m = Math.min(n, p);
    motion.set(frames.subarray((n - m) * d), (p - m) * d);
    mask.fill(1.0, p - m);
  }
  return [motion, mask];
}

export type Texts = ReadonlyMap<string, ArrayLike<number>>;

function embedding(texts: Texts, text: string): Float64Array {
  const v = texts.get(text);
  if (v === undefined) throw new Error(`no embedding for '${text}': embed every string of textsNeeded(spec)`);
  return Float64Array.from(v);
}

/** The conditioning of unit u (step 3); music: the spec's signal (null: none). */
export function conditioning(
  spec: TimelineSpecLike,
  units: readonly Unit[],
  u: number,
  rawBefore: Float64Array | null,
  prev: Float64Array | null,
  texts: Texts,
  shape: ModelShape,
  music: BeatSignal | null = null,
): Conditioning {
  const unit = units[u];
  const blocks = spec.blocks;
  const textCur = embedding(texts, unit.text);
  let source: Float64Array | null = null;
  let textPrev: Float64Array = new Float64Array(textCur.length);
  if (u === 0 && prev !== null) {
    source = prev;
    textPrev = embedding(texts, blocks[0].prompt);
  } else if (unit.mode === 'AMD') {
    if (rawBefore === null) throw new Error(`unit ${u} (AMD) needs the raw segment of unit ${u - 1}`);
    source = rawBefore;
    textPrev = embedding(texts, blocks[unit.first - 1].prompt);
  }
  const [prevMotion, prevMask] = rightAligned(source, shape.prevFrames, shape.nFeatures);
  const n = sampledFrames(unit.frames, shape);
  const window = musicWindow(music, unitStarts(units)[u], n);
  return {
    prevMotion,
    prevMask,
    textPrev,
    textCur,
    length: n,
    music: window.music,
    musicMask: window.mask,
  };
}

interface Pass {
  frames: number;
  seed: number;
  segment: number;
  cond: Conditioning;
  known?: Float64Array; // frames × D
  keep?: Float64Array; // frames, 1 = known frame
}

async function runPass(
  denoise: Denoise,
  item: Pass,
  shape: ModelShape,
  sampling: Sampling,
  onStep: OnStep | undefined,
): Promise<Float64Array> {
  const d = shape.nFeatures;
  let known: Float64Array | undefined;
  let mask: Float64Array | undefined;
  if (item.known !== undefined && item.keep !== undefined) {
    known = item.known;
    mask = new Float64Array(item.frames * d);
    for (let f = 0; f < item.frames; f++) mask.fill(item.keep[f], f * d, (f + 1) * d);
  }
  return sample((x, t) => denoise(x, t, item.cond), {
    shape: [item.frames, d],
    steps: sampling.steps,
    eta: sampling.eta,
    w: sampling.w,
    seed: item.seed,
    segment: item.segment,
    variant: sampling.variant,
    ...(known !== undefined && mask !== undefined ? { known, mask } : {}),
    ...(onStep !== undefined ? { onStep } : {}),
  });
}

// ----------------------------------------------------------------------------- reuse, assembly

function sameUnit(a: Unit, b: Unit): boolean {
  return (
    a.first === b.first &&
    a.last === b.last &&
    a.frames === b.frames &&
    a.text === b.text &&
    a.seed === b.seed &&
    a.segment === b.segment &&
    a.mode === b.mode
  );
}

function sameArray(a: Float64Array, b: Float64Array): boolean {
  if (a.length !== b.length) return false;
  for (let k = 0; k < a.length; k++) if (a[k] !== b[k]) return false;
  return true;
}

/**
 * How many leading units' raw segments of `previous` the new plan reuses (see the contract); fromBlock
 * null = no block is forced to regenerate.
 */
export function reusableUnits(
  previous: Timeline | null,
  units: readonly Unit[],
  prev: Float64Array | null,
  fromBlock: number | null = null,
  music: BeatSignal | null = null,
): number {
  const from = fromBlock ?? (units.length ? units[units.length - 1].last + 1 : 0);
  if (previous === null || !sameSignal(previous.music, music)) return 0;
  if ((previous.prev === null) !== (prev === null)) return 0;
  if (prev !== null && previous.prev !== null && !sameArray(previous.prev, prev)) return 0;
  let n = 0;
  while (
    n < Math.min(units.length, previous.units.length) &&
    sameUnit(units[n], previous.units[n]) &&
    units[n].last < from
  ) {
    n += 1;
  }
  return n;
}

export function unitStarts(units: readonly Unit[]): number[] {
  const out: number[] = [];
  let s = 0;
  for (const u of units) {
    out.push(s);
    s += u.frames;
  }
  return out;
}

/** Block 0's head bridged from the user's motion (step 5, before the seams), in place. */
function blendOntoPrev(clip: Float64Array, prev: Float64Array, d: number): void {
  const n = prev.length / d;
  const before = prev.subarray(Math.max(0, n - 3) * d);
  clip.set(seamBlend(before, clip.subarray(0, (SEAM_BRIDGE_FRAMES + 2) * d), d), 0);
}

/** F's inpainting pass at the seam before unit u (step 5, "F"); returns [item, La, hf]. */
function fPassItem(
  spec: TimelineSpecLike,
  units: readonly Unit[],
  u: number,
  clip: Float64Array,
  texts: Texts,
  shape: ModelShape,
  music: BeatSignal | null,
): [Pass, number, number] {
  const d = shape.nFeatures;
  const s = unitStarts(units)[u];
  const fa = units[u - 1].frames;
  const fb = units[u].frames;
  const hf = fHalfWindow(fa, fb);
  const ctx = fContext(shape);
  const la = Math.min(fa, ctx);
  const lb = Math.min(fb, ctx);
  const keep = new Float64Array(la + lb).fill(1.0);
  keep.fill(0.0, la - hf, la + hf);
  const b = units[u].first;
  const blocks = spec.blocks;
  const textCur = embedding(texts, blocks[b - 1].prompt + JOIN_TEXT + blocks[b].prompt);
  const [prevMotion, prevMask] = rightAligned(null, shape.prevFrames, d);
  const window = musicWindow(music, s - la, la + lb);
  const item: Pass = {
    frames: la + lb,
    seed: blocks[b].seed,
    segment: F_SEGMENT_BASE + b - 1,
    cond: {
      prevMotion,
      prevMask,
      textPrev: new Float64Array(textCur.length),
      textCur,
      length: la + lb,
      music: window.music,
      musicMask: window.mask,
    },
    known: clip.slice((s - la) * d, (s + lb) * d),
    keep,
  };
  return [item, la, hf];
}

/** The AMD or I seam before unit u, in place (step 5); F goes through fPassItem and a sampler pass. */
function applySeam(clip: Float64Array, units: readonly Unit[], u: number, d: number): void {
  const s = unitStarts(units)[u];
  const h = SEAM_HALF;
  const mode = units[u].mode;
  if (mode === 'AMD') {
    const b = SEAM_BRIDGE_FRAMES;
    clip.set(seamBlend(clip.subarray((s - 3) * d, s * d), clip.subarray(s * d, (s + b + 2) * d), d), s * d);
  } else if (mode === 'I') {
    const a = clip.slice((s - h - 1) * d, (s - h) * d);
    const b = clip.slice((s + h) * d, (s + h + 1) * d);
    clip.set(seamInterpolate(a, b, 2 * h), (s - h) * d);
  } else {
    throw new Error(`applySeam handles AMD and I, not ${String(mode)}`);
  }
}

// ----------------------------------------------------------------------------- the whole thing

/** A unit has been sampled and its seam applied: clip[0 : end) is assembled, clip[0 : finalFrames) final. */
export interface UnitDone {
  unit: number;
  blocks: [number, number];
  clip: Float64Array; // end × D, a copy
  end: number;
  finalFrames: number;
  reused: boolean;
  seconds: number;
}

/** Where a sampler pass is: unit u's, or the F pass at the seam before unit u. */
export type OnPassStep = (pass: { kind: 'unit' | 'seam'; unit: number; block: number; step: number }) => void;

export interface GenerateTimelineOptions {
  prev?: Float64Array | null; // the user's previous motion, normalised, n × D
  previous?: Timeline | null;
  fromBlock?: number | null;
  onUnit?: (done: UnitDone) => void;
  onStep?: OnPassStep;
  /** Called before each pass; throwing (e.g. on cancel) stops the generation. */
  checkCancel?: () => void;
  clock?: () => number;
}

/** Frames of the clip up to unit u's end that no later seam will change (the next seam's reach back). */
function finalFramesAfter(units: readonly Unit[], u: number, end: number): number {
  const next = units[u + 1] as Unit | undefined;
  if (next === undefined) return end;
  if (next.mode === 'I') return end - SEAM_HALF;
  if (next.mode === 'F') return end - fHalfWindow(units[u].frames, next.frames);
  return end; // AMD is one-sided; J does not end a unit
}

/** One timeline by the contract, streaming each unit as soon as its seam is applied. */
export async function generateTimeline(
  denoise: Denoise,
  shape: ModelShape,
  sampling: Sampling,
  spec: TimelineSpecLike,
  texts: Texts,
  options: GenerateTimelineOptions = {},
): Promise<Timeline> {
  const clock = options.clock ?? (() => performance.now() / 1000);
  const d = shape.nFeatures;
  const units = planUnits(spec, shape);
  const prev = options.prev ?? null;
  if (prev !== null) {
    if (prev.length < d || prev.length % d !== 0) {
      throw new TimelineError('invalid_prev_motion', `previous motion must be (frames >= 1, ${d})`);
    }
    if (!prev.every((v) => Number.isFinite(v))) {
      throw new TimelineError('invalid_prev_motion', 'previous motion holds NaN or Inf: import another file');
    }
  }
  const previous = options.previous ?? null;
  const music = musicSignal(spec.music ?? null);
  let k = reusableUnits(previous, units, prev, options.fromBlock ?? null, music);
  if (
    k &&
    previous !== null &&
    !(sameShape(previous.shape, shape) && sameSampling(previous.sampling, sampling))
  ) {
    k = 0;
  }
  const raw: Float64Array[] = [];
  const starts = unitStarts(units);
  const total = units.reduce((a, u) => a + u.frames, 0);
  const clip = new Float64Array(total * d);
  const seconds: number[] = [];

  for (let u = 0; u < units.length; u++) {
    const unit = units[u];
    const reused = u < k && previous !== null;
    let dt = 0;
    if (reused) {
      raw.push(previous.raw[u].slice());
    } else {
      options.checkCancel?.();
      const cond = conditioning(spec, units, u, u > 0 ? raw[u - 1] : null, prev, texts, shape, music);
      const t0 = clock();
      const out = await runPass(
        denoise,
        { frames: cond.length, seed: unit.seed, segment: unit.segment, cond },
        shape,
        sampling,
        options.onStep && ((i) => options.onStep?.({ kind: 'unit', unit: u, block: unit.first, step: i })),
      );
      dt = clock() - t0;
      seconds.push(dt);
      raw.push(out.slice(0, unit.frames * d));
    }
    clip.set(raw[u], starts[u] * d);
    if (u === 0 && prev !== null) blendOntoPrev(clip, prev, d);
    if (u > 0) {
      if (unit.mode === 'F') {
        options.checkCancel?.();
        const [item, la, hf] = fPassItem(spec, units, u, clip, texts, shape, music);
        const t0 = clock();
        const out = await runPass(
          denoise,
          item,
          shape,
          sampling,
          options.onStep && ((i) => options.onStep?.({ kind: 'seam', unit: u, block: unit.first, step: i })),
        );
        const dtF = clock() - t0;
        seconds.push(dtF);
        dt += dtF;
        const s = starts[u];
        clip.set(out.subarray((la - hf) * d, (la + hf) * d), (s - hf) * d);
        fBridgeEdges(clip, s, hf, s + unit.frames, d);
      } else {
        applySeam(clip, units, u, d);
      }
    }
    const end = starts[u] + unit.frames;
    options.onUnit?.({
      unit: u,
      blocks: [unit.first, unit.last],
      clip: clip.slice(0, end * d),
      end,
      finalFrames: finalFramesAfter(units, u, end),
      reused,
      seconds: dt,
    });
  }

  return {
    spec: {
      blocks: spec.blocks.map((b) => ({ ...b })),
      modes: [...spec.modes],
      ...(spec.music !== undefined && spec.music !== null ? { music: spec.music } : {}),
    },
    units,
    raw,
    clip,
    frames: total,
    segments: segmentsOf(spec),
    prev,
    prevFrames: prev === null ? 0 : prev.length / d,
    shape,
    sampling,
    reused: k,
    seconds,
    music,
  };
}

function sameShape(a: ModelShape, b: ModelShape): boolean {
  return (
    a.prevFrames === b.prevFrames &&
    a.maxFrames === b.maxFrames &&
    a.framesPerToken === b.framesPerToken &&
    a.nFeatures === b.nFeatures
  );
}

function sameSampling(a: Sampling, b: Sampling): boolean {
  return a.steps === b.steps && a.eta === b.eta && a.w === b.w && a.variant === b.variant;
}

/** Step 9: normalised clip -> 263-d features (float64), feet planted (plantFeet). */
export function toFeatures(
  clip: Float64Array,
  mean: ArrayLike<number>,
  std: ArrayLike<number>,
  skeleton: Skeleton,
): Float64Array {
  const d = mean.length;
  const out = new Float64Array(clip.length);
  for (let k = 0; k < clip.length; k++) out[k] = clip[k] * std[k % d] + mean[k % d];
  return plantFeet(out, clip.length / d, skeleton);
}

/**
 * Features -> the model's normalised space (toFeatures without planting, inverted), for a user's previous
 * motion (un-normalised features, e.g. an imported BVH).
 */
export function normalise(
  features: ArrayLike<number>,
  mean: ArrayLike<number>,
  std: ArrayLike<number>,
): Float64Array {
  const d = mean.length;
  const out = new Float64Array(features.length);
  for (let k = 0; k < features.length; k++) out[k] = (features[k] - mean[k % d]) / std[k % d];
  return out;
}
