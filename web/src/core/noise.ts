/**
 * Seeded noise: a port of `model_export/amd/core/noise.py`, whose module docstring is THE contract.
 *
 * 1. Threefry-2x32, 20 rounds, exactly Random123's `threefry2x32_20`: rotations 13, 15, 26, 6, 17, 29,
 *    16, 24; ks = (k0, k1, 0x1BD11BDA ^ k0 ^ k1); key added before round 0 and injected after every 4th
 *    round (after round 4s: x0 += ks[s mod 3], x1 += ks[(s+1) mod 3] + s); arithmetic modulo 2^32.
 * 2. key = (seed, segment), counter = (step, k), all integers in [0, 2^32 − 1]; counter (step, k) gives
 *    the words (a_k, b_k).
 * 3. The uint32 stream of (seed, segment, step) is a_0, b_0, a_1, b_1, …; `bits(…, n)` is its first n.
 * 4. u1 = (a_k + 1) / 2^32, u2 = (b_k + 1) / 2^32, both in (0, 1], exact in float64.
 * 5. Box–Muller in float64: r = sqrt(−2 ln u1), θ = 2π u2; element 2k = r cos θ, element 2k+1 = r sin θ,
 *    rounded to float32 at the end; `normals(…, n)` is the first n (a prefix of any longer draw).
 *
 * Integer streams equal Python's exactly; normals agree within 1e-6. Words are plain numbers kept in
 * [0, 2^32) with `>>> 0`: a sum of two words is below 2^33, exact in a double, so no BigInt is needed.
 */

const ROTATIONS = [13, 15, 26, 6, 17, 29, 16, 24] as const;
const KS_PARITY = 0x1bd11bda;
const ROUNDS = 20;
const UINT32_MAX = 0xffffffff;
const TWO_POW_32 = 4294967296;

function checkWord(name: string, v: number): void {
  if (!Number.isInteger(v) || v < 0 || v > UINT32_MAX) {
    throw new RangeError(`${name} must be an integer in [0, 2^32 - 1], got ${v}`);
  }
}

/** Random123's threefry2x32_20 of one counter under one key; returns the two output words. */
export function threefry2x32(ctr0: number, ctr1: number, key0: number, key1: number): [number, number] {
  const out = new Uint32Array(2);
  threefryInto(ctr0 >>> 0, ctr1 >>> 0, key0 >>> 0, key1 >>> 0, out, 0);
  return [out[0], out[1]];
}

// The hot path: writes the two words to out[at], out[at + 1] without allocating.
function threefryInto(c0: number, c1: number, k0: number, k1: number, out: Uint32Array, at: number): void {
  const ks0 = k0;
  const ks1 = k1;
  const ks2 = (k0 ^ k1 ^ KS_PARITY) >>> 0;
  let x0 = (c0 + ks0) >>> 0;
  let x1 = (c1 + ks1) >>> 0;
  for (let r = 0; r < ROUNDS; r++) {
    const rot = ROTATIONS[r % 8];
    x0 = (x0 + x1) >>> 0;
    x1 = ((x1 << rot) | (x1 >>> (32 - rot))) >>> 0;
    x1 = (x1 ^ x0) >>> 0;
    if (r % 4 === 3) {
      const s = (r + 1) / 4;
      const m = s % 3;
      x0 = (x0 + (m === 0 ? ks0 : m === 1 ? ks1 : ks2)) >>> 0;
      x1 = (x1 + (m === 0 ? ks1 : m === 1 ? ks2 : ks0)) >>> 0;
      x1 = (x1 + s) >>> 0;
    }
  }
  out[at] = x0;
  out[at + 1] = x1;
}

function words(seed: number, segment: number, step: number, n: number): Uint32Array {
  checkWord('seed', seed);
  checkWord('segment', segment);
  checkWord('step', step);
  if (!Number.isInteger(n) || n < 0) throw new RangeError(`n must be a non-negative integer, got ${n}`);
  const pairs = Math.ceil(n / 2);
  if (pairs > UINT32_MAX + 1) {
    throw new RangeError(`at most 2^33 numbers per (seed, segment, step), asked for ${n}`);
  }
  const out = new Uint32Array(2 * pairs);
  for (let k = 0; k < pairs; k++) threefryInto(step, k, seed, segment, out, 2 * k);
  return out;
}

/** The first n uint32 words of the stream a_0, b_0, a_1, b_1, … of (seed, segment, step). */
export function bits(seed: number, segment: number, step: number, n: number): Uint32Array {
  return words(seed, segment, step, n).subarray(0, n);
}

/** n standard normals (float32) for (seed, segment, step), by the contract above. */
export function normals(seed: number, segment: number, step: number, n: number): Float32Array {
  const w = words(seed, segment, step, n);
  const out = new Float32Array(n);
  for (let k = 0; 2 * k < n; k++) {
    const u1 = (w[2 * k] + 1) / TWO_POW_32;
    const u2 = (w[2 * k + 1] + 1) / TWO_POW_32;
    const r = Math.sqrt(-2 * Math.log(u1));
    const theta = 2 * Math.PI * u2;
    out[2 * k] = r * Math.cos(theta);
    if (2 * k + 1 < n) out[2 * k + 1] = r * Math.sin(theta);
  }
  return out;
}
