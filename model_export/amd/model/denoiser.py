"""The AMD module: a transformer encoder that predicts x0 of the current segment's normalised 263-d features.

Conditioning follows the paper's z = C(C(C(z_m^{i-1}, z_c^{i-1}) + RM(z_c^i), z_t), z_m^i, PE(F^i)) as one
token sequence (C = concatenation along the sequence):

  token            from                                                    count
  timestep         sinusoid(t) -> MLP                                       1
  length           learned embedding of F^i in frames-per-token units       1
  text_prev        shared text linear(z_c^{i-1}) + type embedding           1   (masked with prev motion)
  text_cur         shared text linear(RM(z_c^i)) + type embedding           1   (RM: zeros = the null text)
  prev motion      motion_in(last P frames, fpt per token) + prev PE        P / fpt
  current motion   motion_in(x_t, fpt per token) + frame PE                 F / fpt   (<= max_frames / fpt)
                   + music_in(per-frame condition, zero and masked when absent)

The previous motion goes through the same `motion_in` linear as the noisy current motion. "No previous
segment" is prev_mask all zero: the prev motion tokens and the text_prev token are left out of attention, so
a first or single segment runs through the same network. The null text for classifier-free guidance is the
zero vector (text embeddings are unit vectors, so zero is never a real caption; the text linear's bias makes
it a learned null), which keeps the exported step a function of plain tensors:

  forward(x_t, t, prev_motion, prev_mask, text_prev, text_cur, length, music, music_mask) -> x0

with x_t (B, F, 263), t (B,) int, prev_motion (B, P, 263) right-aligned (its last row is the frame just before
the segment; fewer frames are padded on the left with prev_mask 0), prev_mask (B, P), text_* (B, 384),
length (B,) frames (<= F, a multiple of fpt), music (B, F, n_music), music_mask (B, F). Padded frames (index >=
length) are zeroed and their tokens left out of attention, so they change nothing in the valid outputs.

With adaln (DiT's adaLN-Zero, Peebles & Xie 2023), every block also reads c = time_mlp(t) + text_in(RM(z_c^i)):
SiLU(c) -> a linear -> shift, scale and gate for both sublayers, the linear zero at init so each block starts as
the identity. The text tokens alone are DiT's "in-context" conditioning, the weakest of its four; model
c395f5041d35 had only them and drew "raises the right hand" as a wave (single content accuracy 0.81 against
real motion's 0.96). With adaln the current text reaches every token of every layer, not only through attention:
the shipped weights have it (0.89 as 964fd01fda24 at 5 steps, 0.90 as 722e0c225710 at 10; budget.json).

The output head writes each current token's fpt frames and, with out_overlap = o > 0, o more on either side
that add into its neighbours' (`_overlap_add`): without it every token boundary was a step in the recovered
joints. The shipped model has o = 2 (configs/budget.json's notes hold the measurement).

Only plain ops (Linear, LayerNorm, MatMul, Softmax, GELU via erf, Gather, Where), no fused attention kernel:
the same graph exports to ONNX for onnxruntime-web (the tests export it and compare onnxruntime's output).

Size (configs/budget.json's notes hold the measurements): 192 wide, 4 layers, 4 frames per token, 40 previous
frames = 63 tokens and 0.56 GFLOP per guided step at 196 frames (0.60 with the overlapping head,
`forward_flops`), ~100 training samples/s on two cores. The WASM budget binds, not training: <= 0.8 GFLOP for
10 DDIM steps, ~0.4 for 20 (FACTS.md section 12).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..core.skeleton import N_FEATURES

TEXT_DIM = 384


@dataclass(frozen=True)
class DenoiserConfig:
    width: int = 192
    depth: int = 4
    heads: int = 4
    mlp_ratio: int = 4
    frames_per_token: int = 4  # divides the window unit (4 frames), so a segment is a whole number of tokens
    prev_frames: int = 40  # the last 2 s of the previous segment
    max_frames: int = 196  # 9.8 s
    n_music: int = 4  # the reserved per-frame condition channel (section 9: beat phase sin/cos, pulse, energy)
    out_overlap: int = 0  # frames each current token's output also writes into each neighbour (overlap-add)
    dropout: float = 0.1
    adaln: bool = False  # adaLN-Zero from the timestep and the current text in every block (see the docstring)
    n_features: int = N_FEATURES
    text_dim: int = TEXT_DIM

    def __post_init__(self) -> None:
        if self.width % self.heads:
            raise ValueError(f"width {self.width} is not a multiple of heads {self.heads}")
        for name in ("prev_frames", "max_frames"):
            if getattr(self, name) % self.frames_per_token:
                raise ValueError(f"{name} {getattr(self, name)} is not a multiple of frames_per_token")
        if not 0 <= self.out_overlap <= self.frames_per_token:
            raise ValueError(f"out_overlap {self.out_overlap} must be within 0..frames_per_token")

    @property
    def n_tokens(self) -> int:
        """Sequence length at the longest segment: 4 condition tokens + prev tokens + current tokens."""
        return 4 + (self.prev_frames + self.max_frames) // self.frames_per_token

    def to_dict(self) -> dict:
        return asdict(self)


def forward_flops(cfg: DenoiserConfig, batch: int = 2, frames: int | None = None) -> dict[str, float]:
    """Multiply-adds x 2 of one forward at `frames` current frames (default the longest), batch 2 = a guided step.

    "transformer" is FACTS.md section 12's L * B * (24 D^2 N + 4 N^2 D); "projections" adds the motion in/out
    linears, the music and text linears and the timestep MLP, which that formula leaves out.
    """
    frames = cfg.max_frames if frames is None else frames
    d, k = cfg.width, cfg.frames_per_token
    n_prev, n_cur = cfg.prev_frames // k, frames // k
    n = 4 + n_prev + n_cur
    per_token = 2 * (4 + 2 * cfg.mlp_ratio) * d * d  # qkv, out, MLP: 24 D^2 at mlp_ratio 4
    transformer = cfg.depth * batch * (per_token * n + 4 * n * n * d)
    motion_in = 2 * (n_prev + n_cur) * k * cfg.n_features * d
    motion_out = 2 * n_cur * d * (k + 2 * cfg.out_overlap) * cfg.n_features
    music_in = 2 * n_cur * k * cfg.n_music * d
    cond = 2 * (2 * cfg.text_dim * d + 2 * d * d)
    if cfg.adaln:
        cond += cfg.depth * 2 * 6 * d * d  # each block's modulation linear
    projections = batch * (motion_in + motion_out + music_in + cond)
    return {"tokens": n, "transformer": transformer, "projections": projections, "total": transformer + projections}


def timestep_embedding(t: Tensor, dim: int, max_period: float = 10000.0) -> Tensor:
    """(B,) timesteps -> (B, dim) sinusoids, as in DDPM/MDM."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32, device=t.device) / half)
    args = t.to(torch.float32)[:, None] * freqs[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=-1)


