"""`amd export`: a training checkpoint -> the content-addressed model directory `models/<version>/`.

Files written (all hashed in manifest.json):
  denoiser.onnx   ONE guided denoising step of B segments (the studio uses B = 1; the batch axis B and the
                  frame axis F are dynamic). Inputs:
                    x_t (B, F, 263) float32, t (B,) int64, prev_motion (B, P, 263), prev_mask (B, P),
                    text_prev (B, 384), text_cur (B, 384), length (B,) int64, music (B, F, n_music),
                    music_mask (B, F)
                  Outputs x0_uncond, x0_cond, each (B, F, 263): the guidance batch of two is built inside the
                  graph by stacking the null text (zeros) and text_cur, everything else repeated, so a caller
                  runs one session call per step and applies amd.core.sampler.guided() itself.
                  Everything is in the normalised feature space (features = x * std + mean, stats.json).
  duration.onnx   E_D: text (B, 384) -> logits (B, 40); class c is c + 10 units of 4 frames.
  stats.json      the training split's feature mean and std (263 each) of the prepared data.
  skeleton.json   the prepared data's skeleton file (amd.core.skeleton).
  vocabulary.json what the model knows (amd.vocabulary.build_vocabulary over the prepared data's takes, caption
                  embeddings through the shared EmbeddingCache): card, int8 caption bank, calibrated thresholds.
                  Optional for the loader (older exports lack it: no prompt understanding then), hashed like
                  the rest when listed; the manifest's "vocabulary" holds its summary (`vocabulary_summary`).
  manifest.json   per file bytes, sha256 (hex) and sha384 in SRI form (sha384-<base64>); the training config,
                  the denoiser config, the prepared data's key, FLOPs per guided denoiser step, the opset;
                  "sampling" {steps, eta, w, variant}: the defaults every generator uses (amd.core.sampler's
                  DEFAULT_*); "reference": real-data figures the studio's per-seam readout compares against
                  (`reference_figures`).
                  "grounding" {nearest, temperature, keep}: how a prompt's embedding is pulled toward the bank's
                  captions before the networks see it (amd.vocabulary.ground; only with vocabulary.json).
  ../current.json {"version": ...}: the version last exported into this models root (the one served by default).

The version is the first 12 hex digits of a sha256 over the files' sha256s, the data key, the opset and the
sampling and grounding defaults (not local paths), so the same checkpoint exports to the same directory name
and a CDN can serve it unchanged. The manifest's "evaluation" (written later by `amd evaluate`) is not part of
the name.
Export writes into a temporary directory next to the target and renames it; an existing version directory is
never overwritten (same files: it is returned as is; anything else is refused). `reexport_model` (`amd export
--from-model DIR`) gives an exported model this code's sampling and grounding defaults as a new version.

`check_model_dir(path)` is the loader's gate (RELIABILITY.md M1-M3): every manifest hash and size must match
the bytes, no ONNX file may use external data (refused from the proto alone, the external path is never
opened), and no initializer or Constant may hold NaN or Inf; each refusal names the file and the tensor.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .core.sampler import DEFAULT_ETA, DEFAULT_STEPS, DEFAULT_VARIANT, DEFAULT_W

OPSET = 17
MODEL_FILES = ("denoiser.onnx", "duration.onnx", "stats.json", "skeleton.json")  # every export has these
VOCABULARY_FILE = "vocabulary.json"  # exports since issue 8 have it too; older ones still load without
DEFAULT_OUT = Path(__file__).resolve().parents[2] / "models"
DENOISER_INPUTS = (
    "x_t",
    "t",
    "prev_motion",
    "prev_mask",
    "text_prev",
    "text_cur",
    "length",
    "music",
    "music_mask",
)


def file_entry(path: Path) -> dict[str, Any]:
    """bytes, sha256 (hex) and sha384 (SRI form) of one file."""
    data = path.read_bytes()
    sri = "sha384-" + base64.b64encode(hashlib.sha384(data).digest()).decode("ascii")
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest(), "sha384": sri}


# ----------------------------------------------------------------------------- checks


def _has_external_data(tensor: Any) -> bool:
    import onnx

    return bool(tensor.HasField("data_location") and tensor.data_location == onnx.TensorProto.EXTERNAL) or bool(
        len(tensor.external_data)
    )


def _graph_tensors(graph: Any) -> list[tuple[str, Any]]:
    """(name, TensorProto) of the initializers and Constant node values, subgraphs included."""
    out: list[tuple[str, Any]] = [(t.name, t) for t in graph.initializer]
    for node in graph.node:
        for attr in node.attribute:
            if attr.HasField("t"):
                out.append((attr.t.name or f"{node.name or node.op_type}.{attr.name}", attr.t))
            if attr.HasField("g"):
                out.extend(_graph_tensors(attr.g))
            for g in attr.graphs:
                out.extend(_graph_tensors(g))
    return out


def check_onnx(path: Path) -> None:
    """Refuse external data and NaN/Inf tensors in one ONNX file, naming the file and the tensor."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load(str(path), load_external_data=False)  # never follows an external path
    tensors = _graph_tensors(model.graph)
    for name, t in tensors:
        if _has_external_data(t):
            raise ValueError(
                f"{path.name}: tensor {name} uses ONNX external data; refused (the model must be one file)"
            )
    for name, t in tensors:
        if t.data_type in (onnx.TensorProto.FLOAT, onnx.TensorProto.DOUBLE, onnx.TensorProto.FLOAT16):
            if not np.isfinite(numpy_helper.to_array(t)).all():
                raise ValueError(f"{path.name}: tensor {name} holds NaN or Inf; refused")


