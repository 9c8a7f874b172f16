"""The API routes: thin, each a few lines over the validator, the store and the shared dependencies.

No `from __future__ import annotations` here: FastAPI reads the `Annotated[..., Depends(...)]` parameters at
definition time, and some name dependencies local to `build_router`.
"""

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

from fastapi import APIRouter, Depends, Request, Response, status
from fastapi.responses import FileResponse, HTMLResponse
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool
from starlette.convertors import Convertor, register_url_convertor

from .body import JSON_MEDIA_TYPE, JsonBody, json_body
from .clips import ClipRepository, StorageUnavailable
from .deps import get_repo, pool_place, rate_limited
from .errors import ApiError, ProblemText, problem_responses
from .generation import GeneratedClip, Generator
from .ids import ClipIdFormat
from .limits import Limits
from .model_files import IMMUTABLE, ModelFiles
from .music import AUDIO_MEDIA_TYPES, MusicAnalysis, MusicAnalyzer, read_upload, require_audio
from .pool import Ticket, WorkPool
from .spec import SpecModels, validate_clip, validate_spec

T = TypeVar("T")
STORAGE_RETRY_AFTER_S = 1


class _AnyText(Convertor[str]):
    """The whole rest of the path, line feeds included: Starlette's `path` stops before a trailing one
    (its `.*` and `$`), which would let `<id>%0A` reach the store as `<id>`."""

    regex = r"[\s\S]*"

    def convert(self, value: str) -> str:
        return value

    def to_string(self, value: str) -> str:
        return value


register_url_convertor("anytext", _AnyText())


class Health(BaseModel):
    status: Literal["ok"]


class ClipCreated(BaseModel):
    id: str
    url: str


class ModelFile(BaseModel):
    url: str
    bytes: int
    sha384: str = Field(description="Subresource Integrity form: sha384-<base64>")


class ModelInfo(BaseModel):
    """The model version this server runs: its manifest as exported, and where each file is served."""

    version: str
    manifest: dict[str, Any]
    files: dict[str, ModelFile] = Field(
        description="denoiser.onnx, duration.onnx, stats.json, skeleton.json, text_encoder.onnx, tokenizer.json"
    )


async def _in_store(fn: Callable[..., T], *args: object) -> T:
    try:
        return await run_in_threadpool(fn, *args)
    except StorageUnavailable as e:
        raise ApiError("storage_unavailable", retry_after_s=STORAGE_RETRY_AFTER_S) from e


