"""E_D, the duration network: a caption embedding -> a categorical over segment lengths L in {10, ..., 49} units.

One unit is 4 frames (0.2 s at 20 fps), so the classes span 2.0-9.8 s, the window range. Trained with
cross-entropy on the takes' natural lengths, clipped to the range; inference takes the argmax, and the studio
draws the softmax. The baseline it must beat is the per-content median length of the training takes.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import Tensor, nn

from .denoiser import TEXT_DIM

UNIT_FRAMES = 4
MIN_UNITS = 10
MAX_UNITS = 49
N_CLASSES = MAX_UNITS - MIN_UNITS + 1


@dataclass(frozen=True)
class DurationConfig:
    hidden: int = 256
    dropout: float = 0.1
    text_dim: int = TEXT_DIM

    def to_dict(self) -> dict:
        return asdict(self)


class DurationNet(nn.Module):
    def __init__(self, cfg: DurationConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.net = nn.Sequential(
            nn.Linear(cfg.text_dim, cfg.hidden),
            nn.GELU(),
            nn.Dropout(cfg.dropout),
            nn.Linear(cfg.hidden, cfg.hidden),
            nn.GELU(),
            nn.Dropout(cfg.dropout),
            nn.Linear(cfg.hidden, N_CLASSES),
        )

    def forward(self, text: Tensor) -> Tensor:
        """(B, 384) caption embeddings -> (B, 40) logits; class c is L = c + 10 units."""
        return self.net(text)


def frames_to_class(n_frames: np.ndarray | Sequence[int]) -> np.ndarray:
    """Natural lengths in frames -> class indices (units of 4 frames, rounded down, clipped to 10..49)."""
    units = np.asarray(n_frames, dtype=np.int64) // UNIT_FRAMES
    return np.clip(units, MIN_UNITS, MAX_UNITS) - MIN_UNITS


def class_to_frames(c: np.ndarray | int) -> np.ndarray:
    return (np.asarray(c) + MIN_UNITS) * UNIT_FRAMES


def accuracy(pred: np.ndarray, target: np.ndarray) -> dict[str, float]:
    """Top-1 and within-one-unit accuracy of predicted classes."""
    pred, target = np.asarray(pred), np.asarray(target)
    return {
        "top1": float(np.mean(pred == target)) if len(target) else 0.0,
        "within1": float(np.mean(np.abs(pred - target) <= 1)) if len(target) else 0.0,
    }


def median_baseline(train_groups: Sequence[str], train_classes: np.ndarray) -> dict[str, int]:
    """Per group (content) the median class of the training examples, rounded down to a class (lower median)."""
    by: dict[str, list[int]] = defaultdict(list)
    for g, c in zip(train_groups, np.asarray(train_classes).tolist(), strict=True):
        by[g].append(int(c))
    return {g: sorted(cs)[(len(cs) - 1) // 2] for g, cs in by.items()}


def baseline_predict(table: dict[str, int], groups: Sequence[str], fallback: int) -> np.ndarray:
    """The baseline's class for each group; groups the training split never saw get `fallback`."""
    return np.array([table.get(g, fallback) for g in groups], dtype=np.int64)


@torch.no_grad()
def predict(model: DurationNet, text: Tensor) -> np.ndarray:
    model.eval()
    return model(text).argmax(dim=-1).cpu().numpy()
