"""Golden vectors for the TypeScript ports, written by the Python reference (`amd vectors`).

`npm test` rewrites them and fails when they differ from the committed files, so a change to the
contract on either side cannot pass unnoticed.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from .core import noise, sampler
from .core.features import canonicalize, features_to_joints, joints_to_features
from .core.rotation import rotate_y
from .core.skeleton import PARENTS, Skeleton
from .data.prepare import load_prepared, prepared_dir
from .io_vectors import write_bvh_import_vectors

FEATURES_TOLERANCE_M = 1e-6
REAL_CASE_FRAMES = 60
NORMALS_TOLERANCE = 1e-6
SAMPLER_TOLERANCE = 1e-6
SCHEDULE_TOLERANCE = 1e-12
SAMPLER_DECIMALS = 9  # far below the tolerance; keeps the file small

# Random123's known-answer vectors for threefry2x32_20 (its kat_vectors file): (ctr, key, out).
THREEFRY_KAT = (
    ((0x00000000, 0x00000000), (0x00000000, 0x00000000), (0x6B200159, 0x99BA4EFE)),
    ((0xFFFFFFFF, 0xFFFFFFFF), (0xFFFFFFFF, 0xFFFFFFFF), (0x1CB996FC, 0xBB002BE7)),
    ((0x243F6A88, 0x85A308D3), (0x13198A2E, 0x03707344), (0xC4923A9C, 0x483DF7A0)),
)


def synthetic_turning_walk(skeleton: Skeleton, n: int = 80, turn: float = 0.05) -> np.ndarray:
    """A rest pose that walks a curve (`turn` radians per frame; the default turns more than a half circle in
    80 frames, which exercises heading wrap-around)."""
    rest = np.zeros((22, 3))
    for j in range(1, 22):
        rest[j] = rest[PARENTS[j]] + skeleton.offsets[j]
    rest[:, 1] -= rest[:, 1].min()
    t = np.arange(n)
    heading = 0.3 + turn * t  # radians
    sway = 0.03 * np.sin(t[:, None] * 0.7 + np.arange(22)[None, :])[..., None] * np.array([1.0, 0.2, 1.0])
    joints = np.stack([rotate_y(rest, h) for h in heading]) + sway
    step = rotate_y(np.array([0.0, 0.0, 0.06]), heading)
    joints += np.cumsum(step, axis=0)[:, None, :]
    return canonicalize(joints)


def _case(name: str, features: np.ndarray) -> dict:
    f = np.round(np.asarray(features, dtype=np.float64), 6)
    joints = np.round(features_to_joints(f), 7)
    return {"name": name, "n_frames": len(f), "features": f.tolist(), "joints": joints.tolist()}


def _noise_doc() -> dict:
    kat = []
    for ctr, key, _ in THREEFRY_KAT:
        x0, x1 = noise.threefry2x32(*ctr, *key)
        kat.append({"ctr": list(ctr), "key": list(key), "out": [int(x0[0]), int(x1[0])]})
    m = noise.UINT32_MAX
    addresses = [(seed, segment, step, 64) for seed in (0, 1, m) for segment in (0, 3) for step in (0, 7)]
    addresses += [(m, m, m, 64), (5, 1, 2, 7)]  # every word at its maximum; an odd n
    streams = [
        {
            "seed": seed,
            "segment": segment,
            "step": step,
            "n": n,
            "bits": noise.bits(seed, segment, step, n).tolist(),
            "normals": [float(v) for v in noise.normals(seed, segment, step, n)],
        }
        for seed, segment, step, n in addresses
    ]
    return {
        "contract": "model_export/amd/core/noise.py",
        "tolerance": {"bits": 0, "normals": NORMALS_TOLERANCE},
        "kat": kat,
        "streams": streams,
    }


# The tiny fixed model of the sampler vectors, defined identically in web/src/core/sampler.test.ts. Softsign
# rather than tanh: it needs only IEEE + - * / and |.|, so the vectors are bit-reproducible on every numpy
# build (numpy's SIMD tanh differs by CPU in the last bit).
TOY_MODEL = "x0_uncond = s(0.9 x + 0.1 t / T), x0_cond = s(0.9 x + 0.3 c + 0.1 t / T), s(z) = z / (1 + |z|)"
TOY_SHAPE = (40, 8)


@dataclasses.dataclass(frozen=True)
class SamplerCase:
    name: str
    variant: sampler.Variant
    steps: int
    eta: float
    w: float
    seed: int
    segment: int
    inpaint: bool = False  # known values on the first quarter of the frames
    record_steps: bool = False  # also write every step's x0_pred and sample, to show where a port diverges


SAMPLER_CASES = (
    SamplerCase("ddim eta=0, 10 steps, w=2.5", "ddim", 10, 0.0, 2.5, seed=7, segment=0, record_steps=True),
    SamplerCase("ddim eta=1, 20 steps, w=2.5", "ddim", 20, 1.0, 2.5, seed=7, segment=1),
    SamplerCase("renoise, 10 steps, w=2.5", "renoise", 10, 0.0, 2.5, seed=noise.UINT32_MAX, segment=2),
    SamplerCase("inpainting first quarter, ddim eta=0.5, 10 steps", "ddim", 10, 0.5, 2.5, 11, 3, inpaint=True),
)


def _softsign(z: np.ndarray) -> np.ndarray:
    return z / (1.0 + np.abs(z))


def _toy_model(c: np.ndarray, T: int) -> sampler.Model:
    def model(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        return _softsign(0.9 * x + 0.1 * t / T), _softsign(0.9 * x + 0.3 * c + 0.1 * t / T)

    return model


def _sampler_doc() -> dict:
    T = sampler.NUM_TRAIN_TIMESTEPS
    frames, feats = TOY_SHAPE
    k = np.arange(frames * feats, dtype=np.float64).reshape(TOY_SHAPE)
    c = np.round(np.sin(1.3 * k + 0.2), 3)
    f, j = np.meshgrid(np.arange(frames), np.arange(feats), indexing="ij")
    known = np.round(0.8 * np.sin(0.3 * f + 0.5 * j), 3)
    mask = (f < frames // 4).astype(np.float64)  # the first quarter of the frames
    model = _toy_model(c, T)

    def rounded(a: np.ndarray) -> list:
        return np.round(a, SAMPLER_DECIMALS).ravel().tolist()

    cases = []
    for case in SAMPLER_CASES:
        x0_preds: list[list] = []
        samples: list[list] = []

        def on_step(i: int, t: int, x0_pred: np.ndarray, x: np.ndarray, x0s=x0_preds, xs=samples) -> None:
            x0s.append(rounded(x0_pred))
            xs.append(rounded(x))

        x = sampler.sample(
            model,
            TOY_SHAPE,
            case.steps,
            case.eta,
            case.w,
            case.seed,
            case.segment,
            case.variant,
            known if case.inpaint else None,
            mask if case.inpaint else None,
            on_step=on_step,
        )
        doc = {**dataclasses.asdict(case), "timesteps": sampler.set_timesteps(case.steps, T).tolist()}
        if case.inpaint:
            doc["known"] = known.ravel().tolist()
            doc["mask"] = mask.ravel().tolist()
        if case.record_steps:
            doc["x0_preds"] = x0_preds
            doc["samples"] = samples
        doc["sample"] = rounded(x)
        cases.append(doc)
    return {
        "contract": "model_export/amd/core/sampler.py",
        "tolerance": SAMPLER_TOLERANCE,
        "schedule_tolerance": SCHEDULE_TOLERANCE,
        "T": T,
        "beta_start": sampler.BETA_START,
        "beta_end": sampler.BETA_END,
        "alphas_cumprod": sampler.alphas_cumprod(T).tolist(),
        "model": TOY_MODEL,
        "shape": list(TOY_SHAPE),
        "c": c.ravel().tolist(),
        "cases": cases,
    }


def write_contract_vectors(out: Path) -> list[Path]:
    """The vectors made from fixed constants only (seeded noise, the sampling loop): no corpus needed."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, doc in (("noise.json", _noise_doc()), ("sampler.json", _sampler_doc())):
        path = out / name
        path.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
        written.append(path)
    written.append(write_spec_vectors(out))
    return written


