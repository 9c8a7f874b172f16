"""Compound pairs: two takes joined where they match, as motion graphs do (DESIGN.md section 3).

The metric. For a feature frame p, the descriptor is [ric_p / sqrt(21), w * vel_p / sqrt(22)]: the
root-relative positions of joints 1..21 with the facing removed (the `ric` slice, heights absolute)
and the velocities of all 22 joints in the root frame (the `local_vel` slice), metres and metres per
frame. The distance between two frames is the Euclidean distance of their descriptors,

    D(p, q) = sqrt( mean_j |ric_p,j - ric_q,j|^2 + w^2 mean_j |vel_p,j - vel_q,j|^2 )   (metres),

with w = 5 frames: a velocity mismatch counts as the position gap it opens in a quarter of a second,
half the crossfade. Positions alone would join a still pose to the same pose passed at speed; the
velocity term keeps a stride's phase and a gesture's rest apart. D ignores the root's XZ position and
facing, which the join sets (B is placed to continue A).

The search. A join is a frame i in A's end region (its last 1.5 s, leaving the crossfade's 10 frames
after i and at least 40 frames before it) and a frame j in B's start region (its first 1.5 s, leaving
at least 40 frames after it), B a different take whose (content, style) differs from A's, both of one
split. Every ordered (content A, content B) pair of classes is searched in two stages, so that the
rare takes that can join (the few walks that stop, for walk -> wave) are not missed by sampling: a
coarse stage over all take pairs of the two classes (descriptors projected on their first 16
principal components, every 3rd frame of each region), then the exact distance over the full frame
grid for the best `candidates` take pairs (no take more than twice among them).

The threshold, from the corpus itself: the 90th percentile of D between consecutive frames (1 frame
apart) of real training takes. A join below it is a seam no larger than 90 % of the real
frame-to-frame steps, before the crossfade spreads it over half a second. Not the 99th: the tail of
that distribution is sprints, jumps and dance, whose steps are as large as the mismatch of a walk at
1 m/s with a standstill (D 0.2-0.25 m, nearly all of it the velocity jump), so at p99 a walk that
never stops would join a gesture that starts from standing, which is what must not be faked. The
training split's value serves both splits.

The join. A up to frame i, then B from frame j, B turned and moved so that its root XZ and (smoothed)
facing at j are A's at i; over the next 10 frames (0.5 s) joint positions cross-fade from A's
continuation to B's (quintic smoothstep weights, bones brought back to the skeleton's lengths). The
pair is prev = A's frames [i - P, i) and cur = the joined frames [i, i + C), P and C 40..196 frames in
units of 4 as windows are; the joined segment is placed with its first root at the XZ origin facing
+Z (heights kept: both takes stand on their floor) and converted to features in one go.

The jerk check: FlowMDM's jerk (third finite difference of joint positions, per joint the L1 norm over
xyz, the maximum over joints; m/frame^3) over the frames whose stencil touches the seam or the
crossfade; a join whose peak exceeds the 99th percentile of the per-frame jerk of real training takes
is rejected and the next candidate tried. Per (content A, content B) up to sqrt(n) / 2 joins are kept
(n the smaller class's eligible takes, 1..6), each take at most once within it. Everything is ordered
by (distance rounded to 1e-6, take order), so the same input gives the same pairs.

Output, `compound_pairs(...)` -> (entry, features, joints); prepare stores the entry in index.json
under "compound_pairs" and the arrays in compound.npz:
  config, distance_threshold (m), jerk_threshold (m/frame^3), gt_jerk_mean (mean per-frame jerk of
    real training takes: FlowMDM's GT_jerk for the Area Under the Jerk), corpus (the distributions)
  pairs: {split, a, b (take indices), a_frame i, b_frame j, distance, prev_len P, cur_len C,
    a_range [i - P, i] (A's frames that prev is), b_range [j, j + C] (B's frames that cur follows),
    feature_range, joint_range (rows of compound.npz: prev = features[f0 : f0 + P], cur = the other C;
    joints has P + C + 1 frames), peak_jerk, own_jerk (A's and B's own peak over the frames the join
    uses), seam_root_step (m/frame), seam_turn (rad/frame), speed_a, speed_b (root speed at the join,
    m/s)}; training pairs first, then test, each in (content A, content B, distance) order
  content_pairs: per split, "content A -> content B": candidates, below_threshold, jerk_rejected, kept
  unsupported, no_candidates: per split, the prompt pairs no real join supports (searched and none
    kept; or no take pair to search: too short, or one (content, style) only) -- 'unseen transitions'
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from ..core.features import facing_headings, joints_to_features
from ..core.rotation import rotate_y, wrap_angle
from ..core.skeleton import FEATURE_SLICES, FPS, L_HIP, L_SHOULDER, N_FEATURES, N_JOINTS, PARENTS, R_HIP, R_SHOULDER


@dataclass(frozen=True)
class JoinConfig:
    region: int = 30  # frames (1.5 s): A's end region and B's start region
    crossfade: int = 10  # frames (0.5 s)
    velocity_weight: float = 5.0  # frames
    threshold_gap: int = 1  # the corpus distance is between frames this far apart
    threshold_percentile: float = 90.0
    jerk_percentile: float = 99.0
    coarse_dims: int = 16
    coarse_stride: int = 3
    candidates: int = 8  # take pairs given the exact search per (content A, content B), at least 4 per join kept
    keep_max: int = 6  # joins kept per (content A, content B): sqrt(smaller class) / 2, 1..keep_max
    window_min: int = 40
    window_max: int = 196
    window_unit: int = 4
    splits: tuple[str, ...] = ("train", "test")


JOIN_CONFIG = JoinConfig()
_RIC = slice(*FEATURE_SLICES["ric"])
_VEL = slice(*FEATURE_SLICES["local_vel"])
N_DESC = (N_JOINTS - 1) * 3 + N_JOINTS * 3


# ---------------------------------------------------------------- metric, corpus statistics


def descriptors(features: np.ndarray, velocity_weight: float = JOIN_CONFIG.velocity_weight) -> np.ndarray:
    """(T, 129) frame descriptors whose Euclidean distance is D (see the module docstring)."""
    f = np.asarray(features, dtype=np.float64)
    return np.concatenate(
        [f[:, _RIC] / np.sqrt(N_JOINTS - 1), f[:, _VEL] * (velocity_weight / np.sqrt(N_JOINTS))], axis=1
    )


def jerk_curve(joints: np.ndarray) -> np.ndarray:
    """FlowMDM's per-frame jerk (T-3,): third difference, per joint L1 over xyz, max over joints."""
    d3 = np.diff(np.asarray(joints, dtype=np.float64), n=3, axis=0)
    return np.abs(d3).sum(axis=-1).max(axis=-1)


