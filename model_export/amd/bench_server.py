"""`amd bench-server`: a bounded load run against a fresh server on 127.0.0.1 (RELIABILITY.md L1 and L7).

Starts `python -m amd_server` on a free loopback port with a temporary clip store (and a placeholder studio
page when web/dist is not built), rate limits raised, then runs closed-loop phases (clip writes of 24 s of
motion and reads with 8 clients; generate and analyze with P clients), each capped in requests and seconds,
and an open-loop overload of generate at 3x the measured throughput. Prints p50/p99/throughput/errors per
phase and the overload's 503 share and rejection p99; exits 1 on any error (in the overload: a status other
than 200/503, or a 503 without Retry-After). Nothing but 127.0.0.1 is ever contacted. The L7 test runs the
overload phase, `open_loop`, itself.
"""

from __future__ import annotations

import http.client
import io
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from amd_server.settings import REPO_ROOT

LOOPBACK = "127.0.0.1"
RAISED = "analyze=100000000,generate=100000000,clip_write=100000000,clip_read=100000000"
JSON = {"content-type": "application/json"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


def _request(
    port: int, method: str, path: str, body: bytes | None = None, headers: dict | None = None, timeout_s: float = 60
):
    conn = http.client.HTTPConnection(LOOPBACK, port, timeout=timeout_s)
    try:
        conn.request(method, path, body=body, headers=headers or {})
        r = conn.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()  # names as the server spelt them
    finally:
        conn.close()


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * (len(s) - 1)))] if s else float("nan")


