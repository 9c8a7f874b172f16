"""The clip store: a small repository interface and its SQLite implementation.

SQLite runs in WAL mode with `synchronous=FULL`, so a commit is on disk before `add` returns and a 201 is
never sent for a clip a crash could lose. Every statement, reads included, goes through ONE connection
under a lock: SQLite 3.7.0-3.51.2 has a WAL-reset race when two connections write and checkpoint at once
(fixed in 3.51.3, 3.50.7, 3.44.6), and Debian 12's 3.40.1 is in that range (FACTS.md section 7). A second
connection for reads would be safe only on a fixed version; `wal_reset_fixed` says which.

The body is stored exactly as received (it was parsed and validated first, duplicate names refused), so a
read returns the same bytes the writer sent.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from pathlib import Path
from typing import Protocol

from .ids import new_clip_id
from .limits import ClipIdLimits

BUSY_TIMEOUT_MS = 5000
SYNCHRONOUS_FULL = 2
_ID_ATTEMPTS = 3  # a collision of 128 random bits does not happen; retrying keeps the insert total anyway


class StorageUnavailable(Exception):
    """The store cannot serve this request now (disk full, read-only, I/O error): a 503, never a 500."""


class StorageRefused(RuntimeError):
    """The store cannot be opened safely: the server does not start."""


class ClipRepository(Protocol):
    def add(self, body: bytes) -> str: ...

    def get(self, clip_id: str) -> bytes | None: ...

    def count(self) -> int: ...

    def close(self) -> None: ...


def wal_reset_fixed(version: tuple[int, int, int] = sqlite3.sqlite_version_info) -> bool:
    """Whether this SQLite has the fix for the WAL-reset race (3.51.3+, or the 3.50.7 / 3.44.6 backports)."""
    major, minor, patch = version
    if (major, minor) == (3, 50):
        return patch >= 7
    if (major, minor) == (3, 44):
        return patch >= 6
    return version >= (3, 51, 3)


class SqliteClipRepository:
    def __init__(self, path: Path, id_rule: ClipIdLimits) -> None:
        self._id_rule = id_rule
        self._lock = threading.Lock()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._conn = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
        except (OSError, sqlite3.Error) as e:
            raise StorageRefused(f"clip store {path} cannot be opened: {e}") from e
        try:
            self._configure(path)
        except sqlite3.Error as e:
            self._conn.close()
            raise StorageRefused(f"clip store {path} is unusable ({e}): not starting") from e
        except StorageRefused:
            self._conn.close()
            raise

    def _configure(self, path: Path) -> None:
        c = self._conn
        c.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
        c.execute("PRAGMA journal_mode = WAL")
        c.execute("PRAGMA synchronous = FULL")
        got = {
            "journal_mode": c.execute("PRAGMA journal_mode").fetchone()[0],
            "synchronous": c.execute("PRAGMA synchronous").fetchone()[0],
            "busy_timeout": c.execute("PRAGMA busy_timeout").fetchone()[0],
        }
        want = {"journal_mode": "wal", "synchronous": SYNCHRONOUS_FULL, "busy_timeout": BUSY_TIMEOUT_MS}
        if got != want:
            raise StorageRefused(f"clip store {path}: pragmas are {got}, need {want}: not starting")
        check = c.execute("PRAGMA quick_check").fetchall()
        if check != [("ok",)]:
            raise StorageRefused(f"clip store {path} is damaged (quick_check: {check[:3]}): not starting")
        c.execute(
            "CREATE TABLE IF NOT EXISTS clips (id TEXT PRIMARY KEY NOT NULL, body BLOB NOT NULL, created REAL NOT NULL)"
        )

    def add(self, body: bytes) -> str:
        """Stores the body under a fresh id; returns only after the commit is durable."""
        with self._lock:
            for _ in range(_ID_ATTEMPTS):
                clip_id = new_clip_id(self._id_rule)
                try:
                    self._conn.execute("BEGIN IMMEDIATE")
                    try:
                        self._conn.execute(
                            "INSERT INTO clips (id, body, created) VALUES (?, ?, ?)", (clip_id, body, time.time())
                        )
                        self._conn.execute("COMMIT")
                    except BaseException:
                        self._rollback()
                        raise
                except sqlite3.IntegrityError:
                    continue
                except sqlite3.Error as e:
                    raise StorageUnavailable(str(e)) from e
                return clip_id
        raise StorageUnavailable("no free id")

    def get(self, clip_id: str) -> bytes | None:
        with self._lock:
            try:
                row = self._conn.execute("SELECT body FROM clips WHERE id = ?", (clip_id,)).fetchone()
            except sqlite3.Error as e:
                raise StorageUnavailable(str(e)) from e
        return None if row is None else bytes(row[0])

    def count(self) -> int:
        with self._lock:
            return int(self._conn.execute("SELECT count(*) FROM clips").fetchone()[0])

    def close(self) -> None:
        with self._lock:
            self._conn.close()

    def _rollback(self) -> None:
        try:
            self._conn.execute("ROLLBACK")
        except sqlite3.Error:
            pass  # no transaction left to roll back
