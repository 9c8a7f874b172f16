// A user's BVH file -> the 22 joints at 20 fps on the skeleton file, and the 263-d features the model
// continues from ("previous motion" of the first prompt). Ports of the Python corpus readers, so an
// imported file goes through exactly what `amd prepare` did to the training takes:
//   parse (`amd/data/bvh.py` parse_bvh) -> forward kinematics (bvh_global_positions) -> naming and the
//   22 joints (`amd/data/retarget.py` read_bvh_take: cgspeed's T-pose frame dropped and its true rate,
//   units fixed or guessed from the leg length) -> resample to 20 fps -> uniform_skeleton onto the
//   skeleton file's bone lengths -> canonicalize -> joints_to_features (`amd/core/features.py`).
// Every problem with the file is a BvhImportError whose `kind` says what to tell the user: a corrupt
// file (with the line), an unsupported skeleton (with the missing joints), or units/values that make
// no body. Tested against the Python pipeline's output for the same texts (testdata/bvh_import.json).
import { N_JOINTS, type Skeleton } from '../core/skeleton';
import {
  canonicalize,
  jointsToFeatures,
  resample,
  skeletonBoneLengths,
  uniformSkeleton,
} from './jointsToFeatures';
import {
  MAX_ABS_M,
  NamingError,
  UnitsError,
  cgspeedFps,
  detectNaming,
  guessUnits,
  toSmpl22,
} from './retarget';

export type BvhImportErrorKind = 'corrupt' | 'unsupported_skeleton' | 'units' | 'too_large' | 'too_short';

export class BvhImportError extends Error {
  override name = 'BvhImportError';
  constructor(
    message: string,
    readonly kind: BvhImportErrorKind,
    /** 1-based line of the problem, for corrupt files where one line is at fault. */
    readonly line: number | null = null,
    /** Target joints (with the source names looked for) an unsupported skeleton lacks. */
    readonly missingJoints: readonly string[] = [],
  ) {
    super(message);
  }
}

/** A file this big is not a take a person uploads to continue from (a 10-minute 60-joint take is ~40 MB). */
export const MAX_BVH_CHARS = 64 * 1024 * 1024;
const MAX_DEPTH = 256; // nesting of joints; deeper is not a body
const MAX_JOINTS = 1024; // a body with fingers and a face has ~200

export interface BvhMotion {
  readonly names: readonly string[];
  /** -1 for a root; a parent always precedes its children. */
  readonly parents: readonly number[];
  /** J × 3, file units. */
  readonly offsets: Float64Array;
  /** Per joint, e.g. ["Xposition", …, "Yrotation"], file order. */
  readonly channels: readonly (readonly string[])[];
  /** Seconds, as stated. */
  readonly frameTime: number;
  readonly nFrames: number;
  /** nFrames × total channels, joints in file order. */
  readonly frames: Float64Array;
}

const CHANNEL_NAMES = new Map<string, string>();
for (const a of 'xyz') {
  for (const kind of ['position', 'rotation']) CHANNEL_NAMES.set(`${a}${kind}`, `${a.toUpperCase()}${kind}`);
}

function short(tok: string, limit = 40): string {
  return JSON.stringify(tok.length <= limit ? tok : `${tok.slice(0, limit)}…`);
}

