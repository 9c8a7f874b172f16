"""Every limit of RELIABILITY.md section 2, read from `limits.json` at the repository root.

The file is the one place the numbers live: the studio's validator, the OpenAPI schema and the tests read
the same file, so no limit is written as a literal in Python. The model below only checks the file's shape
(strict types, no unknown keys), so a typo in the file stops the server at start instead of loosening a
limit silently.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field


class _Strict(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)


class PromptLimits(_Strict):
    min_code_points: int = Field(description="after trimming leading/trailing Unicode Zs")
    max_code_points: int


class CountRange(_Strict):
    min: int
    max: int


class DurationLimits(_Strict):
    min: float
    max: float
    step: float
    step_tolerance: float = Field(description="|d/step - round(d/step)| <= step_tolerance")


class TotalLimits(_Strict):
    max: int


class MotionLimits(_Strict):
    joints: int
    coords: int
    fps: int
    max_frames: int
    precision_m: float = Field(description="the studio rounds joint positions to this before sending")


class FragmentLimits(_Strict):
    encoded: int
    decoded: int


class AudioFormats(_Strict):
    codecs: dict[str, list[str]]
    channels: CountRange
    sample_rate_hz: CountRange


class DecodeLimits(_Strict):
    deadline_s: int
    address_space_bytes: int
    threads: int


class PoolLimits(_Strict):
    workers_per_cpu: int
    queue_per_worker: int


class RateLimits(_Strict):
    window_s: int
    quota: dict[str, int] = Field(description="requests per window and bucket size, per socket address")


class ClipIdLimits(_Strict):
    bytes: int
    length: int
    last_chars: str


class TimeRange(_Strict):
    min: float
    max: float


class MusicLimits(_Strict):
    """The spec's optional `music` (the track's analysis, issue 7): amd.core.music reads these."""

    title_max_code_points: int = Field(description="code points, no control characters")
    tempo_bpm: TimeRange
    time_s: TimeRange = Field(description="beat and downbeat times, seconds from the clip's start")
    max_beats: int
    max_downbeats: int
    onset_fps: int
    onset_max_frames: int
    onset_levels: int = Field(description="Q: the accent is quantised to the integers 0..Q")
    time_decimals: int = Field(description="beat times are rounded to 10^-time_decimals s")


class Limits(_Strict):
    source: str
    prompt: PromptLimits
    blocks: CountRange
    duration_s: DurationLimits
    seed: CountRange
    modes: list[str]
    total_motion_s: TotalLimits
    motion: MotionLimits
    json_body_bytes: int
    json_max_depth: int
    clip_body_bytes: int
    share_fragment_bytes: FragmentLimits
    audio_upload_bytes: int
    audio_formats: AudioFormats
    audio_decoded_s: int
    decode: DecodeLimits
    pool: PoolLimits
    rate_per_ip: RateLimits
    clip_id: ClipIdLimits
    music: MusicLimits

    @property
    def steps_per_second(self) -> int:
        """Durations are whole multiples of the step: 5 steps per second for a 0.2 s step."""
        return round(1 / self.duration_s.step)


def load_limits(path: Path) -> Limits:
    """The limits file, checked; a missing or malformed file is an error naming the file."""
    try:
        return Limits.model_validate_json(path.read_bytes())
    except OSError as e:
        raise FileNotFoundError(f"limits file {path} cannot be read: {e.strerror}") from e
    except ValueError as e:
        raise ValueError(f"limits file {path} is malformed: {e}") from e
