// Source skeletons -> the 22 SMPL-order joints, by joint names; units; the cgspeed frame-rate rule.
// Port of `model_export/amd/data/retarget.py`. The naming tables themselves are not written here: they
// are `testdata/bvh_namings.json`, which `amd vectors` writes from the Python tables, so the browser
// reads the same data the corpus pipeline uses (a table edited in Python reaches the studio on the
// next `amd vectors`, and the test run fails until it is committed).
import namingsFile from '../../../testdata/bvh_namings.json';
import { JOINT_NAMES, N_JOINTS } from '../core/skeleton';

/** Weighted source joints a target joint sits at; weights sum to 1 (a midpoint is two halves). */
export type Source = readonly (readonly [name: string, weight: number])[];
export type NamingTable = Readonly<Record<string, Source>>;

interface NamingsFile {
  order: string[];
  namings: Record<string, Record<string, [string, number][]>>;
  signatures: Record<string, string[]>;
  fixed_scales: Record<string, number>;
  unit_candidates: [string, number][];
  leg_range_m: [number, number];
  max_abs_m: number;
  cgspeed_fps: { default: number; slow: number; slow_subjects: number[]; slow_takes: [number, number][] };
}

function fail(what: string): never {
  throw new Error(`testdata/bvh_namings.json: ${what} (regenerate it with \`amd vectors\`)`);
}

/** Checks the shape of the bundled tables once, so a bad file fails on load, not as a wrong pose. */
function parseNamingsFile(data: unknown): NamingsFile {
  const d = data as Partial<NamingsFile> | null;
  if (typeof d !== 'object' || d === null) fail('expected an object');
  if (!Array.isArray(d.order) || d.order.length === 0) fail('"order" must list the namings');
  const namings = d.namings ?? fail('no "namings"');
  for (const naming of d.order) {
    const table = namings[naming] ?? fail(`no table for "${naming}"`);
    for (const joint of JOINT_NAMES) {
      const src = table[joint] as unknown;
      const ok =
        Array.isArray(src) &&
        src.length > 0 &&
        src.every((e: unknown) => Array.isArray(e) && typeof e[0] === 'string' && typeof e[1] === 'number');
      if (!ok) fail(`"${naming}" has no source for ${joint}`);
    }
  }
  if (
    typeof d.fixed_scales !== 'object' ||
    !Array.isArray(d.unit_candidates) ||
    !Array.isArray(d.leg_range_m)
  ) {
    fail('"fixed_scales", "unit_candidates" and "leg_range_m" are required');
  }
  if (
    typeof d.max_abs_m !== 'number' ||
    typeof d.cgspeed_fps !== 'object' ||
    typeof d.signatures !== 'object'
  ) {
    fail('"max_abs_m", "cgspeed_fps" and "signatures" are required');
  }
  return d as NamingsFile;
}

const FILE = parseNamingsFile(namingsFile);

/** Namings in the order they are tried; the first whose every source joint (and signature) is present wins. */
export const NAMING_ORDER: readonly string[] = FILE.order;
export const NAMINGS: Readonly<Record<string, NamingTable>> = FILE.namings;
/** Names a naming needs besides its table's, to tell it from a look-alike (cgspeed vs Mixamo). */
export const SIGNATURES: Readonly<Record<string, readonly string[]>> = FILE.signatures;
/** Metres per file unit of the corpus namings (Bandai centimetres, CMU units). */
export const FIXED_SCALES: Readonly<Record<string, number>> = FILE.fixed_scales;
/** Candidate units of user files, tried in order by the leg length they imply. */
export const UNIT_CANDIDATES: readonly (readonly [unit: string, metres: number])[] = FILE.unit_candidates;
export const LEG_RANGE_M: readonly [number, number] = FILE.leg_range_m;
export const MAX_ABS_M: number = FILE.max_abs_m;

/** A skeleton this reader cannot map: `missing` lists the target joints (with their source names). */
export class NamingError extends Error {
  override name = 'NamingError';
  constructor(
    message: string,
    readonly closest: string,
    readonly missing: readonly string[],
  ) {
    super(message);
  }
}

// "mixamorig:Hips", "Character1:Hips", "rig|Hips", "mixamorig_Hips" -> "hips" (Python's `_PREFIX`).
const PREFIX = /^(?:.*[:|])|^mixamorig\d*_/i;

export function normaliseName(name: string): string {
  return name.trim().replace(PREFIX, '').toLowerCase();
}

