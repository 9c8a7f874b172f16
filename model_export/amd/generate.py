"""Generation from an exported model directory: onnxruntime + the text encoder around amd.core.timeline (no torch).

The algorithm (units, conditioning, noise keys, seams, partial regeneration) is the contract in
`amd.core.timeline`; this module loads the ONNX files, embeds the prompts, checks the spec against limits.json
and turns the timeline into a clip:

    {"fps": 20, "joints": [T][22][3], "features": [T][263], "segments": [{"prompt", "start", "end",
     "understanding"}], "spec": spec, "timings": {"total_s", "per_segment_s": [...]}}

(segments in frames, end exclusive; joints in metres and features un-normalised, both rounded to CLIP_DECIMALS).
"understanding" (issue 8) is what the model makes of the block's prompt: amd.vocabulary.understand against the
model's vocabulary.json, from the same prompt embedding the generation uses -- {"nearest": [{"caption",
"similarity"}], "content", "style", "similarity", "badge": known | unsure | unknown}. A model exported without
vocabulary.json has no understanding key in its segments.
Used by `amd generate`, the backend (`/api/generate`) and the evaluator (`ort_denoiser` batched).

Errors are `GenerationError` (a ValueError) with a stable `code`: the spec codes of backend/amd_server/errors.py
(schema_violation, prompt_empty, prompt_too_long, prompt_control_char, empty_timeline, too_many_blocks,
duration_out_of_range, duration_off_step, seed_out_of_range, unknown_mode, total_too_long, invalid_music), and
model_invalid, model_mismatch, j_too_long, invalid_spec, invalid_prev_motion, cancelled. Each message says what
to change.
"""

from __future__ import annotations

import json
import math
import sys
import time
import unicodedata
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort

from .core.beats import N_CHANNELS as N_MUSIC_CHANNELS
from .core.features import features_to_joints
from .core.music import music_violations, spec_music_from_analysis
from .core.skeleton import FPS, N_FEATURES, Skeleton
from .core.timeline import (
    BatchDenoiser,
    Conditioning,
    GenerationError,
    ModelShape,
    Sampling,
    generate_timeline,
    normalise,
    plan_units,
    texts_needed,
    to_features,
)
from .data.corpus import REPO_ROOT
from .export import VOCABULARY_FILE, check_model_dir
from .text_encoder import TextEncoder
from .vocabulary import bank_array, grounded, understand

__all__ = [
    "GenerationError",
    "Models",
    "check_spec",
    "generate_clip",
    "load_limits",
    "load_models",
    "ort_denoiser",
    "suggest_durations",
    "understand_prompts",
    "unknown_warning",
]

LIMITS_PATH = REPO_ROOT / "limits.json"
CLIP_DECIMALS = 6  # 1 µm and 1e-6 feature units: far below the 1 mm the studio and the server must agree to
# amd.model.duration's classes (that module imports torch): class c is (c + MIN_UNITS) units of UNIT_FRAMES
DURATION_MIN_UNITS = 10
DURATION_UNIT_FRAMES = 4

OnSegment = Callable[[dict], None]
SPEC_KEYS = frozenset({"version", "model", "blocks", "modes", "music"})


# ----------------------------------------------------------------------------- the spec


@lru_cache(maxsize=4)
def _limits(path: str) -> dict:
    return json.loads(Path(path).read_text())


def load_limits(path: Path | str = LIMITS_PATH) -> dict:
    """limits.json as parsed JSON (the backend checks its shape; here only the numbers are read)."""
    try:
        return _limits(str(path))
    except OSError as e:
        raise FileNotFoundError(f"limits file {path} cannot be read: {e.strerror}") from e


def _is_number(v: object) -> bool:
    return type(v) is int or type(v) is float


def _trim_zs(s: str) -> str:
    """Strip leading and trailing Unicode Zs (space separators), as the backend's and the studio's validators do."""
    a, b = 0, len(s)
    while a < b and unicodedata.category(s[a]) == "Zs":
        a += 1
    while b > a and unicodedata.category(s[b - 1]) == "Zs":
        b -= 1
    return s[a:b]


