"""Model serving: the one loaded version, its files with SRI hashes (M5), and refusals at start (M1, M3)."""

from __future__ import annotations

import base64
import hashlib
import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import onnx
import pytest
from amd.export import file_entry
from amd_server.model_files import IMMUTABLE, ModelRefused, default_model_dir
from onnx import numpy_helper
from support import LOOPBACK, assert_problem, free_port

NAMES = {"denoiser.onnx", "duration.onnx", "stats.json", "skeleton.json", "text_encoder.onnx", "tokenizer.json"}


def _sri(data: bytes) -> str:
    return "sha384-" + base64.b64encode(hashlib.sha384(data).digest()).decode()


def test_api_models_lists_the_loaded_version_and_every_file(api, model_dir):
    info = api.get("/api/models").json()
    manifest = json.loads((model_dir / "manifest.json").read_text())
    assert info["version"] == manifest["version"] == model_dir.name
    assert info["manifest"] == manifest
    assert set(info["files"]) == NAMES | set(manifest["files"])  # vocabulary.json when the export has it
    assert info["files"]["text_encoder.onnx"]["url"] == "/models/text/model.onnx"
    assert info["files"]["tokenizer.json"]["url"] == "/models/text/tokenizer.json"
    assert info["files"]["denoiser.onnx"]["url"] == f"/models/{model_dir.name}/denoiser.onnx"


def test_M5_sri_hashes_equal_the_bytes_served_and_the_manifest(api, model_dir):
    info = api.get("/api/models").json()
    manifest = info["manifest"]
    for name, entry in info["files"].items():
        r = api.get(entry["url"])
        assert r.status_code == 200, name
        assert _sri(r.content) == entry["sha384"] and len(r.content) == entry["bytes"], name
        assert r.headers["cache-control"] == IMMUTABLE, name
        want_type = "application/octet-stream" if name.endswith(".onnx") else "application/json"
        assert r.headers["content-type"].split(";")[0] == want_type, name
        if name in manifest["files"]:
            assert entry["sha384"] == manifest["files"][name]["sha384"], name
            assert r.content == (model_dir / name).read_bytes(), name


def test_M5_files_are_served_from_what_was_checked_not_the_disk_now(make_app, model_dir, tmp_path):
    from fastapi.testclient import TestClient

    copy = tmp_path / model_dir.name
    shutil.copytree(model_dir, copy)
    with TestClient(make_app(model_dir=copy)) as c:
        before = c.get(f"/models/{copy.name}/stats.json").content
        (copy / "stats.json").write_text("{}")  # changed after the start
        assert c.get(f"/models/{copy.name}/stats.json").content == before


@pytest.mark.parametrize(
    "path",
    [
        "/models/{v}/manifest.json.bak",
        "/models/{v}/%2e%2e/{v}/denoiser.onnx",
        "/models/{v}/%2e%2e%2fmanifest.json",
        "/models/other/denoiser.onnx",
        "/models/text/vocab.txt",
        "/models/{v}",
        "/models/{v}/",
        "/models/",
        "/models/{v}/denoiser.onnx/x",
    ],
)
def test_only_the_listed_files_of_the_loaded_version_are_served(api, model_dir, path):
    r = api.get(path.format(v=model_dir.name))
    assert_problem(r, 404, "not_found")


def _start(model: Path, studio: Path, tmp_path: Path) -> tuple[subprocess.CompletedProcess[str], float, int]:
    port = free_port()
    env = {
        "PATH": "/usr/bin:/bin",
        "AMD_HOST": LOOPBACK,
        "AMD_PORT": str(port),
        "AMD_STATIC_DIR": str(studio),
        "AMD_DB_PATH": str(tmp_path / "c.sqlite3"),
        "AMD_MODEL_DIR": str(model),
    }
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-m", "amd_server"], env=env, capture_output=True, text=True, timeout=30)
    return out, time.monotonic() - t0, port


def _port_is_free(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex((LOOPBACK, port)) != 0


@pytest.mark.parametrize("name", ["denoiser.onnx", "duration.onnx", "stats.json", "skeleton.json"])
def test_M1_one_flipped_byte_stops_the_start_naming_the_file(model_dir, studio, tmp_path, name):
    bad = tmp_path / "model"
    shutil.copytree(model_dir, bad)
    data = bytearray((bad / name).read_bytes())
    data[len(data) // 2] ^= 0x01
    (bad / name).write_bytes(bytes(data))
    out, took, port = _start(bad, studio, tmp_path)
    assert out.returncode != 0 and took < 10, (out.returncode, took)
    assert name in out.stderr and "mismatch" in out.stderr, out.stderr[-500:]
    assert "Traceback" not in out.stderr
    assert _port_is_free(port)
    assert not (tmp_path / "c.sqlite3").exists()  # refused before anything was opened


@pytest.mark.parametrize("bad_value", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
def test_M3_a_nan_or_inf_initializer_stops_the_start_naming_the_tensor(model_dir, studio, tmp_path, bad_value):
    bad = tmp_path / "model"
    shutil.copytree(model_dir, bad)
    model = onnx.load(str(bad / "denoiser.onnx"))
    tensor = next(t for t in model.graph.initializer if t.data_type == onnx.TensorProto.FLOAT and np.prod(t.dims) > 1)
    values = numpy_helper.to_array(tensor).copy()
    values.flat[0] = bad_value
    tensor.CopyFrom(numpy_helper.from_array(values, tensor.name))
    onnx.save(model, str(bad / "denoiser.onnx"))
    manifest = json.loads((bad / "manifest.json").read_text())
    manifest["files"]["denoiser.onnx"] = file_entry(bad / "denoiser.onnx")  # hashes agree: only the NaN is wrong
    (bad / "manifest.json").write_text(json.dumps(manifest))
    out, took, port = _start(bad, studio, tmp_path)
    assert out.returncode != 0 and took < 10
    assert tensor.name in out.stderr and "NaN or Inf" in out.stderr, out.stderr[-500:]
    assert "Traceback" not in out.stderr
    assert _port_is_free(port)


def test_a_missing_model_directory_is_refused_with_what_to_do(make_app, tmp_path):
    with pytest.raises(ModelRefused, match="no manifest.json"):
        make_app(model_dir=tmp_path / "nothing")
    with pytest.raises(ModelRefused, match="AMD_MODEL_DIR"):
        default_model_dir(tmp_path)
    (tmp_path / "current.json").write_text(json.dumps({"version": "../x"}))
    with pytest.raises(ModelRefused, match="plain directory name"):
        default_model_dir(tmp_path)
    (tmp_path / "current.json").write_text(json.dumps({"version": "abc"}))
    assert default_model_dir(tmp_path) == tmp_path / "abc"


def test_the_default_model_is_the_one_current_json_names(model_dir):
    assert default_model_dir(model_dir.parent) == model_dir  # amd.tiny_model writes current.json as export does
