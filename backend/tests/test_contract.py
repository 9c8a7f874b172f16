"""The error contract (RELIABILITY.md section 3), the headers on every new route and status (S1), and OpenAPI."""

from __future__ import annotations

import json

import pytest
from amd_server.app import CSP
from amd_server.deps import get_repo
from amd_server.errors import problem_texts
from amd_server.settings import REPO_ROOT
from fastapi.testclient import TestClient
from support import JSON, LIMITS, VECTORS, assert_problem, clip

GOOD_ID = next(c["clip_id"] for c in VECTORS["id_cases"] if c["valid"])
ISOLATION = {
    "cross-origin-opener-policy": "same-origin",
    "cross-origin-embedder-policy": "require-corp",
    "cross-origin-resource-policy": "same-origin",
    "content-security-policy": CSP,
    "x-content-type-options": "nosniff",
    "referrer-policy": "no-referrer",
}


def _assert_headers(r, what: str) -> None:
    for name, value in ISOLATION.items():
        assert r.headers.get(name) == value, (what, name)
    assert len(r.headers["x-request-id"]) >= 16, what


def _every_kind_of_response(c: TestClient) -> list[tuple[str, object, int]]:
    stored = c.post("/api/clips", json=clip()).json()["id"]
    return [
        ("index", c.get("/"), 200),
        ("js", c.get("/assets/app.js"), 200),
        ("wasm", c.get("/assets/ort.wasm"), 200),
        ("health", c.get("/api/health"), 200),
        ("limits", c.get("/api/limits"), 200),
        ("models", c.get("/api/models"), 200),
        ("model file", c.get(c.get("/api/models").json()["files"]["denoiser.onnx"]["url"]), 200),
        ("text encoder", c.get("/models/text/model.onnx"), 200),
        ("not_found model", c.get("/models/nope/denoiser.onnx"), 404),
        ("openapi", c.get("/openapi.json"), 200),
        ("clip page", c.get(f"/c/{stored}"), 200),
        ("clip", c.get(f"/api/clips/{stored}"), 200),
        ("created", c.post("/api/clips", json=clip()), 201),
        ("invalid_id", c.get("/api/clips/nope"), 400),
        ("invalid_id page", c.get("/c/nope"), 400),
        ("invalid_json", c.post("/api/clips", content=b"{", headers=JSON), 400),
        ("clip_not_found", c.get(f"/api/clips/{GOOD_ID}"), 404),
        ("not_found static", c.get("/missing.js"), 404),
        ("not_found api", c.get("/api/nothing"), 404),
        ("method_not_allowed", c.delete(f"/api/clips/{GOOD_ID}"), 405),
        ("method_not_allowed static", c.post("/"), 405),
        ("body_too_large", c.post("/api/clips", content=b" " * (LIMITS.clip_body_bytes + 1), headers=JSON), 413),
        ("unsupported_media", c.post("/api/clips", content=b"{}", headers={"content-type": "text/plain"}), 415),
        ("validation_failed", c.post("/api/clips", json={}), 422),
    ]


def test_S1_every_route_and_status_carries_the_headers(api):
    for what, r, status in _every_kind_of_response(api):
        assert r.status_code == status, (what, r.status_code)  # type: ignore[attr-defined]
        _assert_headers(r, what)


def test_S1_docs_and_redoc_are_off(api):
    for path in ("/docs", "/redoc", "/docs/oauth2-redirect"):
        assert_problem(api.get(path), 404, "not_found")


def test_every_error_is_problem_json_with_its_code(api):
    codes = {
        "invalid_id": 400,
        "invalid_json": 400,
        "clip_not_found": 404,
        "not_found": 404,
        "method_not_allowed": 405,
        "body_too_large": 413,
        "unsupported_media": 415,
        "validation_failed": 422,
    }
    seen = set()
    for what, r, status in _every_kind_of_response(api):
        if status >= 400:
            code = what.split()[0]
            assert_problem(r, codes[code], code)
            seen.add(code)
    assert seen == set(codes)


