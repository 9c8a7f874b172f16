// The timeline spec validator, ported line for line from the Python reference
// `backend/amd_server/spec.py` (the contract); both are held to `testdata/spec_vectors.json`.
//
//     {"version": 1, "model": str, "blocks": [{"prompt": str, "duration_s": number, "seed": int}], "modes": [str],
//      "music": {...} (optional)}
//
// `modes` has one entry per seam (blocks - 1). `music` follows `model_export/amd/core/music.py` rule 2
// (`music_violations`, ported here as `musicViolations`; codes `schema_violation` and `invalid_music`). The rules, beyond RELIABILITY.md section 2, as in Python:
// - Types are JavaScript's: a number is not a boolean; an integer is a number with no fractional part (so
//   `1.0` is one); `"7"` and `true` are `schema_violation`.
// - A missing member is reported at its own pointer (`/blocks/0/seed`), an unknown one at its parent (the
//   member's name is input and is never echoed).
// - One code per value: a prompt with a control character is `prompt_control_char` whatever its length; a
//   duration out of range is not also checked for its step.
// - Blocks past the block limit, and modes past the seam limit, are not examined. The total is checked only
//   when the block count is within the limits and every duration is valid; it is summed in whole steps.
// - Errors come in a fixed order (missing and unknown members of an object first), each pair once; music's
//   come last.
// Every limit comes from `limits.json` through `Limits`; none is written here.

import type { ErrorItem } from '../api/types';
import { LIMITS, stepsPerSecond, type Limits } from './limits';

/** The codes of `errors[]` items in a 422 `validation_failed` (RELIABILITY.md section 2), as the server's
 * OpenAPI document lists them: a code added on one side only fails the type check. */
export type ItemCode = ErrorItem['code'];

/** One reason a value was refused: an RFC 6901 pointer into it and a stable code, never the value. */
export interface Violation {
  readonly pointer: string;
  readonly code: ItemCode;
}

export const SPEC_VERSION = 1;
const SPEC_MEMBERS = ['version', 'model', 'blocks', 'modes'] as const;
const SPEC_OPTIONAL = ['music'] as const;
const MUSIC_MEMBERS = ['tempo_bpm', 'beats', 'downbeats', 'onset'] as const;
const MUSIC_OPTIONAL = ['title'] as const;
const BLOCK_MEMBERS = ['prompt', 'duration_s', 'seed'] as const;
const CLIP_MEMBERS = ['spec', 'motion'] as const;
const MOTION_MEMBERS = ['fps', 'joints'] as const;

/**
 * Unicode general category Zs (stable since Unicode 6.3), the only characters trimmed from a prompt's ends;
 * the same list as Python's `spec.ZS`. Not JavaScript's `trim()`, which also strips Cc, U+FEFF, U+2028 and
 * U+2029 (validator.test.ts checks this list against `\p{Zs}`).
 */
export const ZS =
  '\u0020\u00a0\u1680\u2000\u2001\u2002\u2003\u2004\u2005\u2006\u2007\u2008\u2009\u200a\u202f\u205f\u3000';
const ZS_POINTS: ReadonlySet<number> = new Set(Array.from(ZS, (ch) => ch.codePointAt(0) ?? -1));

/** Cc (U+0000-U+001F, U+007F-U+009F; immutable by Unicode policy) or a surrogate code point. */
export function isControlOrSurrogate(codePoint: number): boolean {
  return (
    codePoint <= 0x1f ||
    (codePoint >= 0x7f && codePoint <= 0x9f) ||
    (codePoint >= 0xd800 && codePoint <= 0xdfff)
  );
}

// JSON values as JavaScript parses them: an object is a plain object (a dict in Python), not null or an array.
type JsonObject = Readonly<Record<string, unknown>>;

function isObject(v: unknown): v is JsonObject {
  if (typeof v !== 'object' || v === null || Array.isArray(v)) return false;
  const proto: unknown = Object.getPrototypeOf(v);
  return proto === Object.prototype || proto === null;
}

function isNumber(v: unknown): v is number {
  return typeof v === 'number';
}

