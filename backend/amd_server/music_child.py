"""Music analysis as it runs inside the killable child: decode, count, resample, then tempo, beats, downbeats and
onset strength (librosa). The parent side (limits, sniffing, the deadline) is `amd_server.music`.

The child is forked from a warm parent (`music_warm`, multiprocessing's fork server with librosa imported and its
numba functions compiled once), so a request pays neither the import nor the JIT. First thing after the fork
it caps its own address space (RLIMIT_AS) and runs on one thread; then it decodes the upload block by block,
downmixing and resampling as it goes, and counts the decoded duration while decoding, so a small file that
decodes to hours (silence compresses to nothing) is stopped at the limit and never held whole.

Analysis, at ANALYSIS_SR with a HOP-sample hop (60 frames/s, three per output frame at 20 fps):
- the log-power mel spectrogram, computed in chunks of CHUNK_FRAMES frames that reproduce librosa's centred
  STFT exactly (zero padding of n_fft/2 at both ends), so 10 minutes never need one 300 MB STFT;
- onset strength = `librosa.onset.onset_strength` on that spectrogram (librosa's own lag and centring);
- beats = `librosa.beat.beat_track` on the onset envelope (its tempo prior from at most TEMPO_WINDOW_S in the
  middle of the track, which bounds the cost of a 10-minute upload), its grid continued to the track's ends while the
  onsets support it (`_extend_grid`); tempo = 60 / the mean of the inter-beat intervals
  near their median (the beat grid's own period: finer than the tempogram's lag bins at 60 frames/s);
- downbeats: the beat phase (of BEATS_PER_BAR) whose beats carry the most energy, every BEATS_PER_BAR-th beat
  from there (an accented first beat of the bar, as in most dance music; no meter detection);
- silence (no energy at all) gives tempo null and no beats. Every number is finite and rounded, so the JSON is
  strict and a repeat is byte-identical.
"""

from __future__ import annotations

import io
import resource
import time
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

ANALYSIS_SR = 24_000
HOP = 400  # 60 frames per second
N_FFT = 2048
N_MELS = 128
OUTPUT_FPS = 20
CHUNK_FRAMES = 3600  # 60 s of frames per STFT chunk
READ_BLOCK = 32_768  # decoded frames per read
BEATS_PER_BAR = 4
TEMPO_WINDOW_S = 60
EDGE_SUPPORT = 0.5  # an extrapolated beat needs half the median onset strength of the tracked beats
EDGE_SNAP = 2  # frames either side of the extrapolated position searched for the onset peak
IBI_TOLERANCE = 0.25  # inter-beat intervals within 25 % of the median define the tempo
ROUND_S = 4  # 0.1 ms
ROUND_ONSET = 4

# soundfile's names -> the codec names of limits.json's audio_formats
SF_FORMATS = {"WAV": "wav", "FLAC": "flac", "OGG": "ogg", "MP3": "mp3"}
SF_CODECS = {
    "PCM_16": "pcm_16",
    "PCM_24": "pcm_24",
    "PCM_32": "pcm_32",
    "FLOAT": "float",
    "VORBIS": "vorbis",
    "OPUS": "opus",
    "MPEG_LAYER_III": "mp3",
}

# Test hooks (RELIABILITY.md U7): only with AMD_TEST_HOOKS=1, which also pins the server to loopback.
HOOK_HANG = b"AMD-TEST-HOOK-HANG"
HOOK_ALLOC = b"AMD-TEST-HOOK-ALLOC"
HOOK_ALLOC_BYTES = 4 << 30


class Refused(Exception):
    """A refusal with a stable problem code (unsupported_media, audio_too_long, decode_failed)."""

    def __init__(self, code: str) -> None:
        super().__init__(code)
        self.code = code