def write_spec_vectors(out: Path) -> Path:
    """The timeline spec validator's cases (from limits.json; no corpus needed), for pytest and vitest."""
    from amd_server.spec_cases import spec_vectors_text

    path = out / "spec_vectors.json"
    path.write_text(spec_vectors_text())
    return path


def write_vectors(out: Path) -> list[Path]:
    contract = write_contract_vectors(out)
    prepared = prepared_dir()
    if not (prepared / "report.json").is_file():
        raise FileNotFoundError(
            f"no prepared data at {prepared}: run `amd prepare` first "
            f"(wrote {', '.join(p.name for p in contract)}, which need no corpus)"
        )
    index, features, _, _, skeleton = load_prepared(prepared)
    cases = [_case("synthetic turning walk", joints_to_features(synthetic_turning_walk(skeleton)))]
    for want in ("bandai/dataset-2_walk-turn-left_elderly", "cmu-actions/"):
        take = min((t for t in index["takes"] if t["id"].startswith(want)), key=lambda t: t["id"])
        a, _ = take["feature_range"]
        cases.append(_case(take["id"], features[a : a + REAL_CASE_FRAMES]))
    skel_path = out / "skeleton.json"
    skeleton.save(skel_path)
    f2j = out / "features_to_joints.json"
    doc = {"tolerance_m": FEATURES_TOLERANCE_M, "skeleton": skeleton.to_json(), "cases": cases}
    f2j.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    contract.extend(write_bvh_import_vectors(out, skeleton))  # bvh_namings.json, bvh_import.json
    return [*contract, skel_path, f2j]
