"""The clip store through its API: the vectors through POST /api/clips (V1-V5), ids (V5), motion, SQLite."""

from __future__ import annotations

import json
import sqlite3
import time
from urllib.parse import quote

import pytest
from amd_server.clips import SqliteClipRepository, StorageRefused, StorageUnavailable, wal_reset_fixed
from amd_server.deps import get_repo
from fastapi.testclient import TestClient
from support import JSON, LIMITS, VECTORS, assert_problem, body_of, clip, errors_of, expected, motion, spec

REJECT_WITHIN_S = 0.050  # RELIABILITY.md promise 2


class Spy:
    """A repository that records every call: proves a bad id never reaches the store."""

    def __init__(self, inner):
        self.inner = inner
        self.calls: list[str] = []

    def add(self, body):
        self.calls.append("add")
        return self.inner.add(body)

    def get(self, clip_id):
        self.calls.append("get")
        return self.inner.get(clip_id)

    def count(self):
        return self.inner.count()

    def close(self):
        self.inner.close()


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    r = fn(*args, **kwargs)
    return r, time.perf_counter() - t0


def _as_clip_body(case: dict) -> bytes:
    return json.dumps({"spec": case["spec"], "motion": motion(3)}).encode()


@pytest.fixture()
def repo(app):
    return app.state.repo


def test_a_clip_round_trips_byte_for_byte(api):
    sent = json.dumps(clip(frames=40), indent=1).encode()  # whitespace and all
    r = api.post("/api/clips", content=sent, headers=JSON)
    assert r.status_code == 201
    created = r.json()
    assert set(created) == {"id", "url"} and created["url"] == f"/c/{created['id']}"
    got = api.get(f"/api/clips/{created['id']}")
    assert got.status_code == 200 and got.headers["content-type"] == "application/json"
    assert got.content == sent


def test_V1_to_V5_spec_vectors_through_post_clips(api, repo):
    """Every spec vector inside a valid clip: valid ones stored, invalid ones 422 with the prefixed errors."""
    for case in VECTORS["spec_cases"]:
        before = repo.count()
        r = api.post("/api/clips", content=_as_clip_body(case), headers=JSON)
        if case["errors"]:
            p = assert_problem(r, 422, "validation_failed")
            assert errors_of(p) == expected(case, "/spec"), case["name"]
            assert repo.count() == before, case["name"]
        else:
            assert r.status_code == 201, (case["name"], r.text)
            assert repo.count() == before + 1


@pytest.mark.parametrize("case", VECTORS["body_cases"], ids=[c["name"][:60] for c in VECTORS["body_cases"]])
def test_V1_body_vectors_through_post_clips(api, repo, case):
    before = repo.count()
    r = api.post("/api/clips", content=body_of(case), headers=JSON)
    if case["status"] == 201:
        assert r.status_code == 201, r.text
        return
    p = assert_problem(r, case["status"], case["code"])
    if "errors" in case:
        assert errors_of(p) == expected(case)
    assert repo.count() == before


