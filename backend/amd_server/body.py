"""Reading a JSON body: media type first, then bytes counted while reading, then strict parsing.

The order matters for promise 2 (fast 4xx, nothing stored): a wrong media type is refused before a byte is
read, a declared Content-Length over the limit before a byte is read, and a body that grows past the limit
(chunked, or a Content-Length that lies) as soon as the count passes it, so at most the limit plus one
chunk is ever held.
"""

from __future__ import annotations

import json
import re
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from fastapi import Request
from starlette.concurrency import run_in_threadpool
from starlette.requests import ClientDisconnect

from .errors import ApiError

JSON_MEDIA_TYPE = "application/json"
UTF8_CHARSETS = frozenset({"utf-8", "utf8"})

# A JSON string (valid JSON only; on invalid JSON the parser refuses the body anyway), unrolled so it scans
# in linear time.
_JSON_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)
_DEPTH_STEP = np.zeros(256, dtype=np.int32)
_DEPTH_STEP[[ord("["), ord("{")]] = 1
_DEPTH_STEP[[ord("]"), ord("}")]] = -1


@dataclass(frozen=True)
class JsonBody:
    raw: bytes
    doc: Any


def require_json(request: Request) -> None:
    media_type, _, params = request.headers.get("content-type", "").partition(";")
    if media_type.strip().lower() != JSON_MEDIA_TYPE:
        raise ApiError("unsupported_media")
    for param in params.split(";"):
        name, _, value = param.partition("=")
        if name.strip().lower() == "charset" and value.strip().strip('"').lower() not in UTF8_CHARSETS:
            raise ApiError("unsupported_media")


async def read_limited(request: Request, limit: int) -> bytes:
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > limit:
        raise ApiError("body_too_large")
    chunks: list[bytes] = []
    size = 0
    try:
        async for chunk in request.stream():
            size += len(chunk)
            if size > limit:
                raise ApiError("body_too_large")
            chunks.append(chunk)
    except ClientDisconnect as e:
        raise ApiError("bad_request") from e
    return b"".join(chunks)


def nesting_depth(text: str) -> int:
    """The deepest nesting of arrays and objects, counted without the recursion a parser would need."""
    outside_strings = _JSON_STRING.sub("", text).encode("utf-8", "surrogatepass")
    if not outside_strings:
        return 0
    steps = _DEPTH_STEP[np.frombuffer(outside_strings, dtype=np.uint8)]
    return int(np.cumsum(steps).max())


def _refuse_constant(name: str) -> Any:
    raise ValueError("NaN and Infinity are not JSON")


def _refuse_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    doc = dict(pairs)
    if len(doc) != len(pairs):
        raise ValueError("duplicate member name")  # parsers disagree on which one wins
    return doc


def parse_json(raw: bytes, max_depth: int) -> Any:
    """Strict JSON: UTF-8 without BOM, no NaN/Infinity, no duplicate names, nesting at most `max_depth`."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ApiError("invalid_json") from e
    if nesting_depth(text) > max_depth:
        raise ApiError("invalid_json")
    try:
        return json.loads(text, parse_constant=_refuse_constant, object_pairs_hook=_refuse_duplicates)
    except (ValueError, RecursionError) as e:  # JSONDecodeError is a ValueError, as is a 5000-digit integer
        raise ApiError("invalid_json") from e


def json_body(limit: int, max_depth: int) -> Callable[[Request], Awaitable[JsonBody]]:
    """A dependency: the request's JSON body, at most `limit` bytes, parsed off the event loop."""

    async def dependency(request: Request) -> JsonBody:
        require_json(request)
        raw = await read_limited(request, limit)
        doc = await run_in_threadpool(parse_json, raw, max_depth)
        return JsonBody(raw, doc)

    return dependency
