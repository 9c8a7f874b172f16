"""Security: ids (S4), no echo (S5), no CORS and JSON-only POSTs (S6), body limits (S7)."""

from __future__ import annotations

import ast
import base64
import json
import time
from pathlib import Path
from typing import Annotated
from urllib.parse import quote

import numpy as np
import pytest
from amd_server.body import JsonBody, json_body
from amd_server.errors import install_error_handlers
from amd_server.ids import ClipIdFormat, new_clip_id
from amd_server.settings import REPO_ROOT
from fastapi import Depends, FastAPI
from fastapi.testclient import TestClient
from support import JSON, LIMITS, assert_problem, clip, motion, spec

SERVER = REPO_ROOT / "backend" / "amd_server"
TOO_LARGE_WITHIN_S = 0.100  # S7


def test_S4_ids_are_unique_128_random_bits_with_unbiased_bits():
    n = 100_000
    ids = [new_clip_id(LIMITS.clip_id) for _ in range(n)]
    assert len(set(ids)) == n
    fmt = ClipIdFormat(LIMITS.clip_id)
    assert all(len(i) == LIMITS.clip_id.length and i[-1] in LIMITS.clip_id.last_chars and fmt.matches(i) for i in ids)
    raw = b"".join(base64.urlsafe_b64decode(i + "==") for i in ids)
    bits = np.unpackbits(np.frombuffer(raw, dtype=np.uint8).reshape(n, LIMITS.clip_id.bytes), axis=1)
    assert bits.shape == (n, 8 * LIMITS.clip_id.bytes)
    means = bits.mean(axis=0)
    assert np.all(np.abs(means - 0.5) <= 0.01), means[np.abs(means - 0.5) > 0.01]


