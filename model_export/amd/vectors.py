"""Golden vectors for the TypeScript ports, written by the Python reference (`amd vectors`).

`npm test` rewrites them and fails when they differ from the committed files, so a change to the
contract on either side cannot pass unnoticed.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .core import noise, sampler, timeline
from .core.beats import write_beat_vectors
from .core.features import canonicalize, features_to_joints, joints_to_features
from .core.music import music_limits, write_music_vectors
from .core.planting import plant_feet
from .core.rotation import rotate_y
from .core.skeleton import FEATURE_SLICES, PARENTS, Skeleton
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
    planted = np.round(plant_feet(f), 9)
    return {"name": name, "n_frames": len(f), "features": f.tolist(), "joints": joints.tolist(),
            "planted": planted.tolist()}  # fmt: skip


def _graded_contacts(features: np.ndarray) -> np.ndarray:
    """The same features with contact values between and beyond 0 and 1, as a denoiser emits them."""
    f = np.array(features, dtype=np.float64)
    t, k = np.meshgrid(np.arange(len(f)), np.arange(4), indexing="ij")
    f[:, slice(*FEATURE_SLICES["foot_contact"])] = np.round(0.75 * np.sin(0.3 * t + 1.1 * k) + 0.5, 3)
    return f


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


# ----------------------------------------------------------------------------- the timeline (core/timeline.py)

# The tiny fixed model of the timeline vectors: every conditioning input moves the output, it is padding- and
# batch-invariant, and it needs only IEEE + - * / and |.| (see TOY_MODEL on softsign). D = 6 features, E = 4
# text dimensions, P = 8 previous frames, at most 96 frames per segment.
TIMELINE_TOY_MODEL = (
    "per item b, frame f < length, feature d (E = text width): m_d = sum_p mask_p prev_p,d / max(1, sum_p mask_p), "
    "has = max_p mask_p, base = 0.9 x_f,d + 0.25 m_d + 0.2 has text_prev[d mod E] + 0.1 t / T + 0.05 f / length "
    "+ 0.15 music_mask_f music_f,(d mod 4); "
    "x0_uncond = s(base), x0_cond = s(base + 0.3 text_cur[d mod E]), s(z) = z / (1 + |z|); frames >= length are 0"
)
TIMELINE_TOY_SHAPE = timeline.ModelShape(prev_frames=8, max_frames=96, frames_per_token=4, n_features=6)
TIMELINE_TOY_TEXT_DIM = 4
TIMELINE_TOLERANCE = 1e-6
TIMELINE_DECIMALS = 9


def timeline_toy_denoiser(x: np.ndarray, t: int, c: timeline.Conditioning) -> tuple[np.ndarray, np.ndarray]:
    """TIMELINE_TOY_MODEL over a batch (a timeline.BatchDenoiser)."""
    _, f, d = x.shape
    idx = np.arange(d) % c.text_cur.shape[1]
    m = (c.prev_mask[:, :, None] * c.prev_motion).sum(axis=1) / np.maximum(1.0, c.prev_mask.sum(axis=1))[:, None]
    has = c.prev_mask.max(axis=1)
    frame = np.arange(f, dtype=np.float64)
    base = (
        0.9 * x
        + 0.25 * m[:, None, :]
        + 0.2 * has[:, None, None] * c.text_prev[:, None, idx]
        + 0.1 * t / sampler.NUM_TRAIN_TIMESTEPS
        + 0.05 * frame[None, :, None] / c.length[:, None, None]
        + 0.15 * c.music_mask[:, :, None] * c.music[:, :, np.arange(d) % c.music.shape[2]]
    )
    valid = (np.arange(f)[None, :] < c.length[:, None])[..., None]
    return (
        np.where(valid, _softsign(base), 0.0),
        np.where(valid, _softsign(base + 0.3 * c.text_cur[:, None, idx]), 0.0),
    )


def _toy_spec(blocks: list[tuple[str, float, int]], modes: list[str]) -> dict:
    return {"blocks": [{"prompt": p, "duration_s": d, "seed": s} for p, d, s in blocks], "modes": modes}


_EVERY_MODE = _toy_spec(
    [("walk", 2.0, 11), ("turn left", 2.2, 12), ("wave", 2.0, 13), ("jump", 2.4, 14), ("sit down", 2.2, 15)],
    ["AMD", "J", "I", "F"],
)
_THREE_AMD = _toy_spec([("walk", 2.0, 1), ("run", 2.2, 2), ("stop", 2.4, 3)], ["AMD", "AMD"])
_TWO = _toy_spec([("walk", 2.0, 5), ("run", 2.0, 6)], ["AMD"])
_FOUR_AMD = _toy_spec([("walk", 2.0, 1), ("run", 2.2, 2), ("stop", 2.4, 3), ("wave", 2.0, 4)], ["AMD"] * 3)
_FULL_FIRST = _toy_spec([("walk", 4.8, 3), ("run", 2.0, 4)], ["AMD"])  # 96 frames = TIMELINE_TOY_SHAPE.max_frames
_RESEEDED = {**_EVERY_MODE, "blocks": [dict(b) for b in _EVERY_MODE["blocks"]]}
_RESEEDED["blocks"][3]["seed"] = 99


def _toy_music(first_beat_s: float, seconds: float = 7.5) -> dict:
    """A spec music (amd.core.music rule 1) shorter than _EVERY_MODE's 10.8 s: frames past it get no music."""
    q = music_limits()["onset_levels"]
    beats = [round(first_beat_s + 0.5 * k, 3) for k in range(int((seconds - first_beat_s) / 0.5) + 1)]
    onset = [q if k % 10 == 6 else (13 * k) % (q // 4) for k in range(round(seconds * timeline.FPS))]
    return {"title": "toy.wav", "tempo_bpm": 120.0, "beats": beats, "downbeats": beats[::4], "onset": onset}


_MUSIC = _toy_music(0.3)
_WITH_MUSIC = {**_EVERY_MODE, "music": _MUSIC}
_MUSIC_SHIFTED = {**_EVERY_MODE, "music": _toy_music(0.4)}
_RESEEDED_MUSIC = {**_RESEEDED, "music": _MUSIC}
_ONE_BEAT = {**_THREE_AMD, "music": {**_MUSIC, "beats": [0.5], "downbeats": []}}


@dataclasses.dataclass(frozen=True)
class TimelineCase:
    name: str
    spec: dict
    sampling: timeline.Sampling = timeline.Sampling(steps=4, eta=0.5, w=2.5, variant="ddim")
    prev_frames: int = 0  # a user previous motion of this many frames (formula in _toy_prev)
    previous: str | None = None  # partial regeneration: the earlier timeline is this case's result
    from_block: int | None = None


TIMELINE_CASES = (
    TimelineCase("one block", _toy_spec([("walk", 2.0, 7)], [])),
    TimelineCase("a block of max_frames: no room for the extra token (step 4)", _FULL_FIRST),
    TimelineCase("three blocks, AMD seams", _THREE_AMD),
    TimelineCase("every mode: AMD, J, I, F", _EVERY_MODE),
    TimelineCase("renoise variant, eta 0", _EVERY_MODE, timeline.Sampling(3, 0.0, 2.0, "renoise")),
    TimelineCase(
        "J refused: three blocks joined past max_frames",
        _toy_spec([("walk", 2.0, 1), ("run", 2.4, 2), ("stop", 2.6, 3)], ["J", "J"]),
    ),
    TimelineCase("user previous motion (12 frames > P)", _TWO, prev_frames=12),
    TimelineCase("user previous motion (5 frames < P), then I", {**_TWO, "modes": ["I"]}, prev_frames=5),
    TimelineCase("partial: block 4's seed changed after every mode", _RESEEDED, previous="every mode: AMD, J, I, F"),
    TimelineCase("partial: from block 3, same spec", _THREE_AMD, previous="three blocks, AMD seams", from_block=2),
    TimelineCase("partial: a block appended, every earlier unit reused", _FOUR_AMD, previous="three blocks, AMD seams"),
    TimelineCase("music: every mode, the track ends before the clip", _WITH_MUSIC),
    TimelineCase("music: user previous motion (12 frames), then I", {**_TWO, "modes": ["I"], "music": _MUSIC},
                 prev_frames=12),
    TimelineCase("music: one beat (no tempo) gives the clip without music", _ONE_BEAT),
    TimelineCase("music: partial, block 4's seed changed, same music", _RESEEDED_MUSIC,
                 previous="music: every mode, the track ends before the clip"),
    TimelineCase("music: partial, the beats moved: nothing reused", _MUSIC_SHIFTED,
                 previous="music: every mode, the track ends before the clip"),
    TimelineCase("music: partial, the music removed: nothing reused", _EVERY_MODE,
                 previous="music: every mode, the track ends before the clip"),
)  # fmt: skip


def _toy_prev(frames: int) -> np.ndarray:
    f, d = np.meshgrid(np.arange(frames), np.arange(TIMELINE_TOY_SHAPE.n_features), indexing="ij")
    return np.round(0.5 * np.sin(0.4 * f + 0.7 * d), 3)


def _toy_texts() -> dict[str, np.ndarray]:
    """Every string the cases embed -> E values: v_e = round(sin(1.7 (k + 1) + 0.9 e), 3), k in sorted order."""
    strings = sorted({t for case in TIMELINE_CASES for t in timeline.texts_needed(case.spec)})
    e = np.arange(TIMELINE_TOY_TEXT_DIM)
    return {t: np.round(np.sin(1.7 * (k + 1) + 0.9 * e), 3) for k, t in enumerate(strings)}


def _timeline_doc() -> dict:
    texts = _toy_texts()
    results: dict[str, timeline.Timeline] = {}

    def rounded(a: np.ndarray) -> list:
        return np.round(a, TIMELINE_DECIMALS).ravel().tolist()

    cases = []
    for case in TIMELINE_CASES:
        doc: dict = {
            "name": case.name,
            "spec": case.spec,
            "sampling": dataclasses.asdict(case.sampling),
            "texts_needed": timeline.texts_needed(case.spec),
        }
        prev = _toy_prev(case.prev_frames) if case.prev_frames else None
        if prev is not None:
            doc["prev"] = {"frames": len(prev), "values": prev.ravel().tolist()}
        if case.previous is not None:
            doc["previous"] = case.previous
        if case.from_block is not None:
            doc["from_block"] = case.from_block
        try:
            r = timeline.generate_timeline(
                timeline_toy_denoiser, TIMELINE_TOY_SHAPE, case.sampling, case.spec, texts, prev=prev,
                previous=results.get(case.previous) if case.previous else None, from_block=case.from_block,
            )  # fmt: skip
        except timeline.GenerationError as e:
            doc["error"] = {"code": e.code, "message": str(e)}
            cases.append(doc)
            continue
        results[case.name] = r
        doc["expect"] = {
            "units": [dataclasses.asdict(u) for u in r.units],
            "reused": r.reused,
            "segments": r.segments,
            "frames": len(r.clip),
            "raw": [rounded(x) for x in r.raw],
            "clip": rounded(r.clip),
        }
        cases.append(doc)
    return {
        "contract": "model_export/amd/core/timeline.py",
        "tolerance": TIMELINE_TOLERANCE,
        "model": TIMELINE_TOY_MODEL,
        "shape": dataclasses.asdict(TIMELINE_TOY_SHAPE),
        "text_dim": TIMELINE_TOY_TEXT_DIM,
        "constants": {
            "fps": timeline.FPS,
            "join_text": timeline.JOIN_TEXT,
            "seam_half": timeline.SEAM_HALF,
            "seam_bridge_frames": timeline.SEAM_BRIDGE_FRAMES,
            "f_segment_base": timeline.F_SEGMENT_BASE,
            "min_block_frames": timeline.MIN_BLOCK_FRAMES,
        },
        "texts": {k: v.tolist() for k, v in texts.items()},
        "cases": cases,
    }


# ----------------------------------------------------------------------------- the text encoder

TEXT_ENCODER_TOLERANCE = 1e-3  # per embedding component; token ids exactly. Chosen, not yet measured in WASM.
TEXT_ENCODER_DECIMALS = 7
TEXT_ENCODER_REWRITE_ABOVE = 1e-6
TEXT_PROMPTS = (
    "a person walks forward",
    "A PERSON WALKS FORWARD",
    "A Person Walks Forward.",
    "an elderly person walks and turns left",
    "then waves with the right hand",
    "someone raises a hand and waves goodbye gracefully, in a feminine manner",
    "a person jumps!",
    "a person jumps?!",
    "walk, turn, walk; stop.",
    "run -- then stop",
    "it's a happy dance (with spins)",
    "kick: left, right, left",
    "100 steps at 2.5 m/s",
    "\"quoted\" prompt with 'single' quotes",
    "tabs\tand   multiple   spaces",
    "  leading and trailing spaces  ",
    "café naïve façade",
    "Ångström Über straße",
    "日本語のプロンプト",
    "человек идёт вперёд",
    "una persona camina y saluda",
    "emoji 🙂🕺",
    "e\u0301 combining accent",
    "hyphen-ated well-known sub-steps",
    "x",
    "bow",
    "a person walks forward " * 40,
    "wave " * 200,
    "#hashtag @mention http://example.com/path?q=1",
    "C3PO and R2-D2 walk",
)


def _text_encoder_doc() -> dict:
    from .text_encoder import MAX_TOKENS, MODEL_ID, TextEncoder

    enc = TextEncoder()
    cases = []
    for prompt in TEXT_PROMPTS:
        ids = enc._tokenizer.encode(prompt).ids  # the session's own tokenizer: no padding, truncation at 128
        emb = enc.encode([prompt])[0]  # alone, as the studio embeds one prompt at a time
        cases.append({"prompt": prompt, "ids": list(ids), "embedding": np.round(emb.astype(np.float64), 7).tolist()})
    return {
        "contract": "model_export/amd/text_encoder.py",
        "model": MODEL_ID,
        "model_sha256": enc.model_sha256(),
        "max_tokens": MAX_TOKENS,
        "tolerance": {"ids": 0, "embedding": TEXT_ENCODER_TOLERANCE},
        "cases": cases,
    }


def _same_embeddings(old: dict, new: dict) -> bool:
    """Whether a committed text_encoder.json says the same as a fresh one: ids equal, embeddings within 1e-6.

    onnxruntime's int8 kernels are picked per CPU, so the last digits of an embedding may differ on another
    machine; rewriting the file then would fail the test run's vector diff for no change of contract.
    """
    keys = ("contract", "model", "model_sha256", "max_tokens", "tolerance")
    if any(old.get(k) != new.get(k) for k in keys) or len(old.get("cases", [])) != len(new["cases"]):
        return False
    for a, b in zip(old["cases"], new["cases"], strict=True):
        if a.get("prompt") != b["prompt"] or a.get("ids") != b["ids"]:
            return False
        if np.abs(np.asarray(a.get("embedding"), dtype=np.float64) - b["embedding"]).max() > TEXT_ENCODER_REWRITE_ABOVE:
            return False
    return True


def write_text_encoder_vectors(out: Path) -> Path:
    path = out / "text_encoder.json"
    doc = _text_encoder_doc()
    if path.is_file():
        try:
            if _same_embeddings(json.loads(path.read_text()), doc):
                return path
        except (ValueError, TypeError):
            pass  # unreadable: rewrite it
    path.write_text(json.dumps(doc, separators=(",", ":"), ensure_ascii=False) + "\n")
    return path


# ----------------------------------------------------------------------------- the studio's per-seam readout

SEAM_METRICS_TOLERANCE = 1e-9
SEAM_METRICS_DECIMALS = 12
SEAM_CLIP_HALF = 40  # frames kept either side of a real pair's seam


def _seam_case(name: str, joints: np.ndarray, seams: list[int], gt_jerk: float) -> dict:
    from .eval.metrics import foot_skate_ratio, jerk_curve, transition_jerk, transition_window

    j = np.round(np.asarray(joints, dtype=np.float64), 6)

    def r(v: float) -> float:
        return round(float(v), SEAM_METRICS_DECIMALS)

    readouts = []
    for seam in seams:
        a, b = transition_window(seam)
        start, stop = max(a, 0), min(b, len(j))
        curve = jerk_curve(j[start:stop])
        readouts.append(
            {
                "frame": seam,
                "window": [a, b],
                "start": start,
                "stop": stop,
                "full_window": a >= 0 and b <= len(j),
                "peak_jerk": r(curve.max(initial=0.0)),
                "foot_skate": r(foot_skate_ratio(j[start:stop])) if stop - start >= 2 else 0.0,
            }
        )
    doc = {
        "name": name,
        "frames": len(j),
        "joints": j.ravel().tolist(),
        "seams": seams,
        "jerk_curve": [r(v) for v in jerk_curve(j)],
        "foot_skate": r(foot_skate_ratio(j)),
        "readouts": readouts,
    }
    try:
        tj = transition_jerk([j], [seams], gt_jerk=gt_jerk)
        doc["transition"] = {"peak_jerk": r(tj["peak_jerk"]), "auj": r(tj["auj"]), "n_transitions": tj["n_transitions"],
                             "n_skipped": tj["n_skipped"]}  # fmt: skip
    except ValueError:
        doc["transition"] = None  # no window fits
    return doc


def _seam_metrics_doc(prepared: Path, index: dict, skeleton: Skeleton) -> dict:
    from .eval.metrics import SKATE_JOINTS, TRANSITION_WINDOW

    entry = index["compound_pairs"]
    with np.load(prepared / "compound.npz") as m:
        cjoints = m["joints"]  # only this member is read
    gt_jerk = float(entry["gt_jerk_mean"])
    cases = []
    for p in [q for q in entry["pairs"] if q["split"] == "test"][:2]:
        a = p["joint_range"][0] + p["prev_len"] - SEAM_CLIP_HALF
        seg = cjoints[a : a + 2 * SEAM_CLIP_HALF]
        cases.append(_seam_case(f"real compound test pair {p['a']} -> {p['b']}", seg, [SEAM_CLIP_HALF], gt_jerk))
    # Three synthetic walks back to back (features concatenated: real seams, no blend), the last seam 20 frames
    # from the end so its window is cut at the clip's end.
    walks = [synthetic_turning_walk(skeleton, n, turn) for n, turn in ((41, 0.02), (41, -0.03), (21, 0.05))]
    joined = features_to_joints(np.concatenate([joints_to_features(w) for w in walks]))
    cases.append(_seam_case("synthetic walks, last window cut", joined, [40, 80], gt_jerk))
    return {
        "contract": "model_export/amd/eval/metrics.py (jerk_curve, transition_window, foot_skate_ratio, "
        "transition_jerk): each seam's window clipped to the clip, peak of its jerk curve, foot skate over it",
        "tolerance": SEAM_METRICS_TOLERANCE,
        "window": TRANSITION_WINDOW,
        "skate_joints": list(SKATE_JOINTS),
        "fps": skeleton.fps,
        "gt_jerk": gt_jerk,
        "n_joints": 22,
        "cases": cases,
    }


# ----------------------------------------------------------------------------- what the model knows (vocabulary.py)

VOCABULARY_TOLERANCE = 1e-6  # similarities; nearest order and badges exactly
VOCABULARY_GRID = 4096  # prompt embeddings are stored as round(4096 e): see _vocabulary_doc
VOCABULARY_CAPTIONS_PER_TAKE = 3
VOCABULARY_CASES_PER_KIND = 8
VOCABULARY_TYPED = ("a person walks forward", "someone dances happily", "a man swims in a pool", "waves", "bow")


def _vocabulary_takes(takes: list[dict]) -> list[dict]:
    """A small slice of the prepared takes: the first training take of every content and of every style (three
    captions each), and the first test take of every content with its held-out phrasings."""
    train = sorted((t for t in takes if t["split"] == "train"), key=lambda t: t["id"])
    test = sorted((t for t in takes if t["split"] == "test" and t.get("heldout_captions")), key=lambda t: t["id"])
    picked: dict[str, dict] = {}
    for key in ("content", "style"):
        for t in train:
            if not any(p[key] == t[key] for p in picked.values()):
                picked.setdefault(t["id"], {**t, "captions": t["captions"][:VOCABULARY_CAPTIONS_PER_TAKE]})
    out = list(picked.values())
    seen: set[str] = set()
    for t in test:
        if t["content"] not in seen:
            seen.add(t["content"])
            out.append(t)
    return out


def _vocabulary_doc(takes: list[dict], embed: Callable[[list[str]], np.ndarray]) -> dict:
    """A vocabulary.json of a slice of the corpus (amd.vocabulary.build_vocabulary, thresholds calibrated on it)
    and `understand` of a few prompts: held-out phrasings, outside-the-corpus prompts, bank captions, typed ones.

    The prompt embeddings are rounded to multiples of 1/4096 before `understand` sees them: with int8 bank
    values every float32 partial sum of the dot products is then exact (|sum| < 2^24 / 4096), so the expected
    similarities do not depend on the BLAS build's summation order, and a port is held to the reference's own
    numbers rather than to its rounding.
    """
    from .vocabulary import (
        GROUNDING,
        VOTE,
        bank_array,
        build_vocabulary,
        ground,
        known_prompts,
        read_prompt_list,
        understand,
    )

    sub = _vocabulary_takes(takes)
    outside = read_prompt_list()
    vocab = build_vocabulary(sub, embed, outside)
    bank = vocab["bank"]["captions"]
    known = known_prompts(sub)

    def every(items: list[str]) -> list[str]:
        step = max(1, len(items) // VOCABULARY_CASES_PER_KIND)
        return items[::step][:VOCABULARY_CASES_PER_KIND]

    kinds = [("held-out phrasing", every(known)), ("outside the corpus", every(outside)),
             ("bank caption", [bank[i] for i in (0, len(bank) // 3, 2 * len(bank) // 3, len(bank) - 1)]),
             ("typed", list(VOCABULARY_TYPED))]  # fmt: skip
    prompts = [(kind, p) for kind, ps in kinds for p in ps]
    q12 = np.rint(embed([p for _, p in prompts]).astype(np.float64) * VOCABULARY_GRID).astype(np.int64)
    bank_q = bank_array(vocab)
    cases = []
    for (kind, prompt), q in zip(prompts, q12, strict=True):
        emb = (q / VOCABULARY_GRID).astype(np.float32)  # exact: q is a small integer
        sims = (bank_q.astype(np.float32) @ emb) / np.float32(127)
        order = np.argsort(-sims, kind="stable")[:VOTE]
        cases.append(
            {
                "kind": kind,
                "prompt": prompt,
                "embedding_q": q.tolist(),
                "order": order.tolist(),
                "similarities": [float(sims[i]) for i in order],
                "understanding": understand(vocab, emb, bank_q),
                "grounded": ground(emb, bank_q, **GROUNDING).tolist(),
            }
        )
    return {
        "contract": "model_export/amd/vocabulary.py (understand, similarities, badge, ground)",
        "tolerance": VOCABULARY_TOLERANCE,
        "embedding_grid": VOCABULARY_GRID,
        "grounding": GROUNDING,
        "vocabulary": vocab,
        "cases": cases,
    }


def _same_vocabulary(old: dict, new: dict) -> bool:
    """Whether a committed vocabulary.json vector file says the same as a fresh one, but for the last digit of the
    text encoder (onnxruntime's int8 kernels differ per CPU, see _same_embeddings): the same card, captions and
    prompts, bank and prompt grids within one step, thresholds within 2e-6."""
    try:
        ov, nv = old["vocabulary"], new["vocabulary"]
        if ov["card"] != nv["card"] or ov["bank"]["captions"] != nv["bank"]["captions"]:
            return False
        if [(c["kind"], c["prompt"]) for c in old["cases"]] != [(c["kind"], c["prompt"]) for c in new["cases"]]:
            return False
        if old.get("grounding") != new["grounding"]:
            return False
        if any(set(o) != set(n) for o, n in zip(old["cases"], new["cases"], strict=True)):
            return False
        if any(abs(ov["thresholds"][k] - nv["thresholds"][k]) > 2e-6 for k in ("known", "unknown")):
            return False
        from .vocabulary import bank_array

        if np.abs(bank_array(ov).astype(int) - bank_array(nv).astype(int)).max() > 1:
            return False
        oq = np.asarray([c["embedding_q"] for c in old["cases"]])
        return bool(np.abs(oq - np.asarray([c["embedding_q"] for c in new["cases"]])).max() <= 1)
    except (KeyError, TypeError, ValueError):
        return False


def write_vocabulary_vectors(out: Path, takes: list[dict]) -> Path:
    from .text_encoder import EmbeddingCache

    path = out / "vocabulary.json"
    doc = _vocabulary_doc(takes, EmbeddingCache().get_many)
    if path.is_file():
        try:
            if _same_vocabulary(json.loads(path.read_text()), doc):
                return path
        except ValueError:
            pass  # unreadable: rewrite it
    path.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    return path


def write_contract_vectors(out: Path) -> list[Path]:
    """The vectors made from fixed constants only (seeded noise, the sampling loop, the timeline): no corpus."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    docs = (("noise.json", _noise_doc()), ("sampler.json", _sampler_doc()), ("timeline.json", _timeline_doc()))
    for name, doc in docs:
        path = out / name
        path.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
        written.append(path)
    written.append(write_spec_vectors(out))
    written.append(write_beat_vectors(out))  # beats.json
    written.append(write_music_vectors(out))  # music.json
    return written


def write_spec_vectors(out: Path) -> Path:
    """The timeline spec validator's cases (from limits.json; no corpus needed), for pytest and vitest."""
    from amd_server.spec_cases import spec_vectors_text

    path = out / "spec_vectors.json"
    path.write_text(spec_vectors_text())
    return path


def write_vectors(out: Path) -> list[Path]:
    contract = [*write_contract_vectors(out), write_text_encoder_vectors(out)]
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
    cases.append(_case(f"{cases[1]['name']}, graded contacts", _graded_contacts(np.asarray(cases[1]["features"]))))
    skel_path = out / "skeleton.json"
    skeleton.save(skel_path)
    f2j = out / "features_to_joints.json"
    doc = {"tolerance_m": FEATURES_TOLERANCE_M, "skeleton": skeleton.to_json(), "cases": cases}
    f2j.write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    seam = out / "seam_metrics.json"
    seam.write_text(json.dumps(_seam_metrics_doc(prepared, index, skeleton), separators=(",", ":")) + "\n")
    contract.extend(write_bvh_import_vectors(out, skeleton))  # bvh_namings.json, bvh_import.json
    contract.append(write_vocabulary_vectors(out, index["takes"]))
    return [*contract, skel_path, f2j, seam]
