"""The server's first duties: serve the built studio with the security headers, and report health."""

from __future__ import annotations

import pytest
from amd_server.app import CSP, create_app
from amd_server.settings import Settings
from fastapi.testclient import TestClient


@pytest.fixture()
def client(tmp_path):
    (tmp_path / "index.html").write_text("<!doctype html><title>AMD Studio</title>")
    (tmp_path / "assets").mkdir()
    (tmp_path / "assets" / "ort.wasm").write_bytes(b"\0asm\1\0\0\0")
    (tmp_path.parent / "secret.txt").write_text("sentinel-outside-root")
    return TestClient(create_app(Settings(static_dir=tmp_path)))


def test_S1_every_response_carries_isolation_and_csp_headers(client):
    for path in ("/", "/api/health", "/assets/ort.wasm", "/missing"):
        r = client.get(path)
        assert r.headers["cross-origin-opener-policy"] == "same-origin", path
        assert r.headers["cross-origin-embedder-policy"] == "require-corp", path
        assert r.headers["cross-origin-resource-policy"] == "same-origin", path
        assert r.headers["content-security-policy"] == CSP, path
        assert r.headers["x-content-type-options"] == "nosniff", path
        assert r.headers["referrer-policy"] == "no-referrer", path


def test_S1_wasm_is_served_as_application_wasm(client):
    r = client.get("/assets/ort.wasm")
    assert r.status_code == 200 and r.headers["content-type"] == "application/wasm"


def test_health_answers_ok(client):
    r = client.get("/api/health")
    assert r.status_code == 200 and r.json() == {"status": "ok"}


def test_studio_index_is_served_at_root(client):
    r = client.get("/")
    assert r.status_code == 200 and "AMD Studio" in r.text


@pytest.mark.parametrize(
    "path", ["/../secret.txt", "/%2e%2e/secret.txt", "/assets/../../secret.txt", "/%2e%2e%2fsecret.txt"]
)
def test_S3_paths_outside_the_static_root_are_not_served(client, path):
    r = client.get(path)
    assert r.status_code in (400, 404) and "sentinel-outside-root" not in r.text


def test_server_refuses_to_start_without_a_built_studio(tmp_path):
    with pytest.raises(FileNotFoundError, match="build the studio"):
        create_app(Settings(static_dir=tmp_path))


def test_backend_never_imports_torch():
    import subprocess
    import sys

    code = "import sys, amd_server.app; print('torch' in sys.modules, 'onnxruntime' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]
