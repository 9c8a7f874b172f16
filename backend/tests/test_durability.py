"""Durability and shutdown against a real uvicorn on 127.0.0.1 (L8, and L3 for clip writes)."""

from __future__ import annotations

import hashlib
import http.client
import json
import random
import sqlite3
import threading
import time
from collections.abc import Iterator

import pytest
from support import JSON, Server, clip, motion, spec

WRITERS = 8
KILLS = 10
RAISED = "clip_write=1000000,clip_read=1000000"


@pytest.fixture()
def server(studio, tmp_path) -> Iterator[Server]:
    s = Server(studio, tmp_path / "clips.sqlite3", tmp_path / "server.log", AMD_RATE_QUOTA=RAISED)
    yield s
    s.kill()


def _clip_body(rng: random.Random) -> bytes:
    frames = rng.choice((5, 40, 200, 600))  # up to ~350 KB, so some kills land inside a body or a commit
    doc = {"spec": spec(rng.randint(1, 4)), "motion": motion(frames, value=round(rng.uniform(-1, 1), 4))}
    doc["spec"]["blocks"][0]["seed"] = rng.randrange(2**32)
    return json.dumps(doc).encode()


class Writers:
    """WRITERS threads posting clips until told to stop; each 201 is recorded with the sha256 of what was sent."""

    def __init__(self, server: Server, max_requests: int, max_s: float) -> None:
        self.server = server
        self.acked: dict[str, str] = {}
        self.unexpected: list[int] = []
        self.attempts = 0
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.max_requests = max_requests
        self.deadline = time.monotonic() + max_s
        self.threads = [threading.Thread(target=self._run, args=(k,), daemon=True) for k in range(WRITERS)]

    def __enter__(self) -> Writers:
        for t in self.threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        for t in self.threads:
            t.join(timeout=30)

    def _run(self, k: int) -> None:
        rng = random.Random(k)
        while not self.stop.is_set() and time.monotonic() < self.deadline:
            with self.lock:
                if self.attempts >= self.max_requests:
                    return
                self.attempts += 1
            body = _clip_body(rng)
            try:
                status, _, reply = self.server.request("POST", "/api/clips", body, JSON, timeout_s=10)
            except (OSError, http.client.HTTPException):  # refused while down, or cut by the kill: not acknowledged
                time.sleep(0.02)
                continue
            with self.lock:
                if status == 201:
                    self.acked[json.loads(reply)["id"]] = hashlib.sha256(body).hexdigest()
                else:
                    self.unexpected.append(status)


@pytest.mark.slow
def test_L8_no_acknowledged_clip_is_lost_to_kill_9(server, tmp_path):
    rng = random.Random(8)
    with Writers(server, max_requests=20_000, max_s=120) as w:
        for _ in range(KILLS):
            server.start()
            time.sleep(rng.uniform(0.2, 1.2))  # writers are mid-body, mid-commit or between requests
            server.kill()
        server.start()
        time.sleep(0.3)
    assert not w.unexpected, w.unexpected[:10]
    assert len(w.acked) >= 50, f"only {len(w.acked)} clips acknowledged: the test proves little"
    lost = []
    for clip_id, digest in w.acked.items():
        status, _, stored = server.request("GET", f"/api/clips/{clip_id}")
        if status != 200 or hashlib.sha256(stored).hexdigest() != digest:
            lost.append((clip_id, status))
    assert server.terminate() == 0
    with sqlite3.connect(tmp_path / "clips.sqlite3") as db:
        assert db.execute("PRAGMA integrity_check").fetchall() == [("ok",)]
        rows = db.execute("SELECT count(*) FROM clips").fetchone()[0]
    print(f"\nL8: {KILLS} kills, {w.attempts} attempts, {len(w.acked)} acknowledged, {rows} rows, {len(lost)} lost")
    assert lost == []
    assert rows >= len(w.acked)


@pytest.mark.slow
def test_L3_sigterm_lets_in_flight_clip_writes_finish_and_exits_0(server):
    server.start()
    bodies = [json.dumps(clip(frames=600)).encode() for _ in range(20)]
    results: list[object] = [None] * len(bodies)
    go = threading.Barrier(len(bodies) + 1)

    def write(i: int) -> None:
        go.wait()
        try:
            status, _, reply = server.request("POST", "/api/clips", bodies[i], JSON, timeout_s=20)
            results[i] = (status, reply)
        except (OSError, http.client.HTTPException) as e:
            results[i] = e

    threads = [threading.Thread(target=write, args=(i,)) for i in range(len(bodies))]
    for t in threads:
        t.start()
    go.wait()
    time.sleep(0.05)
    t0 = time.monotonic()
    code = server.terminate(timeout_s=server_shutdown_budget())
    took = time.monotonic() - t0
    for t in threads:
        t.join(timeout=30)
    answered = [r for r in results if isinstance(r, tuple)]
    assert code == 0 and took < server_shutdown_budget()
    assert all(status == 201 for status, _ in answered), [s for s, _ in answered]
    server.start()
    for _, reply in answered:
        status, _, _ = server.request("GET", f"/api/clips/{json.loads(reply)['id']}")
        assert status == 200
    print(f"\nL3: {len(answered)} of {len(bodies)} in-flight writes answered 201, exit {code} in {took:.2f} s")


def server_shutdown_budget() -> float:
    from amd_server.settings import Settings

    return Settings().shutdown_timeout_s + 2.0
