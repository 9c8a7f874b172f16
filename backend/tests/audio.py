"""Test audio, generated here (numpy + soundfile), never downloaded or committed (RELIABILITY.md section 5)."""

from __future__ import annotations

import io

import numpy as np
import soundfile as sf

CLICK_S = 0.02
OFFSET_S = 0.5  # the first beat: a beat at 0.0 has no onset before it to be found by
ACCENT, PLAIN = 0.9, 0.3


def beat_times(bpm: float, duration_s: float, offset_s: float = OFFSET_S) -> np.ndarray:
    period = 60.0 / bpm
    return np.arange(offset_s, duration_s - CLICK_S, period)


def click_track(
    bpm: float,
    sr: int = 44_100,
    duration_s: float = 20.0,
    channels: int = 1,
    accent_every: int = 4,
    tone_hz: float = 1000.0,
    burst_s: float = CLICK_S,
) -> np.ndarray:
    """Decaying tone bursts on each beat; every `accent_every`-th (from the first) louder: the downbeat."""
    y = np.zeros(int(sr * duration_s), dtype=np.float64)
    n = int(burst_s * sr)
    t = np.arange(n) / sr
    burst = np.sin(2 * np.pi * tone_hz * t) * np.exp(-t / max(burst_s / 6, 0.003))
    for i, start in enumerate(beat_times(bpm, duration_s)):
        s = int(round(start * sr))
        amp = ACCENT if accent_every and i % accent_every == 0 else PLAIN
        y[s : s + n] += amp * burst[: len(y) - s]
    if channels == 1:
        return y.astype(np.float32)
    return np.repeat(y[:, None], channels, axis=1).astype(np.float32)


WRITE_BLOCK = 1 << 16  # libsndfile's FLAC encoder crashed here on one multi-million-sample write; blocks do not


def encode(y: np.ndarray, sr: int, fmt: str, subtype: str | None = None) -> bytes:
    buf = io.BytesIO()
    channels = 1 if y.ndim == 1 else y.shape[1]
    with sf.SoundFile(buf, "w", sr, channels, subtype=subtype, format=fmt) as f:
        for i in range(0, len(y), WRITE_BLOCK):
            f.write(y[i : i + WRITE_BLOCK])
    return buf.getvalue()


def wav(y: np.ndarray, sr: int = 44_100, subtype: str = "PCM_16") -> bytes:
    return encode(y, sr, "WAV", subtype)


def silence(duration_s: float, sr: int = 8000) -> np.ndarray:
    return np.zeros(int(duration_s * sr), dtype=np.float32)


# Every allowed container/codec of limits.json, as (name, format, subtype) for soundfile.
ALLOWED = [
    ("wav pcm_16", "WAV", "PCM_16"),
    ("wav pcm_24", "WAV", "PCM_24"),
    ("wav pcm_32", "WAV", "PCM_32"),
    ("wav float", "WAV", "FLOAT"),
    ("flac", "FLAC", "PCM_16"),
    ("ogg vorbis", "OGG", "VORBIS"),
    ("ogg opus", "OGG", "OPUS"),
    ("mp3", "MP3", "MPEG_LAYER_III"),
]


def not_audio() -> dict[str, bytes]:
    """Files that are not an allowed format, whatever they would be called."""
    import struct
    import zipfile
    import zlib

    png = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + struct.pack(">IIBBBBB", 1, 1, 8, 0, 0, 0, 0)
    png += struct.pack(">I", zlib.crc32(png[12:29]))
    z = io.BytesIO()
    with zipfile.ZipFile(z, "w") as f:
        f.writestr("track.wav", wav(click_track(120, duration_s=1.0)))
    return {
        "png": png + b"\0" * 64,
        "zip": z.getvalue(),
        "text": b"RIFF is not here, this is text pretending to be track.wav\n" * 4,
        "aiff": encode(click_track(120, duration_s=1.0), 44_100, "AIFF", "PCM_16"),
        "wav pcm_u8": encode(click_track(120, duration_s=1.0), 44_100, "WAV", "PCM_U8"),
        "wav double": encode(click_track(120, duration_s=1.0), 44_100, "WAV", "DOUBLE"),
        "empty": b"",
        "short": b"RIFF",
    }