// Python's str.splitlines() boundaries (less the ASCII separators 0x1c-0x1e), so line numbers agree
// with the Python reader's messages.
const LINE_BREAK = /\r\n|[\n\r\v\f\x85\u2028\u2029]/;
const FLOAT = /^[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$/;
const NON_FINITE = /^[+-]?(?:nan|inf|infinity)$/i;

function parseNumber(tok: string): number | null {
  if (FLOAT.test(tok)) return Number(tok);
  if (NON_FINITE.test(tok))
    return tok.toLowerCase().includes('nan') ? Number.NaN : tok.startsWith('-') ? -Infinity : Infinity;
  return null;
}

class Tokens {
  readonly toks: [string, number][] = [];
  i = 0;
  readonly lastLine: number;

  constructor(
    lines: readonly string[],
    readonly fileName: string,
  ) {
    lines.forEach((line, k) => {
      for (const tok of line.replaceAll('{', ' { ').replaceAll('}', ' } ').split(/\s+/)) {
        if (tok !== '') this.toks.push([tok, k + 1]);
      }
    });
    this.lastLine = lines.length;
  }

  error(problem: string, line?: number): BvhImportError {
    const at = line ?? (this.i > 0 && this.i <= this.toks.length ? this.toks[this.i - 1][1] : this.lastLine);
    return new BvhImportError(`${this.fileName}: line ${at}: ${problem}`, 'corrupt', at);
  }

  peek(): string | null {
    return this.i < this.toks.length ? this.toks[this.i][0] : null;
  }

  next(what: string): string {
    if (this.i >= this.toks.length) {
      throw this.error(`HIERARCHY ends while expecting ${what} (unbalanced braces or truncated file)`);
    }
    return this.toks[this.i++][0];
  }

  expect(literal: string): void {
    const tok = this.next(JSON.stringify(literal));
    if (tok.toLowerCase() !== literal.toLowerCase())
      throw this.error(`expected "${literal}", found ${short(tok)}`);
  }

  number(what: string): number {
    const tok = this.next(what);
    const v = parseNumber(tok);
    if (v === null) throw this.error(`${what}: ${short(tok)} is not a number`);
    if (!Number.isFinite(v)) throw this.error(`${what} is ${tok}`);
    return v;
  }

  count(what: string, maximum: number): number {
    const tok = this.next(what);
    if (!/^[+-]?\d+$/.test(tok)) throw this.error(`${what}: ${short(tok)} is not a whole number`);
    const v = Number(tok);
    if (!(v >= 0 && v <= maximum)) throw this.error(`${what} is ${short(tok)}, expected 0 to ${maximum}`);
    return v;
  }
}

function parseHierarchy(
  lines: readonly string[],
  fileName: string,
): { names: string[]; parents: number[]; offsets: number[][]; channels: string[][] } {
  const tk = new Tokens(lines, fileName);
  tk.expect('HIERARCHY');
  const names: string[] = [];
  const parents: number[] = [];
  const offsets: (number[] | null)[] = [];
  const channels: (string[] | null)[] = [];
  const stack: number[] = [];
  const seen = new Set<string>();
  for (;;) {
    const tok = tk.peek();
    if (tok === null) break;
    tk.next('a keyword');
    const key = tok.toUpperCase();
    if (key === 'ROOT' || key === 'JOINT') {
      if (key === 'ROOT' && stack.length > 0) throw tk.error('ROOT inside another joint');
      if (key === 'JOINT' && stack.length === 0) throw tk.error('JOINT outside any ROOT');
      const joint = tk.next('a joint name');
      if (joint === '{' || joint === '}') throw tk.error(`${tok} has no name`);
      if (seen.has(joint)) throw tk.error(`joint name ${short(joint)} appears twice`);
      if (names.length >= MAX_JOINTS) throw tk.error(`more than ${MAX_JOINTS} joints`);
      if (stack.length >= MAX_DEPTH) throw tk.error(`joints nested deeper than ${MAX_DEPTH}`);
      tk.expect('{');
      seen.add(joint);
      names.push(joint);
      parents.push(stack.length > 0 ? stack[stack.length - 1] : -1);
      offsets.push(null);
      channels.push(null);
      stack.push(names.length - 1);
    } else if (key === 'END') {
      if (stack.length === 0) throw tk.error('End Site outside any joint');
      tk.expect('Site');
      tk.expect('{');
      tk.expect('OFFSET');
      for (const axis of 'xyz') tk.number(`End Site OFFSET ${axis}`);
      tk.expect('}');
    } else if (key === 'OFFSET') {
      if (stack.length === 0) throw tk.error('OFFSET outside any joint');
      const j = stack[stack.length - 1];
      if (offsets[j] !== null) throw tk.error(`joint ${short(names[j])} has two OFFSETs`);
      offsets[j] = [tk.number('OFFSET x'), tk.number('OFFSET y'), tk.number('OFFSET z')];
    } else if (key === 'CHANNELS') {
      if (stack.length === 0) throw tk.error('CHANNELS outside any joint');
      const j = stack[stack.length - 1];
      if (channels[j] !== null) throw tk.error(`joint ${short(names[j])} has two CHANNELS lines`);
      const n = tk.count(`joint ${short(names[j])} CHANNELS count`, 6);
      const chans: string[] = [];
      for (let c = 0; c < n; c++) {
        const ch = tk.next('a channel name');
        const canon = CHANNEL_NAMES.get(ch.toLowerCase());
        if (canon === undefined) throw tk.error(`joint ${short(names[j])}: unknown channel ${short(ch)}`);
        if (chans.includes(canon)) throw tk.error(`joint ${short(names[j])}: channel ${canon} listed twice`);
        chans.push(canon);
      }
      channels[j] = chans;
    } else if (key === '}') {
      const j = stack.pop();
      if (j === undefined) throw tk.error("unbalanced braces: '}' without a matching '{'");
      if (offsets[j] === null) throw tk.error(`joint ${short(names[j])} has no OFFSET`);
    } else if (key === '{') {
      throw tk.error("unexpected '{'");
    } else {
      throw tk.error(`unexpected ${short(tok)} in HIERARCHY`);
    }
  }
  if (stack.length > 0) {
    throw tk.error(`unbalanced braces: ${stack.length} joint(s) not closed before MOTION`, tk.lastLine);
  }
  if (names.length === 0) throw tk.error('HIERARCHY has no joints', tk.lastLine);
  return {
    names,
    parents,
    offsets: offsets.map((o) => o ?? [0, 0, 0]),
    channels: channels.map((c) => c ?? []),
  };
}

function corrupt(fileName: string, problem: string, line: number | null = null): BvhImportError {
  return new BvhImportError(
    `${fileName}: ${line === null ? '' : `line ${line}: `}${problem}`,
    'corrupt',
    line,
  );
}

function headerValue(line: string, key: string, fileName: string, lineno: number): string {
  const colon = line.indexOf(':');
  const head = colon < 0 ? '' : line.slice(0, colon).trim().split(/\s+/).join(' ');
  if (colon < 0 || head.toLowerCase() !== key.toLowerCase()) {
    throw corrupt(fileName, `expected '${key}:', found ${short(line.trim())}`, lineno);
  }
  return line.slice(colon + 1).trim();
}

/** Parse BVH text (LF or CRLF). `fileName` is used in every error message. */
export function parseBvh(text: string, fileName: string): BvhMotion {
  if (text.length > MAX_BVH_CHARS) {
    throw new BvhImportError(
      `${fileName}: ${(text.length / 1048576).toFixed(0)} MB is more than the ${MAX_BVH_CHARS / 1048576} MB a BVH may have here`,
      'too_large',
    );
  }
  // A byte-order mark (Windows tools write one) is not part of the text; the corpus files have none.
  const lines = (text.startsWith('\uFEFF') ? text.slice(1) : text).split(LINE_BREAK);
  if (lines.length > 0 && lines[lines.length - 1] === '' && LINE_BREAK.test(text.slice(-2))) lines.pop();
  const motionAt = lines.findIndex((l) => l.trim().toUpperCase() === 'MOTION');
  if (motionAt < 0) throw corrupt(fileName, 'no MOTION section (is this a BVH file?)');
  const h = parseHierarchy(lines.slice(0, motionAt), fileName);
  const nChannels = h.channels.reduce((s, c) => s + c.length, 0);
  if (nChannels === 0) throw corrupt(fileName, 'no joint has CHANNELS');

  let k = motionAt + 1;
  const header: [number, string][] = [];
  while (header.length < 2 && k < lines.length) {
    if (lines[k].trim() !== '') header.push([k + 1, lines[k]]);
    k++;
  }
  if (header.length < 2) throw corrupt(fileName, "MOTION section ends before 'Frames:' and 'Frame Time:'");
  const [[framesLine, framesText], [timeLine, timeText]] = header;
  const framesValue = headerValue(framesText, 'Frames', fileName, framesLine);
  if (!/^[+-]?\d+$/.test(framesValue)) {
    throw corrupt(fileName, `Frames: ${short(framesValue)} is not a count`, framesLine);
  }
  const nFrames = Number(framesValue);
  const timeValue = headerValue(timeText, 'Frame Time', fileName, timeLine);
  const frameTime = parseNumber(timeValue);
  if (frameTime === null)
    throw corrupt(fileName, `Frame Time: ${short(timeValue)} is not a number`, timeLine);
  if (!(Number.isFinite(frameTime) && frameTime >= 1e-5 && frameTime <= 10)) {
    throw corrupt(fileName, `Frame Time ${short(timeValue)} is not a plausible period`, timeLine);
  }
  if (nFrames <= 0) throw corrupt(fileName, `Frames: ${nFrames}, the file has no motion`, framesLine);

  const rows = lines.slice(k);
  const nRows = rows.reduce((n, line) => n + (line.trim() !== '' ? 1 : 0), 0);
  if (nRows < nFrames) {
    throw corrupt(fileName, `truncated: Frames: says ${nFrames} but only ${nRows} frame rows follow`);
  }
  if (nRows > nFrames) throw corrupt(fileName, `Frames: says ${nFrames} but ${nRows} frame rows follow`);

  const values = new Float64Array(nFrames * nChannels);
  let frame = 0;
  rows.forEach((line, r) => {
    const toks = line.trim().split(/\s+/);
    if (toks.length === 1 && toks[0] === '') return;
    const lineno = k + 1 + r;
    if (toks.length !== nChannels) {
      throw corrupt(fileName, `frame ${frame} has ${toks.length} values, expected ${nChannels}`, lineno);
    }
    toks.forEach((tok, c) => {
      const v = parseNumber(tok);
      if (v === null) throw corrupt(fileName, `frame ${frame}: ${short(tok)} is not a number`, lineno);
      if (!Number.isFinite(v)) {
        const [joint, channel] = channelOwner(h.channels, c);
        throw corrupt(
          fileName,
          `frame ${frame}: ${h.names[joint]} ${channel} is ${tok} (NaN or infinite values)`,
          lineno,
        );
      }
      values[frame * nChannels + c] = v;
    });
    frame++;
  });
  return {
    names: h.names,
    parents: h.parents,
    offsets: Float64Array.from(h.offsets.flat()),
    channels: h.channels,
    frameTime,
    nFrames,
    frames: values,
  };
}

function channelOwner(channels: readonly (readonly string[])[], column: number): [number, string] {
  for (let j = 0; j < channels.length; j++) {
    if (column < channels[j].length) return [j, channels[j][column]];
    column -= channels[j].length;
  }
  return [0, '?'];
}

const AXES: Record<string, number> = { x: 0, y: 1, z: 2 };

/**
 * Joint positions (F × J × 3, file units) by forward kinematics, as Python's `bvh_global_positions`:
 * Euler channels in degrees, intrinsic in the listed order (`Zrotation Xrotation Yrotation` -> Rz·Rx·Ry);
 * joint global = parent global · R; position = parent position + parent global · t, where t is the
 * joint's position channels where it has them and its OFFSET otherwise.
 */
export function bvhGlobalPositions(m: BvhMotion): Float64Array {
  const nJ = m.names.length;
  const nC = m.frames.length / m.nFrames;
  const starts: number[] = [];
  let s = 0;
  for (const ch of m.channels) {
    starts.push(s);
    s += ch.length;
  }
  const pos = new Float64Array(m.nFrames * nJ * 3);
  const glob = new Float64Array(nJ * 9);
  const local = new Float64Array(9);
  for (let f = 0; f < m.nFrames; f++) {
    const row = f * nC;
    for (let j = 0; j < nJ; j++) {
      // Local rotation as a quaternion: q <- q · (cos, sin·e_axis) per channel, then one matrix.
      let w = 1;
      const q = [0, 0, 0];
      const t = [m.offsets[3 * j], m.offsets[3 * j + 1], m.offsets[3 * j + 2]];
      m.channels[j].forEach((ch, c) => {
        const value = m.frames[row + starts[j] + c];
        const axis = AXES[ch[0].toLowerCase()];
        if (ch.endsWith('position')) {
          t[axis] = value;
          return;
        }
        const half = ((value * Math.PI) / 180) * 0.5;
        const ca = Math.cos(half);
        const sa = Math.sin(half);
        const i = axis;
        const a = (i + 1) % 3;
        const b = (i + 2) % 3;
        const nw = w * ca - q[i] * sa;
        const ni = q[i] * ca + w * sa;
        const na = q[a] * ca + q[b] * sa;
        const nb = q[b] * ca - q[a] * sa;
        w = nw;
        q[i] = ni;
        q[a] = na;
        q[b] = nb;
      });
      const [x, y, z] = q;
      local[0] = 1 - 2 * (y * y + z * z);
      local[1] = 2 * (x * y - w * z);
      local[2] = 2 * (x * z + w * y);
      local[3] = 2 * (x * y + w * z);
      local[4] = 1 - 2 * (x * x + z * z);
      local[5] = 2 * (y * z - w * x);
      local[6] = 2 * (x * z - w * y);
      local[7] = 2 * (y * z + w * x);
      local[8] = 1 - 2 * (x * x + y * y);
      const p = m.parents[j];
      const o = (f * nJ + j) * 3;
      if (p < 0) {
        glob.set(local, 9 * j);
        pos[o] = t[0];
        pos[o + 1] = t[1];
        pos[o + 2] = t[2];
      } else {
        const g = 9 * p;
        for (let r = 0; r < 3; r++) {
          for (let c = 0; c < 3; c++) {
            glob[9 * j + 3 * r + c] =
              glob[g + 3 * r] * local[c] +
              glob[g + 3 * r + 1] * local[3 + c] +
              glob[g + 3 * r + 2] * local[6 + c];
          }
          const po = (f * nJ + p) * 3;
          pos[o + r] =
            pos[po + r] + glob[g + 3 * r] * t[0] + glob[g + 3 * r + 1] * t[1] + glob[g + 3 * r + 2] * t[2];
        }
      }
    }
  }
  return pos;
}

/** 1 / Frame Time, snapped to a whole number when within 0.01 % (".0333333" -> 30, not 30.00003). */
export function statedFps(frameTime: number): number {
  const fps = 1 / frameTime;
  const whole = Math.round(fps);
  return whole > 0 && Math.abs(fps - whole) <= fps / 10_000 ? whole : fps;
}

export interface SourceTake {
  /** F × 22 × 3, metres, Y up, the take's own proportions and placement, at `fps`. */
  readonly joints: Float64Array;
  readonly frames: number;
  /** The true capture rate. */
  readonly fps: number;
  readonly naming: string;
  /** Metres per file unit, and which unit that is ("fixed" for the corpus namings). */
  readonly scale: number;
  readonly unit: string;
  readonly droppedTPose: boolean;
  /** 1 / Frame Time as the file states it. */
  readonly statedFps: number;
}

/** Python's `read_bvh_take`: parse, forward kinematics, naming, 22 joints, metres, true frame rate. */
export function readBvhTake(text: string, fileName: string): SourceTake {
  const motion = parseBvh(text, fileName);
  let naming: string;
  try {
    naming = detectNaming(motion.names, fileName);
  } catch (e) {
    if (e instanceof NamingError)
      throw new BvhImportError(e.message, 'unsupported_skeleton', null, e.missing);
    throw e;
  }
  const positions = bvhGlobalPositions(motion);
  let joints = toSmpl22(motion.names, positions, motion.nFrames, naming, fileName);
  let frames = motion.nFrames;
  const stated = statedFps(motion.frameTime);
  let fps = stated;
  const droppedTPose = naming === 'cgspeed';
  if (droppedTPose) {
    // cgspeed's frame 0 is an added T-pose, and its stated rate is 120 fps whatever the capture.
    if (frames < 2) {
      throw corrupt(fileName, 'a cgspeed BVH needs its T-pose frame and at least one motion frame');
    }
    joints = joints.slice(N_JOINTS * 3);
    frames -= 1;
    fps = cgspeedFps(fileName);
  }
  if (!joints.every(Number.isFinite)) {
    throw new BvhImportError(
      `${fileName}: forward kinematics gives NaN or infinite positions (absurd values?)`,
      'units',
    );
  }
  let units;
  try {
    units = guessUnits(naming, joints, frames, fileName);
  } catch (e) {
    if (e instanceof UnitsError) throw new BvhImportError(e.message, 'units');
    throw e;
  }
  let big = 0;
  for (let i = 0; i < joints.length; i++) {
    joints[i] *= units.scale;
    big = Math.max(big, Math.abs(joints[i]));
  }
  if (!joints.every(Number.isFinite)) {
    throw new BvhImportError(`${fileName}: joint positions are NaN or infinite after scaling`, 'units');
  }
  if (big > MAX_ABS_M) {
    throw new BvhImportError(
      `${fileName}: joint positions reach ${big.toPrecision(3)} m from the origin (more than 1 km)`,
      'units',
    );
  }
  return {
    joints,
    frames,
    fps,
    naming,
    scale: units.scale,
    unit: units.unit,
    droppedTPose,
    statedFps: stated,
  };
}

export interface ImportedBvh {
  /** frames × 22 × 3, metres, Y up, 20 fps (the skeleton file's), canonical: on the floor, facing +Z. */
  readonly joints: Float32Array;
  readonly frames: number;
  readonly fps: number;
  /** (frames - 1) × 263 raw (not normalised) features: the previous motion for the first prompt. */
  readonly features: Float32Array;
  readonly featureFrames: number;
  /** "bandai" | "asf" | "cmu_max" | "cgspeed" | "mixamo". */
  readonly naming: string;
  readonly source: {
    readonly fps: number;
    readonly frames: number;
    readonly unit: string;
    readonly scale: number;
  };
  /** Things the user may want to know that did not stop the import. */
  readonly warnings: readonly string[];
}

/** The import in float64: the source take, and the joints and features on the skeleton file. */
export function importBvh64(
  text: string,
  fileName: string,
  skeleton: Skeleton,
): { take: SourceTake; joints: Float64Array; frames: number; features: Float64Array } {
  const take = readBvhTake(text, fileName);
  const at20 = resample(take.joints, take.frames, take.fps, skeleton.fps);
  const frames = at20.length / (N_JOINTS * 3);
  if (frames < 2) {
    throw new BvhImportError(
      `${fileName}: ${take.frames} frame(s) at ${take.fps} fps is less than 2 frames at ${skeleton.fps} fps`,
      'too_short',
    );
  }
  const joints = canonicalize(
    uniformSkeleton(at20, frames, skeletonBoneLengths(skeleton), skeleton.parents),
    frames,
    skeleton,
  );
  const features = jointsToFeatures(joints, frames, skeleton);
  if (!features.every(Number.isFinite)) {
    throw new BvhImportError(`${fileName}: the motion gives non-finite features`, 'units');
  }
  return { take, joints, frames, features };
}

/**
 * A user's BVH -> the 22 joints at the skeleton file's rate and proportions, and their features.
 * `skeleton` is the loaded model's skeleton file: its bone lengths are the body the model knows.
 * Throws BvhImportError (never anything else for bad text).
 */
export function importBvh(text: string, fileName: string, skeleton: Skeleton): ImportedBvh {
  const { take, joints, frames, features } = importBvh64(text, fileName, skeleton);
  const warnings: string[] = [];
  if (take.droppedTPose) warnings.push('dropped frame 0 (the T-pose cgspeed adds)');
  if (take.fps !== take.statedFps) {
    warnings.push(`read at the take's true ${take.fps} fps, not the ${take.statedFps} fps the file states`);
  }
  if (take.unit !== 'fixed') warnings.push(`units taken as ${take.unit} (from the leg length)`);
  if (take.fps !== skeleton.fps) warnings.push(`resampled from ${take.fps} fps to ${skeleton.fps} fps`);
  return {
    joints: Float32Array.from(joints),
    frames,
    fps: skeleton.fps,
    features: Float32Array.from(features),
    featureFrames: frames - 1,
    naming: take.naming,
    source: { fps: take.fps, frames: take.frames, unit: take.unit, scale: take.scale },
    warnings,
  };
}