def _music_hint(pointer: str, rules: Mapping[str, Any]) -> str:
    """What to change for the first music problem (the field is the pointer's third part)."""
    parts = pointer.split("/")
    field = parts[2] if len(parts) > 2 else ""
    t, bpm = rules["time_s"], rules["tempo_bpm"]
    span = f"ascending seconds in {t['min']:g}-{t['max']:g}"
    return {
        "title": f"the title must be at most {rules['title_max_code_points']} characters, no control characters",
        "tempo_bpm": f"the tempo must be a number of beats per minute in {bpm['min']:g}-{bpm['max']:g}",
        "beats": f"beats must be at most {rules['max_beats']} {span}",
        "downbeats": f"downbeats must be at most {rules['max_downbeats']} {span}",
        "onset": f"onset must be at most {rules['onset_max_frames']} integers in 0..{rules['onset_levels']}",
    }.get(field, 'music must be {"tempo_bpm", "beats", "downbeats", "onset"} and optionally "title"')


def check_spec(spec: object, limits: Mapping[str, Any] | None = None) -> None:
    """Raise GenerationError for the first rule of limits.json the spec breaks (the backend's validator,
    backend/amd_server/spec.py, reports them all; this is its first-error form for the CLI and library callers)."""
    lim = load_limits() if limits is None else limits
    if type(spec) is not dict or not {"version", "model", "blocks", "modes"} <= set(spec) <= SPEC_KEYS:
        raise GenerationError(
            "schema_violation", 'a spec is exactly {"version": 1, "model", "blocks", "modes"}, optionally with "music"'
        )
    if not (type(spec["version"]) in (int, float) and spec["version"] == 1) or type(spec["model"]) is not str:
        raise GenerationError("schema_violation", "spec version must be 1 and model a string")
    blocks, modes = spec["blocks"], spec["modes"]
    if type(blocks) is not list or type(modes) is not list:
        raise GenerationError("schema_violation", "blocks and modes must be lists")
    n_min, n_max = lim["blocks"]["min"], lim["blocks"]["max"]
    if len(blocks) < n_min:
        raise GenerationError("empty_timeline", f"the timeline needs at least {n_min} block: add a prompt")
    if len(blocks) > n_max:
        raise GenerationError("too_many_blocks", f"{len(blocks)} blocks; at most {n_max}: remove some")
    p, d, sd = lim["prompt"], lim["duration_s"], lim["seed"]
    total_steps = 0
    for i, b in enumerate(blocks, start=1):
        if type(b) is not dict or set(b) != {"prompt", "duration_s", "seed"}:
            raise GenerationError("schema_violation", f'block {i} must be {{"prompt", "duration_s", "seed"}} exactly')
        prompt, dur, seed = b["prompt"], b["duration_s"], b["seed"]
        if type(prompt) is not str:
            raise GenerationError("schema_violation", f"block {i}: the prompt must be a string")
        if any(unicodedata.category(ch) in ("Cc", "Cs") for ch in prompt):
            raise GenerationError("prompt_control_char", f"block {i}: the prompt holds a control character: remove it")
        n = len(_trim_zs(prompt))
        if n < p["min_code_points"]:
            raise GenerationError("prompt_empty", f"block {i}: the prompt is empty: describe the motion in words")
        if n > p["max_code_points"]:
            raise GenerationError(
                "prompt_too_long",
                f"block {i}: the prompt has {n} characters, at most {p['max_code_points']}: shorten it",
            )
        if not _is_number(dur) or not math.isfinite(dur):
            raise GenerationError("schema_violation", f"block {i}: duration_s must be a number of seconds")
        if not d["min"] <= dur <= d["max"]:
            raise GenerationError(
                "duration_out_of_range",
                f"block {i}: {dur} s is outside {d['min']}-{d['max']} s: choose a duration in it",
            )
        steps = dur / d["step"]
        if abs(steps - round(steps)) > d["step_tolerance"]:
            raise GenerationError(
                "duration_off_step", f"block {i}: {dur} s is not a multiple of {d['step']} s: round it to one"
            )
        total_steps += round(steps)
        if not (type(seed) is int or (type(seed) is float and seed.is_integer())):
            raise GenerationError("schema_violation", f"block {i}: the seed must be an integer")
        if not sd["min"] <= seed <= sd["max"]:
            raise GenerationError("seed_out_of_range", f"block {i}: seed {seed} is outside {sd['min']}..{sd['max']}")
    if len(modes) != len(blocks) - 1:
        raise GenerationError(
            "schema_violation", f"{len(blocks)} blocks need {len(blocks) - 1} seam modes, got {len(modes)}"
        )
    for j, m in enumerate(modes, start=1):
        if type(m) is not str:
            raise GenerationError("schema_violation", f"seam {j}: the mode must be a string")
        if m not in lim["modes"]:
            raise GenerationError("unknown_mode", f"seam {j}: unknown mode {m!r}: use one of {', '.join(lim['modes'])}")
    steps_per_second = round(1 / d["step"])
    if total_steps > lim["total_motion_s"]["max"] * steps_per_second:
        raise GenerationError(
            "total_too_long",
            f"the timeline lasts {total_steps / steps_per_second:.1f} s, at most {lim['total_motion_s']['max']} s: "
            "shorten or remove blocks",
        )
    if "music" in spec:
        problems = music_violations(spec["music"], lim["music"])
        if problems:
            pointer, code = problems[0]
            raise GenerationError(code, f"{pointer}: {_music_hint(pointer, lim['music'])}")