function isInteger(v: unknown): v is number {
  return Number.isInteger(v);
}

class Collector {
  readonly items: Violation[] = [];

  add(pointer: string, code: ItemCode): void {
    if (!this.items.some((v) => v.pointer === pointer && v.code === code)) this.items.push({ pointer, code });
  }

  members(doc: JsonObject, names: readonly string[], at: string, optional: readonly string[] = []): void {
    for (const name of names) {
      if (!Object.hasOwn(doc, name)) this.add(`${at}/${name}`, 'schema_violation');
    }
    if (Object.keys(doc).some((key) => !names.includes(key) && !optional.includes(key))) {
      this.add(at, 'schema_violation');
    }
  }
}

/** The code of a prompt that is not valid, or null: length in code points after trimming Zs, no normalisation. */
export function promptCode(prompt: string, limits: Limits): ItemCode | null {
  const points: number[] = [];
  for (const ch of prompt) {
    // The string iterator yields code points; a lone surrogate comes as itself.
    const c = ch.codePointAt(0) ?? 0;
    if (isControlOrSurrogate(c)) return 'prompt_control_char';
    points.push(c);
  }
  let start = 0;
  let end = points.length;
  while (start < end && ZS_POINTS.has(points[start])) start += 1;
  while (end > start && ZS_POINTS.has(points[end - 1])) end -= 1;
  const n = end - start;
  if (n < limits.prompt.min_code_points) return 'prompt_empty';
  if (n > limits.prompt.max_code_points) return 'prompt_too_long';
  return null;
}

/** The code of a duration (a number) that is not valid, or null. */
export function durationCode(d: number, limits: Limits): ItemCode | null {
  const rule = limits.duration_s;
  if (!(rule.min <= d && d <= rule.max)) return 'duration_out_of_range'; // also refuses ±Infinity
  const steps = d / rule.step;
  // Math.round and Python's round differ only at .5, where the distance is 0.5 either way.
  if (Math.abs(steps - Math.round(steps)) > rule.step_tolerance) return 'duration_off_step';
  return null;
}

/** Checks one block; returns its duration in whole steps when the duration is valid. */
function checkBlock(block: unknown, at: string, limits: Limits, out: Collector): number | null {
  if (!isObject(block)) {
    out.add(at, 'schema_violation');
    return null;
  }
  out.members(block, BLOCK_MEMBERS, at);
  if (Object.hasOwn(block, 'prompt')) {
    const prompt = block.prompt;
    if (typeof prompt !== 'string') {
      out.add(`${at}/prompt`, 'schema_violation');
    } else {
      const code = promptCode(prompt, limits);
      if (code !== null) out.add(`${at}/prompt`, code);
    }
  }
  let steps: number | null = null;
  if (Object.hasOwn(block, 'duration_s')) {
    const d = block.duration_s;
    if (!isNumber(d)) {
      out.add(`${at}/duration_s`, 'schema_violation');
    } else {
      const code = durationCode(d, limits);
      if (code !== null) out.add(`${at}/duration_s`, code);
      else steps = Math.round(d / limits.duration_s.step);
    }
  }
  if (Object.hasOwn(block, 'seed')) {
    const seed = block.seed;
    if (!isInteger(seed)) {
      out.add(`${at}/seed`, 'schema_violation');
    } else if (!(limits.seed.min <= seed && seed <= limits.seed.max)) {
      out.add(`${at}/seed`, 'seed_out_of_range');
    }
  }
  return steps;
}