def closed_loop(name: str, clients: int, max_requests: int, max_s: float, one: Callable[[int], int]) -> dict:
    lat: list[float] = []
    errors: list[int] = []
    lock = threading.Lock()
    count = [0]
    t_start = time.monotonic()

    def run() -> None:
        while time.monotonic() - t_start < max_s:
            with lock:
                if count[0] >= max_requests:
                    return
                count[0] += 1
                i = count[0]
            t0 = time.perf_counter()
            try:
                status = one(i)
            except (OSError, http.client.HTTPException):
                status = -1
            took = time.perf_counter() - t0
            with lock:
                lat.append(took)
                if not 200 <= status < 300:
                    errors.append(status)

    threads = [threading.Thread(target=run) for _ in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.monotonic() - t_start
    out = {"name": name, "n": len(lat), "p50_ms": _pct(lat, 0.5) * 1000, "p99_ms": _pct(lat, 0.99) * 1000}
    out |= {"per_s": len(lat) / wall, "errors": len(errors), "clients": clients}
    print(
        f"{name:<12} {out['n']:>5} req  {clients} clients  p50 {out['p50_ms']:8.1f} ms  p99 {out['p99_ms']:8.1f} ms"
        f"  {out['per_s']:7.1f}/s  errors {out['errors']}" + (f" {sorted(set(errors))}" if errors else ""),
        flush=True,
    )
    return out


def open_loop(port: int, body: bytes, rate: float, max_s: float, max_requests: int) -> dict:
    """The overload phase (L7): generate arrivals at a fixed rate, each in its own thread whatever the server
    answers (open loop), health probed every 5 arrivals (enough probes that the p99 is not the one slowest);
    bounded in requests and seconds. Returns the 503 share, the rejection p99, the statuses other than
    200/503, the 503s without a valid Retry-After, health latency, and every (status, seconds, headers)."""
    results: list[tuple[int, float, dict[str, str]]] = []
    lock = threading.Lock()
    threads = []
    health: list[float] = []

    def one() -> None:
        t0 = time.perf_counter()
        try:
            status, headers, _ = _request(port, "POST", "/api/generate", body, JSON)
        except (OSError, http.client.HTTPException):
            status, headers = -1, {}
        with lock:
            results.append((status, time.perf_counter() - t0, headers))

    start = time.monotonic()
    n = 0
    while n < max_requests and time.monotonic() - start < max_s:
        t = threading.Thread(target=one, daemon=True)
        t.start()
        threads.append(t)
        n += 1
        if n % 5 == 0:
            t0 = time.perf_counter()
            _request(port, "GET", "/api/health")
            health.append(time.perf_counter() - t0)
        time.sleep(max(0.0, start + n / rate - time.monotonic()))
    for t in threads:
        t.join(timeout=120)
    rejected = [took for s, took, _ in results if s == 503]
    other = [s for s, _, _ in results if s not in (200, 503)]
    retry = [h.get("retry-after", "") for s, _, h in results if s == 503]
    no_retry = sum(1 for r in retry if not (r.isdigit() and int(r) >= 1))
    out = {
        "sent": n,
        "answered": len(results),
        "rate_per_s": rate,
        "share_503": len(rejected) / max(1, len(results)),
        "rejection_p99_ms": _pct(rejected, 0.99) * 1000,
        "ok": sum(1 for s, _, _ in results if s == 200),
        "other": len(other),
        "other_statuses": sorted(set(other)),
        "no_retry_after": no_retry,
        "health_p99_ms": _pct(health, 0.99) * 1000,
        "results": results,
    }
    print(
        f"{'overload':<12} {n:>5} req  open loop {rate:.1f}/s  503 share {out['share_503']:.1%}  rejection p99 "
        f"{out['rejection_p99_ms']:.1f} ms  200s {out['ok']}  other {out['other']}"
        + (f" {out['other_statuses']}" if other else "")
        + f"  no Retry-After {no_retry}  health p99 {out['health_p99_ms']:.1f} ms",
        flush=True,
    )
    return out


def _click_wav(seconds: float = 20.0, sr: int = 22_050, bpm: float = 120.0) -> bytes:
    import soundfile as sf

    y = np.zeros(int(seconds * sr), dtype=np.float32)
    n = int(0.02 * sr)
    burst = (np.sin(2 * np.pi * 1000 * np.arange(n) / sr) * np.exp(-np.arange(n) / (0.003 * sr))).astype(np.float32)
    for start in np.arange(0.5, seconds - 0.05, 60 / bpm):
        s = int(start * sr)
        y[s : s + n] += 0.5 * burst
    buf = io.BytesIO()
    sf.write(buf, y, sr, format="WAV", subtype="PCM_16")
    return buf.getvalue()


def bench(model_dir: Path | None, phase_s: float) -> int:
    t_all = time.monotonic()
    errors = -1  # until every phase has run
    workers = len(os.sched_getaffinity(0))
    with tempfile.TemporaryDirectory(prefix="amd-bench-") as tmp:
        static = REPO_ROOT / "web" / "dist"
        if not (static / "index.html").is_file():
            static = Path(tmp) / "studio"
            static.mkdir()
            (static / "index.html").write_text("<!doctype html><title>AMD Studio</title>")
        port = _free_port()
        env = {**os.environ, "AMD_HOST": LOOPBACK, "AMD_PORT": str(port), "AMD_STATIC_DIR": str(static)}
        env |= {"AMD_DB_PATH": str(Path(tmp) / "clips.sqlite3"), "AMD_RATE_QUOTA": RAISED}
        if model_dir is not None:
            env["AMD_MODEL_DIR"] = str(model_dir)
        log = open(Path(tmp) / "server.log", "wb")  # noqa: SIM115 (closed below)
        proc = subprocess.Popen([sys.executable, "-m", "amd_server"], env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 120
            while True:
                if proc.poll() is not None:
                    log.close()
                    print((Path(tmp) / "server.log").read_text()[-2000:], file=sys.stderr)
                    return 2
                try:
                    if _request(port, "GET", "/api/health")[0] == 200:
                        break
                except OSError:
                    pass
                if time.monotonic() > deadline:
                    raise TimeoutError("server not up in 120 s")
                time.sleep(0.1)
            info = json.loads(_request(port, "GET", "/api/models")[2])
            print(f"amd bench-server: 127.0.0.1:{port}, model {info['version']}, P = {workers}", flush=True)
            wav = _click_wav()
            # the first analysis waits for the zygote's librosa warm-up (seconds idle, minutes on a loaded machine)
            if _request(port, "POST", "/api/music/analyze", wav, {"content-type": "audio/wav"}, 600)[0] != 200:
                print("warning: first analysis failed", file=sys.stderr)

            frames = 24 * 20  # 24 s of motion at 20 fps, rounded to 0.1 mm as the studio sends it
            rng = np.random.default_rng(0)
            motion = np.round(rng.normal(0, 0.3, (frames, 22, 3)), 4).tolist()
            spec = {
                "version": 1,
                "model": info["version"],
                "blocks": [{"prompt": "a person walks forward", "duration_s": 4.0, "seed": 1}],
                "modes": [],
            }
            clip_body = json.dumps({"spec": spec, "motion": {"fps": 20, "joints": motion}}).encode()
            ids: list[str] = []

            def write(i: int) -> int:
                status, _, body = _request(port, "POST", "/api/clips", clip_body, JSON)
                if status == 201:
                    ids.append(json.loads(body)["id"])
                return status

            def read(i: int) -> int:
                return _request(port, "GET", f"/api/clips/{ids[i % len(ids)]}")[0]

            gen_body = json.dumps(spec).encode()
            phases = [
                closed_loop("clip write", 8, 2000, phase_s, write),
                closed_loop("clip read", 8, 2000, phase_s, read),
            ]
            g = closed_loop(
                "generate", workers, 2000, phase_s, lambda i: _request(port, "POST", "/api/generate", gen_body, JSON)[0]
            )
            phases.append(g)
            phases.append(
                closed_loop(
                    "analyze",
                    workers,
                    2000,
                    phase_s,
                    lambda i: _request(port, "POST", "/api/music/analyze", wav, {"content-type": "audio/wav"})[0],
                )
            )
            over = open_loop(port, gen_body, 3 * max(g["per_s"], 0.5), phase_s, 5000)
            # under overload only 200 and 503 + Retry-After are right; anything else counts as an error
            errors = sum(p["errors"] for p in phases) + over["other"] + over["no_retry_after"]
        finally:
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.kill(proc.pid, signal.SIGKILL)
                    proc.wait()
            log.close()
    print(f"amd bench-server: done in {time.monotonic() - t_all:.0f} s, errors {errors}, server exit {proc.returncode}")
    return 0 if proc.returncode == 0 and errors == 0 else 1


def main(argv: list[str] | None = None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="amd bench-server")
    p.add_argument("--model-dir", default=None)
    p.add_argument("--phase-s", type=float, default=12.0)
    a = p.parse_args(argv)
    return bench(Path(a.model_dir) if a.model_dir else None, a.phase_s)


if __name__ == "__main__":
    sys.exit(main())