# ----------------------------------------------------------------------------- the model


@dataclass
class Models:
    model_dir: Path
    manifest: dict
    version: str
    skeleton: Skeleton
    mean: np.ndarray
    std: np.ndarray
    denoiser: ort.InferenceSession
    duration: ort.InferenceSession
    text: TextEncoder
    shape: ModelShape
    sampling: Sampling
    n_music: int
    vocabulary: dict | None = None  # vocabulary.json when the export has it (hash-checked with the rest)
    vocabulary_bank: np.ndarray | None = None  # its int8 caption bank, decoded once
    grounding: dict | None = None  # the manifest's (amd.vocabulary.ground); None: the networks see MiniLM's

    def denoise(self) -> BatchDenoiser:
        return ort_denoiser(self.denoiser, self.n_music)

    def model_text(self, raw: np.ndarray) -> np.ndarray:
        """The embeddings the denoiser and E_D see, from the prompts' MiniLM embeddings (grounded if so exported)."""
        return grounded(raw, self.vocabulary_bank, self.grounding)


def _session(path: Path, threads: int) -> ort.InferenceSession:
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])


def load_models(model_dir: Path | str, threads: int = 1, text: TextEncoder | None = None) -> Models:
    """The model directory, checked first (check_model_dir: hashes, no external data, no NaN), as ORT CPU sessions."""
    model_dir = Path(model_dir)
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    try:
        manifest = check_model_dir(model_dir)
    except FileNotFoundError as e:
        raise GenerationError("model_invalid", f"{e}: pass a model directory made by `amd export`") from e
    except ValueError as e:
        raise GenerationError("model_invalid", f"{model_dir}: {e}") from e
    stats = json.loads((model_dir / "stats.json").read_text())
    mean, std = np.asarray(stats["mean"], dtype=np.float64), np.asarray(stats["std"], dtype=np.float64)
    if mean.shape != (N_FEATURES,) or std.shape != (N_FEATURES,) or not (std > 0).all():
        raise GenerationError(
            "model_invalid", f"{model_dir / 'stats.json'}: mean and std must be {N_FEATURES} (std > 0)"
        )
    vocabulary, bank = None, None
    if VOCABULARY_FILE in manifest["files"]:
        vocabulary = json.loads((model_dir / VOCABULARY_FILE).read_text())
        bank = bank_array(vocabulary)
    d = manifest["denoiser"]
    shape = ModelShape(int(d["prev_frames"]), int(d["max_frames"]), int(d["frames_per_token"]), int(d["n_features"]))
    return Models(
        model_dir=model_dir,
        manifest=manifest,
        version=str(manifest["version"]),
        skeleton=Skeleton.load(model_dir / "skeleton.json"),
        mean=mean,
        std=std,
        denoiser=_session(model_dir / "denoiser.onnx", threads),
        duration=_session(model_dir / "duration.onnx", threads),
        text=text if text is not None else TextEncoder(intra_op_threads=threads),
        shape=shape,
        sampling=Sampling.from_manifest(manifest),
        n_music=int(d["n_music"]),
        vocabulary=vocabulary,
        vocabulary_bank=bank,
        grounding=manifest.get("grounding"),
    )


