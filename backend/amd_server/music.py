"""`POST /api/music/analyze`, the parent's side: media type, bytes counted while streaming, magic bytes, then
one killable child per upload with a deadline and a memory cap (RELIABILITY.md `audio_*`, `decode`).

Order of refusals, cheapest first, nothing stored and no process left behind:
1. Content-Type must be `application/octet-stream` or `audio/*` (a cross-site "simple" POST is 415 unread);
2. a declared Content-Length over `audio_upload_bytes` is 413 before a byte is read; a stream that passes it
   is 413 at the chunk that does (at most the limit plus one chunk is held);
3. the container is recognised by its first bytes (never by a file name: the body is raw, there is none):
   RIFF/WAVE, fLaC, OggS, an ID3 tag or an MPEG-1/2 layer III frame header; anything else is 415 as soon
   as those bytes have arrived;
4. the child (see `music_child`) checks codec, channels and rate (415), counts the decoded duration (422
   `audio_too_long`) and fails as 422 `decode_failed`; past `decode.deadline_s` it is SIGKILLed (422
   `decode_timeout`).

Children are forked by `music_zygote`, started when the app is built, which imports librosa and compiles its
numba functions once, so a child is warm in milliseconds. The data goes to the child through a socket, never
a temporary file; the child is killed through a pidfd, so a recycled pid is never hit.
"""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import subprocess
import sys
import threading
from multiprocessing.connection import Connection
from typing import Any

from fastapi import Request
from pydantic import BaseModel, Field
from starlette.requests import ClientDisconnect

from .errors import ApiError
from .limits import Limits

AUDIO_MEDIA_TYPES = ("application/octet-stream",)
AUDIO_MEDIA_PREFIX = "audio/"
SNIFF_BYTES = 12
_KILL_WAIT_S = 5.0


class OnsetEnvelope(BaseModel):
    fps: int = Field(description="frames per second of `values` (the motion's frame rate)")
    values: list[float] = Field(description="onset strength per frame, scaled so the largest is 1")


class MusicAnalysis(BaseModel):
    format: str = Field(description="container recognised from the bytes: wav, flac, ogg, mp3")
    codec: str
    channels: int
    sample_rate_hz: int
    duration_s: float = Field(description="decoded duration")
    tempo_bpm: float | None = Field(description="null when no beat was found (silence)")
    beats_s: list[float] = Field(description="beat times in seconds, ascending")
    downbeats_s: list[float] = Field(description="the first beat of each bar (a subset of beats_s)")
    onset: OnsetEnvelope


def sniff(head: bytes, test_hooks: bool = False) -> str | None:
    """The container named by the first bytes, or None."""
    from .music_child import HOOK_ALLOC, HOOK_HANG

    if head[:4] == b"RIFF" and head[8:12] == b"WAVE":
        return "wav"
    if head[:4] == b"fLaC":
        return "flac"
    if head[:4] == b"OggS":
        return "ogg"
    if head[:3] == b"ID3":
        return "mp3"
    if len(head) >= 2 and head[0] == 0xFF and head[1] & 0xE0 == 0xE0:
        version, layer = (head[1] >> 3) & 3, (head[1] >> 1) & 3
        if version != 1 and layer == 1:  # not the reserved version; layer III
            return "mp3"
    if test_hooks and (head.startswith(HOOK_HANG[:SNIFF_BYTES]) or head.startswith(HOOK_ALLOC[:SNIFF_BYTES])):
        return "hook"
    return None


def require_audio(request: Request) -> None:
    media_type = request.headers.get("content-type", "").partition(";")[0].strip().lower()
    if media_type not in AUDIO_MEDIA_TYPES and not (
        media_type.startswith(AUDIO_MEDIA_PREFIX) and len(media_type) > len(AUDIO_MEDIA_PREFIX)
    ):
        raise ApiError("unsupported_media")


async def read_upload(request: Request, limit: int, test_hooks: bool) -> tuple[bytes, str]:
    """The body and its container; 413 past the limit, 415 as soon as the first bytes are not audio."""
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > limit:
        raise ApiError("body_too_large")
    chunks: list[bytes] = []
    size = 0
    container: str | None = None
    try:
        async for chunk in request.stream():
            size += len(chunk)
            if size > limit:
                raise ApiError("body_too_large")
            chunks.append(chunk)
            if container is None and size >= SNIFF_BYTES:
                head = b"".join(chunks)[:SNIFF_BYTES]
                container = sniff(head, test_hooks)
                if container is None:
                    raise ApiError("unsupported_media")
    except ClientDisconnect as e:
        raise ApiError("bad_request") from e
    data = b"".join(chunks)
    container = container or sniff(data, test_hooks)
    if container is None:
        raise ApiError("unsupported_media")
    return data, container