class SelfAttention(nn.Module):
    def __init__(self, cfg: DenoiserConfig) -> None:
        super().__init__()
        self.heads, self.width = cfg.heads, cfg.width
        self.head_dim = cfg.width // cfg.heads
        self.qkv = nn.Linear(cfg.width, 3 * cfg.width)
        self.proj = nn.Linear(cfg.width, cfg.width)
        self.dropout = nn.Dropout(cfg.dropout)

    def forward(self, x: Tensor, key_bias: Tensor) -> Tensor:
        """x (B, N, D); key_bias (B, 1, 1, N): 0 for tokens to attend to, a large negative number otherwise."""
        b, n = x.shape[0], x.shape[1]
        q, k, v = self.qkv(x).split(self.width, dim=-1)
        q = q.reshape(b, n, self.heads, self.head_dim).transpose(1, 2)
        k = k.reshape(b, n, self.heads, self.head_dim).transpose(1, 2)
        v = v.reshape(b, n, self.heads, self.head_dim).transpose(1, 2)
        att = (q @ k.transpose(-2, -1)) * (1.0 / math.sqrt(self.head_dim)) + key_bias
        att = self.dropout(torch.softmax(att, dim=-1))
        y = (att @ v).transpose(1, 2).reshape(b, n, self.width)
        return self.dropout(self.proj(y))


class MLP(nn.Module):
    def __init__(self, cfg: DenoiserConfig) -> None:
        super().__init__()
        self.fc = nn.Linear(cfg.width, cfg.mlp_ratio * cfg.width)
        self.proj = nn.Linear(cfg.mlp_ratio * cfg.width, cfg.width)
        self.dropout = nn.Dropout(cfg.dropout)

    def forward(self, x: Tensor) -> Tensor:
        return self.dropout(self.proj(F.gelu(self.fc(x))))


