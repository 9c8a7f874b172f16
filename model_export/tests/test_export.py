"""`amd export`: the model directory's ONNX against torch, a seeded sample through both, and the loader's refusals."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch
from amd.cli import main as cli_main  # noqa: E402
from amd.core.features import features_to_joints  # noqa: E402
from amd.core.sampler import (  # noqa: E402
    DEFAULT_ETA,
    DEFAULT_STEPS,
    DEFAULT_VARIANT,
    DEFAULT_W,
    sample,  # noqa: E402
)
from amd.core.skeleton import N_FEATURES  # noqa: E402
from amd.export import (  # noqa: E402
    MODEL_FILES,
    VOCABULARY_FILE,
    check_model_dir,
    example_inputs,
    export_model,
    file_entry,
    guided_step_module,
    reexport_model,
)
from amd.model import Denoiser, DenoiserConfig, DurationConfig, DurationNet  # noqa: E402
from amd.tiny_model import write_checkpoint  # noqa: E402
from amd.vocabulary import GROUNDING  # noqa: E402
from onnx import numpy_helper  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("export")
    ckpt = write_checkpoint(root)
    return ckpt, export_model(ckpt, root / "models")


def _torch_step(ckpt_dir: Path) -> tuple[torch.nn.Module, DenoiserConfig]:
    ckpt = torch.load(ckpt_dir / "ckpt.pt", weights_only=False)
    dcfg = DenoiserConfig(**ckpt["denoiser"])
    net = Denoiser(dcfg)
    net.load_state_dict(ckpt["ema"])
    return guided_step_module(net.eval()), dcfg


def _feeds(dcfg: DenoiserConfig, frames: int, length: int, has_prev: bool, seed: int) -> dict[str, np.ndarray]:
    g = np.random.default_rng(seed)
    x = {k: v.numpy() for k, v in example_inputs(dcfg, frames).items()}
    unit = g.normal(size=(2, dcfg.text_dim)).astype(np.float32)
    unit /= np.linalg.norm(unit, axis=-1, keepdims=True)
    x["x_t"] = g.normal(size=x["x_t"].shape).astype(np.float32)
    x["t"] = np.array([int(g.integers(0, 1000))], dtype=np.int64)
    x["text_cur"] = unit[:1]
    x["length"] = np.array([length], dtype=np.int64)
    if has_prev:
        x["prev_motion"] = g.normal(size=x["prev_motion"].shape).astype(np.float32)
        x["prev_mask"][:] = 1
        x["text_prev"] = unit[1:]
    return x


def test_manifest_lists_every_file_with_matching_hashes(exported):
    _, path = exported
    manifest = check_model_dir(path)
    assert path.name == manifest["version"] and len(manifest["version"]) == 12
    names = {"denoiser.onnx", "duration.onnx", "stats.json", "skeleton.json", "vocabulary.json"}
    assert set(manifest["files"]) == {*MODEL_FILES, VOCABULARY_FILE} == names
    for name, entry in manifest["files"].items():
        assert entry == file_entry(path / name), name
        assert entry["sha384"].startswith("sha384-")
    assert manifest["opset"] == 17 and manifest["data"]["prepared_key"] == "synthetic0000"
    assert manifest["config"]["name"] == "tiny" and manifest["flops_per_step"]["total"] > 0
    assert not list(path.parent.glob(".export-*")), "no temporary directory left behind"


def test_manifest_has_sampling_defaults_reference_figures_and_current_json(exported):
    _, path = exported
    manifest = check_model_dir(path)
    want = {"steps": DEFAULT_STEPS, "eta": DEFAULT_ETA, "w": DEFAULT_W, "variant": DEFAULT_VARIANT}
    assert manifest["sampling"] == want
    ref = manifest["reference"]
    for key in ("transition_jerk", "peak_jerk", "auj", "foot_skate"):
        assert isinstance(ref[key], float) and np.isfinite(ref[key]) and ref[key] >= 0, key
    # one synthetic compound pair: the averaged curve is that pair's own curve, so its peak is the pair's peak
    assert ref["n_transitions"] == 1 and ref["peak_jerk"] == ref["transition_jerk"] > 0
    assert ref["n_takes"] == 3 and ref["gt_jerk"] > 0
    assert json.loads((path.parent / "current.json").read_text()) == {"version": path.name}


def test_vocabulary_json_is_written_and_summarised_in_the_manifest(exported):
    _, path = exported
    manifest = check_model_dir(path)
    vocab = json.loads((path / "vocabulary.json").read_text())
    summary = manifest["vocabulary"]
    # the synthetic prepared folder: three training walks in three styles, six distinct captions
    assert summary["contents"] == {"walk": {"takes": 3, "minutes": vocab["card"]["contents"]["walk"]["minutes"]}}
    assert set(summary["styles"]) == {"neutral", "elderly", "happy"} and summary["dance_styles"] == []
    assert summary["thresholds"] == vocab["thresholds"] and summary["calibration"] == vocab["calibration"]
    assert summary["bank_captions"] == len(vocab["bank"]["captions"]) == 6
    assert summary["calibration"]["sizes"] == {"known": 3, "unknown": 162, "calibration_half": [2, 81]}
    assert vocab["thresholds"]["unknown"] <= vocab["thresholds"]["known"]


def test_a_tampered_vocabulary_is_refused(exported, tmp_path):
    _, path = exported
    copy = tmp_path / "m"
    shutil.copytree(path, copy)
    vocab = json.loads((copy / "vocabulary.json").read_text())
    vocab["thresholds"]["known"] = 0.0  # everything "known": exactly what the hash must prevent
    (copy / "vocabulary.json").write_text(json.dumps(vocab, separators=(",", ":")) + "\n")
    with pytest.raises(ValueError, match="vocabulary.json: (bytes|sha256) mismatch"):
        check_model_dir(copy)
    (copy / "vocabulary.json").unlink()
    with pytest.raises(ValueError, match="vocabulary.json: listed in the manifest but missing"):
        check_model_dir(copy)


def test_an_export_without_vocabulary_still_loads(exported, tmp_path):
    """Exports from before issue 8 have no vocabulary.json; the loader's gate accepts them."""
    _, path = exported
    copy = tmp_path / "m"
    shutil.copytree(path, copy)
    (copy / "vocabulary.json").unlink()
    manifest = json.loads((copy / "manifest.json").read_text())
    del manifest["files"]["vocabulary.json"], manifest["vocabulary"]
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="grounding is set but vocabulary.json is not listed"):
        check_model_dir(copy)  # grounding needs the bank
    del manifest["grounding"]  # older exports have neither
    (copy / "manifest.json").write_text(json.dumps(manifest))
    assert "vocabulary.json" not in check_model_dir(copy)["files"]


