"""The app: the built studio as static files behind the security headers, and `/api/health`.

Every response carries cross-origin isolation (onnxruntime-web's threads need SharedArrayBuffer) and
the strict CSP of RELIABILITY.md section 4.
"""

from __future__ import annotations

import mimetypes
from pathlib import Path

from fastapi import FastAPI, Request, Response
from fastapi.staticfiles import StaticFiles
from starlette.middleware.base import BaseHTTPMiddleware, RequestResponseEndpoint

from .settings import Settings

CSP = (
    "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; worker-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'"
)
SECURITY_HEADERS = {
    "Cross-Origin-Opener-Policy": "same-origin",
    "Cross-Origin-Embedder-Policy": "require-corp",
    "Cross-Origin-Resource-Policy": "same-origin",
    "Content-Security-Policy": CSP,
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}
mimetypes.add_type("application/wasm", ".wasm")
mimetypes.add_type("text/javascript", ".mjs")


class SecurityHeaders(BaseHTTPMiddleware):
    async def dispatch(self, request: Request, call_next: RequestResponseEndpoint) -> Response:
        response = await call_next(request)
        response.headers.update(SECURITY_HEADERS)
        return response


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings.from_env()
    app = FastAPI(title="AMD Studio", docs_url=None, redoc_url=None)
    app.add_middleware(SecurityHeaders)

    @app.get("/api/health")
    def health() -> dict[str, str]:
        return {"status": "ok"}

    static: Path = settings.static_dir
    if not (static / "index.html").is_file():
        raise FileNotFoundError(f"{static}/index.html not found: build the studio first (npm run build:web)")
    app.mount("/", StaticFiles(directory=static, html=True), name="studio")
    return app