def check_model_dir(path: Path | str) -> dict[str, Any]:
    """Verify a model directory against its manifest (M1-M3); returns the manifest, raises ValueError naming
    the file (and tensor) otherwise."""
    path = Path(path)
    manifest_path = path / "manifest.json"
    if not manifest_path.is_file():
        raise FileNotFoundError(f"{path}: no manifest.json")
    manifest = json.loads(manifest_path.read_text())
    files = manifest.get("files")
    if not isinstance(files, dict) or not files:
        raise ValueError(f"{manifest_path}: no files listed")
    for name in MODEL_FILES:
        if name not in files:
            raise ValueError(f"{manifest_path}: {name} is not listed")
    for name, want in files.items():
        if Path(name).name != name:
            raise ValueError(f"{manifest_path}: file name {name!r} is not a plain name")
        f = path / name
        if not f.is_file():
            raise ValueError(f"{name}: listed in the manifest but missing")
        got = file_entry(f)
        for key in ("bytes", "sha256", "sha384"):
            if got[key] != want.get(key):
                raise ValueError(f"{name}: {key} mismatch (manifest {want.get(key)}, file {got[key]}); refused")
    for name in files:
        if name.endswith(".onnx"):
            check_onnx(path / name)
    if "grounding" in manifest:
        check_grounding(manifest["grounding"], VOCABULARY_FILE in files, manifest_path)
    return manifest


def check_grounding(g: Any, has_vocabulary: bool, where: Path) -> None:
    """The manifest's "grounding" needs the vocabulary's bank and sane parameters (amd.vocabulary.ground)."""
    if not has_vocabulary:
        raise ValueError(f"{where}: grounding is set but {VOCABULARY_FILE} is not listed")
    ok = (
        isinstance(g, dict)
        and set(g) == {"nearest", "temperature", "keep"}
        and type(g["nearest"]) is int
        and g["nearest"] >= 1
        and all(type(g[k]) in (int, float) for k in ("temperature", "keep"))
        and g["temperature"] > 0
        and 0 <= g["keep"] <= 1
    )
    if not ok:
        raise ValueError(f"{where}: grounding must be {{nearest: int >= 1, temperature: > 0, keep: 0..1}}, got {g!r}")


# ----------------------------------------------------------------------------- reference figures


