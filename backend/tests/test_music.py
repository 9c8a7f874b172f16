"""POST /api/music/analyze: formats by magic bytes, limits, the killable child, and the analysis (U1, U4-U12)."""

from __future__ import annotations

import json
import math
import os
import re
import select
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from audio import ALLOWED, beat_times, click_track, encode, not_audio, silence, wav
from fastapi.testclient import TestClient
from support import LIMITS, LOOPBACK, Server, assert_problem

OCTET = {"content-type": "application/octet-stream"}
RAISED = "analyze=1000000,generate=1000000,clip_write=1000000,clip_read=1000000"
ANALYZE = "/api/music/analyze"


@pytest.fixture(scope="module")
def music_api(studio_module, model_dir, tmp_path_factory) -> Iterator[TestClient]:
    """One app for the module (the analysis zygote is shared by the process), warmed by a first analysis."""
    from amd_server.app import create_app
    from amd_server.settings import Settings

    settings = Settings(
        static_dir=studio_module,
        db_path=tmp_path_factory.mktemp("music") / "c.sqlite3",
        rate_quota={"analyze": 1_000_000},
        model_dir=model_dir,
    )
    app = create_app(settings)
    with TestClient(app) as c:
        r = c.post(ANALYZE, content=wav(click_track(120, duration_s=2.0)), headers=OCTET)
        assert r.status_code == 200, r.text
        yield c


@pytest.fixture(scope="module")
def studio_module(tmp_path_factory) -> Path:
    from support import write_studio

    return write_studio(tmp_path_factory.mktemp("studio"))


def _post(c: TestClient, data: bytes, headers: dict | None = None):
    return c.post(ANALYZE, content=data, headers=OCTET if headers is None else headers)


def _best_time(fn, tries: int = 5):
    best, r = float("inf"), None
    for _ in range(tries):
        t0 = time.perf_counter()
        r = fn()
        best = min(best, time.perf_counter() - t0)
    return r, best


# ------------------------------------------------------------------ U4: formats


@pytest.mark.parametrize(("name", "fmt", "subtype"), ALLOWED, ids=[a[0] for a in ALLOWED])
def test_U4_allowed_formats_are_recognised_by_their_bytes(music_api, name, fmt, subtype):
    sr = 48_000 if subtype == "OPUS" else 44_100
    data = encode(click_track(120, sr=sr, duration_s=4.0), sr, fmt, subtype)
    for content_type in ("application/octet-stream", "audio/wav", "audio/mpeg"):  # the type is not the format
        r = _post(music_api, data, {"content-type": content_type})
        assert r.status_code == 200, (name, content_type, r.text[:200])
        doc = r.json()
        assert doc["format"] == fmt.lower() and doc["channels"] == 1 and doc["sample_rate_hz"] == sr
        assert abs(doc["duration_s"] - 4.0) < 0.1, doc["duration_s"]


@pytest.mark.parametrize("name", ["png", "zip", "text", "aiff", "empty", "short"])
def test_U4_other_files_are_415_at_once(music_api, name):
    data = not_audio()[name]
    r, took = _best_time(lambda: _post(music_api, data))
    assert_problem(r, 415, "unsupported_media")
    assert took < 0.050, f"{name}: {took * 1000:.1f} ms"


@pytest.mark.parametrize("name", ["wav pcm_u8", "wav double"])
def test_U4_a_wav_with_a_codec_outside_the_list_is_415(music_api, name):
    assert_problem(_post(music_api, not_audio()[name]), 415, "unsupported_media")


def test_U3_three_channels_are_415_two_are_analysed(music_api):
    assert_problem(_post(music_api, wav(click_track(120, duration_s=2.0, channels=3))), 415, "unsupported_media")
    assert _post(music_api, wav(click_track(120, duration_s=2.0, channels=2))).json()["channels"] == 2


@pytest.mark.parametrize("content_type", ["text/plain", "application/json", "multipart/form-data", "", "audio/"])
def test_S6_an_upload_that_is_not_octet_stream_or_audio_is_415_unread(music_api, content_type):
    headers = {"content-type": content_type} if content_type else {}
    assert_problem(_post(music_api, wav(click_track(120, duration_s=1.0)), headers), 415, "unsupported_media")


# ------------------------------------------------------------------ U2: multipart uploads

BOUNDARY = "amd-u2-boundary"