function checkSpec(doc: unknown, at: string, limits: Limits, out: Collector): void {
  if (!isObject(doc)) {
    out.add(at, 'schema_violation');
    return;
  }
  out.members(doc, SPEC_MEMBERS, at, SPEC_OPTIONAL);
  if (Object.hasOwn(doc, 'version') && !(isInteger(doc.version) && doc.version === SPEC_VERSION)) {
    out.add(`${at}/version`, 'schema_violation');
  }
  if (Object.hasOwn(doc, 'model') && typeof doc.model !== 'string')
    out.add(`${at}/model`, 'schema_violation');

  let nBlocks: number | null = null;
  if (Object.hasOwn(doc, 'blocks')) {
    const blocks = doc.blocks;
    if (!Array.isArray(blocks)) {
      out.add(`${at}/blocks`, 'schema_violation');
    } else {
      nBlocks = blocks.length;
      if (nBlocks < limits.blocks.min) out.add(`${at}/blocks`, 'empty_timeline');
      else if (nBlocks > limits.blocks.max) out.add(`${at}/blocks`, 'too_many_blocks');
      // slice(0, n) is Python's [:n], negative n included.
      const steps = blocks
        .slice(0, limits.blocks.max)
        .map((b: unknown, i) => checkBlock(b, `${at}/blocks/${i}`, limits, out));
      const within = limits.blocks.min <= nBlocks && nBlocks <= limits.blocks.max;
      if (within && steps.every((s) => s !== null)) {
        const total = steps.reduce((sum, s) => sum + s, 0);
        if (total > limits.total_motion_s.max * stepsPerSecond(limits)) {
          out.add(`${at}/blocks`, 'total_too_long');
        }
      }
    }
  }

  if (Object.hasOwn(doc, 'modes')) {
    const modes = doc.modes;
    if (!Array.isArray(modes)) {
      out.add(`${at}/modes`, 'schema_violation');
    } else {
      if (nBlocks !== null && modes.length !== Math.max(nBlocks - 1, 0)) {
        out.add(`${at}/modes`, 'schema_violation');
      }
      modes.slice(0, limits.blocks.max - 1).forEach((mode: unknown, j) => {
        if (typeof mode !== 'string') out.add(`${at}/modes/${j}`, 'schema_violation');
        else if (!limits.modes.includes(mode)) out.add(`${at}/modes/${j}`, 'unknown_mode');
      });
    }
  }

  if (Object.hasOwn(doc, 'music')) {
    for (const v of musicViolations(doc.music, limits, `${at}/music`)) out.add(v.pointer, v.code);
  }
}

/** Beats or downbeats: a list of at most `most` ascending seconds inside music.time_s; the first bad item. */
function checkTimes(v: unknown, at: string, most: number, limits: Limits, out: Collector): void {
  if (!Array.isArray(v)) {
    out.add(at, 'schema_violation');
    return;
  }
  if (v.length > most) {
    out.add(at, 'invalid_music');
    return;
  }
  const { min, max } = limits.music.time_s;
  for (const [k, x] of (v as unknown[]).entries()) {
    if (!isNumber(x)) {
      out.add(`${at}/${k}`, 'schema_violation');
      return;
    }
    if (!(min <= x && x <= max) || (k > 0 && x < (v[k - 1] as number))) {
      out.add(`${at}/${k}`, 'invalid_music');
      return;
    }
  }
}

/** The music member's rule-2 violations (amd.core.music.music_violations); empty when it is valid. */
export function musicViolations(music: unknown, limits: Limits, at = '/music'): Violation[] {
  const out = new Collector();
  const rule = limits.music;
  if (!isObject(music)) {
    out.add(at, 'schema_violation');
    return out.items;
  }
  out.members(music, MUSIC_MEMBERS, at, MUSIC_OPTIONAL);
  if (Object.hasOwn(music, 'title')) {
    const title = music.title;
    if (typeof title !== 'string') {
      out.add(`${at}/title`, 'schema_violation');
    } else {
      const points = Array.from(title, (ch) => ch.codePointAt(0) ?? 0);
      if (points.some(isControlOrSurrogate) || points.length > rule.title_max_code_points) {
        out.add(`${at}/title`, 'invalid_music');
      }
    }
  }
  if (Object.hasOwn(music, 'tempo_bpm')) {
    const tempo = music.tempo_bpm;
    if (!isNumber(tempo)) out.add(`${at}/tempo_bpm`, 'schema_violation');
    else if (!(rule.tempo_bpm.min <= tempo && tempo <= rule.tempo_bpm.max)) {
      out.add(`${at}/tempo_bpm`, 'invalid_music');
    }
  }
  if (Object.hasOwn(music, 'beats')) checkTimes(music.beats, `${at}/beats`, rule.max_beats, limits, out);
  if (Object.hasOwn(music, 'downbeats')) {
    checkTimes(music.downbeats, `${at}/downbeats`, rule.max_downbeats, limits, out);
  }
  if (Object.hasOwn(music, 'onset')) {
    const onset = music.onset;
    if (!Array.isArray(onset)) {
      out.add(`${at}/onset`, 'schema_violation');
    } else if (onset.length > rule.onset_max_frames) {
      out.add(`${at}/onset`, 'invalid_music');
    } else {
      for (const [k, x] of (onset as unknown[]).entries()) {
        if (!isInteger(x)) {
          out.add(`${at}/onset/${k}`, 'schema_violation');
          break;
        }
        if (!(0 <= x && x <= rule.onset_levels)) {
          out.add(`${at}/onset/${k}`, 'invalid_music');
          break;
        }
      }
    }
  }
  return out.items;
}