def reference_figures(prepared: Path) -> dict[str, Any]:
    """Real-data figures of the prepared data's test split, for readouts of generated motion to compare against.

    transition_jerk  mean over the real compound test pairs of the peak of each one's own jerk curve over its
                     FlowMDM transition window (60 frames centred on the seam): what one seam's peak jerk is
                     compared with (m/frame^3, amd.eval.metrics.jerk_curve)
    peak_jerk, auj   FlowMDM's Peak Jerk and Area Under the Jerk over the same windows (the curve averaged over
                     the pairs first), AUJ against gt_jerk, the mean jerk of real training takes that `amd prepare`
                     measured (compound_pairs.gt_jerk_mean) -- the figures `amd evaluate` reports for GT
    foot_skate       mean over real test takes of GMD's foot-skating ratio
    Cheap: only the two joints arrays are read (the npz members are loaded one by one).
    """
    from .eval.metrics import TRANSITION_WINDOW, foot_skate_ratio, jerk_curve, transition_jerk, transition_window

    index_path = prepared / "index.json"
    if not index_path.is_file():
        raise FileNotFoundError(f"no {index_path}: the reference figures need the prepared data (`amd prepare`)")
    index = json.loads(index_path.read_text())
    compound = index.get("compound_pairs")
    if not compound:
        raise ValueError(f"{index_path}: no compound_pairs; the reference figures need them (`amd prepare`)")
    with np.load(prepared / "motion.npz") as m:
        joints = m["joints"]
    takes = [joints[slice(*t["joint_range"])] for t in index["takes"] if t["split"] == "test"]
    with np.load(prepared / "compound.npz") as m:
        cjoints = m["joints"]
    pairs = [p for p in compound["pairs"] if p["split"] == "test"]
    if not takes or not pairs:
        raise ValueError(f"{index_path}: no test takes ({len(takes)}) or no test compound pairs ({len(pairs)})")
    seqs = [cjoints[slice(*p["joint_range"])] for p in pairs]
    seams = [[int(p["prev_len"])] for p in pairs]
    gt_jerk = float(compound["gt_jerk_mean"])
    tj = transition_jerk(seqs, seams, TRANSITION_WINDOW, gt_jerk=gt_jerk)
    peaks = []
    for seq, (seam,) in zip(seqs, seams, strict=True):
        start, stop = transition_window(seam)
        if start >= 0 and stop <= len(seq):
            peaks.append(float(jerk_curve(seq[start:stop]).max()))
    return {
        "split": "test",
        "transition_jerk": round(float(np.mean(peaks)), 6),
        "peak_jerk": round(tj["peak_jerk"], 6),
        "auj": round(tj["auj"], 6),
        "foot_skate": round(float(np.mean([foot_skate_ratio(t) for t in takes])), 6),
        "gt_jerk": gt_jerk,
        "window": TRANSITION_WINDOW,
        "n_transitions": tj["n_transitions"],
        "n_takes": len(takes),
    }


def vocabulary_summary(vocab: dict[str, Any]) -> dict[str, Any]:
    """The manifest's "vocabulary": the card without its example captions, the thresholds and calibration figures."""
    card = vocab["card"]
    return {
        "file": VOCABULARY_FILE,
        "contents": {k: {"takes": v["takes"], "minutes": v["minutes"]} for k, v in card["contents"].items()},
        "styles": card["styles"],
        "dance_styles": card["dance_styles"],
        "thresholds": vocab["thresholds"],
        "calibration": vocab["calibration"],
        "bank_captions": len(vocab["bank"]["captions"]),
    }


def export_vocabulary(prepared: Path, out: Path, embedding_cache: Path | None = None) -> dict[str, Any]:
    """Write out (vocabulary.json) from the prepared data's takes; returns the vocabulary."""
    from .text_encoder import EmbeddingCache
    from .vocabulary import build_vocabulary, write_vocabulary

    takes = json.loads((prepared / "index.json").read_text())["takes"]
    vocab = build_vocabulary(takes, EmbeddingCache(path=embedding_cache).get_many)
    write_vocabulary(vocab, out)
    return vocab


def write_current(out_root: Path, version: str) -> Path:
    """out_root/current.json = {"version": version}, written atomically (temp file + rename)."""
    path = out_root / "current.json"
    tmp = out_root / f".current-{os.getpid()}-{version}.tmp"
    with open(tmp, "w") as f:  # the umask's permissions (mkstemp's would be 0600)
        f.write(json.dumps({"version": version}) + "\n")
    os.replace(tmp, path)
    return path


# ----------------------------------------------------------------------------- export


def _load_inputs(checkpoint_dir: Path) -> dict[str, Any]:
    from .train import load_checkpoint

    ckpt_path = checkpoint_dir / "ckpt.pt"
    if not ckpt_path.is_file():
        raise FileNotFoundError(f"no checkpoint at {ckpt_path}: run `amd train` first")
    ckpt = load_checkpoint(ckpt_path)  # refuses NaN/Inf, naming the tensor
    if "ema" not in ckpt or "denoiser" not in ckpt:
        raise ValueError(f"{ckpt_path}: not a training checkpoint (no ema or denoiser config)")
    dur_path = checkpoint_dir / "duration.pt"
    if not dur_path.is_file():
        raise FileNotFoundError(f"no duration network at {dur_path}")
    duration = load_checkpoint(dur_path)
    meta_path = checkpoint_dir / "config.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    data = meta.get("data", {})
    candidates = [Path(p) for p in (data.get("prepared_dir"), ckpt.get("config", {}).get("data_dir")) if p]
    candidates.append(checkpoint_dir)
    prepared = next((p for p in candidates if (p / "stats.npz").is_file() and (p / "skeleton.json").is_file()), None)
    if prepared is None:
        raise FileNotFoundError(
            f"no stats.npz and skeleton.json of the prepared data in {[str(p) for p in candidates]}"
        )
    return {"ckpt": ckpt, "duration": duration, "data": data, "prepared": prepared}


