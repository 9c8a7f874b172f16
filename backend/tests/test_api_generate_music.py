"""POST /api/generate with the spec's optional music (issue 7, amd.core.music): the same clip as amd.generate, the
music moving the tiny model's joints, a bad track refused by the validator with its pointer, and the largest
music the limits allow fitting the JSON body limit."""

from __future__ import annotations

import json
from collections.abc import Iterator

import pytest
from amd.core.beats import click_track
from amd.core.music import analysis_of_track, spec_music_from_analysis
from amd.generate import generate_clip, load_models
from amd_server.spec import validate_spec
from fastapi.testclient import TestClient
from support import LIMITS, assert_problem, errors_of, spec


@pytest.fixture()
def gen_api(make_app) -> Iterator[TestClient]:
    with TestClient(make_app(rate_quota={"generate": 1_000_000})) as c:
        yield c


def _music(seconds: float) -> dict:
    track = click_track(110.0, round(seconds * LIMITS.motion.fps), first_beat_s=0.2)
    return spec_music_from_analysis(analysis_of_track(track), LIMITS.music.model_dump(), title="click.wav")


def _ours(model_dir, music: dict | None) -> dict:
    doc = spec(2, 2.0)
    doc["model"] = model_dir.name
    doc["modes"] = ["F"]
    if music is not None:
        doc["music"] = music
    return doc


def test_generate_with_music_is_amd_generates_clip_and_the_music_moves_it(gen_api, model_dir):
    doc = _ours(model_dir, _music(3.0))  # shorter than the 4 s clip: its last second has no music
    r = gen_api.post("/api/generate", json=doc)
    assert r.status_code == 200, r.text[:300]
    got = r.json()
    assert got["spec"] == doc and got["joints"] == generate_clip(load_models(model_dir), doc)["joints"]
    plain = gen_api.post("/api/generate", json=_ours(model_dir, None)).json()
    moved = max(abs(a - b) for fa, fb in zip(got["joints"], plain["joints"], strict=True)
                for ja, jb in zip(fa, fb, strict=True) for a, b in zip(ja, jb, strict=True))  # fmt: skip
    assert moved > 1e-3


def test_a_bad_track_is_422_with_its_pointer_before_the_model(gen_api, model_dir):
    music = _music(3.0)
    music["onset"][3] = LIMITS.music.onset_levels + 1
    music["beats"] = list(reversed(music["beats"]))
    p = assert_problem(gen_api.post("/api/generate", json=_ours(model_dir, music)), 422, "validation_failed")
    assert errors_of(p) == {("/music/beats/1", "invalid_music"), ("/music/onset/3", "invalid_music")}
    del music["tempo_bpm"]
    p = assert_problem(gen_api.post("/api/generate", json=_ours(model_dir, {**music, "bpm": 1})), 422,
                       "validation_failed")  # fmt: skip
    assert ("/music/tempo_bpm", "schema_violation") in errors_of(p) and ("/music", "schema_violation") in errors_of(p)


def test_the_largest_music_and_timeline_fit_the_json_body_limit():
    m = LIMITS.music
    t = m.time_s.max
    times = [round(t - k * t / m.max_beats, m.time_decimals) for k in range(m.max_beats)][::-1]
    doc = spec(LIMITS.blocks.max, LIMITS.duration_s.min)
    doc["music"] = {
        "title": "\U0001f600" * m.title_max_code_points,
        "tempo_bpm": m.tempo_bpm.max,
        "beats": times,
        "downbeats": times[: m.max_downbeats],
        "onset": [m.onset_levels] * m.onset_max_frames,
    }
    assert validate_spec(doc, LIMITS) == []
    size = len(json.dumps(doc).encode())
    print(f"\nlargest spec with music: {size} bytes of {LIMITS.json_body_bytes}")
    assert size < LIMITS.json_body_bytes