def build_router(
    limits: Limits,
    texts: Mapping[str, ProblemText],
    index_html: Path,
    test_hooks: bool,
) -> APIRouter:
    models = SpecModels(limits)
    id_format = ClipIdFormat(limits.clip_id)
    clip_body = json_body(limits.clip_body_bytes, limits.json_max_depth)
    spec_body = json_body(limits.json_body_bytes, limits.json_max_depth)
    router = APIRouter()

    def problems(*codes: str) -> dict[int | str, dict]:
        return problem_responses(texts, *codes, "internal")

    @router.get("/api/health", responses=problems())
    async def health() -> Health:
        return Health(status="ok")

    @router.get("/api/limits", responses=problems())
    async def get_limits() -> Limits:
        """Every limit, as in `limits.json`: the studio validates with the same numbers."""
        return limits

    @router.get("/api/models", responses=problems())
    async def get_models(request: Request) -> ModelInfo:
        """The loaded model: the studio fetches each file from its url and checks it against its sha384."""
        model: ModelFiles = request.app.state.model
        return ModelInfo(version=model.version, manifest=model.manifest, files=model.listing)  # type: ignore[arg-type]

    @router.get(
        "/models/{version}/{name}",
        response_class=Response,
        responses={
            status.HTTP_200_OK: {
                "description": "A file of the loaded version (or `text`: the text encoder and its tokenizer)",
                "content": {"application/octet-stream": {}, JSON_MEDIA_TYPE: {}},
            },
            **problems("not_found"),
        },
    )
    async def model_file(version: str, name: str, request: Request) -> Response:
        """Served from memory, the bytes whose hashes were checked at start; a lookup, never a path on disk."""
        model: ModelFiles = request.app.state.model
        served = model.files.get(f"/models/{version}/{name}")
        if served is None:
            raise ApiError("not_found")
        return Response(served.data, media_type=served.media_type, headers={"Cache-Control": IMMUTABLE})

    @router.post(
        "/api/clips",
        status_code=status.HTTP_201_CREATED,
        responses=problems(
            "invalid_json",
            "body_too_large",
            "unsupported_media",
            "validation_failed",
            "rate_limited",
            "storage_unavailable",
        ),
        openapi_extra={
            "requestBody": {
                "required": True,
                "content": {JSON_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Clip"}}},
            }
        },
    )
    async def create_clip(
        _: Annotated[None, Depends(rate_limited("clip_write"))],
        body: Annotated[JsonBody, Depends(clip_body)],
        repo: Annotated[ClipRepository, Depends(get_repo)],
    ) -> ClipCreated:
        """Stores a clip (spec and motion); answers only once it is durable on disk."""
        violations = await run_in_threadpool(validate_clip, body.doc, limits)
        if violations:
            raise ApiError("validation_failed", errors=violations)
        clip_id = await _in_store(repo.add, body.raw)
        return ClipCreated(id=clip_id, url=f"/c/{clip_id}")

    @router.get(
        "/api/clips/{clip_id:anytext}",
        response_class=Response,
        responses={
            status.HTTP_200_OK: {"model": models.Clip, "description": "The clip, byte for byte as it was stored"},
            **problems("invalid_id", "clip_not_found", "rate_limited", "storage_unavailable"),
        },
    )
    async def read_clip(
        clip_id: str,
        _: Annotated[None, Depends(rate_limited("clip_read"))],
        repo: Annotated[ClipRepository, Depends(get_repo)],
    ) -> Response:
        if not id_format.matches(clip_id):
            raise ApiError("invalid_id")  # before, and instead of, any query
        stored = await _in_store(repo.get, clip_id)
        if stored is None:
            raise ApiError("clip_not_found")
        return Response(stored, media_type=JSON_MEDIA_TYPE)

    @router.get(
        "/c/{clip_id:anytext}",
        response_class=HTMLResponse,
        responses={
            status.HTTP_200_OK: {"description": "The studio, which then loads the clip"},
            **problems("invalid_id"),
        },
    )
    async def clip_page(clip_id: str) -> FileResponse:
        """The studio page for a short link; the id's format is checked, the store is not asked."""
        if not id_format.matches(clip_id):
            raise ApiError("invalid_id")
        return FileResponse(index_html, media_type="text/html")

    @router.post(
        "/api/generate",
        response_class=Response,
        responses={
            status.HTTP_200_OK: {"model": GeneratedClip, "description": "The clip of the spec"},
            **problems(
                "bad_request",
                "invalid_json",
                "body_too_large",
                "unsupported_media",
                "validation_failed",
                "model_mismatch",
                "j_too_long",
                "invalid_spec",
                "rate_limited",
                "queue_full",
                "shutting_down",
            ),
        },
        openapi_extra={
            "requestBody": {
                "required": True,
                "content": {JSON_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Spec"}}},
            }
        },
    )
    async def generate(
        _: Annotated[None, Depends(rate_limited("generate"))],
        place: Annotated[Ticket, Depends(pool_place)],
        body: Annotated[JsonBody, Depends(spec_body)],
        request: Request,
    ) -> Response:
        """Generates the clip of a timeline spec with the loaded model: the same clip as the studio's."""
        violations = await run_in_threadpool(validate_spec, body.doc, limits)
        if violations:
            raise ApiError("validation_failed", errors=violations)
        generator: Generator = request.app.state.generator
        if body.doc["model"] != generator.version:
            raise ApiError("model_mismatch")
        pool: WorkPool = request.app.state.pool
        return Response(await pool.run(place, generator.generate_json, body.doc), media_type=JSON_MEDIA_TYPE)

    @router.post(
        "/api/music/analyze",
        responses=problems(
            "bad_request",
            "body_too_large",
            "unsupported_media",
            "audio_too_long",
            "decode_failed",
            "decode_timeout",
            "rate_limited",
            "queue_full",
            "shutting_down",
        ),
        openapi_extra={
            "requestBody": {
                "required": True,
                "description": "The track's bytes as they are (no multipart): WAV, FLAC, Ogg or MP3",
                "content": {
                    media: {"schema": {"type": "string", "format": "binary"}}
                    for media in (*AUDIO_MEDIA_TYPES, "audio/*")
                },
            }
        },
    )
    async def analyze_music(
        request: Request,
        _: Annotated[None, Depends(rate_limited("analyze"))],
        __: Annotated[None, Depends(require_audio)],
        place: Annotated[Ticket, Depends(pool_place)],
    ) -> MusicAnalysis:
        """Tempo, beat and downbeat times and onset strength at the motion's frame rate, from an uploaded track."""
        data, container = await read_upload(request, limits.audio_upload_bytes, test_hooks)
        music: MusicAnalyzer = request.app.state.music
        pool: WorkPool = request.app.state.pool
        return MusicAnalysis.model_validate(await pool.run(place, music.analyze, data, container))

    return router