def ort_denoiser(session: ort.InferenceSession, n_music: int, per_item: bool = True) -> BatchDenoiser:
    """The exported denoiser step as a timeline.BatchDenoiser.

    per_item (the default, what the backend and the studio do): one session call per item at its own length,
    so an item's result never depends on the others. per_item=False: one call for the whole batch padded to the
    longest (faster for the evaluator's large batches; padding changes float32 rounding at the 1e-6 level).
    """

    def feeds(x: np.ndarray, t: int, c: Conditioning, rows: slice, frames: int) -> dict[str, np.ndarray]:
        b = x[rows].shape[0]
        # A Conditioning without music (size 0) feeds zeros with mask 0, as the model was exported.
        music = c.music[rows, :frames] if c.music.size else np.zeros((b, frames, n_music))
        music_mask = c.music_mask[rows, :frames] if c.music_mask.size else np.zeros((b, frames))
        return {
            "x_t": np.ascontiguousarray(x[rows, :frames], dtype=np.float32),
            "t": np.full(b, t, dtype=np.int64),
            "prev_motion": c.prev_motion[rows].astype(np.float32),
            "prev_mask": c.prev_mask[rows].astype(np.float32),
            "text_prev": c.text_prev[rows].astype(np.float32),
            "text_cur": c.text_cur[rows].astype(np.float32),
            "length": c.length[rows].astype(np.int64),
            "music": np.ascontiguousarray(music, dtype=np.float32),
            "music_mask": np.ascontiguousarray(music_mask, dtype=np.float32),
        }

    def denoise(x: np.ndarray, t: int, c: Conditioning) -> tuple[np.ndarray, np.ndarray]:
        u_out, c_out = np.zeros(x.shape, dtype=np.float32), np.zeros(x.shape, dtype=np.float32)
        if not per_item:
            u, cc = session.run(["x0_uncond", "x0_cond"], feeds(x, t, c, slice(None), x.shape[1]))
            return u, cc
        for b in range(x.shape[0]):
            f = int(c.length[b])
            u, cc = session.run(["x0_uncond", "x0_cond"], feeds(x, t, c, slice(b, b + 1), f))
            u_out[b, :f], c_out[b, :f] = u[0], cc[0]
        return u_out, c_out

    return denoise


def suggest_durations(models: Models, prompts: list[str]) -> list[dict]:
    """The duration network's choice per prompt: {"seconds": float, "probs": [40 floats]} (argmax class)."""
    for i, prompt in enumerate(prompts, start=1):
        if type(prompt) is not str or not _trim_zs(prompt):
            raise GenerationError("prompt_empty", f"prompt {i} is empty: describe the motion in words")
    if not prompts:
        return []
    (logits,) = models.duration.run(["logits"], {"text": models.model_text(models.text.encode(prompts))})
    z = logits.astype(np.float64)
    z -= z.max(axis=1, keepdims=True)
    probs = np.exp(z)
    probs /= probs.sum(axis=1, keepdims=True)
    out = []
    for row in probs:
        frames = (int(np.argmax(row)) + DURATION_MIN_UNITS) * DURATION_UNIT_FRAMES
        out.append({"seconds": frames / FPS, "probs": [round(float(v), 6) for v in row]})
    return out


# ----------------------------------------------------------------------------- what the model understood


def understand_prompts(
    models: Models, prompts: Sequence[str], embeddings: Mapping[str, np.ndarray] | None = None
) -> list[dict] | None:
    """amd.vocabulary.understand of each prompt (None without vocabulary.json); embeddings: prompt -> its text
    embedding where already computed (generation's), the rest are encoded here."""
    if models.vocabulary is None:
        return None
    known = dict(embeddings or {})
    missing = list(dict.fromkeys(p for p in prompts if p not in known))
    if missing:
        known.update(zip(missing, models.text.encode(missing), strict=True))
    return [understand(models.vocabulary, known[p], models.vocabulary_bank) for p in prompts]


