"""The few real takes the studio's first page plays: features from the prepared cache, as JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .corpus import REPO_ROOT
from .prepare import load_prepared

STUDIO_DATA_DIR = REPO_ROOT / "web" / "public" / "data"
# One take of each kind the corpus is good at: (source, content, style) wanted, first match in id order.
SHOWCASE = (
    ("bandai", "walk-turn-left", "elderly"),
    ("bandai", "wave-right-hand", "normal"),
    ("bandai", "run", "active"),
    ("cmu-actions", "jump", ""),
    ("cmu-dance", "dance", ""),
)
MAX_FRAMES = 400  # 20 s: enough to see, small enough to load at once


def pick_showcase(takes: list[dict]) -> list[dict]:
    chosen = []
    for source, content, style in SHOWCASE:
        matches = sorted(
            (
                t
                for t in takes
                if t["source"] == source and t["content"] == content and (not style or t["style"] == style)
            ),
            key=lambda t: t["id"],
        )
        if matches:
            chosen.append(matches[0])
    return chosen


def write_studio_data(prepared: Path, out_dir: Path = STUDIO_DATA_DIR) -> Path:
    index, features, _, _, skeleton = load_prepared(prepared)
    out_dir.mkdir(parents=True, exist_ok=True)
    skeleton.save(out_dir / "skeleton.json")
    takes = []
    for t in pick_showcase(index["takes"]):
        a, b = t["feature_range"]
        f = np.round(features[a : min(b, a + MAX_FRAMES)].astype(np.float64), 5)
        takes.append(
            {
                "id": t["id"],
                "caption": t["captions"][0],
                "source": t["source"],
                "fps": skeleton.fps,
                "n_frames": len(f),
                "features": f.tolist(),
            }
        )
    tmp = out_dir / "takes.json.tmp"
    tmp.write_text(json.dumps({"takes": takes}, separators=(",", ":")))
    tmp.replace(out_dir / "takes.json")
    return out_dir