function lookup(names: readonly string[]): Map<string, number> {
  const out = new Map<string, number>();
  // The exact name first, then without its prefix, as Python's `_lookup`.
  names.forEach((n, i) => {
    if (!out.has(n.toLowerCase())) out.set(n.toLowerCase(), i);
  });
  names.forEach((n, i) => {
    const key = normaliseName(n);
    if (!out.has(key)) out.set(key, i);
  });
  return out;
}

interface Resolved {
  found: Map<string, [number, number][]>;
  missing: string[];
}

function resolve(table: NamingTable, index: Map<string, number>): Resolved {
  const found = new Map<string, [number, number][]>();
  const missing: string[] = [];
  for (const joint of JOINT_NAMES) {
    const src = table[joint];
    const idx = src.map(([s, w]) => [index.get(s.toLowerCase()), w] as const);
    if (idx.some(([i]) => i === undefined)) {
      missing.push(`${joint} (${src.map(([s]) => s).join(' + ')})`);
    } else {
      found.set(
        joint,
        idx.map(([i, w]) => [i ?? -1, w]),
      );
    }
  }
  return { found, missing };
}

/** The naming ("bandai", "asf", "cmu_max", "cgspeed", "mixamo") whose 22 joints are all present. */
export function detectNaming(names: readonly string[], fileName = 'skeleton'): string {
  const index = lookup(names);
  let best: { n: number; naming: string; missing: string[] } | null = null;
  for (const naming of NAMING_ORDER) {
    const { found, missing } = resolve(NAMINGS[naming], index);
    const signature = SIGNATURES[naming] ?? [];
    if (missing.length === 0 && signature.every((s) => index.has(s.toLowerCase()))) return naming;
    if (best === null || found.size > best.n) best = { n: found.size, naming, missing };
  }
  if (best === null) throw new Error('no naming tables loaded');
  throw new NamingError(
    `${fileName}: unknown skeleton naming (closest: ${best.naming}, ${best.n}/${N_JOINTS} joints); ` +
      `target joints not found: ${best.missing.join(', ')}`,
    best.naming,
    best.missing,
  );
}

/** W (22 × J, row-major) with smpl = W · source joints; each row's weights sum to 1. */
export function mappingMatrix(names: readonly string[], naming: string, fileName = 'skeleton'): Float64Array {
  const table = NAMINGS[naming] as NamingTable | undefined;
  if (table === undefined) {
    throw new NamingError(
      `${fileName}: unknown naming "${naming}"; known: ${NAMING_ORDER.join(', ')}`,
      '',
      [],
    );
  }
  const { found, missing } = resolve(table, lookup(names));
  if (missing.length > 0) {
    throw new NamingError(
      `${fileName}: not a ${naming} skeleton; target joints not found: ${missing.join(', ')}`,
      naming,
      missing,
    );
  }
  const w = new Float64Array(N_JOINTS * names.length);
  JOINT_NAMES.forEach((joint, k) => {
    for (const [i, weight] of found.get(joint) ?? []) w[k * names.length + i] += weight;
  });
  return w;
}

/** Source joint positions (F × J × 3) -> the 22 SMPL-order joints (F × 22 × 3), same units. */
export function toSmpl22(
  names: readonly string[],
  positions: Float64Array,
  frames: number,
  naming: string,
  fileName = 'skeleton',
): Float64Array {
  const nJ = names.length;
  if (positions.length !== frames * nJ * 3) {
    throw new RangeError(`positions have ${positions.length} values, expected ${frames} × ${nJ} × 3`);
  }
  const w = mappingMatrix(names, naming, fileName);
  const rows: [number, number][][] = [];
  for (let k = 0; k < N_JOINTS; k++) {
    const row: [number, number][] = [];
    for (let i = 0; i < nJ; i++) if (w[k * nJ + i] !== 0) row.push([i, w[k * nJ + i]]);
    rows.push(row);
  }
  const out = new Float64Array(frames * N_JOINTS * 3);
  for (let f = 0; f < frames; f++) {
    for (let k = 0; k < N_JOINTS; k++) {
      for (let c = 0; c < 3; c++) {
        let s = 0;
        for (const [i, weight] of rows[k]) s += weight * positions[(f * nJ + i) * 3 + c];
        out[(f * N_JOINTS + k) * 3 + c] = s;
      }
    }
  }
  return out;
}