def unknown_warning(block: int, prompt: str, u: dict) -> str:
    """The warning for a prompt the badge calls unknown: what the model will probably do instead."""
    best = u["nearest"][0]["caption"] if u["nearest"] else "-"
    return (
        f'block {block}: "{prompt}" is unknown to this model (similarity {u["similarity"]:.2f}); '
        f"closest: {best} ({u['content']}, {u['style']})"
    )


# ----------------------------------------------------------------------------- the clip


def _prev_array(models: Models, prev_features: Any) -> np.ndarray | None:
    if prev_features is None:
        return None
    try:
        f = np.asarray(prev_features, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise GenerationError("invalid_prev_motion", f"previous motion is not an array of numbers: {e}") from e
    if f.ndim != 2 or f.shape[1] != N_FEATURES or len(f) < 1:
        raise GenerationError(
            "invalid_prev_motion", f"previous motion must be frames x {N_FEATURES} features, got shape {f.shape}"
        )
    if not np.isfinite(f).all():
        raise GenerationError("invalid_prev_motion", "previous motion holds NaN or Inf: import the file again")
    return normalise(f, models.mean, models.std)


def generate_clip(
    models: Models,
    spec: dict,
    *,
    prev_features: Any = None,
    on_segment: OnSegment | None = None,
    should_cancel: Callable[[], bool] | None = None,
) -> dict:
    """The clip of a timeline spec (module docstring), by amd.core.timeline's contract.

    prev_features: the user's previous motion for block 0, un-normalised (frames, 263). on_segment(info) after
    each sampler pass (timeline.OnPass's info). should_cancel() is polled after every denoising step; True
    raises GenerationError "cancelled".
    """
    t0 = time.perf_counter()
    check_spec(spec)
    if spec["model"] != models.version:
        raise GenerationError(
            "model_mismatch",
            f"the spec was made with model {spec['model']!r}, this generator has {models.version!r}: "
            "set the spec's model to it (the same seeds give other motion on another model)",
        )
    if "music" in spec and models.n_music != N_MUSIC_CHANNELS:
        raise GenerationError(
            "model_invalid", f"the model's music slot has {models.n_music} channels, the beat signal {N_MUSIC_CHANNELS}"
        )
    prev = _prev_array(models, prev_features)
    strings = texts_needed(spec)
    raw = models.text.encode(strings)
    texts = dict(zip(strings, models.model_text(raw), strict=True))

    def on_step(i: int, t: int, x0: np.ndarray, x: np.ndarray) -> None:
        if should_cancel is not None and should_cancel():
            raise GenerationError("cancelled", "generation was cancelled")

    timeline = generate_timeline(
        models.denoise(), models.shape, models.sampling, spec, texts, prev=prev, on_pass=on_segment, on_step=on_step,
        music_rules=load_limits()["music"],
    )  # fmt: skip
    features = to_features(timeline.clip, models.mean, models.std)
    joints = features_to_joints(features)
    segments = timeline.segments
    understood = understand_prompts(models, [seg["prompt"] for seg in segments], dict(zip(strings, raw, strict=True)))
    if understood is not None:
        segments = [{**seg, "understanding": u} for seg, u in zip(segments, understood, strict=True)]
    return {
        "fps": FPS,
        "joints": np.round(joints, CLIP_DECIMALS).tolist(),
        "features": np.round(features, CLIP_DECIMALS).tolist(),
        "segments": segments,
        "spec": spec,
        "timings": {
            "total_s": round(time.perf_counter() - t0, 4),
            "per_segment_s": [round(s, 4) for s in timeline.seconds],
        },
    }


def default_model_dir(models_root: Path = REPO_ROOT / "models") -> Path:
    """models/<current.json's version>, the model `amd export` wrote last."""
    current = models_root / "current.json"
    if not current.is_file():
        raise FileNotFoundError(
            f"no {current}: run `amd export`, or pass --model DIR (e.g. `python -m amd.tiny_model`)"
        )
    version = json.loads(current.read_text()).get("version")
    if not isinstance(version, str) or Path(version).name != version:
        raise ValueError(f"{current}: version must be a plain directory name, got {version!r}")
    return models_root / version


def build_spec(
    version: str,
    prompts: Sequence[str],
    seconds: Sequence[float] | None,
    modes: Sequence[str] | None,
    seed: int,
    music: dict | None = None,
) -> dict:
    """The spec `amd generate` runs: one seed for every block (the noise key also holds the block index), modes
    given once for every seam or once per seam (case-insensitive), AMD by default; music: the spec's music
    (amd.core.music), if any."""
    n = len(prompts)
    seams = max(n - 1, 0)
    ms = [m.upper() if m.upper() in ("AMD", "J", "I", "F") else m for m in (modes or ["AMD"])]
    if len(ms) == 1:
        ms = ms * seams
    elif len(ms) != seams:
        raise GenerationError("schema_violation", f"{n} prompts have {seams} seams: give --mode once or {seams} times")
    if seconds is not None and len(seconds) != n:
        raise GenerationError(
            "schema_violation", f"{n} prompts need {n} --seconds values (or none), got {len(seconds)}"
        )
    durations = list(seconds) if seconds is not None else [2.0] * n
    spec: dict[str, Any] = {
        "version": 1,
        "model": version,
        "blocks": [{"prompt": p, "duration_s": d, "seed": seed} for p, d in zip(prompts, durations, strict=True)],
        "modes": ms,
    }
    if music is not None:
        spec["music"] = music
    return spec


def read_music_analysis(path: Path) -> dict:
    """`amd generate --music FILE`: the analysis JSON /api/music/analyze returned, as the spec's music."""
    try:
        analysis = json.loads(path.read_text())
    except OSError as e:
        raise FileNotFoundError(f"music analysis {path} cannot be read: {e.strerror}") from e
    except ValueError as e:
        raise ValueError(f"music analysis {path} is not JSON: {e}") from e
    return spec_music_from_analysis(analysis, load_limits()["music"])


def write_clip(clip: dict, out: Path) -> None:
    """Write the clip JSON to `out` through a temporary file in the same folder and a rename: an earlier file at
    `out` is replaced only by a complete new one."""
    import os
    import secrets

    if not out.parent.is_dir():
        raise FileNotFoundError(f"folder {out.parent} does not exist: create it or choose another --out")
    tmp = out.parent / f".{out.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with open(tmp, "x") as f:  # created with the umask's permissions, unlike mkstemp's 0600
            json.dump({k: clip[k] for k in ("fps", "joints", "features", "segments", "spec")}, f, separators=(",", ":"))
            f.write("\n")
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _music_summary(music: dict | None) -> str:
    if music is None:
        return ""
    return f", music {music['tempo_bpm']:g} BPM ({len(music['beats'])} beats)"


def generate_command(args: Any) -> int:
    """`amd generate` (argparse namespace from amd.cli): check the input, generate, write, print a summary."""
    out = Path(args.out)
    music = read_music_analysis(Path(args.music)) if getattr(args, "music", None) else None
    # What can be checked without the model is checked first, so a bad prompt is refused in milliseconds.
    provisional = build_spec("", args.prompt, args.seconds, args.mode, args.seed, music)
    check_spec({**provisional, "model": ""})
    if not out.parent.is_dir():
        raise FileNotFoundError(f"folder {out.parent} does not exist: create it or choose another --out")
    models = load_models(Path(args.model) if args.model else default_model_dir(), threads=args.threads)
    seconds = args.seconds
    if seconds is None:
        seconds = [s["seconds"] for s in suggest_durations(models, list(args.prompt))]
    spec = build_spec(models.version, args.prompt, seconds, args.mode, args.seed, music)
    check_spec(spec)
    plan_units(spec, models.shape)  # a J run past the model is refused before any warning
    # Said before the (longer) generation, so the user may stop and rephrase; generation still goes ahead.
    for i, (prompt, u) in enumerate(zip(args.prompt, understand_prompts(models, args.prompt) or [], strict=True)):
        if u["badge"] == "unknown":
            print(f"amd generate: warning: {unknown_warning(i + 1, prompt, u)}", file=sys.stderr)
    clip = generate_clip(models, spec)
    write_clip(clip, out)
    frames = len(clip["joints"])
    print(
        f"amd generate: {len(spec['blocks'])} blocks ({', '.join(f'{s:g} s' for s in seconds)}), "
        f"modes {spec['modes'] or '-'}, {frames / FPS:.1f} s of motion in {clip['timings']['total_s']:.2f} s, "
        f"model {models.version}{_music_summary(music)} -> {out}"
    )
    return 0
