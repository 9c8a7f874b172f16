"""Token buckets per socket address: clip write 60/min, read 600/min, X-Forwarded-For ignored (L2 for clips)."""

from __future__ import annotations

import json

import pytest
from amd_server.ratelimit import RateLimiter
from fastapi.testclient import TestClient
from support import JSON, LIMITS, Server, assert_problem, clip


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def test_bucket_holds_one_windows_quota_and_refills_continuously():
    clock = Clock()
    limiter = RateLimiter({"w": 60}, 60, max_addresses=10, clock=clock)
    assert all(limiter.take("w", "a") is None for _ in range(60))
    assert limiter.take("w", "a") == 1  # one token per second
    clock.t += 1.0
    assert limiter.take("w", "a") is None
    assert limiter.take("w", "a") == 1
    clock.t += 3600
    assert sum(limiter.take("w", "a") is None for _ in range(100)) == 60  # never more than the bucket


def test_retry_after_is_the_whole_seconds_until_a_token():
    clock = Clock()
    limiter = RateLimiter({"g": 10}, 60, max_addresses=10, clock=clock)
    for _ in range(10):
        limiter.take("g", "a")
    assert limiter.take("g", "a") == 6  # 10 per minute: a token every 6 s
    clock.t += 5.5
    assert limiter.take("g", "a") == 1


def test_addresses_and_buckets_are_separate_and_the_table_is_bounded():
    limiter = RateLimiter({"w": 1, "r": 1}, 60, max_addresses=3, clock=Clock())
    assert limiter.take("w", "a") is None and limiter.take("w", "a") is not None
    assert limiter.take("r", "a") is None and limiter.take("w", "b") is None
    for i in range(100):
        limiter.take("w", f"addr{i}")
    assert len(limiter._buckets) == 3


def test_L2_clip_writes_past_the_quota_get_429_and_another_address_is_unaffected(make_app):
    quota = LIMITS.rate_per_ip.quota["clip_write"]
    app = make_app()
    # A stopped clock: on a busy machine 60 writes can take longer than the 1 s in which a token comes back.
    app.state.limiter = RateLimiter(LIMITS.rate_per_ip.quota, LIMITS.rate_per_ip.window_s, 10, clock=Clock())
    with TestClient(app, client=("10.0.0.1", 4000)) as one, TestClient(app, client=("10.0.0.2", 4000)) as two:
        codes = [one.post("/api/clips", json=clip()).status_code for _ in range(quota)]
        assert codes == [201] * quota
        r = one.post("/api/clips", json=clip(), headers={"X-Forwarded-For": "10.9.9.9"})
        assert_problem(r, 429, "rate_limited")
        assert 1 <= int(r.headers["retry-after"]) <= 2
        # a refused request of any kind spends a token too: admission comes before the body is read
        assert_problem(
            one.post("/api/clips", content=b"x", headers={"content-type": "text/plain"}), 429, "rate_limited"
        )
        assert two.post("/api/clips", json=clip()).status_code == 201
        assert one.get("/api/health").status_code == 200  # other routes are not limited by the clip bucket
        assert app.state.repo.count() == quota + 1


def test_clip_reads_past_the_quota_get_429(make_app):
    quota = LIMITS.rate_per_ip.quota["clip_read"]
    app = make_app()
    # A stopped clock: 600 requests take longer than the 0.1 s in which one token comes back.
    app.state.limiter = RateLimiter(LIMITS.rate_per_ip.quota, LIMITS.rate_per_ip.window_s, 10, clock=Clock())
    with TestClient(app) as c:
        codes = {c.get("/api/clips/not-an-id").status_code for _ in range(quota)}
        assert codes == {400}
        assert_problem(c.get("/api/clips/not-an-id"), 429, "rate_limited")
        assert c.post("/api/clips", json=clip(), headers=JSON).status_code == 201  # writes have their own bucket


def test_quota_is_overridable_through_settings(make_app):
    with TestClient(make_app(rate_quota={"clip_write": 2})) as c:
        assert [c.post("/api/clips", json=clip()).status_code for _ in range(3)] == [201, 201, 429]


def test_a_quota_override_for_an_unknown_bucket_is_refused(make_app):
    with pytest.raises(ValueError, match="unknown buckets"):
        make_app(rate_quota={"clip_wirte": 5})


def test_L2_a_real_server_ignores_x_forwarded_for(studio, tmp_path):
    """uvicorn rewrites the client from X-Forwarded-For for loopback peers by default; `amd_server.server` does not."""
    server = Server(studio, tmp_path / "c.sqlite3", tmp_path / "log", AMD_RATE_QUOTA="clip_write=2").start()
    try:
        body = json.dumps(clip()).encode()
        statuses = [
            server.request("POST", "/api/clips", body, {**JSON, "X-Forwarded-For": f"10.0.0.{i}"})[0] for i in range(3)
        ]
        assert statuses == [201, 201, 429]
    finally:
        assert server.terminate() == 0