def _imports(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_S4_ids_come_only_from_secrets():
    for path in SERVER.glob("*.py"):
        tree = ast.parse(path.read_text())
        assert not _imports(tree) & {"random", "uuid"}, path.name
        assert "urandom" not in path.read_text() and "np.random" not in path.read_text(), path.name
    ids = ast.parse((SERVER / "ids.py").read_text())
    new = next(n for n in ast.walk(ids) if isinstance(n, ast.FunctionDef) and n.name == "new_clip_id")
    calls = {ast.unparse(c.func) for c in ast.walk(new) if isinstance(c, ast.Call)}
    assert "secrets.token_bytes" in calls
    # The store makes ids only through new_clip_id.
    clips = ast.parse((SERVER / "clips.py").read_text())
    assert "new_clip_id" in {ast.unparse(c.func) for c in ast.walk(clips) if isinstance(c, ast.Call)}


CANARY = "zqCanary7x"


def _encodings(s: str) -> list[str]:
    return [s, s.lower(), s.upper(), quote(s), base64.b64encode(s.encode()).decode(), s.encode().hex()]


def _canary_requests(c: TestClient) -> list[tuple[str, object]]:
    k = CANARY
    hostile = {
        "X-Request-ID": k,
        "X-Forwarded-For": k,
        "User-Agent": k,
        "Referer": f"http://{k}/",
        "Cookie": f"{k}={k}",
    }
    out: list[tuple[str, object]] = []

    def post(what: str, doc: object = None, content: bytes | None = None, headers: dict | None = None) -> None:
        h = {**JSON, **hostile, **(headers or {})}
        body = content if content is not None else json.dumps(doc).encode()
        out.append((what, c.post(f"/api/clips?{k}={k}", content=body, headers=h)))

    def with_spec(change) -> dict:
        doc = clip()
        change(doc["spec"])
        return doc

    post("prompt value", with_spec(lambda s: s["blocks"][0].update(prompt=k + "\t")))
    post("long prompt value", with_spec(lambda s: s["blocks"][0].update(prompt=k * 30)))
    post("seed value", with_spec(lambda s: s["blocks"][0].update(seed=k)))
    post("duration value", with_spec(lambda s: s["blocks"][0].update(duration_s=k)))
    post("mode value", with_spec(lambda s: s.update(blocks=s["blocks"] * 2, modes=[k])))
    post("version value", with_spec(lambda s: s.update(version=k)))
    post("block key", with_spec(lambda s: s["blocks"][0].update({k: 1})))
    post("root key", {**clip(), k: 1})
    post("spec key", with_spec(lambda s: s.update({k: k})))
    post("motion key", {"spec": spec(), "motion": {**motion(1), k: 1}})
    post("motion value", {"spec": spec(), "motion": {**motion(1), "fps": k}})
    post("bad json", content=f'{{"{k}": '.encode())
    post("duplicate key", content=f'{{"{k}": 1, "{k}": 2}}'.encode())
    post("content type", clip(), headers={"content-type": f"text/{k}"})
    post("too large", content=k.encode() * (LIMITS.clip_body_bytes // len(k) + 1))
    for what, path in (
        ("id in path", f"/api/clips/{k}"),
        ("well-formed id in path", f"/api/clips/{(k + 'A' * 30)[: LIMITS.clip_id.length - 1]}A"),
        ("page id", f"/c/{k}"),
        ("static path", f"/{k}.js"),
        ("api path", f"/api/{k}"),
    ):
        out.append((what, c.get(f"{path}?{k}={k}", headers=hostile)))
    out.append(("method", c.request("DELETE", f"/api/clips/{k}", headers=hostile)))
    return out


def test_S5_a_canary_in_any_input_position_never_comes_back(make_app):
    app = make_app(rate_quota={"clip_write": 1_000_000, "clip_read": 1_000_000})
    with TestClient(app) as c:
        responses = _canary_requests(c)
    with TestClient(make_app(rate_quota={"clip_write": 1, "clip_read": 1})) as c:  # and the 429s
        for _ in range(2):
            write = c.post("/api/clips", content=CANARY.encode(), headers={**JSON, "X-Request-ID": CANARY})
            read = c.get(f"/api/clips/{CANARY}", headers={"X-Forwarded-For": CANARY})
        assert write.status_code == read.status_code == 429
        responses += [("429 write", write), ("429 read", read)]
    statuses = set()
    for what, r in responses:
        assert 400 <= r.status_code < 500, (what, r.status_code)  # type: ignore[attr-defined]
        statuses.add(r.status_code)  # type: ignore[attr-defined]
        haystack = r.text + "\n".join(f"{n}: {v}" for n, v in r.headers.items())  # type: ignore[attr-defined]
        for enc in _encodings(CANARY):
            assert enc not in haystack, (what, enc)
    assert statuses >= {400, 404, 405, 413, 415, 422, 429}


FOREIGN = "https://evil.example"


def test_S6_a_foreign_origin_gets_no_cors_headers(api):
    responses = [
        api.get("/api/health", headers={"Origin": FOREIGN}),
        api.post("/api/clips", json=clip(), headers={"Origin": FOREIGN}),
        api.options(
            "/api/clips",
            headers={
                "Origin": FOREIGN,
                "Access-Control-Request-Method": "POST",
                "Access-Control-Request-Headers": "content-type",
            },
        ),
        api.get("/", headers={"Origin": FOREIGN}),
    ]
    for r in responses:
        assert not [h for h in r.headers if h.lower().startswith("access-control-")], r.headers
    assert_problem(responses[2], 405, "method_not_allowed")  # no preflight answered: the browser stops here


def test_S6_cors_only_for_origins_listed_in_settings(make_app):
    with TestClient(make_app(cors_origins=("https://studio.example",))) as c:
        ok = c.get("/api/health", headers={"Origin": "https://studio.example"})
        foreign = c.get("/api/health", headers={"Origin": FOREIGN})
    assert ok.headers["access-control-allow-origin"] == "https://studio.example"
    assert "access-control-allow-origin" not in foreign.headers


@pytest.mark.parametrize(
    "content_type",
    [
        "text/plain",
        "text/plain;charset=UTF-8",
        "application/x-www-form-urlencoded",
        "multipart/form-data",
        "",
        "application/json-seq",
        "application/json; charset=latin-1",
    ],
)
def test_S6_a_post_that_is_not_application_json_is_415_and_stores_nothing(app, content_type):
    with TestClient(app) as c:
        headers = {"content-type": content_type} if content_type else {}
        r = c.post("/api/clips", content=json.dumps(clip()).encode(), headers=headers)
        assert_problem(r, 415, "unsupported_media")
        assert app.state.repo.count() == 0


def test_S6_application_json_with_utf8_charset_is_accepted(api):
    r = api.post(
        "/api/clips", content=json.dumps(clip()).encode(), headers={"content-type": "Application/JSON; charset=utf-8"}
    )
    assert r.status_code == 201


def _padded_clip(size: int) -> bytes:
    body = json.dumps(clip(frames=4)).encode()
    assert len(body) <= size
    return body + b" " * (size - len(body))


def _timed_post(c: TestClient, content, headers=JSON, tries: int = 3):
    """The best of `tries` (a busy 2-core CI adds scheduling noise, not server work)."""
    best = float("inf")
    for _ in range(tries):
        body = content() if callable(content) else content
        t0 = time.perf_counter()
        r = c.post("/api/clips", content=body, headers=headers)
        best = min(best, time.perf_counter() - t0)
    return r, best


def test_S7_clip_body_at_the_limit_is_stored_one_byte_more_is_413(app):
    limit = LIMITS.clip_body_bytes
    with TestClient(app) as c:
        r, _ = _timed_post(c, _padded_clip(limit), tries=1)
        assert r.status_code == 201
        r, took = _timed_post(c, _padded_clip(limit + 1))
        assert_problem(r, 413, "body_too_large")
        assert took < TOO_LARGE_WITHIN_S, f"{took * 1000:.1f} ms"

        def chunks(total: int, size: int = 64 * 1024):
            sent = 0
            while sent < total:
                n = min(size, total - sent)
                sent += n
                yield b" " * n

        r, took_chunked = _timed_post(c, lambda: chunks(limit + 1))  # chunked: no Content-Length to trust
        assert_problem(r, 413, "body_too_large")
        assert took_chunked < TOO_LARGE_WITHIN_S
        print(
            f"\nS7: 2 MiB + 1 refused in {took * 1000:.1f} ms (Content-Length), {took_chunked * 1000:.1f} ms (chunked)"
        )
        assert_problem(c.post("/api/clips", content=chunks(limit), headers=JSON), 400, "invalid_json")
        assert app.state.repo.count() == 1


def test_S7_json_body_at_64_KiB_is_read_one_byte_more_is_413(studio):
    """The 64 KiB reader every JSON endpoint without a larger limit uses (generate, next), on a probe route."""
    probe = FastAPI()
    install_error_handlers(probe, LIMITS)

    @probe.post("/probe")
    async def read(
        body: Annotated[JsonBody, Depends(json_body(LIMITS.json_body_bytes, LIMITS.json_max_depth))],
    ) -> dict:
        return {"bytes": len(body.raw)}

    limit = LIMITS.json_body_bytes
    doc = b'{"pad": "' + b"x" * (limit - 11) + b'"}'
    assert len(doc) == limit
    with TestClient(probe) as c:
        assert c.post("/probe", content=doc, headers=JSON).json() == {"bytes": limit}
        took = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            r = c.post("/probe", content=doc + b" ", headers=JSON)
            took = min(took, time.perf_counter() - t0)
        assert r.status_code == 413 and r.json()["code"] == "body_too_large"
        assert took < TOO_LARGE_WITHIN_S


def test_S7_a_declared_length_over_the_limit_is_refused_before_reading(studio, tmp_path: Path):
    """A real server: Content-Length of 3 MiB and no body at all still gets its 413 at once."""
    import socket

    from support import Server

    server = Server(studio, tmp_path / "c.sqlite3", tmp_path / "log")
    server.start()
    try:
        with socket.create_connection(("127.0.0.1", server.port), timeout=5) as s:
            declared = LIMITS.clip_body_bytes * 3 // 2
            s.sendall(
                f"POST /api/clips HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                f"Content-Length: {declared}\r\n\r\n".encode()
            )
            t0 = time.perf_counter()
            reply = s.recv(65536).decode("latin-1")
            took = time.perf_counter() - t0
        assert reply.startswith("HTTP/1.1 413"), reply[:200]
        assert "application/problem+json" in reply and took < TOO_LARGE_WITHIN_S
    finally:
        server.terminate()


HTTP_CLIENTS = {"requests", "httpx", "httpx2", "urllib3", "aiohttp", "http", "urllib", "ftplib", "smtplib"}


def test_S8_the_server_code_imports_no_http_client_and_takes_no_url():
    for path in SERVER.glob("*.py"):
        imported = _imports(ast.parse(path.read_text()))
        assert not imported & HTTP_CLIENTS, (path.name, imported & HTTP_CLIENTS)


def test_S8_openapi_has_no_url_input(api):
    doc = api.get("/openapi.json").json()
    text = json.dumps(doc["components"]["schemas"]).lower()
    assert '"format": "uri"' not in text and '"format": "url"' not in text
    for path, ops in doc["paths"].items():
        for op in ops.values():
            names = [p["name"].lower() for p in op.get("parameters", [])]
            assert not [n for n in names if "url" in n or "uri" in n], (path, names)


def test_S8_the_audit_hook_sees_connects():
    import socket

    from conftest import OUTBOUND

    before = len(OUTBOUND)
    s = socket.socket()
    s.setblocking(False)
    try:
        s.connect(("192.0.2.1", 9))  # TEST-NET-1: never routed; non-blocking, so nothing waits
    except OSError:
        pass
    finally:
        s.close()
    assert OUTBOUND[before:] == [("192.0.2.1", 9)]
    del OUTBOUND[before:]  # the probe itself is not an outbound connection of the code under test
