"""F1: schemathesis against /openapi.json of a real uvicorn on 127.0.0.1 (tiny model, rate limits raised):
every operation, >= 300 examples each where the inputs allow (counted from its event stream), sequential;
0 failures (5xx, 503 included, responses that break their schema, undocumented statuses).
positive_data_acceptance is off: a valid-looking spec for another model is rightly a 409, and JSON Schema
cannot say "the model this server loaded"."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from support import LOOPBACK, Server

HERE = Path(__file__).resolve().parent  # fuzz_hooks.py: generated specs name the loaded model
EXAMPLES = int(os.environ.get("AMD_FUZZ_EXAMPLES", "300"))
RAISED = "analyze=100000000,generate=100000000,clip_write=100000000,clip_read=100000000"


@pytest.mark.slow
def test_F1_schemathesis_finds_no_failure_on_any_operation(studio, tmp_path, model_dir):
    server = Server(
        studio, tmp_path / "c.sqlite3", tmp_path / "log", AMD_RATE_QUOTA=RAISED, AMD_MODEL_DIR=str(model_dir)
    )
    server.start()
    st = shutil.which("st", path=str(Path(sys.executable).parent))
    assert st, "schemathesis is not installed (pip install -e .[test])"
    report, events = tmp_path / "report.json", tmp_path / "events.ndjson"
    try:
        assert server.env["AMD_HOST"] == LOOPBACK
        status, _, body = server.request("GET", "/openapi.json")
        assert status == 200
        document = json.loads(body)
        out = subprocess.run(
            [
                st,
                "run",
                f"http://{LOOPBACK}:{server.port}/openapi.json",
                "--max-examples",
                str(EXAMPLES),
                "--seed",
                "1",
                "--workers",
                "1",
                "--checks",
                "all",
                "--exclude-checks",
                "positive_data_acceptance",
                "--phases",
                "examples,coverage,fuzzing",
                "--report",
                "json,ndjson",
                "--report-json-path",
                str(report),
                "--report-ndjson-path",
                str(events),
                "--request-timeout",
                "30",
                "--suppress-health-check",
                "all",
            ],
            capture_output=True,
            text=True,
            timeout=1800,
            env={
                **os.environ,
                "NO_COLOR": "1",
                "SCHEMATHESIS_HOOKS": "fuzz_hooks",
                "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]),
                "AMD_FUZZ_MODEL_VERSION": model_dir.name,
            },
        )
    finally:
        server.terminate()
    print(out.stdout[-3000:])
    assert out.returncode == 0, out.stdout[-6000:] + out.stderr[-2000:]
    # fuzz_hooks at work: valid specs for this model reached the generator and were answered 200
    rates = json.loads(report.read_text())["valid_rates"]["POST /api/generate"]
    generated = sum(phase.get("accepted", 0) for phase in rates.values())
    print(f"F1 POST /api/generate: {generated} cases answered 2xx (generated), by phase {rates}")
    assert generated > 0
    counts = cases_per_operation(events)
    print("F1 cases per operation:", ", ".join(f"{op} {n}" for op, n in sorted(counts.items())))
    for path, item in document["paths"].items():
        for method, operation in item.items():
            if method not in ("get", "post", "put", "patch", "delete", "head", "options"):
                continue
            op = f"{method.upper()} {path}"
            # an operation without parameters or body has one input; every other gets the full budget
            takes_input = bool(operation.get("parameters") or operation.get("requestBody"))
            assert counts.get(op, 0) >= (EXAMPLES if takes_input else 1), (op, counts.get(op, 0))


def cases_per_operation(events: Path) -> dict[str, int]:
    """Test cases schemathesis sent per operation, all phases together, from its NDJSON event stream."""
    counts: dict[str, int] = {}
    for line in events.read_text().splitlines():
        event = json.loads(line)
        if "ScenarioFinished" in event:
            recorder = event["ScenarioFinished"]["recorder"]
            counts[recorder["label"]] = counts.get(recorder["label"], 0) + len(
                recorder.get("cases", {})
            )  # an empty map is left out
    return counts
