"""The bounded work pool for generation and music analysis (RELIABILITY.md `pool`, L3, L7, U11).

P workers (threads: onnxruntime and the analysis child's pipe release the GIL) and room for `queue` more
jobs waiting. Admission happens before the request body is read and costs nothing but a counter, so when all
P + queue places are taken the answer is 503 `queue_full` with Retry-After at once, and a flood never holds
memory for bodies it will refuse. A place is given back when its job has finished in the worker (not when
the request ends: a client that hangs up does not free a worker that is still busy for it), or at the end
of a request that never submitted one (a validation error).

Workers run at a lower CPU priority (nice WORKER_NICE, per thread: Linux schedules threads as tasks), so on a
machine with as many cores as workers the event loop still gets the CPU at once when a request arrives:
health, clip reads and 503 rejections stay fast while every worker computes (L7).

Shutdown: `begin_shutdown` (called on SIGTERM) refuses new admissions with 503 `shutting_down`; jobs
already admitted run to the end, and `shutdown` waits for them.
"""

from __future__ import annotations

import asyncio
import math
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, TypeVar

from .errors import ApiError

T = TypeVar("T")
_EWMA = 0.25  # weight of the newest job in the running mean of job durations, for Retry-After
WORKER_NICE = 10


def _lower_priority() -> None:
    """Thread initializer: this worker thread only (threads are tasks to Linux) yields to the event loop."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), WORKER_NICE)
    except (AttributeError, OSError):  # not Linux, or not permitted: correct, only less responsive
        pass


class Ticket:
    """One admitted place in the pool; released exactly once."""

    def __init__(self, pool: WorkPool) -> None:
        self._pool = pool
        self._released = False
        self.submitted = False

    def release(self) -> None:
        if not self._released:
            self._released = True
            self._pool._release()


class WorkPool:
    def __init__(self, workers: int, queue: int) -> None:
        if workers < 1 or queue < 0:
            raise ValueError(f"pool needs >= 1 worker and a queue >= 0, got {workers} and {queue}")
        self.workers = workers
        self.capacity = workers + queue
        self._executor = ThreadPoolExecutor(
            max_workers=workers, thread_name_prefix="amd-work", initializer=_lower_priority
        )
        self._lock = threading.Lock()
        self._admitted = 0
        self._closing = False
        self._mean_job_s = 1.0

    @property
    def admitted(self) -> int:
        return self._admitted

    def admit(self) -> Ticket:
        """A place for one job, or ApiError 503 (`queue_full`, `shutting_down`) at once."""
        with self._lock:
            if self._closing:
                raise ApiError("shutting_down", retry_after_s=self._retry_after_s())
            if self._admitted >= self.capacity:
                raise ApiError("queue_full", retry_after_s=self._retry_after_s())
            self._admitted += 1
        return Ticket(self)

    def _retry_after_s(self) -> int:
        # the time for the jobs ahead to drain through the workers, at the recent mean job duration
        return max(1, math.ceil(self._mean_job_s * self.capacity / self.workers))

    def _release(self) -> None:
        with self._lock:
            self._admitted -= 1

    async def run(self, ticket: Ticket, fn: Callable[..., T], *args: Any) -> T:
        """Runs fn(*args) on a worker; the ticket's place is given back when the job itself has finished."""
        ticket.submitted = True

        def job() -> T:
            t0 = time.monotonic()
            try:
                return fn(*args)
            finally:
                took = time.monotonic() - t0
                with self._lock:
                    self._mean_job_s += _EWMA * (took - self._mean_job_s)

        try:
            future: Future[T] = self._executor.submit(job)
        except RuntimeError:  # the executor is already shut down
            ticket.release()
            raise ApiError("shutting_down", retry_after_s=1) from None
        future.add_done_callback(lambda _: ticket.release())
        return await asyncio.wrap_future(future)

    def begin_shutdown(self) -> None:
        with self._lock:
            self._closing = True

    def shutdown(self) -> None:
        """Refuses new work and waits for every admitted job to finish."""
        self.begin_shutdown()
        self._executor.shutdown(wait=True)