class Zygote:
    """The server's handle on `music_zygote`: one per process, shared by every app built in it (tests build many)."""

    _shared: Zygote | None = None
    _shared_lock = threading.Lock()

    def __init__(self) -> None:
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        self._ctrl = ours
        self._lock = threading.Lock()
        self._ready = False
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "amd_server.music_zygote", str(theirs.fileno())],
            pass_fds=[theirs.fileno()],
            stdin=subprocess.DEVNULL,
        )
        theirs.close()

    @classmethod
    def shared(cls) -> Zygote:
        with cls._shared_lock:
            if cls._shared is None or cls._shared.proc.poll() is not None:
                cls._shared = Zygote()
            return cls._shared

    def fork(self, rules: dict[str, Any]) -> tuple[int, int, socket.socket]:
        """A fresh child: (pid, pidfd, our end of its socket). Waits for the warm-up on the first call."""
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            with self._lock:
                if not self._ready:
                    if self._ctrl.recv(16) != b"ready":
                        raise RuntimeError("the analysis zygote died while warming up")
                    self._ready = True
                socket.send_fds(self._ctrl, [json.dumps(rules).encode()], [theirs.fileno()])
                pid = int(self._ctrl.recv(32) or b"0")
                if pid <= 0:
                    raise RuntimeError("the analysis zygote could not fork")
                # the child waits for its data, so it is alive here: the pidfd names it without a reuse race
                pidfd = os.pidfd_open(pid)
        except BaseException:
            ours.close()
            raise
        finally:
            theirs.close()
        return pid, pidfd, ours


class MusicAnalyzer:
    """Runs each analysis in a fresh child forked from the warm zygote; blocking (a pool worker calls it)."""

    def __init__(self, limits: Limits, test_hooks: bool) -> None:
        fmt = limits.audio_formats
        self.deadline_s = float(limits.decode.deadline_s)
        self._rules: dict[str, Any] = {
            "codecs": {k: list(v) for k, v in fmt.codecs.items()},
            "channels": (fmt.channels.min, fmt.channels.max),
            "sample_rate_hz": (fmt.sample_rate_hz.min, fmt.sample_rate_hz.max),
            "max_decoded_s": limits.audio_decoded_s,
            "address_space_bytes": limits.decode.address_space_bytes,
            "test_hooks": test_hooks,
        }
        self.test_hooks = test_hooks
        self.last_pids: list[int] = []  # the children of recent requests, for the hygiene tests
        self._zygote: Zygote | None = None

    def start(self) -> None:
        """Starts (or shares) the zygote; it warms up in the background, the first analysis waits for it."""
        self._zygote = Zygote.shared()

    def analyze(self, data: bytes, container: str) -> dict[str, Any]:
        zygote = self._zygote or Zygote.shared()
        try:
            pid, pidfd, sock = zygote.fork({**self._rules, "container": container})
        except (OSError, RuntimeError) as e:
            raise RuntimeError(f"music analysis unavailable: {e}") from e
        self.last_pids = [*self.last_pids[-15:], pid]
        conn = Connection(sock.detach())
        try:
            reply = self._exchange(conn, data)
        finally:
            conn.close()
            try:
                signal.pidfd_send_signal(pidfd, signal.SIGKILL)  # a no-op for a child that has exited
            except ProcessLookupError:
                pass
            select.select([pidfd], [], [], _KILL_WAIT_S)  # readable once the process is gone
            os.close(pidfd)
        if reply is None:
            raise ApiError("decode_timeout")
        status, value = reply
        if status == "error":
            raise ApiError(value)
        if container == "hook":  # the 4 GiB hook came back: the memory cap did not hold, which is a bug
            raise RuntimeError("the test hook's allocation succeeded: RLIMIT_AS is not in force")
        return dict(value)

    def _exchange(self, conn: Connection, data: bytes) -> tuple[str, Any] | None:
        """Sends the upload, waits up to the deadline; None on timeout, decode_failed if the child died."""
        try:
            conn.send_bytes(data)
            if not conn.poll(self.deadline_s):
                return None
            reply: tuple[str, Any] = conn.recv()
            return reply
        except (EOFError, OSError):  # the child died (killed by its memory cap, or a crashing decoder)
            return ("error", "decode_failed")