function median(values: number[]): number {
  const v = [...values].sort((a, b) => a - b);
  const n = v.length;
  if (n === 0) return Number.NaN;
  return n % 2 === 1 ? v[(n - 1) / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

const at = (name: (typeof JOINT_NAMES)[number]): number => JOINT_NAMES.indexOf(name);

/** Median over frames and both legs of |hip - knee| + |knee - ankle| (source units). */
export function legLength(joints: Float64Array, frames: number): number {
  const dist = (f: number, a: number, b: number): number => {
    const o = f * N_JOINTS * 3;
    return Math.hypot(
      joints[o + 3 * a] - joints[o + 3 * b],
      joints[o + 3 * a + 1] - joints[o + 3 * b + 1],
      joints[o + 3 * a + 2] - joints[o + 3 * b + 2],
    );
  };
  const legs: number[] = [];
  for (const side of ['l', 'r'] as const) {
    const hip = at(`${side}_hip`);
    const knee = at(`${side}_knee`);
    const ankle = at(`${side}_ankle`);
    for (let f = 0; f < frames; f++) legs.push(dist(f, knee, hip) + dist(f, ankle, knee));
  }
  return median(legs);
}

export interface Units {
  /** Metres per source unit. */
  readonly scale: number;
  /** "centimetres", "CMU units", …; "fixed" for the corpus namings. */
  readonly unit: string;
}

/**
 * Metres per source unit: fixed for the corpus namings; for others, the unit whose leg fits.
 * `positions` are the 22 SMPL-order joints in source units; the first of metres, centimetres,
 * millimetres, inches and CMU units that puts the median hip-to-ankle leg within 0.6–1.2 m wins.
 */
export function guessUnits(
  naming: string,
  positions: Float64Array,
  frames: number,
  fileName = 'skeleton',
): Units {
  const fixed = FIXED_SCALES[naming] as number | undefined;
  if (fixed !== undefined) return { scale: fixed, unit: 'fixed' };
  const leg = legLength(positions, frames);
  if (!Number.isFinite(leg) || leg <= 0)
    throw new UnitsError(`${fileName}: cannot tell the units: leg length is ${leg}`);
  const [lo, hi] = LEG_RANGE_M;
  const fit = UNIT_CANDIDATES.find(([, s]) => lo <= leg * s && leg * s <= hi);
  if (fit === undefined) {
    const tried = UNIT_CANDIDATES.map(([unit, s]) => `${(leg * s).toPrecision(3)} m as ${unit}`).join(', ');
    throw new UnitsError(
      `${fileName}: cannot tell the units: a leg of ${leg.toPrecision(4)} units is ${tried}; none is ${lo}–${hi} m`,
    );
  }
  return { scale: fit[1], unit: fit[0] };
}

export class UnitsError extends Error {
  override name = 'UnitsError';
}

const TAKE_ID = /(?<!\d)(\d{1,3})_(\d{1,3})(?!\d)/;

/** (subject, take) from a CMU file name such as "05_03.bvh" or "cgspeed-bvh/60_04.bvh". */
export function cmuTakeId(fileName: string): [number, number] | null {
  const base = fileName.replaceAll('\\', '/').split('/').pop() ?? '';
  const stem = base.includes('.') && !base.startsWith('.') ? base.slice(0, base.lastIndexOf('.')) : base;
  const m = TAKE_ID.exec(stem);
  return m ? [Number(m[1]), Number(m[2])] : null;
}

/** cgspeed BVH state 120 (or 30) fps whatever the capture: the true rate of the take (retarget.py). */
export function cgspeedFps(fileName: string): number {
  const rule = FILE.cgspeed_fps;
  const take = cmuTakeId(fileName);
  if (
    take !== null &&
    (rule.slow_subjects.includes(take[0]) || rule.slow_takes.some(([s, t]) => s === take[0] && t === take[1]))
  ) {
    return rule.slow;
  }
  return rule.default;
}

/**
 * The names the exporters give the 22 joints: Mixamo's (from its naming table, where each SMPL joint
 * is one Mixamo joint), so an exported file is recognised by the retargeting tools that know Mixamo
 * rigs, and a file the studio exported imports back through the same table.
 */
export function exportJointNames(): string[] {
  const table = NAMINGS['mixamo'];
  return JOINT_NAMES.map((joint) => {
    const src = table[joint];
    if (src.length !== 1) throw new Error(`the mixamo table blends joints for ${joint}`);
    return src[0][0];
  });
}
