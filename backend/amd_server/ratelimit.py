"""Token buckets per socket address (RELIABILITY.md `rate_per_ip`).

A bucket holds one window's quota and refills continuously at quota per window. The address is the
socket's peer: `X-Forwarded-For` is never read (and `amd_server.server` runs uvicorn without its proxy
header rewrite). The table of addresses is bounded: past `max_addresses` the least recently seen one is
forgotten, which only ever makes a limit more lenient, never the server's memory unbounded.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping


class RateLimiter:
    def __init__(
        self,
        quota: Mapping[str, int],
        window_s: float,
        max_addresses: int,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._quota = dict(quota)
        self._window_s = window_s
        self._max = max_addresses
        self._clock = clock
        self._buckets: OrderedDict[tuple[str, str], tuple[float, float]] = OrderedDict()
        self._lock = threading.Lock()

    def take(self, bucket: str, address: str) -> int | None:
        """Takes one token; None when allowed, else the whole seconds until a token is back (>= 1)."""
        capacity = self._quota[bucket]
        rate = capacity / self._window_s
        now = self._clock()
        key = (bucket, address)
        with self._lock:
            tokens, last = self._buckets.pop(key, (float(capacity), now))
            tokens = min(float(capacity), tokens + (now - last) * rate)
            allowed = tokens >= 1.0
            if allowed:
                tokens -= 1.0
            self._buckets[key] = (tokens, now)
            while len(self._buckets) > self._max:
                self._buckets.popitem(last=False)
        if allowed:
            return None
        return max(1, math.ceil((1.0 - tokens) / rate))