class Block(nn.Module):
    """Pre-LN transformer block."""

    def __init__(self, cfg: DenoiserConfig) -> None:
        super().__init__()
        self.ln_1 = nn.LayerNorm(cfg.width)
        self.attn = SelfAttention(cfg)
        self.ln_2 = nn.LayerNorm(cfg.width)
        self.mlp = MLP(cfg)
        self.ada = nn.Sequential(nn.SiLU(), nn.Linear(cfg.width, 6 * cfg.width)) if cfg.adaln else None

    def forward(self, x: Tensor, key_bias: Tensor, cond: Tensor) -> Tensor:
        """cond (B, 1, D): the adaLN condition, read only when the block has one."""
        if self.ada is None:
            x = x + self.attn(self.ln_1(x), key_bias)
            return x + self.mlp(self.ln_2(x))
        shift_1, scale_1, gate_1, shift_2, scale_2, gate_2 = self.ada(cond).chunk(6, dim=-1)
        x = x + gate_1 * self.attn(self.ln_1(x) * (1 + scale_1) + shift_1, key_bias)
        return x + gate_2 * self.mlp(self.ln_2(x) * (1 + scale_2) + shift_2)


class Denoiser(nn.Module):
    """x0-prediction of the current segment from (x_t, t, previous motion and text, current text, length, music)."""

    def __init__(self, cfg: DenoiserConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, k = cfg.width, cfg.frames_per_token
        self.motion_in = nn.Linear(k * cfg.n_features, d)  # shared by the previous and the noisy current motion
        self.music_in = nn.Linear(k * cfg.n_music, d)
        self.text_in = nn.Linear(cfg.text_dim, d)  # shared by the previous and the current text
        self.time_mlp = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.length_emb = nn.Embedding(cfg.max_frames // k + 1, d)
        self.type_emb = nn.Embedding(4, d)  # text_prev, text_cur, prev motion, current motion
        self.prev_pos = nn.Parameter(torch.zeros(cfg.prev_frames // k, d))
        self.cur_pos = nn.Parameter(torch.zeros(cfg.max_frames // k, d))
        self.drop = nn.Dropout(cfg.dropout)
        self.blocks = nn.ModuleList([Block(cfg) for _ in range(cfg.depth)])
        self.ln_f = nn.LayerNorm(d)
        self.motion_out = nn.Linear(d, (k + 2 * cfg.out_overlap) * cfg.n_features)
        self.apply(self._init_weights)
        nn.init.normal_(self.prev_pos, std=0.02)
        nn.init.normal_(self.cur_pos, std=0.02)
        for block in self.blocks:
            if isinstance(block, Block) and block.ada is not None:  # adaLN-Zero: every block starts as the identity
                linear = block.ada[1]
                assert isinstance(linear, nn.Linear)
                nn.init.zeros_(linear.weight)
                nn.init.zeros_(linear.bias)
        # The music channel starts silent: a model trained without music is unchanged by adding it later.
        nn.init.zeros_(self.music_in.weight)

    @staticmethod
    def _init_weights(module: nn.Module) -> None:
        if isinstance(module, nn.Linear):
            nn.init.normal_(module.weight, std=0.02)
            if module.bias is not None:
                nn.init.zeros_(module.bias)
        elif isinstance(module, nn.Embedding):
            nn.init.normal_(module.weight, std=0.02)

    def _tokens(self, frames: Tensor, n_tokens: int) -> Tensor:
        """(B, n_tokens * fpt, C) per-frame values -> (B, n_tokens, fpt * C): fpt consecutive frames per token."""
        b, _, c = frames.shape
        return frames.reshape(b, n_tokens, self.cfg.frames_per_token * c)

    def forward(
        self,
        x_t: Tensor,
        t: Tensor,
        prev_motion: Tensor,
        prev_mask: Tensor,
        text_prev: Tensor,
        text_cur: Tensor,
        length: Tensor,
        music: Tensor,
        music_mask: Tensor,
    ) -> Tensor:
        cfg = self.cfg
        k = cfg.frames_per_token
        b, f, _ = x_t.shape
        n_cur, n_prev = f // k, cfg.prev_frames // k
        dtype = x_t.dtype

        frame_idx = torch.arange(f, device=x_t.device)
        cur_frame_mask = (frame_idx[None, :] < length[:, None]).to(dtype)  # (B, F)
        cur_token_mask = cur_frame_mask[:, ::k]  # lengths are whole tokens
        prev_frame_mask = prev_mask.to(dtype)
        prev_token_mask = self._tokens(prev_frame_mask[..., None], n_prev).amax(dim=-1)  # (B, n_prev)
        has_prev = prev_frame_mask.amax(dim=-1, keepdim=True)  # (B, 1)

        types = self.type_emb.weight
        z_t = self.time_mlp(timestep_embedding(t, cfg.width))[:, None]
        z_len = self.length_emb(torch.div(length, k, rounding_mode="floor"))[:, None]
        z_text_prev = (self.text_in(text_prev) + types[0])[:, None]
        text_cur_in = self.text_in(text_cur)
        z_text_cur = (text_cur_in + types[1])[:, None]
        prev = self.motion_in(self._tokens(prev_motion * prev_frame_mask[..., None], n_prev))
        z_prev = prev + self.prev_pos + types[2]
        cur = self.motion_in(self._tokens(x_t * cur_frame_mask[..., None], n_cur))
        music_frames = music * (music_mask.to(dtype) * cur_frame_mask)[..., None]
        music_token_mask = self._tokens((music_mask.to(dtype) * cur_frame_mask)[..., None], n_cur).amax(dim=-1)
        cur = cur + self.music_in(self._tokens(music_frames, n_cur)) * music_token_mask[..., None]
        z_cur = cur + self.cur_pos[:n_cur] + types[3]

        z = torch.cat([z_t, z_len, z_text_prev, z_text_cur, z_prev, z_cur], dim=1)
        ones = torch.ones_like(has_prev)
        key_mask = torch.cat([ones, ones, has_prev, ones, prev_token_mask * has_prev, cur_token_mask], dim=1)
        key_bias = ((1.0 - key_mask) * -1e9)[:, None, None, :]

        cond = z_t + text_cur_in[:, None] if cfg.adaln else z_t  # blocks without adaLN never read it
        z = self.drop(z)
        for block in self.blocks:
            z = block(z, key_bias, cond)
        out = self.motion_out(self.ln_f(z[:, -n_cur:])) * cur_token_mask[..., None]  # (B, n_cur, (fpt + 2o) 263)
        return self._overlap_add(out).reshape(b, f, cfg.n_features) * cur_frame_mask[..., None]

    def _overlap_add(self, out: Tensor) -> Tensor:
        """(B, n, (fpt + 2o) * C) token outputs -> (B, n, fpt, C) frames: token i writes frames i*fpt - o ..
        (i+1)*fpt + o - 1, and the overlapping parts add up.

        With o = 0 (every token writes only its own frames) the recovered joints jumped at every token boundary:
        the third difference across a boundary was ~18x the one inside a token (2026-12-14, shipped model 4
        frames per token). Overlap lets two neighbouring tokens agree on the frames they share. Padded tokens
        were zeroed by the caller, so they add nothing to the last valid token. Slices and Concat only (ONNX).
        """
        cfg = self.cfg
        k, o, c = cfg.frames_per_token, cfg.out_overlap, cfg.n_features
        b, n, _ = out.shape
        y = out.reshape(b, n, k + 2 * o, c)
        own = y[:, :, o : o + k]
        if o == 0:
            return own
        token = y.new_zeros(b, 1, o, c)
        middle = y.new_zeros(b, n, k - o, c)
        from_prev = torch.cat([token, y[:, :-1, o + k :]], dim=1)  # token i-1's right tail -> token i's head
        from_next = torch.cat([y[:, 1:, :o], token], dim=1)  # token i+1's left tail -> token i's end
        return own + torch.cat([from_prev, middle], dim=2) + torch.cat([middle, from_next], dim=2)

    def num_params(self) -> int:
        return sum(p.numel() for p in self.parameters())


def grow_overlap(state: dict[str, Tensor], cfg: DenoiserConfig) -> dict[str, Tensor]:
    """A state dict of the same denoiser without output overlap -> one for `cfg` that computes the same function.

    The token's own frames keep their output rows; the new tail rows start at zero, so a fine-tune with
    out_overlap > 0 starts from exactly its parent's predictions.
    """
    k, o, c = cfg.frames_per_token, cfg.out_overlap, cfg.n_features
    grown = dict(state)
    for name in ("motion_out.weight", "motion_out.bias"):
        old = state[name]
        if old.shape[0] != k * c:
            raise ValueError(f"{name} has {old.shape[0]} rows, a head without overlap has {k * c}")
        new = old.new_zeros(((k + 2 * o) * c, *old.shape[1:]))
        new[o * c : (o + k) * c] = old
        grown[name] = new
    return grown
