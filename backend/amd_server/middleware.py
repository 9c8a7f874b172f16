"""The headers every response carries, and the last line of the error contract.

A plain ASGI middleware rather than Starlette's BaseHTTPMiddleware: it wraps `send`, so the headers land on
every response (static files, `/c/<id>`, problems, streamed bodies), and it catches what escapes the app so
that even a bug answers problem+json with a request id instead of Starlette's plain-text 500 (which is sent
from outside all user middleware and would carry none of these headers).
"""

from __future__ import annotations

import logging
import secrets
from collections.abc import Mapping

from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from .errors import PROBLEM_MEDIA_TYPE, REQUEST_ID_SCOPE_KEY, ProblemText, internal_error_body

log = logging.getLogger("amd_server")

# Cross-origin isolation (onnxruntime-web's threads need SharedArrayBuffer) and the strict CSP of
# RELIABILITY.md section 4.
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
REQUEST_ID_HEADER = "X-Request-ID"
REQUEST_ID_BYTES = 12


def new_request_id() -> str:
    return secrets.token_hex(REQUEST_ID_BYTES)


class ContractMiddleware:
    """Server-generated X-Request-ID (an incoming one is ignored), the security headers, and a 500 of last resort."""

    def __init__(self, app: ASGIApp, texts: Mapping[str, ProblemText]) -> None:
        self.app = app
        self.texts = texts

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        request_id = new_request_id()
        scope[REQUEST_ID_SCOPE_KEY] = request_id
        started = False

        async def send_with_headers(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                headers = MutableHeaders(scope=message)
                headers.update(SECURITY_HEADERS)
                headers[REQUEST_ID_HEADER] = request_id
            await send(message)

        try:
            await self.app(scope, receive, send_with_headers)
        except Exception:
            log.exception("internal error, request %s", request_id)
            if started:
                raise  # the status line is gone; the server closes the connection
            body = internal_error_body(self.texts, request_id)
            await send_with_headers(
                {
                    "type": "http.response.start",
                    "status": 500,
                    "headers": [
                        (b"content-type", PROBLEM_MEDIA_TYPE.encode()),
                        (b"content-length", str(len(body)).encode()),
                    ],
                }
            )
            await send({"type": "http.response.body", "body": body})