def raw_headings(joints: np.ndarray) -> np.ndarray:
    """Per-frame heading (radians) from hips and shoulders, unsmoothed (to see a seam, not hide it)."""
    across = (joints[:, R_HIP] - joints[:, L_HIP]) + (joints[:, R_SHOULDER] - joints[:, L_SHOULDER])
    return np.arctan2(across[:, 2], -across[:, 0])


def _real_frames(t: dict) -> int:
    """Joint frames of a take before any held (padded) end."""
    return int(t["n_frames"]) + 1 - int(t.get("padded_frames", 0))


def corpus_statistics(
    takes: list[dict], features: list[np.ndarray], joints: list[np.ndarray], cfg: JoinConfig = JOIN_CONFIG
) -> dict:
    """Thresholds and reference distributions from real continuous motion (padded holds left out)."""
    steps, jerks, peaks, root_steps, turns = [], [], [], [], []
    win = cfg.crossfade + 3
    for t, f, j in zip(takes, features, joints, strict=True):
        n = _real_frames(t)
        d = descriptors(f[: n - 1], cfg.velocity_weight)
        if len(d) > cfg.threshold_gap:
            steps.append(np.linalg.norm(d[cfg.threshold_gap :] - d[: -cfg.threshold_gap], axis=1))
        jj = j[:n].astype(np.float64)
        if n >= 4:
            c = jerk_curve(jj)
            jerks.append(c)
            if len(c) >= win:
                peaks.append(np.lib.stride_tricks.sliding_window_view(c, win).max(axis=1))
        root_steps.append(np.linalg.norm(np.diff(jj[:, 0, [0, 2]], axis=0), axis=1))
        turns.append(np.abs(wrap_angle(np.diff(raw_headings(jj)))))
    s, jk, pk, rs, tu = (np.concatenate(x) if x else np.zeros(1) for x in (steps, jerks, peaks, root_steps, turns))
    pct = (50, 90, 95, 99, 99.9)
    return {
        "distance_threshold": round(float(np.percentile(s, cfg.threshold_percentile)), 6),
        "jerk_threshold": round(float(np.percentile(jk, cfg.jerk_percentile)), 6),
        "gt_jerk_mean": round(float(jk.mean()), 6),
        "step_distance_percentiles": {str(p): round(float(np.percentile(s, p)), 4) for p in pct},
        "jerk_percentiles": {str(p): round(float(np.percentile(jk, p)), 4) for p in pct},
        "jerk_window_peak_percentiles": {str(p): round(float(np.percentile(pk, p)), 4) for p in pct},
        "jerk_window": win,
        "root_step_max": round(float(rs.max()), 4),
        "root_step_p999": round(float(np.percentile(rs, 99.9)), 4),
        "turn_max": round(float(tu.max()), 4),
        "turn_p999": round(float(np.percentile(tu, 99.9)), 4),
    }