def decode(data: bytes, rules: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
    """The upload as mono float32 at ANALYSIS_SR, and what it was; refuses by code."""
    import soundfile as sf
    import soxr

    try:
        f = sf.SoundFile(io.BytesIO(data))
    except (sf.LibsndfileError, RuntimeError, TypeError, ValueError) as e:
        raise Refused("decode_failed") from e
    with f:
        container = SF_FORMATS.get(f.format)
        codec = "flac" if container == "flac" else SF_CODECS.get(f.subtype)
        if container != rules["container"] or codec not in rules["codecs"].get(container, ()):
            raise Refused("unsupported_media")
        channels, rate = f.channels, f.samplerate
        if not rules["channels"][0] <= channels <= rules["channels"][1]:
            raise Refused("unsupported_media")
        if not rules["sample_rate_hz"][0] <= rate <= rules["sample_rate_hz"][1]:
            raise Refused("unsupported_media")
        max_frames = int(rules["max_decoded_s"] * rate)
        stream = soxr.ResampleStream(rate, ANALYSIS_SR, 1, dtype="float32")
        parts: list[np.ndarray] = []
        decoded = 0
        try:
            while True:
                block = f.read(READ_BLOCK, dtype="float32", always_2d=True)
                if not len(block):
                    break
                decoded += len(block)
                if decoded > max_frames:
                    raise Refused("audio_too_long")
                parts.append(stream.resample_chunk(block.mean(axis=1)))
        except (sf.LibsndfileError, RuntimeError) as e:
            if decoded == 0:  # a damaged tail keeps the decoded prefix; nothing decodable is a failure
                raise Refused("decode_failed") from e
        parts.append(stream.resample_chunk(np.zeros(0, dtype=np.float32), last=True))
    if decoded == 0:
        raise Refused("decode_failed")
    y = np.concatenate(parts).astype(np.float32, copy=False)
    if not np.isfinite(y).all():  # float WAVs can carry NaN/Inf samples
        y = np.nan_to_num(y, nan=0.0, posinf=0.0, neginf=0.0)
    info = {"format": container, "codec": codec, "channels": channels, "sample_rate_hz": rate}
    return y, {**info, "duration_s": round(decoded / rate, ROUND_S)}


def mel_power(y: np.ndarray) -> np.ndarray:
    """librosa.feature.melspectrogram(y, sr, n_fft, hop, center=True, pad_mode="constant"), in chunks."""
    import librosa

    n_frames = 1 + len(y) // HOP
    padded = np.pad(y, N_FFT // 2)
    out = np.empty((N_MELS, n_frames), dtype=np.float32)
    for a in range(0, n_frames, CHUNK_FRAMES):
        b = min(n_frames, a + CHUNK_FRAMES)
        seg = padded[a * HOP : (b - 1) * HOP + N_FFT]
        if len(seg) < N_FFT:
            seg = np.pad(seg, (0, N_FFT - len(seg)))
        out[:, a:b] = librosa.feature.melspectrogram(
            y=seg, sr=ANALYSIS_SR, n_fft=N_FFT, hop_length=HOP, center=False, n_mels=N_MELS
        )[:, : b - a]
    return out


def _tempo(beat_times: np.ndarray) -> float | None:
    if len(beat_times) < 2:
        return None
    ibi = np.diff(beat_times)
    near = ibi[np.abs(ibi - np.median(ibi)) <= IBI_TOLERANCE * np.median(ibi)]
    period = float(near.mean()) if len(near) else float(np.median(ibi))
    return round(60.0 / period, 2) if period > 0 else None


def _extend_grid(beats: np.ndarray, onset: np.ndarray) -> np.ndarray:
    """Continues the tracked beat grid towards both ends while onsets support it: librosa's tracker settles in
    over the first beats and trims weak ones at the edges, which would drop the first bar of a track."""
    if len(beats) < 2:
        return beats
    period = float(np.median(np.diff(beats)))
    floor = EDGE_SUPPORT * float(np.median(onset[beats]))
    found = list(beats)
    for direction, start in ((-1, beats[0]), (1, beats[-1])):
        at = float(start)
        while True:
            at += direction * period
            centre = int(round(at))
            if not -EDGE_SNAP <= centre < len(onset) + EDGE_SNAP:
                break
            lo, hi = max(0, centre - EDGE_SNAP), min(len(onset), centre + EDGE_SNAP + 1)
            if hi <= lo:
                break
            best = lo + int(np.argmax(onset[lo:hi]))
            if onset[best] < floor or floor <= 0 or (best - at + direction * period) * direction <= 0:
                break  # unsupported, or it snapped back onto the beat before (no progress)
            found.append(best)
            at = float(best)
    return np.unique(np.asarray(found, dtype=int))


def _downbeats(beats: np.ndarray, energy: np.ndarray) -> np.ndarray:
    if len(beats) < BEATS_PER_BAR:
        return beats[:1]
    # energy near each beat: the strongest frame within +-2 frames (onset frames lead or lag by a frame)
    near = np.array([energy[max(0, b - 2) : b + 3].max() for b in beats])
    scores = [near[k::BEATS_PER_BAR].mean() for k in range(BEATS_PER_BAR)]
    return beats[int(np.argmax(scores)) :: BEATS_PER_BAR]


def analyze(y: np.ndarray) -> dict[str, Any]:
    import librosa

    mel = mel_power(y)
    energy = mel.sum(axis=0)
    onset = librosa.onset.onset_strength(
        S=librosa.power_to_db(mel, ref=np.max), sr=ANALYSIS_SR, n_fft=N_FFT, hop_length=HOP
    )
    onset = np.nan_to_num(onset, nan=0.0, posinf=0.0, neginf=0.0)
    group = ANALYSIS_SR // HOP // OUTPUT_FPS
    n_out = -(-len(onset) // group)
    pooled = np.pad(onset, (0, n_out * group - len(onset))).reshape(n_out, group).max(axis=1)
    peak = float(pooled.max()) if len(pooled) else 0.0
    values = (pooled / peak).round(ROUND_ONSET) if peak > 0 else np.zeros(n_out)

    if not energy.any() or peak <= 0:
        beats = np.zeros(0, dtype=int)
    else:
        # librosa's tempo estimate (a tempogram over every frame) is most of the cost of a long track: it is
        # taken over at most TEMPO_WINDOW_S from the middle, and the beat tracker's dynamic programme then runs
        # over the whole envelope with that tempo
        window = TEMPO_WINDOW_S * ANALYSIS_SR // HOP
        mid = max(0, (len(onset) - window) // 2)
        prior = librosa.feature.tempo(onset_envelope=onset[mid : mid + window], sr=ANALYSIS_SR, hop_length=HOP)
        _, beats = librosa.beat.beat_track(
            onset_envelope=onset, sr=ANALYSIS_SR, hop_length=HOP, bpm=float(prior[0]), units="frames"
        )
        beats = _extend_grid(np.unique(np.asarray(beats, dtype=int)), onset)
    beat_times = librosa.frames_to_time(beats, sr=ANALYSIS_SR, hop_length=HOP)
    down_times = librosa.frames_to_time(_downbeats(beats, energy), sr=ANALYSIS_SR, hop_length=HOP)
    return {
        "tempo_bpm": _tempo(beat_times),
        "beats_s": [round(float(t), ROUND_S) for t in beat_times],
        "downbeats_s": [round(float(t), ROUND_S) for t in down_times],
        "onset": {"fps": OUTPUT_FPS, "values": [float(v) for v in values]},
    }


def _limit_self(address_space_bytes: int) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (address_space_bytes, address_space_bytes))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))


def child_main(conn: Connection, rules: dict[str, Any]) -> None:
    """The child: caps itself, reads the upload from the pipe, answers ("ok", result) or ("error", code)."""
    try:
        _limit_self(rules["address_space_bytes"])
        data = conn.recv_bytes()
        if rules["test_hooks"] and data.startswith(HOOK_HANG):
            while True:
                time.sleep(60)
        if rules["test_hooks"] and data.startswith(HOOK_ALLOC):
            hog = np.ones(HOOK_ALLOC_BYTES, dtype=np.uint8)
            conn.send(("ok", {"bytes": int(hog.sum())}))
            return
        y, info = decode(data, rules)
        del data
        conn.send(("ok", {**info, **analyze(y)}))
    except Refused as e:
        conn.send(("error", e.code))
    except MemoryError:
        conn.send(("error", "decode_failed"))
    except Exception:  # anything else a hostile file provokes in a decoder is its failure, not the server's
        conn.send(("error", "decode_failed"))
    finally:
        conn.close()


def warm_up() -> None:
    """Compile librosa's numba functions once, in the warm parent the children are forked from."""
    t = np.arange(2 * ANALYSIS_SR) / ANALYSIS_SR
    y = (np.sin(2 * np.pi * 440 * t) * (np.mod(t, 0.5) < 0.05)).astype(np.float32)
    analyze(y)