def _export_onnx(
    module: Any, args: tuple, path: Path, inputs: list[str], outputs: list[str], axes: dict[str, dict[int, str]]
) -> None:
    import torch

    torch.onnx.export(
        module,
        args,
        str(path),
        input_names=inputs,
        output_names=outputs,
        dynamic_axes=axes,
        opset_version=OPSET,
        dynamo=False,
    )
    check_onnx(path)  # M2/M3 at export too


def guided_step_module(denoiser: Any) -> Any:
    """Wrap a Denoiser as the exported step: one segment in, (x0_uncond, x0_cond) out."""
    import torch

    class GuidedStep(torch.nn.Module):
        def __init__(self, net: Any) -> None:
            super().__init__()
            self.net = net

        def forward(self, x_t, t, prev_motion, prev_mask, text_prev, text_cur, length, music, music_mask):
            b = x_t.shape[0]  # traced as a Shape op: the batch axis stays dynamic in the graph
            two = [torch.cat([v, v], dim=0) for v in (x_t, t, prev_motion, prev_mask, text_prev)]
            text = torch.cat([torch.zeros_like(text_cur), text_cur], dim=0)
            # Guidance over both conditions of the current segment: the unconditional half has neither its
            # text nor its music (mask 0), so w amplifies the beat as it amplifies the prompt. Without music
            # the mask is 0 in both halves: text-only generation is what it was.
            m_mask = torch.cat([torch.zeros_like(music_mask), music_mask], dim=0)
            rest = [torch.cat([v, v], dim=0) for v in (length, music)]
            x0 = self.net(two[0], two[1], two[2], two[3], two[4], text, rest[0], rest[1], m_mask)
            return x0[:b], x0[b:]

    return GuidedStep(denoiser).eval()


def example_inputs(cfg: Any, frames: int) -> dict[str, Any]:
    import torch

    return {
        "x_t": torch.zeros(1, frames, cfg.n_features),
        "t": torch.tensor([999], dtype=torch.int64),
        "prev_motion": torch.zeros(1, cfg.prev_frames, cfg.n_features),
        "prev_mask": torch.zeros(1, cfg.prev_frames),
        "text_prev": torch.zeros(1, cfg.text_dim),
        "text_cur": torch.zeros(1, cfg.text_dim),
        "length": torch.tensor([frames], dtype=torch.int64),
        "music": torch.zeros(1, frames, cfg.n_music),
        "music_mask": torch.zeros(1, frames),
    }


