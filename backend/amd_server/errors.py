"""The error contract (RELIABILITY.md section 3): every non-2xx answer is RFC 9457 problem+json.

Each problem has a stable `code`; `type` is `/problems/<code>`; `title` and `detail` are fixed texts per
code (they may state a limit, never the input); `request_id` is the server's id of the request; a
`validation_failed` problem lists `errors[]` of `{pointer, code}`. FastAPI's default 422 (which echoes the
input) and Starlette's plain-text 404/405 are replaced here, and no handler ever formats request data into
a response.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from fastapi import FastAPI, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from .limits import Limits

PROBLEM_MEDIA_TYPE = "application/problem+json"
REQUEST_ID_SCOPE_KEY = "amd.request_id"

# The codes of `errors[]` items in a 422 `validation_failed` (RELIABILITY.md section 2).
ItemCode = Literal[
    "schema_violation",
    "prompt_empty",
    "prompt_too_long",
    "prompt_control_char",
    "empty_timeline",
    "too_many_blocks",
    "duration_out_of_range",
    "duration_off_step",
    "seed_out_of_range",
    "unknown_mode",
    "total_too_long",
    "invalid_motion",
    "invalid_music",
]


@dataclass(frozen=True)
class Violation:
    """One reason a body was refused: an RFC 6901 pointer into the body and a stable code, never the value."""

    pointer: str
    code: ItemCode

    def as_json(self) -> dict[str, str]:
        return {"pointer": self.pointer, "code": self.code}


@dataclass(frozen=True)
class ProblemText:
    status: int
    title: str
    detail: str


def problem_texts(limits: Limits) -> dict[str, ProblemText]:
    """Every problem code with its status and fixed texts; the limits come from limits.json."""
    kib = 1024
    mib = kib * kib
    clip_id = limits.clip_id
    return {
        "validation_failed": ProblemText(
            422,
            "The body does not satisfy the contract",
            "See errors[] for the member at fault and its code; GET /api/limits lists every limit.",
        ),
        "invalid_json": ProblemText(
            400,
            "The body is not valid JSON",
            "Send strict UTF-8 JSON: no NaN or Infinity, no duplicate member names, "
            f"at most {limits.json_max_depth} levels of nesting.",
        ),
        "body_too_large": ProblemText(
            413,
            "The body is too large",
            f"JSON requests may have at most {limits.json_body_bytes // kib} KiB, clips "
            f"{limits.clip_body_bytes // mib} MiB, audio uploads {limits.audio_upload_bytes // mib} MiB.",
        ),
        "unsupported_media": ProblemText(
            415,
            "Unsupported media type",
            "JSON endpoints accept only Content-Type application/json (UTF-8). Music uploads are raw bytes "
            "(application/octet-stream or audio/*): WAV (PCM 16/24/32-bit or float), FLAC, Ogg (Vorbis, Opus) or "
            f"MP3, {limits.audio_formats.channels.min}-{limits.audio_formats.channels.max} channels, "
            f"{limits.audio_formats.sample_rate_hz.min // 1000}-{limits.audio_formats.sample_rate_hz.max // 1000} "
            "kHz, recognised from the bytes.",
        ),
        "rate_limited": ProblemText(
            429,
            "Too many requests from this address",
            "Wait the number of seconds in the Retry-After header, then try again.",
        ),
        "invalid_id": ProblemText(
            400,
            "Not a clip id",
            f"A clip id is {clip_id.length} base64url characters ({8 * clip_id.bytes} random bits), "
            f"the last one of {', '.join(clip_id.last_chars)}.",
        ),
        "clip_not_found": ProblemText(404, "No such clip", "No clip is stored under this id."),
        "audio_too_long": ProblemText(
            422, "The track is too long", f"Tracks may decode to at most {limits.audio_decoded_s} seconds."
        ),
        "decode_failed": ProblemText(
            422, "The track could not be decoded", "The file is damaged or not what it claims."
        ),
        "decode_timeout": ProblemText(
            422, "Decoding took too long", f"Decoding and analysis may take at most {limits.decode.deadline_s} seconds."
        ),
        "not_found": ProblemText(404, "Not found", "Nothing is served at this path."),
        "method_not_allowed": ProblemText(
            405, "Method not allowed", "This path does not accept this method; see the Allow header."
        ),
        "bad_request": ProblemText(400, "Bad request", "The request could not be read."),
        "model_mismatch": ProblemText(
            409, "Another model version", "The spec names a model version other than the one this server runs."
        ),
        "j_too_long": ProblemText(
            422,
            "A joined seam is too long for the model",
            "A J seam generates its blocks as one; their durations together pass the model's maximum length "
            "(GET /api/models: manifest.denoiser.max_frames). Shorten them or use another mode.",
        ),
        "invalid_spec": ProblemText(
            422, "The model cannot generate this timeline", "A block's length does not fit the model's frame grid."
        ),
        "queue_full": ProblemText(
            503, "The server is busy", "Every worker is busy and the queue is full; retry after Retry-After seconds."
        ),
        "storage_unavailable": ProblemText(
            503, "Storage unavailable", "The clip store cannot be used right now; retry after Retry-After seconds."
        ),
        "shutting_down": ProblemText(503, "Shutting down", "The server is stopping; retry after Retry-After seconds."),
        "internal": ProblemText(500, "Internal error", "The server failed; the request id identifies it in the log."),
    }


class ApiError(Exception):
    """Raised anywhere below a route; turned into its problem response by the handler below."""

    def __init__(
        self, code: str, *, errors: Sequence[Violation] = (), retry_after_s: int | None = None, allow: str = ""
    ) -> None:
        super().__init__(code)
        self.code = code
        self.errors = tuple(errors)
        self.retry_after_s = retry_after_s
        self.allow = allow


class ErrorItem(BaseModel):
    pointer: str = Field(description="RFC 6901 pointer into the body; an unknown member is reported at its parent")
    code: ItemCode


class Problem(BaseModel):
    """RFC 9457 problem details, as every non-2xx response carries them."""

    type: str = Field(description="/problems/<code>")
    title: str
    detail: str
    status: int
    code: str
    request_id: str
    errors: list[ErrorItem] = Field(default_factory=list, description="only (and always) for validation_failed")


# The statuses under which a problem comes with Retry-After (RELIABILITY.md section 3).
RETRY_STATUSES = frozenset({status.HTTP_429_TOO_MANY_REQUESTS, status.HTTP_503_SERVICE_UNAVAILABLE})
DEFAULT_RETRY_AFTER_S = 1


def problem_body(
    texts: Mapping[str, ProblemText], code: str, request_id: str, errors: Sequence[Violation] = ()
) -> dict:
    text = texts[code]
    body: dict[str, Any] = {
        "type": f"/problems/{code}",
        "title": text.title,
        "detail": text.detail,
        "status": text.status,
        "code": code,
        "request_id": request_id,
    }
    if code == "validation_failed":
        body["errors"] = [e.as_json() for e in errors]
    return body


def problem_response(
    texts: Mapping[str, ProblemText],
    code: str,
    request_id: str,
    *,
    errors: Sequence[Violation] = (),
    retry_after_s: int | None = None,
    allow: str = "",
) -> JSONResponse:
    text = texts[code]
    headers: dict[str, str] = {}
    if text.status in RETRY_STATUSES:
        headers["Retry-After"] = str(max(DEFAULT_RETRY_AFTER_S, retry_after_s or DEFAULT_RETRY_AFTER_S))
    if allow:
        headers["Allow"] = allow
    return JSONResponse(
        problem_body(texts, code, request_id, errors),
        status_code=text.status,
        headers=headers,
        media_type=PROBLEM_MEDIA_TYPE,
    )


def request_id_of(request: Request) -> str:
    return str(request.scope.get(REQUEST_ID_SCOPE_KEY, ""))


_STARLETTE_CODES = {
    status.HTTP_404_NOT_FOUND: "not_found",
    status.HTTP_405_METHOD_NOT_ALLOWED: "method_not_allowed",
    status.HTTP_413_CONTENT_TOO_LARGE: "body_too_large",
    status.HTTP_415_UNSUPPORTED_MEDIA_TYPE: "unsupported_media",
    status.HTTP_429_TOO_MANY_REQUESTS: "rate_limited",
    status.HTTP_503_SERVICE_UNAVAILABLE: "shutting_down",
}


def install_error_handlers(app: FastAPI, limits: Limits) -> dict[str, ProblemText]:
    texts = problem_texts(limits)

    async def on_api_error(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, ApiError)
        return problem_response(
            texts, exc.code, request_id_of(request), errors=exc.errors, retry_after_s=exc.retry_after_s, allow=exc.allow
        )

    async def on_http_exception(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StarletteHTTPException)
        code = _STARLETTE_CODES.get(exc.status_code, "bad_request" if exc.status_code < 500 else "internal")
        allow = (exc.headers or {}).get("Allow", "")
        return problem_response(texts, code, request_id_of(request), allow=allow)

    async def on_request_validation(request: Request, exc: Exception) -> JSONResponse:
        # FastAPI's own 422 lists the offending input; ours names only where it was.
        return problem_response(
            texts, "validation_failed", request_id_of(request), errors=[Violation("", "schema_violation")]
        )

    app.add_exception_handler(ApiError, on_api_error)
    app.add_exception_handler(StarletteHTTPException, on_http_exception)
    app.add_exception_handler(RequestValidationError, on_request_validation)
    return texts


def internal_error_body(texts: Mapping[str, ProblemText], request_id: str) -> bytes:
    return json.dumps(problem_body(texts, "internal", request_id)).encode()


def problem_responses(texts: Mapping[str, ProblemText], *codes: str) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses` entries for these problem codes, grouped by status, each code named."""
    by_status: dict[int, list[str]] = {}
    for code in codes:
        by_status.setdefault(texts[code].status, []).append(code)
    return {
        s: {"model": Problem, "description": "Problem: " + ", ".join(f"`{c}`" for c in cs)}
        for s, cs in sorted(by_status.items())
    }
