"""Clip ids: 128 bits from `secrets`, base64url without padding (RELIABILITY.md promise 4, S4).

With 16 bytes the 22nd character carries only 2 bits, so it is one of A, Q, g, w; anything else is not an id
and is refused before the store is asked.
"""

from __future__ import annotations

import base64
import re
import secrets

from .limits import ClipIdLimits


def new_clip_id(rule: ClipIdLimits) -> str:
    return base64.urlsafe_b64encode(secrets.token_bytes(rule.bytes)).rstrip(b"=").decode("ascii")


class ClipIdFormat:
    def __init__(self, rule: ClipIdLimits) -> None:
        body = rule.length - 1
        self._pattern = re.compile(f"[A-Za-z0-9_-]{{{body}}}[{re.escape(rule.last_chars)}]")

    def matches(self, candidate: str) -> bool:
        return self._pattern.fullmatch(candidate) is not None