def export_model(
    checkpoint_dir: Path | str,
    out_root: Path | str = DEFAULT_OUT,
    version: str | None = None,
    embedding_cache: Path | None = None,
) -> Path:
    """Export the checkpoint's EMA denoiser and E_D with the data's stats, skeleton and vocabulary to
    out_root/<version>/ (embedding_cache: the caption cache's file, default the shared one)."""
    import torch

    from .model.denoiser import Denoiser, DenoiserConfig, forward_flops
    from .model.duration import N_CLASSES, DurationConfig, DurationNet

    checkpoint_dir, out_root = Path(checkpoint_dir), Path(out_root)
    src = _load_inputs(checkpoint_dir)
    ckpt, dur = src["ckpt"], src["duration"]
    dcfg = DenoiserConfig(**ckpt["denoiser"])
    net = Denoiser(dcfg)
    net.load_state_dict(ckpt["ema"])
    net.eval()
    ecfg = DurationConfig(**dur["config"])
    dnet = DurationNet(ecfg)
    dnet.load_state_dict(dur["state"])
    dnet.eval()

    out_root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".export-", dir=out_root))
    try:
        with torch.no_grad():
            frames = dcfg.max_frames
            step = guided_step_module(net)
            x = example_inputs(dcfg, frames)
            axes: dict[str, dict[int, str]] = {k: {0: "batch"} for k in [*x, "x0_uncond", "x0_cond"]}
            for k in ("x_t", "music", "music_mask", "x0_uncond", "x0_cond"):
                axes[k][1] = "frames"
            _export_onnx(step, tuple(x.values()), tmp / "denoiser.onnx", list(x), ["x0_uncond", "x0_cond"], axes)
            _export_onnx(
                dnet,
                (torch.zeros(1, ecfg.text_dim),),
                tmp / "duration.onnx",
                ["text"],
                ["logits"],
                {"text": {0: "batch"}, "logits": {0: "batch"}},
            )
        prepared: Path = src["prepared"]
        with np.load(prepared / "stats.npz") as s:
            stats = {"mean": s["mean"].astype(np.float64).tolist(), "std": s["std"].astype(np.float64).tolist()}
        if not (np.isfinite(stats["mean"]).all() and np.isfinite(stats["std"]).all()):
            raise ValueError(f"{prepared / 'stats.npz'}: mean or std holds NaN or Inf; refused")
        (tmp / "stats.json").write_text(json.dumps(stats) + "\n")
        shutil.copyfile(prepared / "skeleton.json", tmp / "skeleton.json")
        vocab = export_vocabulary(prepared, tmp / VOCABULARY_FILE, embedding_cache)

        files = {name: file_entry(tmp / name) for name in (*MODEL_FILES, VOCABULARY_FILE)}
        flops = forward_flops(dcfg, batch=2)
        body: dict[str, Any] = {
            "format": 1,
            "files": files,
            "config": ckpt.get("config", {}),
            "denoiser": dcfg.to_dict(),
            "duration": {**ecfg.to_dict(), "n_classes": N_CLASSES},
            "data": {"prepared_key": ckpt.get("data_key"), "sha256": src["data"].get("sha256", {})},
            "step": ckpt.get("step"),
            "flops_per_step": {"frames": dcfg.max_frames, "batch": 2, **flops},
            "opset": OPSET,
            "denoiser_io": {"inputs": list(DENOISER_INPUTS), "outputs": ["x0_uncond", "x0_cond"]},
            **generation_defaults(files),
            "reference": reference_figures(prepared),
            "vocabulary": vocabulary_summary(vocab),
        }
        return _publish(tmp, body, out_root, version)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def generation_defaults(files: dict[str, Any]) -> dict[str, Any]:
    """The manifest's "sampling" (amd.core.sampler's DEFAULT_*) and, with a vocabulary, its "grounding"
    (amd.vocabulary.GROUNDING): with the files they fix what a generator produces."""
    from .vocabulary import GROUNDING

    out: dict[str, Any] = {
        "sampling": {"steps": DEFAULT_STEPS, "eta": DEFAULT_ETA, "w": DEFAULT_W, "variant": DEFAULT_VARIANT}
    }
    if VOCABULARY_FILE in files:
        out["grounding"] = dict(GROUNDING)
    return out


def _publish(tmp: Path, body: dict[str, Any], out_root: Path, version: str | None) -> Path:
    """Name the version, write tmp/manifest.json, rename tmp to out_root/<version> (never over other content)."""
    files = body["files"]
    # the files and the generation defaults fix what a generator produces; local paths must not change the name
    keyed = {
        "files": {k: v["sha256"] for k, v in files.items()},
        "data": body["data"]["prepared_key"],
        "opset": body["opset"],
        "sampling": body["sampling"],
    }
    if "grounding" in body:
        keyed["grounding"] = body["grounding"]
    digest = hashlib.sha256(json.dumps(keyed, sort_keys=True).encode()).hexdigest()
    version = version or digest[:12]
    if Path(version).name != version or version.startswith("."):
        raise ValueError(f"version {version!r} is not a plain directory name")
    manifest = {"version": version, **body}
    (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")
    check_model_dir(tmp)

    target = out_root / version
    if not target.exists():
        try:
            os.rename(tmp, target)  # atomic; fails if another export created it meanwhile
            write_current(out_root, version)
            return target
        except OSError:
            if not target.exists():
                raise
    try:
        same = check_model_dir(target).get("files") == files
    except (OSError, ValueError) as e:
        raise FileExistsError(f"{target} exists and fails its check ({e}); it is never overwritten") from e
    if not same:
        raise FileExistsError(f"{target} exists with other content; it is never overwritten")
    write_current(out_root, version)
    return target


def reexport_model(model_dir: Path | str, out_root: Path | str = DEFAULT_OUT, version: str | None = None) -> Path:
    """An exported model under this code's generation defaults (`generation_defaults`): the same files, byte for
    byte, and the same manifest but for "sampling", "grounding", "reexported_from" and no "evaluation" (the
    figures belong to the old defaults), as a new version. No checkpoint needed; the files are checked first."""
    model_dir, out_root = Path(model_dir), Path(out_root)
    manifest = check_model_dir(model_dir)
    out_root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".export-", dir=out_root))
    try:
        for name in manifest["files"]:
            shutil.copyfile(model_dir / name, tmp / name)
        body = {k: v for k, v in manifest.items() if k not in ("version", "evaluation", "sampling", "grounding")}
        body.update(generation_defaults(manifest["files"]), reexported_from=manifest["version"])
        return _publish(tmp, body, out_root, version)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
