"""Server settings, one place, overridable by environment variables `AMD_HOST`, `AMD_PORT`, `AMD_STATIC_DIR`."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Settings:
    host: str = "127.0.0.1"
    port: int = 8000
    static_dir: Path = REPO_ROOT / "web" / "dist"

    @staticmethod
    def from_env() -> Settings:
        d = Settings()
        return Settings(
            host=os.environ.get("AMD_HOST", d.host),
            port=int(os.environ.get("AMD_PORT", d.port)),
            static_dir=Path(os.environ.get("AMD_STATIC_DIR", d.static_dir)),
        )
