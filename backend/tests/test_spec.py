"""The spec validator against testdata/spec_vectors.json (V1-V5, M1: the optional music), and the limits living in
one file (V7)."""

from __future__ import annotations

import ast
import json
import sys
import unicodedata
from pathlib import Path

import pytest
from amd_server import spec as spec_module
from amd_server.limits import load_limits
from amd_server.settings import REPO_ROOT
from amd_server.spec import ZS, validate_spec
from amd_server.spec_cases import spec_vectors_text
from fastapi.testclient import TestClient
from support import JSON, LIMITS, VECTORS, assert_problem, clip, errors_of, expected, spec

SERVER_SOURCES = sorted((REPO_ROOT / "backend" / "amd_server").glob("*.py"))


def _cases(test_id: str) -> list[dict]:
    return [c for c in VECTORS["spec_cases"] if c["id"] == test_id]


def _case_ids(cases: list[dict]) -> list[str]:
    return [f"{c['id']} {c['name']}"[:80] for c in cases]


@pytest.mark.parametrize("test_id", ["V1", "V2", "V3", "V4", "V5", "M1"])
def test_vectors_cover_each_test_id_with_valid_and_invalid_specs(test_id):
    cases = _cases(test_id)
    assert any(c["errors"] for c in cases)
    assert any(not c["errors"] for c in cases) or test_id == "V1"


def _run(case: dict) -> None:
    got = {(v.pointer, v.code) for v in validate_spec(case["spec"], LIMITS)}
    assert got == expected(case), case["name"]


@pytest.mark.parametrize("case", _cases("V1"), ids=_case_ids(_cases("V1")))
def test_V1_structure_vectors(case):
    _run(case)


@pytest.mark.parametrize("case", _cases("V2"), ids=_case_ids(_cases("V2")))
def test_V2_prompt_vectors(case):
    _run(case)


@pytest.mark.parametrize("case", _cases("V3"), ids=_case_ids(_cases("V3")))
def test_V3_block_count_total_and_mode_count_vectors(case):
    _run(case)


@pytest.mark.parametrize("case", _cases("V4"), ids=_case_ids(_cases("V4")))
def test_V4_duration_vectors(case):
    _run(case)


@pytest.mark.parametrize("case", _cases("V5"), ids=_case_ids(_cases("V5")))
def test_V5_seed_and_mode_vectors(case):
    _run(case)


@pytest.mark.parametrize("case", _cases("M1"), ids=_case_ids(_cases("M1")))
def test_M1_music_vectors(case):
    _run(case)


def test_M1_every_music_limit_has_a_boundary_vector():
    m = LIMITS.music
    names = " | ".join(c["name"] for c in _cases("M1"))
    for needle in (
        f"{m.max_beats} beats",
        f"{m.max_beats + 1} beats",
        f"{m.max_downbeats} downbeats",
        f"{m.max_downbeats + 1} downbeats",
        f"{m.onset_max_frames} onset frames",
        f"{m.onset_max_frames + 1} onset frames",
        f"onset {m.onset_levels + 1}",
        f"title of {m.title_max_code_points} emoji",
        f"title of {m.title_max_code_points + 1} code points",
        "tempo at the minimum",
        "tempo just above the maximum",
        "just past the end",
    ):
        assert needle in names, needle


def test_M1_music_is_checked_in_a_stored_clip_too():
    doc = {**spec(), "music": {"tempo_bpm": 0, "beats": [], "downbeats": [], "onset": []}}
    from amd_server.spec import validate_clip

    got = validate_clip({"spec": doc, "motion": {"fps": LIMITS.motion.fps, "joints": [[[0, 0, 0]] * 22]}}, LIMITS)
    assert [(v.pointer, v.code) for v in got] == [("/spec/music/tempo_bpm", "invalid_music")]


def test_V2_trimmed_characters_are_exactly_unicode_zs():
    zs = {chr(c) for c in range(sys.maxunicode + 1) if unicodedata.category(chr(c)) == "Zs"}
    assert set(ZS) == zs


def test_V2_refused_characters_are_exactly_cc_and_surrogates():
    refused = {c for c in range(0x10000) if spec_module._CONTROL_OR_SURROGATE.match(chr(c))}
    assert refused == {c for c in range(0x10000) if unicodedata.category(chr(c)) in ("Cc", "Cs")}


def test_validator_reports_pointers_never_values():
    canary = "zqCANARYx"
    doc = {
        "version": canary,
        "model": 1,
        "blocks": [{"prompt": canary + "\t", canary: 1}],
        "modes": [canary],
        canary: 2,
    }
    errors = validate_spec(doc, LIMITS)
    assert errors and canary not in json.dumps([e.as_json() for e in errors])


def test_vectors_file_is_what_amd_vectors_writes():
    assert (REPO_ROOT / "testdata" / "spec_vectors.json").read_text() == spec_vectors_text()


