"""The sampler's pure functions and its seeded loop: exactness where the maths says so, and determinism."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from amd.core.noise import normals
from amd.core.sampler import alphas_cumprod, ddim_step, guided, renoise, sample, set_timesteps

VECTORS = Path(__file__).resolve().parents[2] / "testdata" / "sampler.json"
SHAPE = (40, 8)


def test_alphas_cumprod_is_the_linear_beta_schedule() -> None:
    a = alphas_cumprod()
    assert a.shape == (1000,) and a.dtype == np.float64
    assert a[0] == pytest.approx(1 - 1e-4, abs=1e-15)
    betas = 1 - a[1:] / a[:-1]
    np.testing.assert_allclose(betas, np.linspace(1e-4, 0.02, 1000)[1:], rtol=1e-9)
    assert np.all(np.diff(a) < 0)
    assert a[-1] == pytest.approx(4.035e-5, rel=1e-3)  # DDPM's linear schedule ends nearly at pure noise


@pytest.mark.parametrize("n", [1, 2, 3, 7, 10, 20, 50, 999, 1000])
def test_set_timesteps_trailing_descending_from_T_minus_1(n: int) -> None:
    ts = set_timesteps(n)
    assert len(ts) == n and ts.dtype == np.int64
    assert ts[0] == 999
    assert np.all(np.diff(ts) < 0)
    assert ts[-1] == 1000 // n - 1 and ts[-1] >= 0


def test_set_timesteps_equals_diffusers_trailing_when_n_divides_T() -> None:
    for n in (1, 2, 4, 5, 10, 20, 25, 50, 100, 1000):
        diffusers_trailing = np.round(np.arange(1000, 0, -1000 / n)).astype(np.int64) - 1
        np.testing.assert_array_equal(set_timesteps(n), diffusers_trailing)
    assert set_timesteps(10).tolist() == [999, 899, 799, 699, 599, 499, 399, 299, 199, 99]


@pytest.mark.parametrize("bad", [0, -1, 1001])
def test_set_timesteps_refuses_impossible_counts(bad: int) -> None:
    with pytest.raises(ValueError, match="steps"):
        set_timesteps(bad)


def test_guided_with_w_1_is_the_conditional_and_w_0_the_unconditional() -> None:
    rng = np.random.default_rng(0)
    u, c = rng.normal(size=SHAPE), rng.normal(size=SHAPE)
    np.testing.assert_allclose(guided(u, c, 1.0), c, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(guided(u, c, 0.0), u)
    np.testing.assert_allclose(guided(u, c, 2.5), u + 2.5 * (c - u), rtol=0, atol=0)


def test_ddim_step_to_minus_1_returns_the_prediction_and_eta_0_is_deterministic() -> None:
    rng = np.random.default_rng(1)
    x0, x = rng.normal(size=SHAPE), rng.normal(size=SHAPE)
    assert ddim_step(x0, 99, -1, x, 1.0, rng.normal(size=SHAPE)) is x0
    a = ddim_step(x0, 999, 899, x, 0.0, None)
    np.testing.assert_array_equal(a, ddim_step(x0, 999, 899, x, 0.0, rng.normal(size=SHAPE)))
    with pytest.raises(ValueError, match="noise"):
        ddim_step(x0, 999, 899, x, 0.5, None)


def test_ddim_eta_0_keeps_the_implied_noise_and_eta_1_is_ddpm_variance() -> None:
    abar = alphas_cumprod()
    rng = np.random.default_rng(2)
    x0, eps = rng.normal(size=SHAPE), rng.normal(size=SHAPE)
    t, t_prev = 899, 799
    x_t = np.sqrt(abar[t]) * x0 + np.sqrt(1 - abar[t]) * eps
    np.testing.assert_allclose(
        ddim_step(x0, t, t_prev, x_t, 0.0), np.sqrt(abar[t_prev]) * x0 + np.sqrt(1 - abar[t_prev]) * eps, atol=1e-12
    )
    # eta = 1: sigma^2 is the DDPM posterior variance (1 - a') / (1 - a) (1 - a / a').
    z = rng.normal(size=SHAPE)
    with_noise = ddim_step(x0, t, t_prev, x_t, 1.0, z)
    without = ddim_step(x0, t, t_prev, x_t, 1.0, np.zeros(SHAPE))
    sigma2 = (1 - abar[t_prev]) / (1 - abar[t]) * (1 - abar[t] / abar[t_prev])
    np.testing.assert_allclose(with_noise - without, np.sqrt(sigma2) * z, atol=1e-12)


def test_renoise_is_a_draw_of_q_at_the_new_level() -> None:
    abar = alphas_cumprod()
    rng = np.random.default_rng(3)
    x0, z = rng.normal(size=SHAPE), rng.normal(size=SHAPE)
    np.testing.assert_allclose(renoise(x0, 499, z), np.sqrt(abar[499]) * x0 + np.sqrt(1 - abar[499]) * z, atol=1e-15)
    assert renoise(x0, -1, None) is x0


def oracle(x0: np.ndarray):
    """A denoiser that always knows the answer (conditional) and is wrong without conditioning."""

    def model(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros_like(x), x0

    return model


@pytest.mark.parametrize("steps", [1, 10, 50])
def test_ddim_eta_0_with_the_true_x0_reaches_it_exactly(steps: int) -> None:
    x0 = np.random.default_rng(4).normal(size=SHAPE)
    out = sample(oracle(x0), SHAPE, steps, 0.0, 1.0, seed=5, segment=0)
    np.testing.assert_allclose(out, x0, rtol=0, atol=1e-15)


def toy(c: np.ndarray):
    def model(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        z = 0.9 * x + 0.1 * t / 1000
        return z / (1 + np.abs(z)), (z + 0.3 * c) / (1 + np.abs(z + 0.3 * c))

    return model


C = np.sin(np.arange(np.prod(SHAPE)) * 1.3).reshape(SHAPE)


@pytest.mark.parametrize(("variant", "eta"), [("ddim", 0.0), ("ddim", 1.0), ("renoise", 0.0)])
def test_inpainting_ends_exactly_on_the_known_values(variant, eta) -> None:
    known = np.random.default_rng(6).normal(size=SHAPE)
    mask = np.zeros(SHAPE)
    mask[:10] = 1
    out = sample(toy(C), SHAPE, 10, eta, 2.5, 1, 2, variant, known, mask)
    np.testing.assert_array_equal(out[:10], known[:10])
    assert np.abs(out[10:] - known[10:]).min() > 0  # the rest is generated


def test_inpainting_renoises_the_known_frames_with_the_documented_streams() -> None:
    known = np.full(SHAPE, 0.5)
    mask = np.zeros(SHAPE)
    mask[:10] = 1
    abar = alphas_cumprod()
    seen: list[np.ndarray] = []
    sample(toy(C), SHAPE, 4, 0.0, 2.5, 9, 1, "ddim", known, mask, on_step=lambda i, t, x0, x: seen.append(x))
    ts = set_timesteps(4)
    n = int(np.prod(SHAPE))
    for i in (1, 2, 3):
        z = normals(9, 1, 2 * i, n).astype(np.float64).reshape(SHAPE)
        want = np.sqrt(abar[ts[i]]) * 0.5 + np.sqrt(1 - abar[ts[i]]) * z
        np.testing.assert_allclose(seen[i - 1][:10], want[:10], atol=1e-15)


def test_x_T_is_the_step_0_stream_and_the_first_call_sees_it() -> None:
    calls: list[tuple[np.ndarray, int]] = []

    def model(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        calls.append((x.copy(), t))
        return np.zeros_like(x), np.zeros_like(x)

    sample(model, SHAPE, 3, 0.0, 2.5, 77, 4)
    np.testing.assert_array_equal(calls[0][0], normals(77, 4, 0, 320).astype(np.float64).reshape(SHAPE))
    assert [t for _, t in calls] == [999, 665, 332]


def test_ddim_eta_1_uses_the_odd_steps_noise() -> None:
    got: list[np.ndarray] = []
    x = normals(3, 0, 0, 320).astype(np.float64).reshape(SHAPE)
    sample(toy(C), SHAPE, 2, 1.0, 2.5, 3, 0, on_step=lambda i, t, x0, xs: got.append(xs))
    ts = set_timesteps(2)
    u, c = toy(C)(x, int(ts[0]))
    z = normals(3, 0, 1, 320).astype(np.float64).reshape(SHAPE)
    np.testing.assert_array_equal(got[0], ddim_step(guided(u, c, 2.5), int(ts[0]), int(ts[1]), x, 1.0, z))


@pytest.mark.parametrize(("variant", "eta"), [("ddim", 0.0), ("ddim", 1.0), ("renoise", 0.0)])
def test_same_seed_and_segment_same_motion_and_other_segments_differ(variant, eta) -> None:
    a = sample(toy(C), SHAPE, 10, eta, 2.5, 123, 0, variant)
    np.testing.assert_array_equal(a, sample(toy(C), SHAPE, 10, eta, 2.5, 123, 0, variant))
    for seed, segment in ((123, 1), (124, 0)):
        b = sample(toy(C), SHAPE, 10, eta, 2.5, seed, segment, variant)
        assert np.abs(a - b).mean() > 1e-3


def test_bad_arguments_say_what_to_change() -> None:
    with pytest.raises(ValueError, match="variant"):
        sample(toy(C), SHAPE, 10, 0.0, 2.5, 0, 0, "ddpm")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="known and mask"):
        sample(toy(C), SHAPE, 10, 0.0, 2.5, 0, 0, "ddim", np.zeros(SHAPE), None)


def test_committed_vectors_are_what_the_code_writes() -> None:
    assert VECTORS.is_file(), f"{VECTORS} not written (`amd vectors --out testdata`)"
    from amd.vectors import _sampler_doc

    doc = json.loads(VECTORS.read_text())
    assert doc["tolerance"] == 1e-6
    assert json.loads(json.dumps(_sampler_doc())) == doc