@pytest.mark.parametrize(
    "grounding",
    [{"nearest": 0, "temperature": 0.05, "keep": 0.5}, {"nearest": 5, "temperature": 0, "keep": 0.5},
     {"nearest": 5, "temperature": 0.05, "keep": 1.5}, {"nearest": 5.0, "temperature": 0.05, "keep": 0.5},
     {"nearest": 5, "temperature": 0.05}, "5 nearest"],
)  # fmt: skip
def test_bad_grounding_parameters_are_refused(exported, tmp_path, grounding):
    _, path = exported
    copy = tmp_path / "m"
    shutil.copytree(path, copy)
    manifest = json.loads((copy / "manifest.json").read_text())
    manifest["grounding"] = grounding
    (copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="grounding must be"):
        check_model_dir(copy)


def test_the_manifest_grounds_prompts_and_names_the_version_by_it(exported):
    _, path = exported
    manifest = check_model_dir(path)
    assert manifest["grounding"] == GROUNDING
    keyed = {
        "files": {k: v["sha256"] for k, v in manifest["files"].items()},
        "data": manifest["data"]["prepared_key"],
        "opset": manifest["opset"],
        "sampling": manifest["sampling"],
        "grounding": manifest["grounding"],
    }
    assert hashlib.sha256(json.dumps(keyed, sort_keys=True).encode()).hexdigest()[:12] == path.name