def test_V7_boundary_vectors_exist_for_every_spec_limit():
    names = " | ".join(c["name"] for c in VECTORS["spec_cases"])
    lim = LIMITS
    for needle in (
        f"{lim.prompt.max_code_points} ASCII",
        f"{lim.prompt.max_code_points + 1} ASCII",
        f"{lim.blocks.max} blocks",
        f"{lim.blocks.max + 1} blocks",
        "no blocks",
        f"exactly {lim.total_motion_s.max} s",
        f"{lim.duration_s.min}",
        f"{lim.duration_s.max}",
        "seed maximum + 1",
        "seed minimum - 1",
        "every mode",
    ):
        assert needle in names, needle
    bodies = " | ".join(c["name"] for c in VECTORS["body_cases"])
    assert f"nesting {lim.json_max_depth} deep" in bodies and f"nesting {lim.json_max_depth + 1} deep" in bodies


@pytest.fixture()
def small_limits(tmp_path) -> Path:
    doc = json.loads((REPO_ROOT / "limits.json").read_text())
    doc["prompt"]["max_code_points"] = 10
    path = tmp_path / "limits.json"
    path.write_text(json.dumps(doc))
    return path


def test_V7_a_temporary_limits_file_moves_the_validator(small_limits):
    limits = load_limits(small_limits)
    one = spec()
    one["blocks"][0]["prompt"] = "a" * 10
    assert validate_spec(one, limits) == []
    one["blocks"][0]["prompt"] = "a" * 11
    assert [(v.pointer, v.code) for v in validate_spec(one, limits)] == [("/blocks/0/prompt", "prompt_too_long")]


def test_V7_server_reads_the_limits_file_from_AMD_LIMITS_PATH(small_limits, monkeypatch, studio):
    from amd_server.app import create_app
    from amd_server.settings import Settings

    monkeypatch.setenv("AMD_LIMITS_PATH", str(small_limits))
    with TestClient(create_app(Settings(static_dir=studio))) as c:
        assert c.get("/api/limits").json()["prompt"]["max_code_points"] == 10
        body = clip()
        body["spec"]["blocks"][0]["prompt"] = "a" * 11
        p = assert_problem(c.post("/api/clips", json=body, headers=JSON), 422, "validation_failed")
        assert errors_of(p) == {("/spec/blocks/0/prompt", "prompt_too_long")}
        body["spec"]["blocks"][0]["prompt"] = "a" * 10
        assert c.post("/api/clips", json=body).status_code == 201
        schema = c.get("/openapi.json").json()["components"]["schemas"]
        assert schema["Block"]["properties"]["prompt"]["maxLength"] == 10


def test_V7_openapi_states_the_limits_of_limits_json(api):
    schemas = api.get("/openapi.json").json()["components"]["schemas"]
    block, spec_schema, motion = schemas["Block"]["properties"], schemas["Spec"]["properties"], schemas["Motion"]
    lim = LIMITS
    assert (block["prompt"]["minLength"], block["prompt"]["maxLength"]) == (
        lim.prompt.min_code_points,
        lim.prompt.max_code_points,
    )
    d = block["duration_s"]
    assert (d["minimum"], d["maximum"], d["multipleOf"]) == (
        lim.duration_s.min,
        lim.duration_s.max,
        lim.duration_s.step,
    )
    assert (block["seed"]["minimum"], block["seed"]["maximum"]) == (lim.seed.min, lim.seed.max)
    assert (spec_schema["blocks"]["minItems"], spec_schema["blocks"]["maxItems"]) == (lim.blocks.min, lim.blocks.max)
    assert spec_schema["modes"]["items"]["enum"] == lim.modes
    joints = motion["properties"]["joints"]
    assert joints["maxItems"] == lim.motion.max_frames
    assert (
        joints["items"]["maxItems"] == lim.motion.joints and joints["items"]["items"]["maxItems"] == lim.motion.coords
    )
    assert api.get("/api/limits").json() == json.loads((REPO_ROOT / "limits.json").read_text())


def _distinctive_limit_values() -> set[float]:
    """Numbers of limits.json that would not appear in code by accident (small counts like 1, 3 or 16 could)."""
    values: set[float] = set()

    def walk(v: object) -> None:
        if isinstance(v, dict):
            for x in v.values():
                walk(x)
        elif isinstance(v, list):
            for x in v:
                walk(x)
        elif isinstance(v, int | float) and not isinstance(v, bool) and (v >= 100 or not float(v).is_integer()):
            values.add(v)

    walk(json.loads((REPO_ROOT / "limits.json").read_text()))
    return values


# Numbers equal to a limit by coincidence, not limits: the default port (= the lowest sample rate).
NOT_LIMITS = {("settings.py", 8000)}


@pytest.mark.parametrize("path", SERVER_SOURCES, ids=[p.name for p in SERVER_SOURCES])
def test_V7_no_limit_is_a_literal_in_the_server_code(path):
    values = _distinctive_limit_values()
    assert {200, 9.8, 0.2, 2400, 65536, 2097152, 4294967295} <= values
    found = [
        (node.lineno, node.value)
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.Constant)
        and isinstance(node.value, int | float)
        and not isinstance(node.value, bool)
        and node.value in values
        and (path.name, node.value) not in NOT_LIMITS
    ]
    assert found == [], f"{path.name}: limit literals {found}; read them from limits.json"