/** The motion: fps, then T x joints x coords finite numbers; only the first bad place is reported. */
function checkMotion(doc: unknown, at: string, limits: Limits, out: Collector): void {
  const rule = limits.motion;
  if (!isObject(doc)) {
    out.add(at, 'schema_violation');
    return;
  }
  out.members(doc, MOTION_MEMBERS, at);
  if (Object.hasOwn(doc, 'fps')) {
    const fps = doc.fps;
    if (!isNumber(fps)) out.add(`${at}/fps`, 'schema_violation');
    else if (fps !== rule.fps) out.add(`${at}/fps`, 'invalid_motion');
  }
  if (!Object.hasOwn(doc, 'joints')) return;
  const frames = doc.joints;
  if (!Array.isArray(frames)) {
    out.add(`${at}/joints`, 'schema_violation');
    return;
  }
  if (!(1 <= frames.length && frames.length <= rule.max_frames)) {
    out.add(`${at}/joints`, 'invalid_motion');
    return;
  }
  for (const [t, frame] of (frames as unknown[]).entries()) {
    if (!Array.isArray(frame) || frame.length !== rule.joints) {
      out.add(`${at}/joints/${t}`, 'invalid_motion');
      return;
    }
    for (const [j, joint] of (frame as unknown[]).entries()) {
      if (!Array.isArray(joint) || joint.length !== rule.coords) {
        out.add(`${at}/joints/${t}/${j}`, 'invalid_motion');
        return;
      }
      for (const [k, x] of (joint as unknown[]).entries()) {
        if (!(isNumber(x) && Number.isFinite(x))) {
          out.add(`${at}/joints/${t}/${j}/${k}`, 'invalid_motion');
          return;
        }
      }
    }
  }
}

/** Every reason `value` (parsed JSON) is not a valid spec; empty when it is one. */
export function validateSpec(value: unknown, limits: Limits, at = ''): Violation[] {
  const out = new Collector();
  checkSpec(value, at, limits, out);
  return out.items;
}

/** Every reason `value` is not a valid clip `{"spec", "motion"}` (the body of POST /api/clips); empty when valid. */
export function validateClip(value: unknown, limits: Limits): Violation[] {
  const out = new Collector();
  if (!isObject(value)) {
    out.add('', 'schema_violation');
    return out.items;
  }
  out.members(value, CLIP_MEMBERS, '');
  if (Object.hasOwn(value, 'spec')) checkSpec(value.spec, '/spec', limits, out);
  if (Object.hasOwn(value, 'motion')) checkMotion(value.motion, '/motion', limits, out);
  return out.items;
}

const BASE64URL = new Set('ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_');

/**
 * Whether `s` has the form of a clip id (`amd_server.ids.ClipIdFormat`): `clip_id.length` base64url
 * characters, the last one of `clip_id.last_chars` (16 bytes leave 2 bits for the last character).
 */
export function isClipId(s: string, limits: Limits = LIMITS): boolean {
  const rule = limits.clip_id;
  if (s.length !== rule.length || rule.length < 1) return false;
  for (let i = 0; i < s.length - 1; i += 1) {
    if (!BASE64URL.has(s[i])) return false;
  }
  return rule.last_chars.includes(s[s.length - 1]);
}