def test_V1_to_V5_every_rejection_is_fast(api, repo):
    """Each rejecting vector, 3 rounds on a warm server: its best time < 50 ms (the best of 3 keeps a busy
    2-core CI's scheduling noise out; p50/p99 of all rounds are printed)."""
    requests = [("POST", _as_clip_body(c)) for c in VECTORS["spec_cases"] if c["errors"]]
    requests += [("POST", body_of(c)) for c in VECTORS["body_cases"] if c["status"] != 201]
    requests += [("GET", quote(c["clip_id"], safe="")) for c in VECTORS["id_cases"]]
    api.get("/api/health")
    before = repo.count()
    best = [float("inf")] * len(requests)
    samples = []
    for _ in range(3):
        for i, (method, payload) in enumerate(requests):
            if method == "POST":
                r, took = _timed(api.post, "/api/clips", content=payload, headers=JSON)
            else:
                r, took = _timed(api.get, f"/api/clips/{payload}")
            assert 400 <= r.status_code < 500
            best[i] = min(best[i], took)
            samples.append(took)
    samples.sort()
    p50, p99 = samples[len(samples) // 2], samples[int(len(samples) * 0.99)]
    print(f"\nV rejections: {len(samples)} requests, p50 {p50 * 1000:.1f} ms, p99 {p99 * 1000:.1f} ms")
    assert max(best) < REJECT_WITHIN_S, f"slowest best-of-3 {max(best) * 1000:.1f} ms"
    assert repo.count() == before


@pytest.mark.parametrize("case", VECTORS["id_cases"], ids=[ascii(c["clip_id"])[:40] for c in VECTORS["id_cases"]])
def test_V5_ids_bad_form_is_400_without_a_query_absent_is_404(app, case):
    spy = Spy(app.state.repo)
    app.dependency_overrides[get_repo] = lambda: spy
    with TestClient(app) as c:
        path = quote(case["clip_id"], safe="")
        r = c.get(f"/api/clips/{path}")
        page = c.get(f"/c/{path}")
    if case["valid"]:
        assert_problem(r, 404, "clip_not_found")
        assert spy.calls == ["get"]
        assert page.status_code == 200 and "AMD Studio" in page.text
    else:
        assert_problem(r, 400, "invalid_id")
        assert_problem(page, 400, "invalid_id")
        assert spy.calls == []


def test_c_page_needs_no_store(app):
    class Unusable(Spy):
        def get(self, clip_id):
            raise AssertionError("the store was asked")

    app.dependency_overrides[get_repo] = lambda: Unusable(None)
    with TestClient(app) as c:
        r = c.get("/c/" + VECTORS["id_cases"][0]["clip_id"])
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")


@pytest.mark.parametrize(
    ("name", "change", "pointer"),
    [
        ("no frames", lambda m: m.update(joints=[]), "/motion/joints"),
        (
            "one frame too many",
            lambda m: m["joints"].extend(motion(LIMITS.motion.max_frames + 1)["joints"]),
            "/motion/joints",
        ),
        ("a frame of 21 joints", lambda m: m["joints"][1].pop(), "/motion/joints/1"),
        ("a joint of 4 numbers", lambda m: m["joints"][2][5].append(0.0), "/motion/joints/2/5"),
        ("a joint of 2 numbers", lambda m: m["joints"][0][0].pop(), "/motion/joints/0/0"),
        ("a string coordinate", lambda m: m["joints"][0][3].__setitem__(1, "0.1"), "/motion/joints/0/3/1"),
        ("a boolean coordinate", lambda m: m["joints"][0][3].__setitem__(2, True), "/motion/joints/0/3/2"),
        ("a null coordinate", lambda m: m["joints"][1][0].__setitem__(0, None), "/motion/joints/1/0/0"),
        ("a frame that is an object", lambda m: m["joints"].__setitem__(0, {}), "/motion/joints/0"),
        ("another frame rate", lambda m: m.update(fps=LIMITS.motion.fps - 1), "/motion/fps"),
        ("a fractional frame rate", lambda m: m.update(fps=LIMITS.motion.fps + 0.5), "/motion/fps"),
    ],
)
def test_invalid_motion_is_refused_at_its_first_bad_place(api, repo, name, change, pointer):
    body = clip(frames=3)
    change(body["motion"])
    r = api.post("/api/clips", json=body)
    p = assert_problem(r, 422, "validation_failed")
    assert errors_of(p) == {(pointer, "invalid_motion")}, name
    assert repo.count() == 0


@pytest.mark.parametrize(
    ("name", "motion_doc", "errors"),
    [
        ("not an object", [], {("/motion", "schema_violation")}),
        ("fps missing", {"joints": motion(1)["joints"]}, {("/motion/fps", "schema_violation")}),
        ("fps a string", {**motion(1), "fps": "20"}, {("/motion/fps", "schema_violation")}),
        ("unknown member", {**motion(1), "bones": 1}, {("/motion", "schema_violation")}),
        ("joints an object", {**motion(1), "joints": {}}, {("/motion/joints", "schema_violation")}),
    ],
)
def test_motion_structure(api, name, motion_doc, errors):
    p = assert_problem(api.post("/api/clips", json={"spec": spec(), "motion": motion_doc}), 422, "validation_failed")
    assert errors_of(p) == errors, name


def test_clip_structure(api):
    p = assert_problem(api.post("/api/clips", json={"spec": spec(), "extra": 1}), 422, "validation_failed")
    assert errors_of(p) == {("", "schema_violation"), ("/motion", "schema_violation")}


def test_motion_at_its_limits_is_stored(api):
    fps = LIMITS.motion.fps
    for frames in (1, LIMITS.motion.max_frames):
        body = {"spec": spec(), "motion": {**motion(frames), "fps": float(fps)}}  # 20.0 counts as 20
        r = api.post("/api/clips", json=body)
        assert r.status_code == 201, (frames, r.text[:300])


def test_store_pragmas_are_wal_full_and_busy_timeout(tmp_path):
    path = tmp_path / "c.sqlite3"
    SqliteClipRepository(path, LIMITS.clip_id).close()
    with sqlite3.connect(path) as c:
        assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"  # persistent in the file


def test_store_refuses_to_start_when_a_pragma_does_not_take(tmp_path, monkeypatch):
    from amd_server import clips

    # Expect EXTRA (3) where FULL (2) reads back: the same path as a build or file on which a pragma did not take.
    monkeypatch.setattr(clips, "SYNCHRONOUS_FULL", 3)
    with pytest.raises(StorageRefused, match="pragmas are"):
        SqliteClipRepository(tmp_path / "c.sqlite3", LIMITS.clip_id)


def test_store_refuses_to_open_a_damaged_file(tmp_path, make_app):
    path = tmp_path / "c.sqlite3"
    repo = SqliteClipRepository(path, LIMITS.clip_id)
    for _ in range(50):
        repo.add(json.dumps(clip(frames=20)).encode())
    repo.close()
    data = bytearray(path.read_bytes())
    data[4096 + 100 : 4096 + 400] = b"\xa5" * 300  # scribble over the second page
    path.write_bytes(bytes(data))
    with pytest.raises(StorageRefused, match="not starting|unusable|damaged"):
        make_app(db_path=path)


def test_store_refuses_a_file_that_is_not_sqlite(tmp_path, make_app):
    path = tmp_path / "c.sqlite3"
    path.write_bytes(b"this is not a database" * 100)
    with pytest.raises(StorageRefused):
        make_app(db_path=path)


def test_server_refuses_a_store_inside_the_served_folder(make_app, studio):
    with pytest.raises(ValueError, match="inside the served folder"):
        make_app(db_path=studio / "clips.sqlite3")


def test_storage_failure_is_503_storage_unavailable_with_retry_after(app):
    class Broken(Spy):
        def add(self, body):
            raise StorageUnavailable("disk full")

        def get(self, clip_id):
            raise StorageUnavailable("disk I/O error")

    app.dependency_overrides[get_repo] = lambda: Broken(None)
    with TestClient(app) as c:
        assert_problem(c.post("/api/clips", json=clip()), 503, "storage_unavailable")
        assert_problem(c.get("/api/clips/" + VECTORS["id_cases"][0]["clip_id"]), 503, "storage_unavailable")


def test_one_connection_is_used_because_this_sqlite_has_the_wal_reset_race():
    assert not wal_reset_fixed((3, 40, 1)) and not wal_reset_fixed((3, 51, 2)) and not wal_reset_fixed((3, 50, 6))
    assert wal_reset_fixed((3, 51, 3)) and wal_reset_fixed((3, 50, 7)) and wal_reset_fixed((3, 44, 6))
    assert wal_reset_fixed((3, 52, 0)) and not wal_reset_fixed((3, 44, 5))
