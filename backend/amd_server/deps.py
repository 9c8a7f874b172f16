"""Dependencies shared by the routes: the store, the rate limiter, the client's address, a place in the pool."""

from __future__ import annotations

from collections.abc import AsyncIterator, Awaitable, Callable

from fastapi import Request

from .clips import ClipRepository
from .errors import ApiError
from .pool import Ticket, WorkPool
from .ratelimit import RateLimiter


async def get_repo(request: Request) -> ClipRepository:
    repo: ClipRepository = request.app.state.repo
    return repo


def client_address(request: Request) -> str:
    """The socket peer's address; headers such as X-Forwarded-For are never consulted."""
    return request.client.host if request.client else ""


def rate_limited(bucket: str) -> Callable[[Request], Awaitable[None]]:
    """A dependency that spends one token of `bucket` for the client's address, or answers 429."""

    async def dependency(request: Request) -> None:
        limiter: RateLimiter = request.app.state.limiter
        wait_s = limiter.take(bucket, client_address(request))
        if wait_s is not None:
            raise ApiError("rate_limited", retry_after_s=wait_s)

    return dependency


async def pool_place(request: Request) -> AsyncIterator[Ticket]:
    """A place in the work pool, taken before the body is read (503 `queue_full` at once when there is none);
    given back here only if the route never submitted a job (the pool gives it back when a job ends)."""
    pool: WorkPool = request.app.state.pool
    ticket = pool.admit()
    try:
        yield ticket
    finally:
        if not ticket.submitted:
            ticket.release()
