"""Running the app under uvicorn with the settings the contract needs.

uvicorn's defaults rewrite the client address from `X-Forwarded-For` when the peer is 127.0.0.1, which
would let any local caller pick its own rate-limit bucket; here that rewrite is off, as is the `Server`
header. Headers are capped at `max_header_bytes` (h11 answers a plain 400/431 past it, never a 5xx), and
SIGTERM lets in-flight requests finish for `shutdown_timeout_s`, after which the process exits 0: a stop
that was asked for is not a failure (uvicorn re-raises the signal once it is done, so the handlers it
restores and then calls must not be the defaults that kill the process).
"""

from __future__ import annotations

import signal
from types import FrameType
from typing import Any

import uvicorn

from .app import create_app
from .settings import Settings


def uvicorn_config(settings: Settings) -> uvicorn.Config:
    return uvicorn.Config(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        proxy_headers=False,
        server_header=False,
        h11_max_incomplete_event_size=settings.max_header_bytes,
        timeout_graceful_shutdown=settings.shutdown_timeout_s,
        log_level="warning",
    )


class StudioServer(uvicorn.Server):
    """uvicorn's server, which on SIGTERM/SIGINT also closes the work pool to new jobs at once: a request that
    arrives on a kept-alive connection while the others drain gets 503 `shutting_down`, not a place."""

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        app: Any = self.config.app  # the FastAPI instance create_app built (uvicorn_config passes it)
        app.state.pool.begin_shutdown()
        super().handle_exit(sig, frame)


def serve(settings: Settings) -> None:
    config = uvicorn_config(settings)
    print(f"amd serve: http://{settings.host}:{settings.port}/ (Ctrl-C to stop)", flush=True)
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda signum, frame: None)  # uvicorn installs its own while serving
    StudioServer(config).run()
