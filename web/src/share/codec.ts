// The share link: the whole spec (prompts, durations, seeds, modes, model version) in the URL
// fragment, so a link reproduces the clip in any browser with no server. The fragment never reaches a
// server (browsers do not send it), and is read back as untrusted input:
//
//     #s=<link version>.<base64url of zlib(JSON of the spec)>
//
// zlib rather than raw deflate for its Adler-32: a tampered or truncated link fails to inflate instead
// of decoding to some other spec. Limits (`share_fragment_bytes`: encoded and decoded) come from
// limits.json; decoding stops inflating as soon as the decoded limit is passed (no zip bomb).

import { LIMITS, type Limits } from '../core/limits';
import { SPEC_VERSION, validateSpec } from '../core/validator';
import type { Spec } from '../timeline/timeline';

/** Bumped when the fragment's layout changes; older links are refused with a message, not misread. */
export const LINK_VERSION = 1;
const PREFIX = 's=';

export type LinkCode = 'link_too_large' | 'link_corrupt' | 'link_old_version' | 'link_invalid';

export type Decoded =
  | { readonly ok: true; readonly spec: Spec }
  | { readonly ok: false; readonly code: LinkCode; readonly message: string };

export type Encoded =
  | { readonly ok: true; readonly fragment: string }
  | { readonly ok: false; readonly code: 'link_too_large'; readonly message: string };

function base64url(bytes: Uint8Array): string {
  let binary = '';
  for (const b of bytes) binary += String.fromCharCode(b);
  return btoa(binary).replaceAll('+', '-').replaceAll('/', '_').replace(/=+$/, '');
}

function fromBase64url(text: string): Uint8Array | null {
  if (!/^[A-Za-z0-9_-]*$/.test(text) || text.length % 4 === 1) return null;
  const padded = text.replaceAll('-', '+').replaceAll('_', '/') + '='.repeat((4 - (text.length % 4)) % 4);
  try {
    return Uint8Array.from(atob(padded), (c) => c.charCodeAt(0));
  } catch {
    return null;
  }
}

async function deflate(bytes: Uint8Array): Promise<Uint8Array> {
  const stream = new Blob([bytes as Uint8Array<ArrayBuffer>])
    .stream()
    .pipeThrough(new CompressionStream('deflate'));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

/** Inflates at most `limit` bytes; null when the data is not zlib or its checksum fails, 'too large' past the limit. */
async function inflate(bytes: Uint8Array, limit: number): Promise<Uint8Array | null | 'too large'> {
  const stream = new Blob([bytes as Uint8Array<ArrayBuffer>])
    .stream()
    .pipeThrough(new DecompressionStream('deflate'));
  const reader = stream.getReader();
  const chunks: Uint8Array[] = [];
  let total = 0;
  try {
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      total += value.length;
      if (total > limit) {
        await reader.cancel();
        return 'too large';
      }
      chunks.push(value);
    }
  } catch {
    return null; // bad header, bad data or a checksum that does not match: tampered or truncated
  }
  const out = new Uint8Array(total);
  let at = 0;
  for (const c of chunks) {
    out.set(c, at);
    at += c.length;
  }
  return out;
}

/** The fragment (without '#') for `spec`, or why there is none (then a short link is the way). */
export async function encodeSpec(spec: Spec, limits: Limits = LIMITS): Promise<Encoded> {
  const json = new TextEncoder().encode(JSON.stringify(spec));
  const fragment = `${PREFIX}${LINK_VERSION}.${base64url(await deflate(json))}`;
  const rule = limits.share_fragment_bytes;
  if (json.length > rule.decoded || fragment.length > rule.encoded) {
    return {
      ok: false,
      code: 'link_too_large',
      message: `This timeline does not fit in a link (${rule.encoded} bytes at most); use a short link instead.`,
    };
  }
  return { ok: true, fragment };
}

/** Whether `fragment` (location.hash without '#') is meant to be a share link at all. */
export function isShareFragment(fragment: string): boolean {
  return fragment.startsWith(PREFIX);
}

/** The spec in a share fragment, checked as `core/validator.ts` checks any spec; never throws. */
export async function decodeSpec(fragment: string, limits: Limits = LIMITS): Promise<Decoded> {
  const fail = (code: LinkCode, message: string): Decoded => ({ ok: false, code, message });
  const rule = limits.share_fragment_bytes;
  if (fragment.length > rule.encoded) {
    return fail('link_too_large', `This link is longer than a share link can be (${rule.encoded} bytes).`);
  }
  const corrupt = fail('link_corrupt', 'This link is damaged (cut off or changed); ask for it again.');
  const body = /^s=(\d+)\.(.*)$/s.exec(fragment);
  if (body === null) return corrupt;
  if (Number(body[1]) !== LINK_VERSION) {
    return fail(
      'link_old_version',
      `This link was made by another version of the studio (link format ${body[1]}); it cannot be opened here.`,
    );
  }
  const bytes = fromBase64url(body[2]);
  if (bytes === null) return corrupt;
  const json = await inflate(bytes, rule.decoded);
  if (json === 'too large') {
    return fail('link_too_large', `This link holds more than a timeline can (${rule.decoded} bytes).`);
  }
  if (json === null) return corrupt;
  let doc: unknown;
  try {
    doc = JSON.parse(new TextDecoder('utf-8', { fatal: true }).decode(json));
  } catch {
    return corrupt;
  }
  if (typeof doc === 'object' && doc !== null && 'version' in doc && doc.version !== SPEC_VERSION) {
    return fail(
      'link_old_version',
      `This link holds a timeline of another format (version ${String(doc.version)}); it cannot be opened here.`,
    );
  }
  const violations = validateSpec(doc, limits);
  if (violations.length > 0) {
    const where = violations.map((v) => `${v.pointer || '/'} (${v.code})`).join(', ');
    return fail('link_invalid', `This link holds a timeline the studio refuses: ${where}.`);
  }
  return { ok: true, spec: doc as Spec };
}