def _multipart(parts: list[tuple[str, str | None, bytes]]) -> bytes:
    """A multipart/form-data body of (field name, filename or None, content) parts, written by hand so that a
    filename can hold what a client library would escape or refuse (`../`, NUL)."""
    out = b""
    for name, filename, content in parts:
        disposition = f'form-data; name="{name}"' + (f'; filename="{filename}"' if filename is not None else "")
        out += f"--{BOUNDARY}\r\nContent-Disposition: {disposition}\r\n".encode("utf-8", "surrogatepass")
        if filename is not None:
            out += b"Content-Type: audio/wav\r\n"
        out += b"\r\n" + content + b"\r\n"
    return out + f"--{BOUNDARY}--\r\n".encode()


def _u2_cases(outside: Path) -> list[tuple[str, bytes]]:
    track = wav(click_track(120, duration_s=1.0))
    return [
        ("no file", _multipart([("title", None, b"my track")])),
        ("two files", _multipart([("file", "a.wav", track), ("file", "b.wav", track)])),
        ("empty file", _multipart([("file", "empty.wav", b"")])),
        ("dot-dot filename", _multipart([("file", "../../u2-escaped.wav", track)])),
        ("absolute filename", _multipart([("file", str(outside / "u2-absolute.wav"), track)])),
        ("NUL in filename", _multipart([("file", "a\0.wav", track)])),
    ]


@pytest.mark.parametrize("case", range(6), ids=[c[0] for c in _u2_cases(Path("/x"))])
def test_U2_multipart_uploads_are_415_fast_and_no_filename_becomes_a_path(music_api, tmp_path, monkeypatch, case):
    # The endpoint takes the track's raw bytes (OpenAPI says so): multipart is refused by its media type, and
    # the same bytes sent as octet-stream fail the magic-byte check, as their first bytes are the boundary.
    cwd = tmp_path / "cwd"  # the server runs in this process: a filename taken as a path would land near here
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    name, body = _u2_cases(tmp_path)[case]
    before = set(tmp_path.rglob("*"))
    for content_type in (f"multipart/form-data; boundary={BOUNDARY}", "application/octet-stream"):
        r, took = _best_time(lambda ct=content_type: _post(music_api, body, {"content-type": ct}))
        assert_problem(r, 415, "unsupported_media")
        assert took < 0.100, f"{name} as {content_type}: {took * 1000:.1f} ms"
        assert b"u2-" not in r.content and "u2-" not in str(r.headers)  # the filename is not echoed
    assert set(tmp_path.rglob("*")) == before, "an upload wrote a file"
    assert not (cwd / "../../u2-escaped.wav").resolve().exists()


# ------------------------------------------------------------------ U5: truncated and lying files


