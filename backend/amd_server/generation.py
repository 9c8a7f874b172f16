"""`POST /api/generate`: the same ONNX files, numpy sampler and timeline contract as `amd generate` and the
studio (amd.generate), run in the work pool.

The spec is checked by the server's own validator first (`spec.validate_spec`, the one the studio's share link
and the clip store use), so nothing invalid reaches the model; then the model version (409 `model_mismatch`);
then the generation, whose own refusals after a valid spec are model-specific: `j_too_long` (a J seam whose
joined blocks pass the model's max frames) and `invalid_spec` (a block length the model cannot represent).
The clip is encoded to JSON in the worker, so a 2 400-frame clip never blocks the event loop. A spec may carry
the track to dance to (`music`, amd.core.music): the validator checks it with the rest, and the generation feeds
its beat signal to every denoiser pass, as the studio does.
"""

from __future__ import annotations

import json
import logging
from typing import Any

from pydantic import BaseModel, Field

from .errors import ApiError

log = logging.getLogger("amd_server")

# GenerationError codes that a valid spec can still meet (the answer is a 422 with that code); any other code
# after our validator passed is a disagreement between the two checks: a bug, answered as 500.
MODEL_REFUSALS = frozenset({"j_too_long", "invalid_spec"})


class Segment(BaseModel):
    prompt: str
    start: int = Field(description="first frame")
    end: int = Field(description="frame after the last")
    understanding: dict[str, Any] | None = Field(default=None, description="what the model makes of the prompt")


class Timings(BaseModel):
    total_s: float
    per_segment_s: list[float]


class GeneratedClip(BaseModel):
    """The clip of a spec: joints (metres, SMPL order) and features per frame at 20 fps, and its segments."""

    fps: int
    joints: list[list[list[float]]] = Field(description="frames x 22 joints x 3")
    features: list[list[float]] = Field(description="frames x 263, un-normalised")
    segments: list[Segment]
    spec: dict[str, Any]
    timings: Timings


class Generator:
    """The loaded models (ONNX sessions, text encoder), once per server."""

    def __init__(self, model_dir: Any, threads: int = 1) -> None:
        from amd.generate import load_models

        self.models = load_models(model_dir, threads=threads)
        self.version: str = self.models.version

    def generate_json(self, spec: dict) -> bytes:
        """The clip as JSON bytes; ApiError for the refusals a valid spec can still meet."""
        from amd.generate import GenerationError, generate_clip

        try:
            clip = generate_clip(self.models, spec)
        except GenerationError as e:
            if e.code in MODEL_REFUSALS:
                raise ApiError(e.code) from e
            log.error("generation refused a spec the validator accepted: %s", e.code)
            raise
        return json.dumps(clip, separators=(",", ":"), allow_nan=False).encode()
