"""POST /api/generate: the validator first (V1-V5 through generate), the model version (M4), the same clip as
amd.generate, rate limits (L2), and against a real server: SIGTERM with work in flight (L3), overload (L7)."""

from __future__ import annotations

import http.client
import json
import os
import threading
import time
from collections.abc import Iterator

import pytest
from amd.generate import generate_clip, load_models
from fastapi.testclient import TestClient
from support import JSON, LIMITS, VECTORS, Server, assert_problem, body_of, clip, errors_of, expected, spec

REJECT_WITHIN_S = 0.050
RAISED = "analyze=1000000,generate=1000000,clip_write=1000000,clip_read=1000000"


@pytest.fixture()
def gen_api(make_app) -> Iterator[TestClient]:
    with TestClient(make_app(rate_quota={"generate": 1_000_000, "clip_write": 1_000_000})) as c:
        yield c


def _ours(model_dir, n_blocks: int = 2, duration_s: float = 2.0, modes: list[str] | None = None) -> dict:
    doc = spec(n_blocks, duration_s)
    doc["model"] = model_dir.name
    if modes is not None:
        doc["modes"] = modes
    return doc


def test_generate_returns_the_same_clip_as_amd_generate(gen_api, model_dir):
    doc = _ours(model_dir, 3, 2.0, ["AMD", "I"])
    r = gen_api.post("/api/generate", json=doc)
    assert r.status_code == 200, r.text[:300]
    got = r.json()
    want = generate_clip(load_models(model_dir), doc)
    frames = sum(round(b["duration_s"] * 20) for b in doc["blocks"])
    assert got["fps"] == 20 and len(got["joints"]) == frames and len(got["joints"][0]) == 22
    assert len(got["features"]) == frames and len(got["features"][0]) == 263
    assert [(s["prompt"], s["start"], s["end"]) for s in got["segments"]] == [
        (s["prompt"], s["start"], s["end"]) for s in want["segments"]
    ]
    assert got["joints"] == want["joints"] and got["features"] == want["features"] and got["spec"] == doc
    assert set(got["timings"]) == {"total_s", "per_segment_s"}


def test_M4_another_model_version_is_409_model_mismatch(gen_api, model_dir):
    doc = _ours(model_dir)
    doc["model"] = "0123456789ab"
    assert_problem(gen_api.post("/api/generate", json=doc), 409, "model_mismatch")


