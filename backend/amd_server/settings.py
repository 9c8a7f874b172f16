"""Server settings, one place, overridable by environment variables.

`AMD_HOST`, `AMD_PORT`, `AMD_STATIC_DIR` (read by `from_env`); `AMD_DB_PATH` (the clip store, default under
the ignored `.cache/`), `AMD_LIMITS_PATH` (default `limits.json` at the repository root), `AMD_RATE_QUOTA`
(`bucket=n,...` replacing limits.json's per-window quotas, for tests and benchmarks) and `AMD_CORS_ORIGINS`
(comma-separated; none by default, so no Access-Control-Allow-* header is ever sent) and `AMD_MODEL_DIR`
(the model version directory; default `models/<version of models/current.json>`). These are read as field
defaults, so a caller that builds `Settings(host=..., port=...)` from its own arguments
still gets them.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def _env_path(name: str, default: Path) -> Path:
    return Path(os.environ.get(name) or default)


def _env_quota() -> Mapping[str, int]:
    pairs = (item.partition("=") for item in os.environ.get("AMD_RATE_QUOTA", "").split(",") if item.strip())
    return {name.strip(): int(value) for name, _, value in pairs}


def _env_optional_path(name: str) -> Path | None:
    value = os.environ.get(name)
    return Path(value) if value else None


def _env_origins() -> tuple[str, ...]:
    return tuple(o.strip() for o in os.environ.get("AMD_CORS_ORIGINS", "").split(",") if o.strip())


@dataclass(frozen=True)
class Settings:
    host: str = "127.0.0.1"
    port: int = 8000
    static_dir: Path = REPO_ROOT / "web" / "dist"
    db_path: Path = field(default_factory=lambda: _env_path("AMD_DB_PATH", REPO_ROOT / ".cache" / "clips.sqlite3"))
    limits_path: Path = field(default_factory=lambda: _env_path("AMD_LIMITS_PATH", REPO_ROOT / "limits.json"))
    rate_quota: Mapping[str, int] = field(default_factory=_env_quota)
    cors_origins: tuple[str, ...] = field(default_factory=_env_origins)
    model_dir: Path | None = field(default_factory=lambda: _env_optional_path("AMD_MODEL_DIR"))
    # RELIABILITY.md U7: decoders that hang or over-allocate on request; only on loopback (create_app checks)
    test_hooks: bool = field(default_factory=lambda: os.environ.get("AMD_TEST_HOOKS") == "1")
    pool_workers: int | None = None  # None: limits.json's workers per CPU times the CPUs this process may use
    rate_max_addresses: int = 10_000  # distinct socket addresses tracked by the rate limiter
    max_header_bytes: int = 16 * 1024  # RELIABILITY.md section 3: larger headers get h11's plain 431/400
    shutdown_timeout_s: int = 10  # in-flight requests get this long after SIGTERM

    @staticmethod
    def from_env() -> Settings:
        d = Settings()
        return Settings(
            host=os.environ.get("AMD_HOST", d.host),
            port=int(os.environ.get("AMD_PORT", d.port)),
            static_dir=Path(os.environ.get("AMD_STATIC_DIR", d.static_dir)),
        )