# ---------------------------------------------------------------- one join


def a_frames(n_frames: int, cfg: JoinConfig = JOIN_CONFIG) -> range:
    """Join frames i allowed in A (n_frames feature frames, so joint frames 0..n_frames)."""
    return range(max(cfg.window_min, n_frames - cfg.region), n_frames - cfg.crossfade + 1)


def b_frames(n_frames: int, cfg: JoinConfig = JOIN_CONFIG) -> range:
    """Join frames j allowed in B."""
    return range(0, min(cfg.region - 1, n_frames - cfg.window_min) + 1)


def best_join(da: np.ndarray, db: np.ndarray) -> tuple[int, int, float]:
    """Exact search: (row of da, row of db, D) of the closest pair of descriptor rows."""
    d2 = np.sum((da[:, None, :] - db[None, :, :]) ** 2, axis=-1)
    k = int(np.argmin(d2))
    r, c = divmod(k, d2.shape[1])
    return r, c, float(np.sqrt(d2[r, c]))


def _best_joins(
    ea: np.ndarray, ma: np.ndarray, eb: np.ndarray, mb: np.ndarray, cands: list[tuple[int, int]]
) -> list[tuple[int, int, float]]:
    """best_join for many take pairs at once: (row in A's region, row in B's region, D rounded to 1e-6)."""
    if not cands:
        return []
    ia, ib = np.array([a for a, _ in cands]), np.array([b for _, b in cands])
    xa, xb = ea[ia], eb[ib]
    d2 = np.sum(xa**2, axis=-1)[:, :, None] + np.sum(xb**2, axis=-1)[:, None, :] - 2 * (xa @ xb.transpose(0, 2, 1))
    d2 = np.where(ma[ia][:, :, None] & mb[ib][:, None, :], np.maximum(d2, 0.0), np.inf)
    flat = d2.reshape(len(cands), -1).argmin(axis=1)
    r, c = np.divmod(flat, d2.shape[2])
    out = []
    for k in range(len(cands)):
        # the winner's distance from its own difference, not the expansion (no cancellation)
        d = float(np.linalg.norm(xa[k, r[k]] - xb[k, c[k]]))
        out.append((int(r[k]), int(c[k]), round(d, 6)))
    return out


def _smootherstep(x: np.ndarray) -> np.ndarray:
    return x * x * x * (x * (6 * x - 15) + 10)


