"""The prepared data as the evaluation reads it: raw features, joints, takes, windows, captions and labels.

Raw (un-normalised) features: the evaluator normalises with its own stored statistics, generated motions are
de-normalised with the model's. The .npz members are memory-mapped when stored uncompressed (prepare uses
np.savez), so a process reads only the rows it touches (compound.npz is ~0.8 GB).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..data.labels import content_vocabulary, style_vocabulary


def npz_member(path: Path, name: str) -> np.ndarray:
    """One array of an .npz file: memory-mapped (read-only) when stored uncompressed, else read whole."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(f"{name}.npy")
        if info.compress_type == zipfile.ZIP_STORED:
            with path.open("rb") as f:
                f.seek(info.header_offset)
                local = f.read(30)
                # local file header: name length at byte 26, extra length at byte 28 (PKWARE APPNOTE 4.3.7)
                n_name = int.from_bytes(local[26:28], "little")
                n_extra = int.from_bytes(local[28:30], "little")
                start = info.header_offset + 30 + n_name + n_extra
                f.seek(start)
                version = np.lib.format.read_magic(f)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
                else:
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
                offset = f.tell()
            return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape, order="F" if fortran else "C")
    with np.load(path) as m:
        return m[name]


@dataclass
class EvalData:
    """Takes, windows and captions of one prepared folder, with their labels as class indices."""

    folder: Path
    takes: list[dict]
    windows: np.ndarray  # (W, 3) take, start, length
    features: np.ndarray  # (rows, 263) raw, memory-mapped
    joints: np.ndarray  # (rows', 22, 3)
    mean: np.ndarray
    std: np.ndarray
    captions: list[str]  # all_captions(takes) order
    caption_row: dict[str, int]
    contents: list[str]
    styles: list[str]
    compound: dict | None = None
    content_of: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # per take
    style_of: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def key(self) -> str:
        return self.folder.name

    def split_windows(self, split: str) -> np.ndarray:
        """Indices into `windows` of the windows whose take is in `split`."""
        return np.array([i for i, (ti, _, _) in enumerate(self.windows) if self.takes[ti]["split"] == split], np.int64)

    def window_features(self, w: int, start: int = 0, length: int | None = None) -> np.ndarray:
        ti, s, n = (int(v) for v in self.windows[w])
        r0 = self.takes[ti]["feature_range"][0] + s + start
        return np.asarray(self.features[r0 : r0 + (n - start if length is None else length)], dtype=np.float32)

    def window_joints(self, w: int) -> np.ndarray:
        """Canonical joints of a window's frames (a take has one more joint frame than feature frames)."""
        ti, s, n = (int(v) for v in self.windows[w])
        j0 = self.takes[ti]["joint_range"][0] + s
        return np.asarray(self.joints[j0 : j0 + n], dtype=np.float32)


def load_eval_data(folder: Path) -> EvalData:
    index = json.loads((folder / "index.json").read_text())
    takes: list[dict] = index["takes"]
    captions: dict[str, None] = {}
    for t in takes:
        for c in t["captions"] + t.get("heldout_captions", []):
            captions[c] = None
    with np.load(folder / "stats.npz") as s:
        mean, std = s["mean"].astype(np.float32), s["std"].astype(np.float32)
    # The vocabularies of labels.py, so class indices do not depend on which takes a folder holds; a label
    # outside them (synthetic test data) is appended in sorted order.
    contents = content_vocabulary()
    styles = style_vocabulary()
    contents += sorted({t["content"] for t in takes} - set(contents))
    styles += sorted({t["style"] for t in takes} - set(styles))
    ci, si = {c: i for i, c in enumerate(contents)}, {s: i for i, s in enumerate(styles)}
    data = EvalData(
        folder=folder,
        takes=takes,
        windows=np.array(index["windows"], dtype=np.int64).reshape(-1, 3),
        features=npz_member(folder / "motion.npz", "features"),
        joints=npz_member(folder / "motion.npz", "joints"),
        mean=mean,
        std=std,
        captions=list(captions),
        caption_row={c: i for i, c in enumerate(captions)},
        contents=contents,
        styles=styles,
        compound=index.get("compound_pairs"),
        content_of=np.array([ci[t["content"]] for t in takes], np.int64),
        style_of=np.array([si[t["style"]] for t in takes], np.int64),
    )
    return data


def embed_all_captions(data: EvalData, cache_path: str = "") -> np.ndarray:
    """(captions, 384) MiniLM embeddings of every caption of the folder, through the shared embedding cache."""
    from ..text_encoder import EmbeddingCache

    return EmbeddingCache(path=cache_path or None).get_many(data.captions)