def _truncations() -> list[tuple[str, bytes]]:
    y = click_track(120, sr=22_050, duration_s=6.0)
    out = []
    for name, fmt, subtype in [("wav", "WAV", "PCM_16"), ("flac", "FLAC", "PCM_16"), ("ogg", "OGG", "VORBIS")]:
        full = encode(y, 22_050, fmt, subtype)
        out += [(f"{name} {p}%", full[: len(full) * p // 100]) for p in (10, 50, 99)]
    full = encode(y, 22_050, "MP3", "MPEG_LAYER_III")
    out += [(f"mp3 {p}%", full[: len(full) * p // 100]) for p in (10, 50, 99)]
    lying = bytearray(wav(y, 22_050))
    data_size = int.from_bytes(lying[40:44], "little")
    lying[40:44] = (data_size * 10).to_bytes(4, "little")  # the data chunk claims 10x what follows
    lying[4:8] = (len(lying) - 8 + data_size * 9).to_bytes(4, "little")
    out.append(("wav claiming 10x its data", bytes(lying)))
    return out


@pytest.mark.parametrize(("name", "data"), _truncations(), ids=[t[0] for t in _truncations()])
def test_U5_truncated_or_lying_files_get_200_on_the_prefix_or_decode_failed(music_api, name, data):
    t0 = time.perf_counter()
    r = _post(music_api, data)
    took = time.perf_counter() - t0
    assert took < 5.0, took
    if r.status_code == 200:
        assert r.json()["duration_s"] <= 6.0 + 0.1
    else:
        assert_problem(r, 422, "decode_failed")


# ------------------------------------------------------------------ U6: long decodes


@pytest.mark.slow
@pytest.mark.parametrize(("fmt", "subtype"), [("FLAC", "PCM_16"), ("OGG", "VORBIS")])
def test_U6_eleven_minutes_of_silence_in_a_small_file_is_audio_too_long(music_api, fmt, subtype):
    data = encode(silence(11 * 60), 8000, fmt, subtype)
    assert len(data) < 1 << 20, len(data)
    t0 = time.perf_counter()
    r = _post(music_api, data)
    took = time.perf_counter() - t0
    assert_problem(r, 422, "audio_too_long")
    assert took < 3.0, f"{took:.2f} s"


@pytest.mark.slow
def test_U6_exactly_ten_minutes_is_analysed(music_api):
    y = click_track(120, sr=8000, duration_s=LIMITS.audio_decoded_s, tone_hz=800)
    r = _post(music_api, wav(y, 8000))
    assert r.status_code == 200, r.text[:200]
    doc = r.json()
    assert doc["duration_s"] == LIMITS.audio_decoded_s and abs(doc["tempo_bpm"] - 120) < 2.4


# ------------------------------------------------------------------ U8-U10: the analysis


def _strict(r) -> dict:
    assert r.status_code == 200, r.text[:300]
    return json.loads(r.text, parse_constant=lambda c: pytest.fail(f"{c} in the response"))


def test_U8_silence_noise_and_a_short_file_give_strict_json(music_api):
    quiet = _strict(_post(music_api, wav(silence(30, 22_050), 22_050)))
    assert quiet["tempo_bpm"] is None and quiet["beats_s"] == [] and quiet["downbeats_s"] == []
    assert set(quiet["onset"]["values"]) == {0.0}
    noise = np.random.default_rng(0).normal(0, 10 ** (-80 / 20), 10 * 22_050).astype(np.float32)
    _strict(_post(music_api, wav(noise, 22_050, "FLOAT")))
    short = _strict(_post(music_api, wav(click_track(120, duration_s=0.5))))
    assert abs(len(short["onset"]["values"]) - math.ceil(20 * 0.5)) <= 1


def _hits(found: list[float], truth: np.ndarray, tol: float = 0.050) -> float:
    """The share of `truth` with a `found` time within tol."""
    if not len(truth):
        return 1.0
    f = np.asarray(found)
    return float(np.mean([len(f) and np.min(np.abs(f - t)) <= tol for t in truth]))


U9_TRACKS = [
    ("clicks 90", 90, {}),
    ("clicks 120", 120, {}),
    ("clicks 140", 140, {}),
    ("tones 100", 100, {"tone_hz": 440.0, "burst_s": 0.1}),
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "bpm", "kw"), U9_TRACKS, ids=[t[0] for t in U9_TRACKS])
def test_U9_U10_tempo_beats_and_downbeats_of_known_tracks(music_api, name, bpm, kw):
    duration = 20.0
    data = wav(click_track(bpm, duration_s=duration, **kw))
    r = _post(music_api, data)
    doc = _strict(r)
    truth = beat_times(bpm, duration)
    assert abs(doc["tempo_bpm"] - bpm) <= 0.02 * bpm, doc["tempo_bpm"]
    beats, downs = doc["beats_s"], doc["downbeats_s"]
    recall, precision = _hits(beats, truth), _hits(truth.tolist(), np.asarray(beats))
    down_recall = _hits(downs, truth[::4])
    print(f"\nU9 {name}: tempo {doc['tempo_bpm']}, beats {recall:.0%}/{precision:.0%}, downbeats {down_recall:.0%}")
    assert recall >= 0.95 and precision >= 0.95, (recall, precision)
    assert down_recall >= 0.80 and _hits(truth[::4].tolist(), np.asarray(downs)) >= 0.80
    # U10: shape and determinism
    assert abs(len(doc["onset"]["values"]) - math.ceil(20 * duration)) <= 1 and doc["onset"]["fps"] == 20
    assert beats == sorted(beats) and set(downs) <= set(beats)
    assert max(doc["onset"]["values"]) == 1.0 and min(doc["onset"]["values"]) >= 0.0
    assert _post(music_api, data).content == r.content


# ------------------------------------------------------------------ real servers: U1, U7, U11, U12


def _descendants(pid: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rpartition(")")[2].split()[1])
            children.setdefault(ppid, []).append(int(entry))
    out, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.add(c)
            todo.append(c)
    return out


def _rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


@pytest.fixture(scope="module")
def music_server(studio_module, tmp_path_factory, model_dir) -> Iterator[Server]:
    tmp = tmp_path_factory.mktemp("music-server")
    s = Server(
        studio_module,
        tmp / "c.sqlite3",
        tmp / "log",
        AMD_RATE_QUOTA=RAISED,
        AMD_MODEL_DIR=str(model_dir),
        TMPDIR=str(tmp / "tmp"),
    )
    (tmp / "tmp").mkdir()
    s.start()
    status, _, body = s.request("POST", ANALYZE, wav(click_track(120, duration_s=2.0)), OCTET, timeout_s=300)
    assert status == 200, body[:300]  # warm: the zygote has compiled librosa
    s.warm_rss_mib = _rss_mib(s.proc.pid)  # type: ignore[attr-defined, union-attr]
    s.tmp = tmp / "tmp"  # type: ignore[attr-defined]
    yield s
    s.kill()


def _stream(port: int, headers: str, body_chunks, max_bytes: int) -> tuple[str, int]:
    """Sends headers then chunks until the server answers or closes; returns (reply, body bytes sent)."""
    sent = 0
    with socket.create_connection((LOOPBACK, port), timeout=30) as s:
        s.sendall(headers.encode())
        try:
            for chunk in body_chunks:
                if select.select([s], [], [], 0)[0]:
                    break  # the answer is here: the server stopped reading
                s.sendall(chunk)
                sent += len(chunk)
                if sent >= max_bytes:
                    break
        except (BrokenPipeError, ConnectionResetError):
            pass
        s.settimeout(30)
        data = b""
        try:  # the head and the body may come in separate segments: read until the body is whole or it closes
            while chunk := s.recv(65536):
                data += chunk
                head, sep, body = data.partition(b"\r\n\r\n")
                length = re.search(rb"(?im)^content-length: *(\d+)", head)
                if sep and length and len(body) >= int(length.group(1)):
                    break
        except ConnectionResetError:
            pass
    return data.decode("latin-1"), sent


@pytest.mark.slow
def test_U1_a_200_MiB_stream_is_cut_at_the_limit_and_a_declared_21_MiB_is_refused_unread(music_server):
    limit = LIMITS.audio_upload_bytes
    chunk = 256 * 1024
    pid = music_server.proc.pid  # type: ignore[union-attr]
    rss0 = _rss_mib(pid)
    head = wav(click_track(120, duration_s=1.0))[:44]

    def chunked():
        yield f"{len(head):x}\r\n".encode() + head + b"\r\n"
        while True:
            yield f"{chunk:x}\r\n".encode() + b"\0" * chunk + b"\r\n"

    request = (
        f"POST {ANALYZE} HTTP/1.1\r\nHost: x\r\nContent-Type: application/octet-stream\r\n"
        "Transfer-Encoding: chunked\r\n\r\n"
    )
    reply, sent = _stream(music_server.port, request, chunked(), 200 << 20)
    assert reply.startswith("HTTP/1.1 413") and "body_too_large" in reply, reply[:300]
    # what the server read is at most limit + one chunk; the client may have more in the kernel's buffers
    assert sent <= limit + chunk + (8 << 20), sent
    request = request.replace("Transfer-Encoding: chunked", f"Content-Length: {200 << 20}")
    reply, sent = _stream(music_server.port, request, iter(lambda: b"\0" * chunk, None), 200 << 20)
    assert reply.startswith("HTTP/1.1 413"), reply[:300]
    assert sent <= limit + chunk + (8 << 20), sent
    declared = f"POST {ANALYZE} HTTP/1.1\r\nHost: x\r\nContent-Type: audio/wav\r\nContent-Length: {21 << 20}\r\n\r\n"
    reply, sent = _stream(music_server.port, declared, iter(()), 0)
    assert reply.startswith("HTTP/1.1 413") and sent == 0
    assert _rss_mib(pid) - rss0 < 50, (rss0, _rss_mib(pid))


@pytest.mark.slow
def test_U11_a_flood_past_the_queue_gets_503_at_once_and_the_rest_200(music_server):
    workers = LIMITS.pool.workers_per_cpu * len(os.sched_getaffinity(0))
    n = workers + workers * LIMITS.pool.queue_per_worker + 16
    # long enough (seconds of analysis each) that no job ends and frees a place while the flood arrives
    data = wav(click_track(120, duration_s=30.0))
    results: list[tuple[int, dict, float]] = []
    lock = threading.Lock()
    go = threading.Barrier(n)

    def upload() -> None:
        go.wait()
        t0 = time.perf_counter()
        status, headers, _ = music_server.request("POST", ANALYZE, data, OCTET, timeout_s=120)
        with lock:
            results.append((status, headers, time.perf_counter() - t0))

    threads = [threading.Thread(target=upload) for _ in range(n)]
    for t in threads:
        t.start()
    health = []
    for _ in range(10):
        t0 = time.perf_counter()
        assert music_server.request("GET", "/api/health")[0] == 200
        health.append(time.perf_counter() - t0)
        time.sleep(0.05)
    for t in threads:
        t.join(timeout=180)
    statuses = [s for s, _, _ in results]
    rejected = [(h, took) for s, h, took in results if s == 503]
    ok = statuses.count(200)
    print(f"\nU11: {n} uploads, {ok} x 200, {len(rejected)} x 503, health max {max(health) * 1000:.0f} ms")
    assert len(results) == n and set(statuses) <= {200, 503}
    assert len(rejected) >= 16
    assert all(int(h["retry-after"]) >= 1 for h, _ in rejected)
    assert max(took for _, took in rejected) < 0.100
    assert max(health) < 0.100


@pytest.mark.slow
def test_U12_hygiene_after_the_suite_no_temp_files_no_orphans_bounded_rss(music_server):
    # after U1 and U11 (module order): nothing left in the server's TMPDIR, no child but the zygote
    pid = music_server.proc.pid  # type: ignore[union-attr]
    for _ in range(5):
        status, _, _ = music_server.request("POST", ANALYZE, wav(click_track(100, duration_s=3.0)), OCTET)
        assert status == 200
    time.sleep(0.5)
    assert list(music_server.tmp.iterdir()) == []  # type: ignore[attr-defined]
    family = _descendants(pid)
    assert len(family) == 1, family  # the zygote only: every analysis child is gone
    assert _rss_mib(pid) <= music_server.warm_rss_mib + 100, (music_server.warm_rss_mib, _rss_mib(pid))  # type: ignore[attr-defined]
    audio_ext = (".wav", ".flac", ".ogg", ".mp3", ".opus", ".aiff")
    tracked = subprocess.run(["git", "ls-files"], capture_output=True, text=True, check=True).stdout.split()
    assert not [f for f in tracked if f.lower().endswith(audio_ext)]


def test_U7_hooks_need_loopback(make_app):
    with pytest.raises(ValueError, match="AMD_TEST_HOOKS"):
        make_app(test_hooks=True, host="0.0.0.0")


@pytest.mark.slow
def test_U7_a_hanging_decoder_is_killed_at_the_deadline_and_a_4_GiB_one_fails(studio_module, tmp_path, model_dir):
    from amd_server.music_child import HOOK_ALLOC, HOOK_HANG

    limits = json.loads(LIMITS.model_dump_json())
    limits["decode"]["deadline_s"] = 2
    (tmp_path / "limits.json").write_text(json.dumps(limits))
    server = Server(
        studio_module,
        tmp_path / "c.sqlite3",
        tmp_path / "log",
        AMD_RATE_QUOTA=RAISED,
        AMD_MODEL_DIR=str(model_dir),
        AMD_LIMITS_PATH=str(tmp_path / "limits.json"),
        AMD_TEST_HOOKS="1",
    )
    server.start()
    try:
        pid = server.proc.pid  # type: ignore[union-attr]
        status, _, body = server.request("POST", ANALYZE, wav(click_track(120, duration_s=2.0)), OCTET, timeout_s=300)
        assert status == 200, body[:200]
        baseline = _descendants(pid)
        out: dict[str, tuple[int, bytes, float]] = {}

        def hang() -> None:
            t0 = time.perf_counter()
            s, _, b = server.request("POST", ANALYZE, HOOK_HANG + b"\0" * 64, OCTET, timeout_s=30)
            out["hang"] = (s, b, time.perf_counter() - t0)

        t = threading.Thread(target=hang)
        t.start()
        time.sleep(0.5)
        during = _descendants(pid)
        health = []
        while t.is_alive() and len(health) < 30:
            t0 = time.perf_counter()
            assert server.request("GET", "/api/health")[0] == 200
            health.append(time.perf_counter() - t0)
            time.sleep(0.05)
        t.join()
        status, body, took = out["hang"]
        assert status == 422 and json.loads(body)["code"] == "decode_timeout", body[:200]
        assert took < 2 + 1, took
        assert max(health) < 0.100, max(health)
        assert len(during - baseline) == 1  # the hanging child existed ...
        time.sleep(0.2)
        assert _descendants(pid) == baseline  # ... and is gone
        status, _, body = server.request("POST", ANALYZE, HOOK_ALLOC + b"\0" * 64, OCTET, timeout_s=30)
        assert status == 422 and json.loads(body)["code"] == "decode_failed", body[:200]
        time.sleep(0.2)
        assert _descendants(pid) == baseline
        print(f"\nU7: hang answered in {took:.2f} s (deadline 2 s), health max {max(health) * 1000:.0f} ms")
    finally:
        server.terminate()