def test_problem_texts_are_fixed_per_code_and_state_limits_not_input(api):
    a = api.post("/api/clips", json={"spec": {"blocks": "x" * 50}}).json()
    b = api.post("/api/clips", json={"motion": 1}).json()
    assert (a["title"], a["detail"]) == (b["title"], b["detail"])
    texts = problem_texts(LIMITS)
    assert "64 KiB" in texts["body_too_large"].detail and "2 MiB" in texts["body_too_large"].detail
    assert str(LIMITS.json_max_depth) in texts["invalid_json"].detail


def test_method_not_allowed_keeps_its_allow_header(api):
    r = api.put("/api/clips")
    assert_problem(r, 405, "method_not_allowed")
    assert "POST" in r.headers["allow"]


def test_request_id_is_generated_by_the_server_never_reflected(api):
    sent = "req-0123456789abcdef0123"
    ids = set()
    for _ in range(20):
        r = api.get("/api/health", headers={"X-Request-ID": sent})
        assert r.headers["x-request-id"] != sent
        ids.add(r.headers["x-request-id"])
    assert len(ids) == 20


def test_an_unexpected_exception_is_a_500_internal_problem_with_the_headers(app):
    def broken():
        raise RuntimeError("a bug with a secret zqSECRETq")

    app.dependency_overrides[get_repo] = broken
    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.get(f"/api/clips/{GOOD_ID}")
    p = assert_problem(r, 500, "internal")
    _assert_headers(r, "500")
    assert "zqSECRETq" not in r.text and "Traceback" not in r.text
    assert p["request_id"] == r.headers["x-request-id"]


def test_fastapis_validation_error_is_replaced(app):
    # No route of ours declares a parameter FastAPI could refuse; this drives its RequestValidationError path.
    from fastapi import Query

    @app.get("/api/_probe")
    def probe(n: int = Query(...)) -> dict:
        return {"n": n}

    app.router.routes.insert(0, app.router.routes.pop())  # ahead of the static mount
    with TestClient(app) as c:
        r = c.get("/api/_probe", params={"n": "zqINPUTq"})
    p = assert_problem(r, 422, "validation_failed")
    assert p["errors"] == [{"pointer": "", "code": "schema_violation"}] and "zqINPUTq" not in r.text


def test_health_and_limits(api):
    assert api.get("/api/health").json() == {"status": "ok"}
    assert api.get("/api/limits").json() == json.loads((REPO_ROOT / "limits.json").read_text())


@pytest.fixture()
def openapi(api) -> dict:
    return api.get("/openapi.json").json()


def test_openapi_documents_every_status_of_every_operation(openapi):
    expected = {
        ("/api/health", "get"): {"200", "500"},
        ("/api/limits", "get"): {"200", "500"},
        ("/api/models", "get"): {"200", "500"},
        ("/models/{version}/{name}", "get"): {"200", "404", "500"},
        ("/api/generate", "post"): {"200", "400", "409", "413", "415", "422", "429", "500", "503"},
        ("/api/music/analyze", "post"): {"200", "400", "413", "415", "422", "429", "500", "503"},
        ("/api/clips", "post"): {"201", "400", "413", "415", "422", "429", "500", "503"},
        ("/api/clips/{clip_id}", "get"): {"200", "400", "404", "429", "500", "503"},
        ("/c/{clip_id}", "get"): {"200", "400", "500"},
    }
    got = {(path, method): set(op["responses"]) for path, ops in openapi["paths"].items() for method, op in ops.items()}
    assert got == expected
    for ops in openapi["paths"].values():
        for op in ops.values():
            for status, response in op["responses"].items():
                if int(status) >= 400:
                    assert list(response["content"]) == ["application/problem+json"], status
    assert "HTTPValidationError" not in json.dumps(openapi)


def test_S4_openapi_has_no_list_operation_for_clips(openapi):
    assert set(openapi["paths"]["/api/clips"]) == {"post"}
    assert not any("list" in op.get("operationId", "") for ops in openapi["paths"].values() for op in ops.values())


def test_openapi_request_body_is_the_clip_schema(openapi):
    body = openapi["paths"]["/api/clips"]["post"]["requestBody"]
    assert body["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/Clip"}
    assert "Clip" in openapi["components"]["schemas"]