def _bones_to_length(frames: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Keep the root and each bone's direction; set every bone to the skeleton's length."""
    out = np.empty_like(frames)
    out[:, 0] = frames[:, 0]
    for k in range(1, N_JOINTS):
        p = PARENTS[k]
        bone = frames[:, k] - frames[:, p]
        n = np.linalg.norm(bone, axis=-1, keepdims=True)
        out[:, k] = out[:, p] + bone / np.maximum(n, 1e-12) * lengths[k]
    return out


def join_motion(
    ja: np.ndarray,
    i: int,
    jb: np.ndarray,
    j: int,
    crossfade: int = JOIN_CONFIG.crossfade,
    headings: tuple[float, float] | None = None,
) -> np.ndarray:
    """A's joints up to frame i, then B's from frame j placed to continue A, cross-faded over `crossfade` frames.

    B is turned about +Y and moved so that its root XZ and smoothed facing at j are A's at i
    (`headings`: those two facings, when ja / jb are cut out of longer takes). Joined frame i + k
    (0 <= k < crossfade) is (1 - w_k) A[i + k] + w_k B'[j + k], w rising from 0 to 1 by a quintic
    smoothstep, with bones set back to A's lengths; from i + crossfade on it is B'[j + k].
    Returns (i + len(jb) - j, 22, 3).
    """
    ja = np.asarray(ja, dtype=np.float64)
    jb = np.asarray(jb, dtype=np.float64)
    if not (0 <= i and i + crossfade <= len(ja) and 0 <= j and j + crossfade <= len(jb)):
        raise ValueError(f"join frames out of range: i={i} of {len(ja)}, j={j} of {len(jb)}")
    ha, hb = headings if headings is not None else (facing_headings(ja)[i], facing_headings(jb)[j])
    placed = jb - np.array([jb[j, 0, 0], 0.0, jb[j, 0, 2]])
    placed = rotate_y(placed, ha - hb) + np.array([ja[i, 0, 0], 0.0, ja[i, 0, 2]])
    w = _smootherstep(np.arange(1, crossfade + 1) / (crossfade + 1))[:, None, None]
    blend = (1 - w) * ja[i : i + crossfade] + w * placed[j : j + crossfade]
    lengths = np.zeros(N_JOINTS)
    lengths[1:] = np.linalg.norm(ja[i, 1:] - ja[i, list(PARENTS[1:])], axis=-1)
    blend = _bones_to_length(blend, lengths)
    return np.concatenate([ja[:i], blend, placed[j + crossfade :]])


def place_at_origin(joints: np.ndarray) -> np.ndarray:
    """The first frame's root at the XZ origin, its smoothed facing +Z; heights kept."""
    j = np.asarray(joints, dtype=np.float64) - np.array([joints[0, 0, 0], 0.0, joints[0, 0, 2]])
    return rotate_y(j, -facing_headings(j)[0])


def pair_lengths(i: int, n_frames_b: int, j: int, cfg: JoinConfig = JOIN_CONFIG) -> tuple[int, int]:
    """(P, C): prev and cur lengths, window_min..window_max in units of window_unit."""
    u = cfg.window_unit
    return min(cfg.window_max, i // u * u), min(cfg.window_max, (n_frames_b - j) // u * u)


def compound_joints(
    ja: np.ndarray,
    i: int,
    jb: np.ndarray,
    j: int,
    cfg: JoinConfig = JOIN_CONFIG,
    headings: tuple[float, float] | None = None,
) -> tuple[np.ndarray, int, int]:
    """(joints (P+C+1, 22, 3) placed at the origin, P, C) of takes A and B joined at A's i and B's j."""
    p, c = pair_lengths(i, len(jb) - 1, j, cfg)
    if p < cfg.window_min or c < cfg.window_min:
        raise ValueError(f"join leaves prev {p} / cur {c} frames, fewer than {cfg.window_min}")
    if headings is None:
        headings = (float(facing_headings(ja)[i]), float(facing_headings(jb)[j]))
    joined = join_motion(ja[i - p : i + cfg.crossfade], p, jb[j : j + c + 1], 0, cfg.crossfade, headings)
    return place_at_origin(joined), p, c


def compound_segment(
    ja: np.ndarray, i: int, jb: np.ndarray, j: int, cfg: JoinConfig = JOIN_CONFIG
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """(joints (P+C+1, 22, 3), features (P+C, 263), P, C): prev = features[:P], cur = features[P:]."""
    seg, p, c = compound_joints(ja, i, jb, j, cfg)
    return seg, joints_to_features(seg), p, c


def seam_measures(seg: np.ndarray, p: int, cfg: JoinConfig = JOIN_CONFIG) -> dict:
    """Peak jerk over the frames whose stencil touches the seam or crossfade; root step and turn there."""
    lo, hi = max(p - 3, 0), p + cfg.crossfade  # jerk index t uses frames t..t+3
    jc = jerk_curve(seg)
    around = slice(max(p - 2, 0), p + cfg.crossfade + 2)
    steps = np.linalg.norm(np.diff(seg[:, 0, [0, 2]], axis=0), axis=1)
    turns = np.abs(wrap_angle(np.diff(raw_headings(seg))))
    return {
        "peak_jerk": round(float(jc[lo:hi].max()), 6),
        "seam_root_step": round(float(steps[around].max()), 6),
        "seam_turn": round(float(turns[around].max()), 6),
    }


def own_jerk(ja: np.ndarray, i: int, jb: np.ndarray, j: int, cfg: JoinConfig = JOIN_CONFIG) -> float:
    """The takes' own peak jerk where the join uses them (A's frames i-3.. i+crossfade, B's j.. j+crossfade+3)."""
    a = jerk_curve(ja[max(i - 3, 0) : i + cfg.crossfade + 3])
    b = jerk_curve(jb[j : j + cfg.crossfade + 3])
    return round(float(max(a.max(initial=0.0), b.max(initial=0.0))), 6)


# ---------------------------------------------------------------- the search


def _region_arrays(
    takes: list[dict], features: list[np.ndarray], cfg: JoinConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Descriptors of every take's A region (N, RA, 129) and B region (N, RB, 129), masks, A offsets."""
    n = len(takes)
    ra, rb = cfg.region - cfg.crossfade + 1, cfg.region
    ea, eb = np.zeros((n, ra, N_DESC)), np.zeros((n, rb, N_DESC))
    ma, mb = np.zeros((n, ra), bool), np.zeros((n, rb), bool)
    a_lo = np.zeros(n, int)
    for k, (t, f) in enumerate(zip(takes, features, strict=True)):
        nf = int(t["n_frames"])
        ia, jb = a_frames(nf, cfg), b_frames(nf, cfg)
        if len(ia) == 0 and len(jb) == 0:
            continue
        d = descriptors(f, cfg.velocity_weight)
        if len(ia):
            ea[k, : len(ia)], ma[k, : len(ia)], a_lo[k] = d[ia.start : ia.stop], True, ia.start
        if len(jb):
            eb[k, : len(jb)], mb[k, : len(jb)] = d[jb.start : jb.stop], True
    return ea, ma, eb, mb, a_lo


def _basis(ea: np.ndarray, ma: np.ndarray, eb: np.ndarray, mb: np.ndarray, dims: int) -> np.ndarray:
    """First `dims` principal components of the region descriptors (every 4th frame is plenty)."""
    x = np.concatenate([ea[ma][::4], eb[mb][::4]])
    x = x - x.mean(axis=0)
    _, vecs = np.linalg.eigh(x.T @ x)
    return vecs[:, ::-1][:, :dims]


def _coarse_matrix(
    ea: np.ndarray, ma: np.ndarray, eb: np.ndarray, mb: np.ndarray, basis: np.ndarray, stride: int
) -> np.ndarray:
    """(N, N) min over strided frame grids of the projected distance (a lower-bound proxy of D).

    The projected coordinates are rounded to integer multiples of a quantum (5 mm, or coarser so that
    no squared norm passes 1500^2) and the distances computed from them in float32, where every sum
    of these integers is exact: the result does not depend on how BLAS orders its sums (which varies
    with memory alignment and threads), so the candidates, and the pairs, are the same on every run.
    """
    mca, mcb = ma[:, ::stride], mb[:, ::stride]
    pa, pb = ea[:, ::stride] @ basis, eb[:, ::stride] @ basis
    norms = [np.linalg.norm(x[m], axis=-1).max(initial=0.0) for x, m in ((pa, mca), (pb, mcb))]
    quantum = max(0.005, max(norms) / 1500)
    ca = np.round(np.where(mca[..., None], pa, 0.0) / quantum).astype(np.float32)
    cb = np.round(np.where(mcb[..., None], pb, 0.0) / quantum).astype(np.float32)
    n, fa, _ = ca.shape
    fb = cb.shape[1]
    cols = cb.reshape(n * fb, -1)
    col_sq = np.where(mcb.reshape(-1), np.sum(cols**2, axis=1), np.inf).astype(np.float32)
    out = np.full((n, n), np.inf, dtype=np.float32)
    block = max(1, 2048 // fa)
    for s in range(0, n, block):
        rows = ca[s : s + block].reshape(-1, ca.shape[2])
        row_sq = np.where(mca[s : s + block].reshape(-1), np.sum(rows**2, axis=1), np.inf).astype(np.float32)
        d2 = rows @ cols.T
        d2 *= -2
        d2 += row_sq[:, None]
        d2 += col_sq[None, :]
        out[s : s + block] = d2.reshape(-1, fa, n, fb).min(axis=3).min(axis=1)
    return np.sqrt(np.maximum(out, 0)) * quantum


def keep_for(n_a: int, n_b: int, cfg: JoinConfig = JOIN_CONFIG) -> int:
    """Joins kept for a (content A, content B) pair whose classes have n_a and n_b eligible takes."""
    return int(np.clip(round(np.sqrt(min(n_a, n_b)) / 2), 1, cfg.keep_max))


def _pick(sub: np.ndarray, ia: list[int], ib: list[int], k: int, allowed: np.ndarray) -> list[tuple[int, int]]:
    """The best k take pairs of a coarse block, no take more than twice, ties by take order."""
    vals = np.where(allowed, sub, np.inf).ravel()
    order = np.argsort(vals, kind="stable")
    used_a: Counter = Counter()
    used_b: Counter = Counter()
    out: list[tuple[int, int]] = []
    for flat in order:
        if not np.isfinite(vals[flat]) or len(out) == k:
            break
        r, c = divmod(int(flat), len(ib))
        a, b = ia[r], ib[c]
        if used_a[a] < 2 and used_b[b] < 2:
            out.append((a, b))
            used_a[a] += 1
            used_b[b] += 1
    return out


def search_split(
    takes: list[dict],
    features: list[np.ndarray],
    joints: list[np.ndarray],
    members: list[int],
    stats: dict,
    basis: np.ndarray | None = None,
    cfg: JoinConfig = JOIN_CONFIG,
) -> tuple[list[dict], list[np.ndarray], dict, np.ndarray]:
    """Compound pairs among `members` (take indices of one split).

    Returns (pairs, joined joints per pair (P+C+1, 22, 3), counts per content pair, the coarse basis:
    the one given, or the first principal components of these takes' region descriptors).
    """
    sub_takes = [takes[m] for m in members]
    ea, ma, eb, mb, a_lo = _region_arrays(sub_takes, [features[m] for m in members], cfg)
    if basis is None and ma.any() and mb.any():
        basis = _basis(ea, ma, eb, mb, cfg.coarse_dims)
    elif basis is None:
        basis = np.eye(N_DESC)[:, : cfg.coarse_dims]
    coarse = _coarse_matrix(ea, ma, eb, mb, basis, cfg.coarse_stride)
    label_of: dict[tuple[str, str], int] = {}
    label = np.array([label_of.setdefault((t["content"], t["style"]), len(label_of)) for t in sub_takes])
    by_content: dict[str, list[int]] = {}
    for k, t in enumerate(sub_takes):
        by_content.setdefault(t["content"], []).append(k)
    has_a = np.asarray(ma.any(axis=1))
    has_b = np.asarray(mb.any(axis=1))
    thr, jthr = stats["distance_threshold"], stats["jerk_threshold"]

    pairs: list[dict] = []
    joints_out: list[np.ndarray] = []
    per_pair: dict[str, dict] = {}
    headings: dict[int, np.ndarray] = {}
    n_a = Counter(sub_takes[k]["content"] for k in range(len(sub_takes)) if has_a[k])
    n_b = Counter(sub_takes[k]["content"] for k in range(len(sub_takes)) if has_b[k])
    for ca in sorted(by_content):
        for cb in sorted(by_content):
            ia = [k for k in by_content[ca] if has_a[k]]
            ib = [k for k in by_content[cb] if has_b[k]]
            allowed = label[ia][:, None] != label[ib][None, :]  # (content, style) differ, so the takes do
            keep = keep_for(n_a[ca], n_b[cb], cfg)
            stat = {"candidates": 0, "below_threshold": 0, "jerk_rejected": 0, "kept": 0}
            per_pair[f"{ca} -> {cb}"] = stat
            if not allowed.any():
                continue
            cands = _pick(coarse[np.ix_(ia, ib)], ia, ib, max(cfg.candidates, 4 * keep), allowed)
            found = _best_joins(ea, ma, eb, mb, cands)
            exact = sorted((d, a, b, int(a_lo[a]) + r, c) for (a, b), (r, c, d) in zip(cands, found, strict=True))
            stat["candidates"] = len(exact)
            stat["below_threshold"] = sum(1 for e in exact if e[0] <= thr)
            used_a: set[int] = set()
            used_b: set[int] = set()
            for d, a, b, i, j in exact:
                if d > thr or stat["kept"] == keep:
                    break
                if a in used_a or b in used_b:
                    continue
                ga, gb = members[a], members[b]
                for g in (ga, gb):
                    if g not in headings:
                        headings[g] = facing_headings(joints[g])
                hd = (float(headings[ga][i]), float(headings[gb][j]))
                seg, p, c = compound_joints(joints[ga], i, joints[gb], j, cfg, hd)
                m = seam_measures(seg, p, cfg)
                if m["peak_jerk"] > jthr:
                    stat["jerk_rejected"] += 1
                    continue
                speeds = [float(np.linalg.norm(features[g][k, 1:3])) * FPS for g, k in ((ga, i), (gb, j))]
                used_a.add(a)
                used_b.add(b)
                stat["kept"] += 1
                pairs.append(
                    {
                        "split": sub_takes[a]["split"],
                        "a": ga,
                        "b": gb,
                        "a_frame": i,
                        "b_frame": j,
                        "distance": d,
                        "a_range": [i - p, i],
                        "b_range": [j, j + c],
                        "prev_len": p,
                        "cur_len": c,
                        **m,
                        "own_jerk": own_jerk(joints[ga], i, joints[gb], j, cfg),
                        "speed_a": round(speeds[0], 4),
                        "speed_b": round(speeds[1], 4),
                    }
                )
                joints_out.append(seg)
    return pairs, joints_out, per_pair, basis


def _features32(seg: np.ndarray) -> np.ndarray:
    return joints_to_features(seg).astype(np.float32)


def _features_of(segs: list[np.ndarray], workers: int) -> list[np.ndarray]:
    """Features of the joined segments, in `workers` processes when there are many (same result)."""
    if workers <= 1 or len(segs) < 256:
        return [_features32(s) for s in segs]
    with get_context("fork").Pool(workers) as pool:
        return pool.map(_features32, segs, chunksize=32)


def compound_pairs(
    takes: list[dict],
    features: list[np.ndarray],
    joints: list[np.ndarray],
    cfg: JoinConfig = JOIN_CONFIG,
    workers: int = 1,
) -> tuple[dict, np.ndarray, np.ndarray]:
    """All splits' compound pairs: (index entry, features (ΣF, 263) float32, joints (ΣT, 22, 3) float32).

    `takes` are prepare's take records (with "split"); features[k] (n_frames, 263) and joints[k]
    (n_frames + 1, 22, 3) belong to takes[k]. Thresholds and the coarse basis come from the training
    split and serve every split; no pair mixes splits. Features of the joined motion are computed from
    the float64 joints, which are then stored as float32 (as prepare does for takes).
    """
    train = [k for k, t in enumerate(takes) if t["split"] == "train"]
    stats = corpus_statistics([takes[k] for k in train], [features[k] for k in train], [joints[k] for k in train], cfg)
    basis = None  # from the training split (searched first), for every split
    pairs: list[dict] = []
    jo: list[np.ndarray] = []
    per_split: dict[str, dict] = {}
    for split in sorted(cfg.splits, key=lambda s: s != "train"):
        members = [k for k, t in enumerate(takes) if t["split"] == split]
        if len(members) < 2:
            per_split[split] = {}
            continue
        p, j, per, basis = search_split(takes, features, joints, members, stats, basis, cfg)
        pairs += p
        jo += j
        per_split[split] = per
    fo = _features_of(jo, workers)
    jo = [j.astype(np.float32) for j in jo]
    f_off = np.cumsum([0] + [len(x) for x in fo])
    j_off = np.cumsum([0] + [len(x) for x in jo])
    for k, e in enumerate(pairs):
        e["feature_range"] = [int(f_off[k]), int(f_off[k + 1])]
        e["joint_range"] = [int(j_off[k]), int(j_off[k + 1])]
    feats = np.concatenate(fo) if fo else np.zeros((0, N_FEATURES), np.float32)
    jts = np.concatenate(jo) if jo else np.zeros((0, N_JOINTS, 3), np.float32)
    entry = {
        "config": asdict(cfg),
        **{k: stats[k] for k in ("distance_threshold", "jerk_threshold", "gt_jerk_mean")},
        "corpus": stats,
        "pairs": pairs,
        "content_pairs": per_split,
        # prompt pairs no real join supports: searched and none kept, or no take pair to search at all
        "unsupported": {
            s: sorted(k for k, v in per.items() if v["candidates"] and not v["kept"]) for s, per in per_split.items()
        },
        "no_candidates": {s: sorted(k for k, v in per.items() if not v["candidates"]) for s, per in per_split.items()},
    }
    return entry, feats, jts


def digest(entry: dict) -> str:
    """A short hash of the pairs (to check that a second run gives the same)."""
    keys = ("split", "a", "b", "a_frame", "b_frame", "distance", "prev_len", "cur_len")
    return hashlib.sha256(json.dumps([[e[k] for k in keys] for e in entry["pairs"]]).encode()).hexdigest()[:16]


# ---------------------------------------------------------------- report and loading


def _percentiles(x: list[float], ps: tuple[float, ...] = (50, 90, 99, 100)) -> dict[str, float]:
    a = np.asarray(x, dtype=np.float64) if len(x) else np.zeros(1)
    return {str(p): round(float(np.percentile(a, p)), 4) for p in ps}


def report_section(entry: dict, seconds: float) -> dict:
    """The figures `amd prepare` reports about compound pairs (`seconds`: the time the search took)."""
    pairs = entry["pairs"]
    cfg = entry["config"]
    out: dict = {
        "seconds": round(seconds, 1),
        "distance_rule": f"p{cfg['threshold_percentile']:g} of D between frames {cfg['threshold_gap']} apart",
        "jerk_rule": f"p{cfg['jerk_percentile']:g} of the per-frame jerk",
        "distance_threshold": entry["distance_threshold"],
        "jerk_threshold": entry["jerk_threshold"],
        "gt_jerk_mean": entry["gt_jerk_mean"],
        "corpus": entry["corpus"],
        "digest": digest(entry),
        "splits": {},
    }
    for split, per in entry["content_pairs"].items():
        ps = [e for e in pairs if e["split"] == split]
        searched = {k: v for k, v in per.items() if v["candidates"]}
        cand = sum(v["candidates"] for v in searched.values())
        below = sum(v["below_threshold"] for v in searched.values())
        out["splits"][split] = {
            "pairs": len(ps),
            "frames": sum(e["prev_len"] + e["cur_len"] for e in ps),
            "content_pairs": len(per),
            "content_pairs_searched": len(searched),
            "content_pairs_covered": sum(1 for v in per.values() if v["kept"]),
            "candidates": cand,
            "below_threshold": below,
            "acceptance_rate": round(below / max(cand, 1), 4),
            "jerk_checked": sum(v["jerk_rejected"] for v in per.values()) + len(ps),
            "jerk_rejected": sum(v["jerk_rejected"] for v in per.values()),
            "distance": _percentiles([e["distance"] for e in ps]),
            "peak_jerk": _percentiles([e["peak_jerk"] for e in ps]),
            "peak_jerk_over_own": _percentiles([e["peak_jerk"] - e["own_jerk"] for e in ps]),
            "seam_root_step_max": max((e["seam_root_step"] for e in ps), default=0.0),
            "seam_turn_max": max((e["seam_turn"] for e in ps), default=0.0),
            "joins_at_rest": sum(1 for e in ps if max(e["speed_a"], e["speed_b"]) < 0.2),
            "unsupported": entry["unsupported"][split],
            "no_candidates": entry["no_candidates"][split],
            "acceptance_by_content_pair": {
                k: [v["candidates"], v["below_threshold"], v["jerk_rejected"], v["kept"]] for k, v in searched.items()
            },
        }
    return out


def print_section(r: dict) -> None:
    c = r["corpus"]
    print(
        f"  compound pairs ({r['seconds']} s): D threshold {r['distance_threshold']} m ({r['distance_rule']}: "
        f"{c['step_distance_percentiles']}); jerk threshold {r['jerk_threshold']} m/frame^3 ({r['jerk_rule']}), "
        f"real mean jerk {r['gt_jerk_mean']}"
    )
    print(
        f"    real jerk per frame {c['jerk_percentiles']}; "
        f"real peak over {c['jerk_window']} frames {c['jerk_window_peak_percentiles']}"
    )
    for split, s in r["splits"].items():
        print(
            f"    {split}: {s['pairs']} pairs ({s['frames']} frames, {s['joins_at_rest']} at rest), content pairs "
            f"covered {s['content_pairs_covered']}/{s['content_pairs']} (searched {s['content_pairs_searched']}); "
            f"{s['candidates']} candidates, {s['acceptance_rate']:.1%} below threshold; "
            f"jerk rejected {s['jerk_rejected']} of {s['jerk_checked']}"
        )
        print(
            f"      accepted: distance {s['distance']}, peak jerk {s['peak_jerk']}, "
            f"over the takes' own {s['peak_jerk_over_own']}, seam root step max {s['seam_root_step_max']} m "
            f"(real max {c['root_step_max']}), seam turn max {s['seam_turn_max']} rad (real max {c['turn_max']})"
        )
        un = s["unsupported"]
        print(f"      no supported join ({len(un)}): " + ", ".join(un[:10]) + (" ..." if len(un) > 10 else ""))
        print(f"      nothing to search ({len(s['no_candidates'])}): " + ", ".join(s["no_candidates"][:6]) + " ...")


def load_compound(path: Path) -> tuple[dict, np.ndarray, np.ndarray]:
    """(index entry, features, joints) of a prepared cache folder's compound pairs."""
    entry = json.loads((path / "index.json").read_text())["compound_pairs"]
    with np.load(path / "compound.npz") as m:
        return entry, m["features"], m["joints"]
