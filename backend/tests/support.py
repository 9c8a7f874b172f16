"""Shared helpers for the backend tests: specs and clips, problem checks, and a real uvicorn on loopback."""

from __future__ import annotations

import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from amd_server.limits import Limits, load_limits
from amd_server.settings import REPO_ROOT

LOOPBACK = "127.0.0.1"
LIMITS = load_limits(REPO_ROOT / "limits.json")
VECTORS = json.loads((REPO_ROOT / "testdata" / "spec_vectors.json").read_text())
JSON = {"content-type": "application/json"}


def make_tiny_model(folder: Path) -> Path:
    """`python -m amd.tiny_model DIR`: the tiny random-weight model, as a path to its version directory."""
    cmd = [sys.executable, "-m", "amd.tiny_model", str(folder)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    if out.returncode != 0:
        raise RuntimeError(f"amd.tiny_model failed ({out.returncode}): {out.stderr[-2000:]}")
    path = Path(out.stdout.strip().splitlines()[-1])
    assert (path / "manifest.json").is_file(), path
    return path


def write_studio(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "index.html").write_text("<!doctype html><title>AMD Studio</title>")
    (folder / "assets").mkdir(exist_ok=True)
    (folder / "assets" / "ort.wasm").write_bytes(b"\0asm\1\0\0\0")
    (folder / "assets" / "app.js").write_text("export {};\n")
    return folder


def spec(n_blocks: int = 1, duration_s: float = 4.0) -> dict:
    blocks = [{"prompt": f"a person walks, part {i}", "duration_s": duration_s, "seed": i} for i in range(n_blocks)]
    return {"version": 1, "model": "amd-test", "blocks": blocks, "modes": ["AMD"] * (n_blocks - 1)}


def motion(frames: int = 3, limits: Limits = LIMITS, value: float = 0.1234) -> dict:
    m = limits.motion
    return {"fps": m.fps, "joints": [[[value, -value, 0.0] for _ in range(m.joints)] for _ in range(frames)]}


def clip(frames: int = 3, spec_doc: Any = None) -> dict:
    return {"spec": spec() if spec_doc is None else spec_doc, "motion": motion(frames)}


def body_of(case: dict) -> bytes:
    return bytes.fromhex(case["body_hex"]) if "body_hex" in case else case["body"].encode("utf-8")


def errors_of(problem: dict) -> set[tuple[str, str]]:
    return {(e["pointer"], e["code"]) for e in problem.get("errors", [])}


def expected(case: dict, prefix: str = "") -> set[tuple[str, str]]:
    return {(prefix + e["pointer"], e["code"]) for e in case["errors"]}


def assert_problem(r: Any, status: int, code: str) -> dict:
    """The response is RFC 9457 problem+json with the contract's members and this status and code."""
    assert r.status_code == status, (r.status_code, r.text[:300])
    assert r.headers["content-type"] == "application/problem+json", r.headers.get("content-type")
    p = r.json()
    assert p["type"] == f"/problems/{code}" and p["code"] == code and p["status"] == status, p
    assert isinstance(p["title"], str) and isinstance(p["detail"], str) and p["title"] and p["detail"]
    assert p["request_id"] == r.headers["x-request-id"] and len(p["request_id"]) >= 16
    assert "instance" not in p
    assert ("errors" in p) == (code == "validation_failed"), p
    if status in (429, 503):
        assert int(r.headers["retry-after"]) >= 1
    return p


def free_port() -> int:
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


class Server:
    """`python -m amd_server` in a subprocess on 127.0.0.1, stopped by pid (kill -9 or SIGTERM)."""

    def __init__(self, static_dir: Path, db_path: Path, log: Path, port: int | None = None, **env: str) -> None:
        self.port = port or free_port()
        self.log = log
        self.env = {
            **os.environ,
            "AMD_HOST": LOOPBACK,
            "AMD_PORT": str(self.port),
            "AMD_STATIC_DIR": str(static_dir),
            "AMD_DB_PATH": str(db_path),
            **env,
        }
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self, timeout_s: float = 180.0) -> Server:
        assert self.env["AMD_HOST"] == LOOPBACK
        with self.log.open("ab") as log:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "amd_server"], env=self.env, stdout=log, stderr=subprocess.STDOUT
            )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}: {self.log.read_text()[-2000:]}")
            try:
                status, _, _ = self.request("GET", "/api/health", timeout_s=1.0)
                if status == 200:
                    return self
            except OSError:
                time.sleep(0.05)
        self.kill()
        raise TimeoutError(f"server not up in {timeout_s} s: {self.log.read_text()[-2000:]}")

    def request(
        self, method: str, path: str, body: bytes | None = None, headers: dict | None = None, timeout_s: float = 10.0
    ) -> tuple[int, dict[str, str], bytes]:
        conn = http.client.HTTPConnection(LOOPBACK, self.port, timeout=timeout_s)
        try:
            conn.request(method, path, body=body, headers=headers or {})
            r = conn.getresponse()
            return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
        finally:
            conn.close()

    def kill(self) -> None:
        if self.proc and self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=10)

    def terminate(self, timeout_s: float = 15.0) -> int:
        assert self.proc is not None
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise
