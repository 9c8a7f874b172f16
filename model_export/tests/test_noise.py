"""Seeded noise: Random123's known answers first, then the stream contract, then the statistics."""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from amd.core.noise import UINT32_MAX, bits, normals, threefry2x32

VECTORS = Path(__file__).resolve().parents[2] / "testdata" / "noise.json"

# Random123's kat_vectors, threefry2x32_20: counter, key, expected output.
KAT = [
    ((0x00000000, 0x00000000), (0x00000000, 0x00000000), (0x6B200159, 0x99BA4EFE)),
    ((0xFFFFFFFF, 0xFFFFFFFF), (0xFFFFFFFF, 0xFFFFFFFF), (0x1CB996FC, 0xBB002BE7)),
    ((0x243F6A88, 0x85A308D3), (0x13198A2E, 0x03707344), (0xC4923A9C, 0x483DF7A0)),
]


@pytest.mark.parametrize(("ctr", "key", "want"), KAT)
def test_threefry2x32_20_matches_random123_known_answers(ctr, key, want) -> None:
    x0, x1 = threefry2x32(*ctr, *key)
    assert (int(x0[0]), int(x1[0])) == want


def test_threefry_vectorised_equals_one_call_at_a_time_without_overflow_warnings() -> None:
    ctr0 = np.array([0, 1, UINT32_MAX, 0x243F6A88], dtype=np.uint32)
    ctr1 = np.array([0, 2, UINT32_MAX, 0x85A308D3], dtype=np.uint32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        x0, x1 = threefry2x32(ctr0, ctr1, 0x13198A2E, 0x03707344)
        for i in range(len(ctr0)):
            y0, y1 = threefry2x32(int(ctr0[i]), int(ctr1[i]), 0x13198A2E, 0x03707344)
            assert (x0[i], x1[i]) == (y0[0], y1[0])
    assert x0.dtype == np.uint32 and x1.dtype == np.uint32


def test_bits_interleave_the_two_words_of_counter_step_k() -> None:
    seed, segment, step = 12345, 3, 7
    b = bits(seed, segment, step, 9)
    for k in range(5):
        x0, x1 = threefry2x32(step, k, seed, segment)
        assert b[2 * k] == x0[0]
        if 2 * k + 1 < 9:
            assert b[2 * k + 1] == x1[0]


def test_normals_are_box_muller_of_the_bits_rounded_to_float32() -> None:
    b = bits(1, 0, 0, 6).astype(np.float64)
    u1, u2 = (b[0::2] + 1) / 2**32, (b[1::2] + 1) / 2**32
    r, theta = np.sqrt(-2 * np.log(u1)), 2 * np.pi * u2
    want = np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1).ravel().astype(np.float32)
    got = normals(1, 0, 0, 6)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, want)


def test_a_shorter_draw_is_a_prefix_of_a_longer_one() -> None:
    long = normals(9, 2, 5, 101)
    for n in (0, 1, 2, 7, 100):
        np.testing.assert_array_equal(normals(9, 2, 5, n), long[:n])
        np.testing.assert_array_equal(bits(9, 2, 5, n), bits(9, 2, 5, 101)[:n])


def test_same_address_same_numbers_and_every_address_field_matters() -> None:
    base = normals(42, 1, 3, 256)
    np.testing.assert_array_equal(base, normals(42, 1, 3, 256))
    for other in (normals(43, 1, 3, 256), normals(42, 2, 3, 256), normals(42, 1, 4, 256)):
        assert not np.any(other == base)


@pytest.mark.parametrize("bad", [-1, 2**32, 1.5, True])
def test_words_outside_uint32_are_refused(bad) -> None:
    with pytest.raises(ValueError, match="2\\^32"):
        normals(bad, 0, 0, 4)
    with pytest.raises(ValueError, match="2\\^32"):
        normals(0, bad, 0, 4)
    with pytest.raises(ValueError, match="2\\^32"):
        normals(0, 0, bad, 4)


def test_one_million_normals_have_mean_0_and_std_1() -> None:
    z = normals(2024, 0, 0, 1_000_000).astype(np.float64)
    assert abs(z.mean()) < 0.005
    assert abs(z.std() - 1.0) < 0.005
    # Box-Muller's two outputs of one counter are independent too.
    assert abs(np.corrcoef(z[0::2], z[1::2])[0, 1]) < 0.01
    assert np.all(np.isfinite(z)) and np.abs(z).max() < 6.7  # sqrt(-2 ln 2^-32) = 6.66


def test_adjacent_segments_and_steps_are_uncorrelated() -> None:
    n = 1_000_000
    a = normals(7, 0, 0, n).astype(np.float64)
    for b in (normals(7, 1, 0, n), normals(7, 0, 1, n), normals(8, 0, 0, n)):
        assert abs(np.corrcoef(a, b.astype(np.float64))[0, 1]) < 0.005  # 5 sigma at n = 1e6


def test_raw_bits_are_uniform() -> None:
    b = bits(3, 0, 0, 1_000_000)
    counts = np.bincount(b >> np.uint32(28), minlength=16)  # top 4 bits
    assert counts.min() > 1_000_000 / 16 * 0.98 and counts.max() < 1_000_000 / 16 * 1.02
    low = b & np.uint32(1)
    assert abs(low.mean() - 0.5) < 0.005


def test_one_million_normals_take_well_under_a_second() -> None:
    # Measured ~0.1 s on two cores; the bound only catches a fall back to per-element Python.
    t0 = time.perf_counter()
    normals(0, 0, 0, 1_000_000)
    assert time.perf_counter() - t0 < 5.0


def test_committed_vectors_are_what_the_code_writes() -> None:
    assert VECTORS.is_file(), f"{VECTORS} not written (`amd vectors --out testdata`)"
    doc = json.loads(VECTORS.read_text())
    assert doc["tolerance"] == {"bits": 0, "normals": 1e-6}
    assert [(tuple(c["ctr"]), tuple(c["key"]), tuple(c["out"])) for c in doc["kat"]] == KAT
    for s in doc["streams"]:
        assert bits(s["seed"], s["segment"], s["step"], s["n"]).tolist() == s["bits"]
        np.testing.assert_array_equal(normals(s["seed"], s["segment"], s["step"], s["n"]), np.float32(s["normals"]))
