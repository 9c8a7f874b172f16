"""The evaluator: a motion encoder and a text encoder aligned contrastively, plus content and style heads.

It plays the part T2M's evaluator plays for HumanML3D (Guo et al. 2022, `EricGuo5513/text-to-motion`,
`networks/modules.py`: MovementConvEncoder + MotionEncoderBiGRUCo, TextEncoderBiGRUCo): every embedding metric
of `amd.eval.metrics` (FID, R-precision, MultiModal Dist, Diversity, MultiModality) and the content and style
accuracies are measured in its space. It is trained on the real training split only (`amd.eval.train_evaluator`),
then frozen and hashed (`weights_sha256`) before any comparison.

  motion  raw 263-d features (T, 263), T in 40..196 frames, a multiple of 4
          -> drop the 4 foot contacts (T2M's evaluator does the same: real contacts are 0/1, generated ones are
             not, and the evaluator must judge the motion, not that) -> normalise with the training split's
             mean/std (stored in the weights)
          -> per-frame linear -> two 1-D convolutions, kernel 4 stride 2 (T2M's movement encoder: one token per
             4 frames) -> `layers` transformer layers over those tokens (T2M uses a bidirectional GRU; self-
             attention over <= 49 tokens is faster on one CPU core) -> masked mean -> linear -> `embed_dim`
  text    the MiniLM caption embedding (384, amd.text_encoder) -> MLP -> `embed_dim`
  heads   content and style logits from the motion embedding (before normalisation)

Both embeddings are L2-normalised: the contrastive loss is InfoNCE on cosine similarity (CLIP/TMR style), and
the Euclidean distances the T2M metrics take are then a monotone function of it (|a - b|^2 = 2 - 2 cos).
Positives in the InfoNCE are the pairs of one (content, style) label: the captions are written from the labels
(DESIGN.md section 3), so two takes of one label under two of its phrasings are not negatives of each other.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..core.skeleton import FEATURE_SLICES, N_FEATURES

TEXT_DIM = 384
VERSION = 2  # of this module's network code; part of the trained evaluator's run key
UNIT = 4  # frames per motion token: the window unit
CONTACT = slice(*FEATURE_SLICES["foot_contact"])
MOTION_DIMS = N_FEATURES - (CONTACT.stop - CONTACT.start)


@dataclass(frozen=True)
class EvaluatorConfig:
    width: int = 128
    layers: int = 2
    heads: int = 4
    embed_dim: int = 256
    text_hidden: int = 512
    dropout: float = 0.1
    max_frames: int = 196
    n_content: int = 1
    n_style: int = 1

    def __post_init__(self) -> None:
        if self.width % self.heads:
            raise ValueError(f"width {self.width} is not a multiple of heads {self.heads}")
        if self.max_frames % UNIT:
            raise ValueError(f"max_frames {self.max_frames} is not a multiple of {UNIT}")

    def to_dict(self) -> dict:
        return asdict(self)


def keep_motion_dims(features: np.ndarray) -> np.ndarray:
    """(..., 263) -> (..., 259): every feature but the foot contacts."""
    return np.concatenate([features[..., : CONTACT.start], features[..., CONTACT.stop :]], axis=-1)


class MotionEncoder(nn.Module):
    def __init__(self, cfg: EvaluatorConfig) -> None:
        super().__init__()
        d = cfg.width
        self.frame_in = nn.Linear(MOTION_DIMS, d)
        self.conv1 = nn.Conv1d(d, d, 4, stride=2, padding=1)
        self.conv2 = nn.Conv1d(d, d, 4, stride=2, padding=1)
        self.act = nn.Sequential(nn.Dropout(cfg.dropout), nn.LeakyReLU(0.2))
        self.pos = nn.Parameter(torch.randn(cfg.max_frames // UNIT, d) * 0.02)
        layer = nn.TransformerEncoderLayer(
            d, cfg.heads, 4 * d, cfg.dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.transformer = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)
        self.ln = nn.LayerNorm(d)
        self.out = nn.Linear(d, cfg.embed_dim)

    def forward(self, x: Tensor, length: Tensor) -> Tensor:
        """x (B, F, 259) normalised, F a multiple of 4, padded frames (index >= length) ignored -> (B, embed_dim)."""
        b, f, _ = x.shape
        frame_mask = (torch.arange(f, device=x.device)[None] < length[:, None]).to(x.dtype)
        # Padded frames are zeroed before each convolution, so a clip's embedding does not depend on how long
        # the other clips of its batch are (the convolution's bias would otherwise leak into the padding).
        h = self.frame_in(x) * frame_mask[..., None]
        h = self.act(self.conv1(h.transpose(1, 2)))  # (B, d, F / 2)
        h = h * frame_mask[:, None, ::2]
        h = self.act(self.conv2(h)).transpose(1, 2)  # (B, F / 4, d)
        n = f // UNIT
        token_mask = frame_mask[:, ::UNIT][:, :n]
        h = (h + self.pos[:n]) * token_mask[..., None]
        h = self.transformer(h, src_key_padding_mask=token_mask == 0)
        h = self.ln(h) * token_mask[..., None]
        pooled = h.sum(dim=1) / token_mask.sum(dim=1, keepdim=True).clamp(min=1.0)
        return self.out(pooled)


class TextProjector(nn.Module):
    def __init__(self, cfg: EvaluatorConfig) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(TEXT_DIM, cfg.text_hidden),
            nn.GELU(),
            nn.Dropout(cfg.dropout),
            nn.Linear(cfg.text_hidden, cfg.text_hidden),
            nn.GELU(),
            nn.Linear(cfg.text_hidden, cfg.embed_dim),
        )

    def forward(self, text: Tensor) -> Tensor:
        return self.net(text)


class EvaluatorNet(nn.Module):
    """Motion and text encoders into one space, content and style heads on the motion embedding."""

    def __init__(self, cfg: EvaluatorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.motion = MotionEncoder(cfg)
        self.text = TextProjector(cfg)
        self.content_head = nn.Linear(cfg.embed_dim, cfg.n_content)
        self.style_head = nn.Linear(cfg.embed_dim, cfg.n_style)
        # Feature normalisation of the training split, kept with the weights so the frozen evaluator is whole.
        self.mean: Tensor
        self.std: Tensor
        self.register_buffer("mean", torch.zeros(MOTION_DIMS))
        self.register_buffer("std", torch.ones(MOTION_DIMS))

    def encode_motion(self, raw: Tensor, length: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """raw (B, F, 259) un-normalised features without contacts -> (unit embedding, content, style logits)."""
        e = self.motion((raw - self.mean) / self.std, length)
        return F.normalize(e, dim=-1), self.content_head(e), self.style_head(e)

    def encode_text(self, text: Tensor) -> Tensor:
        return F.normalize(self.text(text), dim=-1)


def contrastive_loss(text: Tensor, motion: Tensor, labels: Tensor, temperature: float) -> Tensor:
    """Symmetric InfoNCE with every pair of the same label as a positive (the probability mass on positives).

    text, motion (B, D) unit vectors of matched pairs; labels (B,) ints, pair i and j positive when equal.
    """
    logits = text @ motion.T / temperature
    pos = labels[:, None] == labels[None, :]
    neg_inf = torch.finfo(logits.dtype).min

    def side(lg: Tensor) -> Tensor:
        return -(torch.logsumexp(lg.masked_fill(~pos, neg_inf), dim=1) - torch.logsumexp(lg, dim=1)).mean()

    return 0.5 * (side(logits) + side(logits.T))


def weights_sha256(state: dict[str, Tensor]) -> str:
    """sha256 over the state dict: names in sorted order, each tensor's dtype, shape and little-endian bytes."""
    h = hashlib.sha256()
    for k in sorted(state):
        a = state[k].detach().cpu().contiguous().numpy()
        h.update(k.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<"), copy=False).tobytes())
    return h.hexdigest()