def test_a_j_seam_past_the_models_length_is_422_j_too_long(gen_api, model_dir):
    max_frames = json.loads((model_dir / "manifest.json").read_text())["denoiser"]["max_frames"]
    d = LIMITS.duration_s.max
    n = int(max_frames // (d * LIMITS.motion.fps)) + 1
    r = gen_api.post("/api/generate", json=_ours(model_dir, n, d, ["J"] * (n - 1)))
    assert_problem(r, 422, "j_too_long")


def test_V1_to_V5_spec_vectors_through_post_generate(make_app, model_dir):
    """Every vector's codes through /api/generate; each rejection's best of 3 rounds < 50 ms (as test_clips);
    nothing reaches the model."""
    app = make_app(rate_quota={"generate": 1_000_000})
    calls: list[dict] = []
    real = app.state.generator.generate_json
    app.state.generator.generate_json = lambda doc: calls.append(doc) or real(doc)
    cases = VECTORS["spec_cases"]
    best = [float("inf")] * len(cases)
    with TestClient(app) as c:
        c.get("/api/health")
        for _ in range(3):
            for i, case in enumerate(cases):
                t0 = time.perf_counter()
                r = c.post("/api/generate", content=json.dumps(case["spec"]).encode(), headers=JSON)
                best[i] = min(best[i], time.perf_counter() - t0)
                if not case["errors"]:  # a valid vector names another model: refused after the validator
                    assert_problem(r, 409, "model_mismatch")
                else:
                    p = assert_problem(r, 422, "validation_failed")
                    assert errors_of(p) == expected(case), case["id"]
        for case in VECTORS["body_cases"]:
            r = c.post("/api/generate", content=body_of(case), headers=JSON)
            assert 400 <= r.status_code < 500, case["id"]
    assert calls == []
    print(f"\nV through generate: slowest best-of-3 {max(best) * 1000:.1f} ms")
    assert max(best) < REJECT_WITHIN_S, f"slowest best-of-3 {max(best) * 1000:.1f} ms"


def test_generate_body_limit_is_the_json_limit(gen_api):
    big = b'{"pad": "' + b"x" * LIMITS.json_body_bytes + b'"}'
    assert_problem(gen_api.post("/api/generate", content=big, headers=JSON), 413, "body_too_large")
    assert_problem(
        gen_api.post("/api/generate", content=b"{}", headers={"content-type": "text/plain"}), 415, "unsupported_media"
    )


def test_L2_generate_past_the_quota_gets_429_and_another_address_is_unaffected(make_app):
    from amd_server.ratelimit import RateLimiter

    quota = LIMITS.rate_per_ip.quota["generate"]
    app = make_app()

    class Stopped:
        def __call__(self) -> float:
            return 1000.0

    app.state.limiter = RateLimiter(LIMITS.rate_per_ip.quota, LIMITS.rate_per_ip.window_s, 10, clock=Stopped())
    with TestClient(app, client=("10.0.0.1", 1)) as one, TestClient(app, client=("10.0.0.2", 1)) as two:
        codes = [one.post("/api/generate", json={}).status_code for _ in range(40)]
        assert codes[:quota] == [422] * quota and set(codes[quota:]) == {429}
        r = one.post("/api/generate", json={})
        assert_problem(r, 429, "rate_limited")
        assert two.post("/api/generate", json={}).status_code == 422


# ------------------------------------------------------------------ real server: L3, L7


@pytest.fixture()
def gen_server(studio, tmp_path, model_dir) -> Iterator[Server]:
    s = Server(studio, tmp_path / "c.sqlite3", tmp_path / "log", AMD_RATE_QUOTA=RAISED, AMD_MODEL_DIR=str(model_dir))
    s.start(timeout_s=120)
    yield s
    s.kill()


def _workers() -> int:
    return LIMITS.pool.workers_per_cpu * len(os.sched_getaffinity(0))


@pytest.mark.slow
def test_L3_sigterm_lets_in_flight_generates_and_clip_writes_finish(gen_server, model_dir):
    from amd_server.settings import Settings

    gen = json.dumps(_ours(model_dir, 6, 4.0, ["AMD"] * 5)).encode()  # seconds of work each on 2 cores
    writes = [json.dumps(clip(frames=600)).encode() for _ in range(20)]
    jobs = [("/api/generate", gen)] * (2 * _workers()) + [("/api/clips", w) for w in writes]
    results: list[object] = [None] * len(jobs)
    go = threading.Barrier(len(jobs) + 1)

    def send(i: int) -> None:
        path, body = jobs[i]
        go.wait()
        try:
            results[i] = gen_server.request("POST", path, body, JSON, timeout_s=60)[0]
        except (OSError, http.client.HTTPException) as e:
            results[i] = e

    threads = [threading.Thread(target=send, args=(i,)) for i in range(len(jobs))]
    for t in threads:
        t.start()
    go.wait()
    time.sleep(1.0)  # every request is in flight: generates admitted, writes mid-body or mid-commit
    budget = Settings().shutdown_timeout_s + 2.0
    t0 = time.monotonic()
    code = gen_server.terminate(timeout_s=budget + 5)
    took = time.monotonic() - t0
    for t in threads:
        t.join(timeout=60)
    answered = [r for r in results if isinstance(r, int)]
    print(f"\nL3: {len(answered)} of {len(jobs)} answered ({sorted(set(answered))}), exit {code} in {took:.2f} s")
    assert code == 0 and took < budget
    assert all(200 <= s < 300 for s in answered), answered
    assert len(answered) >= 2 * _workers()  # the generates were accepted and finished
    try:
        gen_server.request("GET", "/api/health", timeout_s=1)
        raise AssertionError("the stopped server still accepts connections")
    except OSError:
        pass


@pytest.mark.slow
def test_L7_overload_gets_only_200_or_503_with_retry_after_and_health_stays_fast(gen_server, model_dir, capsys):
    # amd bench-server's own overload phase: this test is also the check that it counts and prints right
    from amd.bench_server import open_loop

    body = json.dumps(_ours(model_dir, 1, 2.0)).encode()
    # one untimed request first: a cold first generate would halve the measured throughput, and an
    # arrival rate of "3x" that then stays below the real capacity never fills the queue
    assert gen_server.request("POST", "/api/generate", body, JSON, timeout_s=60)[0] == 200
    took = []
    for _ in range(3):
        t0 = time.perf_counter()
        assert gen_server.request("POST", "/api/generate", body, JSON, timeout_s=60)[0] == 200
        took.append(time.perf_counter() - t0)
    # P workers at the fastest sequential rate: one slow request (a busy moment) must not set the rate below
    # the real capacity, where the queue never fills (a CI run saw no 503 at all)
    throughput = _workers() / min(took)
    out = open_loop(gen_server.port, body, rate=3 * throughput, max_s=10, max_requests=5000)
    printed = capsys.readouterr().out
    with capsys.disabled():
        print(f"\nL7: {printed.strip()}")
    statuses = [s for s, _, _ in out["results"]]
    assert out["answered"] == out["sent"] == len(statuses)
    assert set(statuses) <= {200, 503}, sorted(set(statuses))
    assert out["other"] == 0 and out["other_statuses"] == []
    rejected = [h for s, _, h in out["results"] if s == 503]
    assert all(int(h["retry-after"]) >= 1 and h["content-type"] == "application/problem+json" for h in rejected)
    assert out["no_retry_after"] == 0
    assert out["share_503"] > 0, "no overload reached"
    assert out["share_503"] == pytest.approx(len(rejected) / len(statuses))
    assert out["ok"] == statuses.count(200) > 0
    # the line a person pastes: the 503 share and the rejection p99 as measured
    assert f"503 share {out['share_503']:.1%}" in printed
    assert f"rejection p99 {out['rejection_p99_ms']:.1f} ms" in printed and "no Retry-After 0" in printed
    assert out["rejection_p99_ms"] < 50
    assert out["health_p99_ms"] < 100  # RELIABILITY.md §1.3: health < 100 ms p99
