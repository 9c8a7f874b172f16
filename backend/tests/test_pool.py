"""The bounded work pool: P workers, P x 8 queued, 503 at once past that, places held until the job ends."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest
from amd_server.errors import ApiError
from amd_server.pool import WorkPool
from support import LIMITS


def test_pool_in_the_app_is_P_workers_and_8P_queued(app):
    pool = app.state.pool
    import os

    p = LIMITS.pool.workers_per_cpu * len(os.sched_getaffinity(0))
    assert pool.workers == p and pool.capacity == p + p * LIMITS.pool.queue_per_worker


def test_admission_past_capacity_is_queue_full_at_once_with_retry_after():
    pool = WorkPool(2, 3)
    tickets = [pool.admit() for _ in range(5)]
    t0 = time.perf_counter()
    with pytest.raises(ApiError) as e:
        pool.admit()
    assert time.perf_counter() - t0 < 0.01
    assert e.value.code == "queue_full" and e.value.retry_after_s is not None and e.value.retry_after_s >= 1
    tickets[0].release()
    tickets[0].release()  # once only
    assert pool.admitted == 4
    pool.admit()
    with pytest.raises(ApiError):
        pool.admit()


def test_a_place_is_held_until_the_job_ends_even_if_the_caller_gave_up():
    pool = WorkPool(1, 0)
    gate = threading.Event()

    async def main() -> None:
        ticket = pool.admit()
        task = asyncio.ensure_future(pool.run(ticket, gate.wait, 5))
        await asyncio.sleep(0.05)
        task.cancel()  # the client hung up; the worker is still busy for it
        await asyncio.sleep(0.05)
        with pytest.raises(ApiError):
            pool.admit()
        gate.set()
        for _ in range(100):
            if pool.admitted == 0:
                return
            await asyncio.sleep(0.01)
        raise AssertionError("place not given back after the job ended")

    asyncio.run(main())


def test_shutdown_refuses_new_work_and_finishes_admitted_jobs():
    pool = WorkPool(2, 4)
    done: list[int] = []

    def job(i: int) -> int:
        time.sleep(0.1)
        done.append(i)
        return i

    async def main() -> list[int]:
        tickets = [pool.admit() for _ in range(6)]
        futures = [asyncio.ensure_future(pool.run(t, job, i)) for i, t in enumerate(tickets)]
        await asyncio.sleep(0.01)
        pool.begin_shutdown()
        with pytest.raises(ApiError) as e:
            pool.admit()
        assert e.value.code == "shutting_down"
        return list(await asyncio.gather(*futures))

    assert asyncio.run(main()) == list(range(6))
    pool.shutdown()
    assert sorted(done) == list(range(6))