def test_from_model_reexports_the_same_files_under_this_codes_defaults(exported, tmp_path, monkeypatch):
    _, path = exported
    # an older export: 10 steps and no grounding, with evaluation figures of its own
    old_root = tmp_path / "old"
    old = old_root / "oldversion000"
    shutil.copytree(path, old)
    manifest = json.loads((old / "manifest.json").read_text())
    del manifest["grounding"]
    manifest.update(version="oldversion000", sampling={**manifest["sampling"], "steps": 10}, evaluation={"x": 1})
    (old / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n")

    out = tmp_path / "models"
    assert cli_main(["export", "--from-model", str(old), "--out", str(out)]) == 0
    new = out / json.loads((out / "current.json").read_text())["version"]
    got = check_model_dir(new)
    assert new.name == path.name  # the same files under the same defaults: the version a fresh export names
    assert got["reexported_from"] == "oldversion000" and "evaluation" not in got
    assert got["sampling"]["steps"] == DEFAULT_STEPS and got["grounding"] == GROUNDING
    assert got["files"] == manifest["files"]
    for name in manifest["files"]:
        assert (new / name).read_bytes() == (old / name).read_bytes(), name
    assert json.loads((old / "manifest.json").read_text())["evaluation"] == {"x": 1}, "the source is untouched"
    # other defaults, another version; a damaged source is refused before anything is written
    monkeypatch.setitem(GROUNDING, "keep", 0.25)
    assert reexport_model(old, out).name != path.name
    (old / "stats.json").write_text("{}\n")
    with pytest.raises(ValueError, match="stats.json: bytes mismatch"):
        reexport_model(old, tmp_path / "none")
    assert not (tmp_path / "none" / "current.json").exists()


def test_denoiser_runs_a_batch_and_each_item_equals_its_own_call(exported):
    ckpt, path = exported
    _, dcfg = _torch_step(ckpt)
    sess = ort.InferenceSession(str(path / "denoiser.onnx"), providers=["CPUExecutionProvider"])
    items = [_feeds(dcfg, 48, length, prev, seed=10 + i) for i, (length, prev) in enumerate([(48, True), (40, False)])]
    batch = {k: np.concatenate([f[k] for f in items]) for k in items[0]}
    u, c = sess.run(["x0_uncond", "x0_cond"], batch)
    assert u.shape == c.shape == (2, 48, N_FEATURES)
    for b, feeds in enumerate(items):
        one = sess.run(["x0_uncond", "x0_cond"], feeds)
        assert np.abs(one[0][0] - u[b]).max() <= 1e-5 and np.abs(one[1][0] - c[b]).max() <= 1e-5


def test_reexport_returns_the_same_version_and_never_overwrites(exported, tmp_path):
    ckpt, path = exported
    assert export_model(ckpt, path.parent) == path
    # a fresh export elsewhere (vocabulary embeddings included) names the very same version
    assert export_model(ckpt, tmp_path / "again").name == path.name
    other = tmp_path / "models"
    shutil.copytree(path, other / path.name)
    (other / path.name / "stats.json").write_text("{}\n")
    with pytest.raises(FileExistsError):
        export_model(ckpt, other, version=path.name)
    assert (other / path.name / "stats.json").read_text() == "{}\n"


def test_onnxruntime_step_matches_torch_within_1e4(exported):
    ckpt, path = exported
    step, dcfg = _torch_step(ckpt)
    sess = ort.InferenceSession(str(path / "denoiser.onnx"), providers=["CPUExecutionProvider"])
    for i, (frames, length, prev) in enumerate([(48, 48, False), (48, 40, True), (196, 196, True), (40, 36, False)]):
        feeds = _feeds(dcfg, frames, length, prev, seed=i)
        got = sess.run(["x0_uncond", "x0_cond"], feeds)
        with torch.no_grad():
            want = [w.numpy() for w in step(**{k: torch.from_numpy(v) for k, v in feeds.items()})]
        for g, w in zip(got, want, strict=True):
            assert g.shape == (1, frames, N_FEATURES)
            assert np.abs(g - w).max() <= 1e-4, (frames, length, prev)
        assert np.abs(got[0] - got[1]).max() > 1e-5, "the null text and the caption give different predictions"
        # the wrapper is the guidance batch of two: row 0 the null text (zeros), row 1 the caption
        two = {k: torch.from_numpy(np.concatenate([v, v])) for k, v in feeds.items()}
        two["text_cur"][0] = 0
        with torch.no_grad():
            direct = step.net(**two).numpy()
        assert np.abs(got[0][0] - direct[0]).max() <= 1e-4 and np.abs(got[1][0] - direct[1]).max() <= 1e-4
    dur = ort.InferenceSession(str(path / "duration.onnx"), providers=["CPUExecutionProvider"])
    text = np.random.default_rng(9).normal(size=(3, 384)).astype(np.float32)
    (logits,) = dur.run(["logits"], {"text": text})
    net = DurationNet(DurationConfig(**torch.load(ckpt / "duration.pt", weights_only=False)["config"]))
    net.load_state_dict(torch.load(ckpt / "duration.pt", weights_only=False)["state"])
    with torch.no_grad():
        assert np.abs(logits - net.eval()(torch.from_numpy(text)).numpy()).max() <= 1e-4


def test_seeded_sample_through_onnxruntime_matches_torch_within_1mm(exported):
    ckpt, path = exported
    step, dcfg = _torch_step(ckpt)
    sess = ort.InferenceSession(str(path / "denoiser.onnx"), providers=["CPUExecutionProvider"])
    frames = 48
    cond = _feeds(dcfg, frames, frames, True, seed=7)

    def ort_model(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        feeds = {**cond, "x_t": x.astype(np.float32), "t": np.array([t], dtype=np.int64)}
        u, c = sess.run(["x0_uncond", "x0_cond"], feeds)
        return u, c

    def torch_model(x: np.ndarray, t: int) -> tuple[np.ndarray, np.ndarray]:
        feeds = {**cond, "x_t": x.astype(np.float32), "t": np.array([t], dtype=np.int64)}
        with torch.no_grad():
            u, c = step(**{k: torch.from_numpy(v) for k, v in feeds.items()})
        return u.numpy(), c.numpy()

    stats = json.loads((path / "stats.json").read_text())
    mean, std = np.asarray(stats["mean"]), np.asarray(stats["std"])
    joints = []
    for model in (ort_model, torch_model):
        x = sample(model, (1, frames, N_FEATURES), steps=10, eta=0.0, w=2.5, seed=123, segment=0)
        joints.append(features_to_joints(x[0] * std + mean))
    assert np.isfinite(joints[0]).all()
    assert np.abs(joints[0] - joints[1]).max() <= 1e-3  # metres


def _rehash(path: Path, name: str) -> None:
    manifest = json.loads((path / "manifest.json").read_text())
    manifest["files"][name] = file_entry(path / name)
    (path / "manifest.json").write_text(json.dumps(manifest))


def test_a_flipped_byte_is_refused_naming_the_file(exported, tmp_path):
    _, path = exported
    for name in ("denoiser.onnx", "stats.json"):
        copy = tmp_path / name / "m"
        shutil.copytree(path, copy)
        data = bytearray((copy / name).read_bytes())
        data[len(data) // 2] ^= 0x01
        (copy / name).write_bytes(bytes(data))
        with pytest.raises(ValueError, match=f"{name}: sha256 mismatch"):
            check_model_dir(copy)


def test_a_nan_initializer_is_refused_naming_the_tensor(exported, tmp_path):
    _, path = exported
    copy = tmp_path / "m"
    shutil.copytree(path, copy)
    model = onnx.load(str(copy / "denoiser.onnx"))
    init = next(t for t in model.graph.initializer if t.data_type == onnx.TensorProto.FLOAT and len(t.dims) == 2)
    arr = numpy_helper.to_array(init).copy()
    arr.flat[0] = np.nan
    init.CopyFrom(numpy_helper.from_array(arr, init.name))
    onnx.save(model, str(copy / "denoiser.onnx"))
    _rehash(copy, "denoiser.onnx")  # the hashes match: only the tensor check can refuse it
    with pytest.raises(ValueError, match=f"denoiser.onnx: tensor {init.name} holds NaN"):
        check_model_dir(copy)


def test_external_data_is_refused_without_opening_it(exported, tmp_path):
    _, path = exported
    copy = tmp_path / "m"
    shutil.copytree(path, copy)
    model = onnx.load(str(copy / "denoiser.onnx"))
    onnx.save(model, str(copy / "denoiser.onnx"), save_as_external_data=True, location="weights.bin", size_threshold=0)
    _rehash(copy, "denoiser.onnx")
    (copy / "weights.bin").unlink()  # were it opened, the error would be a missing file, not this refusal
    with pytest.raises(ValueError, match="denoiser.onnx: tensor .* uses ONNX external data"):
        check_model_dir(copy)


def test_cli_export_writes_a_checked_version_dir(exported, tmp_path):
    ckpt, path = exported
    assert cli_main(["export", "--checkpoint", str(ckpt), "--out", str(tmp_path)]) == 0
    assert check_model_dir(tmp_path / path.name)["version"] == path.name


def test_a_nan_checkpoint_is_refused_at_export_naming_the_tensor(tmp_path):
    ckpt = write_checkpoint(tmp_path)
    state = torch.load(ckpt / "ckpt.pt", weights_only=False)
    state["ema"] = {k: v.clone() for k, v in state["ema"].items()}
    state["ema"]["blocks.0.mlp.fc.weight"][0, 0] = float("inf")
    torch.save(state, ckpt / "ckpt.pt")
    with pytest.raises(ValueError, match="ema.blocks.0.mlp.fc.weight holds NaN or Inf"):
        export_model(ckpt, tmp_path / "models")
    assert not (tmp_path / "models").exists() or not any((tmp_path / "models").iterdir())
