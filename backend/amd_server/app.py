"""The app: the API, the built studio as static files, all behind the security headers and the error contract.

Every response carries cross-origin isolation (onnxruntime-web's threads need SharedArrayBuffer), the strict
CSP of RELIABILITY.md section 4 and a server-generated X-Request-ID; every non-2xx is problem+json.
"""

from __future__ import annotations

import mimetypes
import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.staticfiles import StaticFiles
from fastapi.telemetry import TelemetryConfig
from starlette.routing import Match, Mount
from starlette.types import Scope

from .clips import SqliteClipRepository
from .errors import PROBLEM_MEDIA_TYPE, install_error_handlers
from .generation import Generator
from .limits import load_limits
from .middleware import CSP, SECURITY_HEADERS, ContractMiddleware
from .model_files import ModelFiles, ModelRefused, default_model_dir
from .music import MusicAnalyzer
from .pool import WorkPool
from .ratelimit import RateLimiter
from .routes import build_router
from .settings import Settings

__all__ = ["CSP", "SECURITY_HEADERS", "StudioAPI", "create_app"]

mimetypes.add_type("application/wasm", ".wasm")
mimetypes.add_type("text/javascript", ".mjs")

# FastAPI's native OpenTelemetry hooks off: no exporter may be configured from the environment (no outbound
# connections), and nothing about a request is recorded.
TELEMETRY_OFF: TelemetryConfig = {"tracing": False, "metrics": False, "logs": False, "auto_configure": False}


LOOPBACK = "127.0.0.1"
API_PATHS = ("/api", "/c", "/models", "/openapi.json")


class StudioFiles(Mount):
    """The built studio at `/`, except under the API's own paths: there an unknown path is the router's 404 and
    a known path with another method its 405 with the right Allow header, not the file server's."""

    def matches(self, scope: Scope) -> tuple[Match, Scope]:
        path: str = scope.get("path", "")
        if any(path == p or path.startswith(p + "/") for p in API_PATHS):
            return Match.NONE, {}
        return super().matches(scope)


class StudioAPI(FastAPI):
    def openapi(self) -> dict[str, Any]:
        """FastAPI's schema, with every error documented as problem+json and its own 422 model removed."""
        schema = super().openapi()
        if schema.get("x-amd-contract"):
            return schema
        problem = {PROBLEM_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}}
        for operations in schema.get("paths", {}).values():
            for operation in operations.values():
                responses = operation.get("responses", {})
                for code in list(responses):
                    if int(code) < 400:
                        continue
                    if "HTTPValidationError" in str(responses[code].get("content", {})):
                        del responses[code]  # never sent: validation errors are our own problem+json
                    else:
                        responses[code]["content"] = problem
        components = schema.get("components", {}).get("schemas", {})
        for name in ("HTTPValidationError", "ValidationError"):
            components.pop(name, None)
        schema["x-amd-contract"] = "RELIABILITY.md"
        return schema


def _studio_api(lifespan: Any = None) -> StudioAPI:
    return StudioAPI(
        title="AMD Studio",
        version="0.1.0",
        docs_url=None,
        redoc_url=None,
        lifespan=lifespan,
        separate_input_output_schemas=False,
        telemetry=TELEMETRY_OFF,
    )


def openapi_document(limits_path: Path | None = None) -> dict[str, Any]:
    """The OpenAPI document the server publishes at /openapi.json, without a model, store or studio build (for
    the generated TypeScript types)."""
    limits = load_limits(limits_path or Settings().limits_path)
    app = _studio_api()
    texts = install_error_handlers(app, limits)
    app.include_router(build_router(limits, texts, Path("index.html"), test_hooks=False))
    return app.openapi()


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings.from_env()
    static: Path = settings.static_dir
    if not (static / "index.html").is_file():
        raise FileNotFoundError(f"{static}/index.html not found: build the studio first (npm run build:web)")
    if settings.db_path.resolve().is_relative_to(static.resolve()):
        raise ValueError(f"the clip store {settings.db_path} lies inside the served folder {static}: move it")
    if settings.test_hooks and settings.host != LOOPBACK:
        raise ValueError(f"AMD_TEST_HOOKS is set: the server binds only {LOOPBACK}, not {settings.host}")
    limits = load_limits(settings.limits_path)
    unknown = set(settings.rate_quota) - set(limits.rate_per_ip.quota)
    if unknown:
        raise ValueError(f"rate quota for unknown buckets {sorted(unknown)}; known: {sorted(limits.rate_per_ip.quota)}")
    # The model first: a refused model must stop the start before anything is opened or bound.
    model = ModelFiles(settings.model_dir or default_model_dir())
    try:
        generator = Generator(model.model_dir)  # ONNX sessions and the text encoder, once; one thread each
    except ValueError as e:  # amd.generate's GenerationError
        raise ModelRefused(f"model {model.model_dir} refused: {e}") from e
    repo = SqliteClipRepository(settings.db_path, limits.clip_id)  # refuses to start on bad pragmas or damage

    music = MusicAnalyzer(limits, settings.test_hooks)
    music.start()  # the fork server warms librosa up while the server starts serving
    workers = settings.pool_workers or limits.pool.workers_per_cpu * len(os.sched_getaffinity(0))
    pool = WorkPool(workers, workers * limits.pool.queue_per_worker)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        yield
        # uvicorn has drained the requests by now; admitted jobs still finish before the store closes
        pool.shutdown()
        repo.close()

    app = _studio_api(lifespan)
    app.state.settings = settings
    app.state.limits = limits
    app.state.repo = repo
    app.state.model = model
    app.state.pool = pool
    app.state.music = music
    app.state.generator = generator
    app.state.limiter = RateLimiter(
        {**limits.rate_per_ip.quota, **settings.rate_quota},
        limits.rate_per_ip.window_s,
        settings.rate_max_addresses,
    )
    texts = install_error_handlers(app, limits)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "POST"],
            allow_headers=["Content-Type"],
        )
    app.add_middleware(ContractMiddleware, texts=texts)  # outermost: sees every response
    app.include_router(build_router(limits, texts, static / "index.html", settings.test_hooks))
    app.router.routes.append(StudioFiles("/", app=StaticFiles(directory=static, html=True), name="studio"))
    return app
