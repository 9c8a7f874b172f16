import { describe, expect, it } from 'vitest';
import { LIMITS } from '../core/limits';
import type { Spec } from '../timeline/timeline';
import { decodeSpec, encodeSpec, isShareFragment, LINK_VERSION } from './codec';

const spec: Spec = {
  version: 1,
  model: 'tiny-0123abcd',
  blocks: [
    { prompt: 'a person walks forward', duration_s: 4.2, seed: 7 },
    { prompt: 'jumps — très haut 🦘', duration_s: 2, seed: LIMITS.seed.max },
    { prompt: 'sits down', duration_s: LIMITS.duration_s.max, seed: 0 },
  ],
  modes: ['AMD', 'I'],
};

async function fragmentOf(s: Spec): Promise<string> {
  const encoded = await encodeSpec(s);
  if (!encoded.ok) throw new Error(encoded.message);
  return encoded.fragment;
}

async function zlibFragment(text: string): Promise<string> {
  const stream = new Blob([new TextEncoder().encode(text)])
    .stream()
    .pipeThrough(new CompressionStream('deflate'));
  const bytes = new Uint8Array(await new Response(stream).arrayBuffer());
  return `s=${LINK_VERSION}.${btoa(String.fromCharCode(...bytes))
    .replaceAll('+', '-')
    .replaceAll('/', '_')
    .replace(/=+$/, '')}`;
}

describe('share links', () => {
  it('round-trip the whole spec exactly, unicode included', async () => {
    const fragment = await fragmentOf(spec);
    expect(isShareFragment(fragment)).toBe(true);
    expect(fragment).toMatch(/^s=1\.[A-Za-z0-9_-]+$/);
    expect(await decodeSpec(fragment)).toEqual({ ok: true, spec });
  });

  it('fit a full timeline of long prompts in the encoded limit', async () => {
    const blocks = Array.from({ length: LIMITS.blocks.max }, (_, i) => ({
      prompt: `a person ${'walks then turns '.repeat(12)}${i}`.slice(0, LIMITS.prompt.max_code_points),
      duration_s: LIMITS.duration_s.min,
      seed: i * 7919,
    }));
    const big: Spec = { ...spec, blocks, modes: blocks.slice(1).map(() => 'F') };
    const fragment = await fragmentOf(big);
    expect(fragment.length).toBeLessThanOrEqual(LIMITS.share_fragment_bytes.encoded);
    expect(await decodeSpec(fragment)).toEqual({ ok: true, spec: big });
  });

  it('refuse a spec too large for a link, offering the short link', async () => {
    // Random 4-byte code points barely compress.
    let x = 12345;
    const noise = (): string => {
      let s = '';
      for (let k = 0; k < LIMITS.prompt.max_code_points; k++) {
        x ^= x << 13; // xorshift32
        x ^= x >>> 17;
        x ^= x << 5;
        s += String.fromCodePoint(0x20000 + ((x >>> 0) % 0xa000));
      }
      return s;
    };
    const blocks = Array.from({ length: LIMITS.blocks.max }, (_, i) => ({
      prompt: noise(),
      duration_s: 2,
      seed: i,
    }));
    const encoded = await encodeSpec({ ...spec, blocks, modes: blocks.slice(1).map(() => 'AMD') });
    expect(encoded.ok).toBe(false);
    if (!encoded.ok) expect(encoded.message).toMatch(/short link/);
  });

  it('call a changed or cut link damaged', async () => {
    const fragment = await fragmentOf(spec);
    const body = fragment.slice(fragment.indexOf('.') + 1);
    const flipped = (i: number): string => {
      const c = body[i] === 'A' ? 'B' : 'A';
      return `s=1.${body.slice(0, i)}${c}${body.slice(i + 1)}`;
    };
    for (const bad of [
      flipped(0),
      flipped(Math.floor(body.length / 2)),
      flipped(body.length - 2),
      fragment.slice(0, -6),
      's=1.',
      's=1.***',
      's=1.A',
      'nonsense',
    ]) {
      const decoded = await decodeSpec(bad);
      expect(decoded.ok, bad).toBe(false);
      if (!decoded.ok) expect(decoded.code, bad).toBe('link_corrupt');
    }
  });

  it('refuse other link and spec versions with a message saying so', async () => {
    const fragment = await fragmentOf(spec);
    const old = await decodeSpec(fragment.replace(/^s=1\./, 's=0.'));
    expect(old).toMatchObject({ ok: false, code: 'link_old_version' });
    const v2 = await decodeSpec(await zlibFragment(JSON.stringify({ ...spec, version: 2 })));
    expect(v2).toMatchObject({ ok: false, code: 'link_old_version' });
    if (!v2.ok) expect(v2.message).toMatch(/version 2/);
  });

  it('refuse oversized links before decoding, and stop inflating a bomb at the decoded limit', async () => {
    const long = `s=1.${'A'.repeat(LIMITS.share_fragment_bytes.encoded)}`;
    expect(await decodeSpec(long)).toMatchObject({ ok: false, code: 'link_too_large' });
    const bomb = await zlibFragment(' '.repeat(LIMITS.share_fragment_bytes.decoded + 1));
    expect(bomb.length).toBeLessThan(LIMITS.share_fragment_bytes.encoded);
    expect(await decodeSpec(bomb)).toMatchObject({ ok: false, code: 'link_too_large' });
  });

  it('validate what they hold like any spec, naming where it is wrong', async () => {
    const tooLong = { ...spec, blocks: [{ ...spec.blocks[0], duration_s: 99 }, ...spec.blocks.slice(1)] };
    const decoded = await decodeSpec(await zlibFragment(JSON.stringify(tooLong)));
    expect(decoded).toMatchObject({ ok: false, code: 'link_invalid' });
    if (!decoded.ok) expect(decoded.message).toContain('/blocks/0/duration_s (duration_out_of_range)');
    for (const text of ['[1,2]', '"spec"', 'null', '{"version":1}', '\u00ff\u00fe']) {
      const d = await decodeSpec(await zlibFragment(text));
      expect(d.ok, text).toBe(false);
    }
  });
});
