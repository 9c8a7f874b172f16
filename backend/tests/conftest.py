"""Every backend test gets its own SQLite file, the session's tiny model, and no stray AMD_* overrides from the
caller's environment."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from amd_server.app import create_app
from amd_server.settings import Settings
from fastapi import FastAPI
from fastapi.testclient import TestClient
from support import make_tiny_model, write_studio

OUTBOUND: list[tuple] = []  # S8: every non-loopback connect attempted by this test process


def _audit(event: str, args: tuple) -> None:
    if event == "socket.connect":
        address = args[1]
        if isinstance(address, tuple) and address and address[0] not in ("127.0.0.1", "::1", "localhost"):
            OUTBOUND.append(address)


sys.addaudithook(_audit)  # an audit hook cannot be removed: it watches the whole session


@pytest.fixture(autouse=True)
def _no_outbound_connections():
    before = len(OUTBOUND)
    yield
    assert OUTBOUND[before:] == [], f"S8: outbound connections {OUTBOUND[before:]}"


@pytest.fixture(scope="session")
def model_dir(tmp_path_factory) -> Path:
    """A complete random-weight model directory, exported through the real export code, once per session."""
    return make_tiny_model(tmp_path_factory.mktemp("model"))


@pytest.fixture(autouse=True)
def _isolated_store(tmp_path_factory, monkeypatch, model_dir):
    # Outside any static root: the server refuses a store that it would serve as a file.
    monkeypatch.setenv("AMD_DB_PATH", str(tmp_path_factory.mktemp("store") / "clips.sqlite3"))
    monkeypatch.setenv("AMD_MODEL_DIR", str(model_dir))  # read by Settings and by the real servers' env
    for name in ("AMD_LIMITS_PATH", "AMD_RATE_QUOTA", "AMD_CORS_ORIGINS", "AMD_TEST_HOOKS"):
        monkeypatch.delenv(name, raising=False)


@pytest.fixture()
def studio(tmp_path_factory):
    return write_studio(tmp_path_factory.mktemp("studio"))


@pytest.fixture()
def make_app(studio) -> Callable[..., FastAPI]:
    def make(**overrides) -> FastAPI:
        return create_app(Settings(static_dir=studio, **overrides))

    return make


# Rate limits raised for the tests that send many requests; test_ratelimit uses the real quotas.
RAISED_QUOTA = {"clip_write": 1_000_000, "clip_read": 1_000_000}


@pytest.fixture()
def app(make_app) -> FastAPI:
    return make_app(rate_quota=RAISED_QUOTA)


@pytest.fixture()
def api(app) -> Iterator[TestClient]:
    with TestClient(app) as c:
        yield c
