"""Seeded noise: the one definition of every random number the sampler draws (ported to web/src/core/noise.ts).

THE CONTRACT

1. Generator: Threefry-2x32 with 20 rounds, exactly Random123's ``threefry2x32_20`` (Salmon et al., SC'11):
   rotation constants 13, 15, 26, 6, 17, 29, 16, 24 (round r uses the (r mod 8)-th), key schedule
   ks = (k0, k1, 0x1BD11BDA ^ k0 ^ k1), the key added before round 0 and injected after every 4th round
   (after round 4s: x0 += ks[s mod 3], x1 += ks[(s+1) mod 3] + s). All arithmetic is modulo 2^32.
   Random123's known-answer vectors are the first tests on both sides.
2. Addressing: key = (seed, segment), counter = (step, k); seed, segment and step are integers in
   [0, 2^32 - 1]. Counter (step, k) gives the two words (a_k, b_k).
3. Bits: the uint32 stream of (seed, segment, step) is a_0, b_0, a_1, b_1, ...; ``bits(..., n)`` is its first
   n words.
4. Uniforms: u1 = (a_k + 1) / 2^32 and u2 = (b_k + 1) / 2^32, both in (0, 1] and exact in float64; u1 > 0 keeps
   the logarithm finite.
5. Normals (Box-Muller, float64): r = sqrt(-2 ln u1), theta = 2 pi u2; element 2k = r cos(theta), element
   2k + 1 = r sin(theta); ``normals(..., n)`` is the first n elements, each rounded to the nearest float32
   only at the end. An odd n drops the last sine, so normals(..., n) is always a prefix of normals(..., m > n).

Integer streams are identical across languages; normals agree to 1e-6 (libm's log/cos/sin may differ in the
last float64 bit, which the float32 rounding almost always absorbs).
"""

from __future__ import annotations

import numpy as np

ROTATIONS = (13, 15, 26, 6, 17, 29, 16, 24)
KS_PARITY = 0x1BD11BDA
ROUNDS = 20
UINT32_MAX = 0xFFFFFFFF
TWO_POW_32 = 4294967296.0


def _rotl(x: np.ndarray, r: int) -> np.ndarray:
    return (x << np.uint32(r)) | (x >> np.uint32(32 - r))


def threefry2x32(ctr0, ctr1, key0, key1) -> tuple[np.ndarray, np.ndarray]:
    """Random123's threefry2x32_20 on broadcast uint32 arrays (or ints); returns the two output words.

    numpy array arithmetic on uint32 wraps modulo 2^32 without warnings; everything is kept as arrays so
    no numpy *scalar* overflow (which warns) can occur.
    """
    c0, c1, k0, k1 = np.broadcast_arrays(*(_as_uint32(v) for v in (ctr0, ctr1, key0, key1)))
    ks = (k0, k1, k0 ^ k1 ^ np.uint32(KS_PARITY))
    x0 = c0 + ks[0]
    x1 = c1 + ks[1]
    for r in range(ROUNDS):
        x0 += x1
        x1 = _rotl(x1, ROTATIONS[r % 8])
        x1 ^= x0
        if r % 4 == 3:
            s = (r + 1) // 4
            x0 += ks[s % 3]
            x1 += ks[(s + 1) % 3]
            x1 += np.uint32(s)
    return x0, x1


def _as_uint32(v) -> np.ndarray:
    a = np.asarray(v)
    if a.dtype == np.uint32:
        return np.atleast_1d(a)
    if a.dtype.kind not in "iu" or (a.size and (a.min() < 0 or a.max() > UINT32_MAX)):
        raise ValueError(f"Threefry words must be integers in [0, 2^32 - 1], got {v!r}")
    return np.atleast_1d(a.astype(np.uint32))


def _check_word(name: str, v: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int | np.integer) or not 0 <= int(v) <= UINT32_MAX:
        raise ValueError(f"{name} must be an integer in [0, 2^32 - 1], got {v!r}")
    return int(v)


def _words(seed: int, segment: int, step: int, pairs: int) -> tuple[np.ndarray, np.ndarray]:
    seed, segment, step = _check_word("seed", seed), _check_word("segment", segment), _check_word("step", step)
    if pairs > UINT32_MAX + 1:
        raise ValueError(f"at most 2^33 numbers per (seed, segment, step), asked for {2 * pairs}")
    k = np.arange(pairs, dtype=np.uint32)
    return threefry2x32(np.full(pairs, step, dtype=np.uint32), k, seed, segment)


def bits(seed: int, segment: int, step: int, n: int) -> np.ndarray:
    """The first n uint32 words of the stream a_0, b_0, a_1, b_1, ... of (seed, segment, step)."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    a, b = _words(seed, segment, step, (n + 1) // 2)
    out = np.empty(2 * len(a), dtype=np.uint32)
    out[0::2], out[1::2] = a, b
    return out[:n]


def normals(seed: int, segment: int, step: int, n: int) -> np.ndarray:
    """n standard normals (float32) for (seed, segment, step), by the contract at the top of this module."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    a, b = _words(seed, segment, step, (n + 1) // 2)
    u1 = (a.astype(np.float64) + 1.0) / TWO_POW_32
    u2 = (b.astype(np.float64) + 1.0) / TWO_POW_32
    r = np.sqrt(-2.0 * np.log(u1))
    theta = 2.0 * np.pi * u2
    out = np.empty(2 * len(a), dtype=np.float64)
    out[0::2] = r * np.cos(theta)
    out[1::2] = r * np.sin(theta)
    return out[:n].astype(np.float32)
