// Every limit of RELIABILITY.md section 2, read from `limits.json` at the repository root: the one place
// the numbers live. The backend (`amd_server.limits`), the OpenAPI schema, the tests and this studio read
// the same file, so no limit is written as a literal in TypeScript (V7; validator.test.ts scans web/src).
// `parseLimits` checks the file's shape as strictly as the Python model does (exact keys, strict types),
// so a typo in the file fails on load instead of loosening a limit silently. Keys keep the file's names.

import limitsFile from '../../../limits.json';

export class LimitsError extends Error {
  override name = 'LimitsError';
}

/** Reads one value of the file at a JSON pointer, or throws a LimitsError naming the pointer. */
type Reader<T> = (value: unknown, at: string) => T;

function fail(at: string, what: string): never {
  throw new LimitsError(`limits.json: ${at || '/'} must be ${what}`);
}

function isPlainObject(value: unknown): value is Readonly<Record<string, unknown>> {
  if (typeof value !== 'object' || value === null || Array.isArray(value)) return false;
  const proto: unknown = Object.getPrototypeOf(value);
  return proto === Object.prototype || proto === null;
}

/** An integer JavaScript holds exactly (the file's largest is 2^32 - 1). */
const integer: Reader<number> = (v, at) => {
  if (typeof v !== 'number' || !Number.isSafeInteger(v)) fail(at, 'an integer');
  return v;
};

const finite: Reader<number> = (v, at) => {
  if (typeof v !== 'number' || !Number.isFinite(v)) fail(at, 'a finite number');
  return v;
};

const text: Reader<string> = (v, at) => {
  if (typeof v !== 'string') fail(at, 'a string');
  return v;
};

function list<T>(item: Reader<T>): Reader<readonly T[]> {
  return (v, at) => {
    if (!Array.isArray(v)) fail(at, 'an array');
    return Object.freeze(v.map((x: unknown, i) => item(x, `${at}/${i}`)));
  };
}

function record<T>(item: Reader<T>): Reader<Readonly<Record<string, T>>> {
  return (v, at) => {
    if (!isPlainObject(v)) fail(at, 'an object');
    const out: Record<string, T> = {};
    for (const [key, x] of Object.entries(v)) out[key] = item(x, `${at}/${key}`);
    return Object.freeze(out);
  };
}

type Shape = Record<string, Reader<unknown>>;
type Read<S extends Shape> = { readonly [K in keyof S]: S[K] extends Reader<infer T> ? T : never };

/** An object with exactly the members of `shape`: a missing or an unknown member is an error. */
function object<S extends Shape>(shape: S): Reader<Read<S>> {
  return (v, at) => {
    if (!isPlainObject(v)) fail(at, 'an object');
    for (const key of Object.keys(v)) {
      if (!Object.hasOwn(shape, key)) fail(`${at}/${key}`, 'absent (unknown member)');
    }
    const out: Record<string, unknown> = {};
    for (const [key, read] of Object.entries(shape)) {
      if (!Object.hasOwn(v, key)) fail(`${at}/${key}`, 'present');
      out[key] = read(v[key], `${at}/${key}`);
    }
    return Object.freeze(out) as Read<S>;
  };
}

const countRange = object({ min: integer, max: integer });

// The same sections and types as `amd_server.limits.Limits`.
const readLimits = object({
  source: text,
  prompt: object({ min_code_points: integer, max_code_points: integer }),
  blocks: countRange,
  duration_s: object({ min: finite, max: finite, step: finite, step_tolerance: finite }),
  seed: countRange,
  modes: list(text),
  total_motion_s: object({ max: integer }),
  motion: object({
    joints: integer,
    coords: integer,
    fps: integer,
    max_frames: integer,
    precision_m: finite,
  }),
  json_body_bytes: integer,
  json_max_depth: integer,
  clip_body_bytes: integer,
  share_fragment_bytes: object({ encoded: integer, decoded: integer }),
  audio_upload_bytes: integer,
  audio_formats: object({ codecs: record(list(text)), channels: countRange, sample_rate_hz: countRange }),
  audio_decoded_s: integer,
  decode: object({ deadline_s: integer, address_space_bytes: integer, threads: integer }),
  pool: object({ workers_per_cpu: integer, queue_per_worker: integer }),
  rate_per_ip: object({ window_s: integer, quota: record(integer) }),
  clip_id: object({ bytes: integer, length: integer, last_chars: text }),
  music: object({
    title_max_code_points: integer,
    tempo_bpm: object({ min: finite, max: finite }),
    time_s: object({ min: finite, max: finite }),
    max_beats: integer,
    max_downbeats: integer,
    onset_fps: integer,
    onset_max_frames: integer,
    onset_levels: integer,
    time_decimals: integer,
  }),
});

export type Limits = ReturnType<typeof readLimits>;

/** The limits file's parsed JSON, checked; throws a LimitsError naming the first wrong field. */
export function parseLimits(json: unknown): Limits {
  return readLimits(json, '');
}

/** Durations are whole multiples of the step: 5 steps per second for a 0.2 s step. */
export function stepsPerSecond(limits: Limits): number {
  return Math.round(1 / limits.duration_s.step);
}

/** The repository's limits.json, bundled with the studio at build time. */
export const LIMITS: Limits = parseLimits(limitsFile);
