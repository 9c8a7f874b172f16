"""The paper's metrics (DESIGN.md sections 6 and 9) as pure numpy/scipy functions.

Each function names the public code whose definition it follows:

- T2M / HumanML3D evaluation (Guo et al. 2022, `EricGuo5513/text-to-motion`, `utils/metrics.py` and
  `final_evaluations.py`; the same code is vendored by MDM, GMD and FlowMDM): FID, R-precision,
  MultiModal Dist (their "Matching Score"), Diversity, MultiModality and the 95% interval over repeats.
- GMD (Karunratanakul et al. 2023, `calculate_skating_ratio`): the foot-skating ratio.
- FlowMDM (Barquero et al. 2024, `data_loaders/humanml/utils/metrics.py::calculate_jerk`,
  `utils/metrics.py::evaluate_jerk`, `data_loaders/datasets_composition.py`): Peak Jerk and Area Under
  the Jerk over transition windows.
- Bailando (Li et al. 2022, `utils/beat_align_score.py`): kinematic beats and the Beat Align Score.

Joint positions are (T, J, 3) arrays in metres, Y up, the floor at y = 0 (the canonical frame of
`amd.core.features`), sampled at `amd.core.skeleton.FPS` = 20 frames per second. Random draws take a
seeded `numpy.random.Generator` (or an int seed), never the global numpy state.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg
from scipy.ndimage import gaussian_filter, uniform_filter1d
from scipy.signal import argrelextrema
from scipy.spatial.distance import cdist

from amd.core.skeleton import FPS, JOINT_NAMES

RngLike = np.random.Generator | int

# --- T2M evaluation protocol (final_evaluations.py) ---
R_PRECISION_BATCH = 32  # T2M: batch_size = 32 matched pairs per R-precision pool
R_PRECISION_TOP_K = 3  # T2M: top-1, top-2, top-3
DIVERSITY_PAIRS = 300  # T2M: diversity_times = 300
MULTIMODALITY_PAIRS = 10  # T2M: mm_num_times = 10 (out of mm_num_repeats = 30 samples per prompt)
FID_EPS = 1e-6  # T2M calculate_frechet_distance: diagonal offset when sqrtm(C1 C2) is not finite
FID_IMAG_ATOL = 1e-3  # T2M: largest tolerated imaginary part on the diagonal of sqrtm(C1 C2)
CI95_Z = 1.96  # T2M get_metric_statistics: 1.96 * std / sqrt(replications), std with ddof = 0

# --- Foot skating (GMD calculate_skating_ratio) ---
SKATE_JOINTS: tuple[int, ...] = (JOINT_NAMES.index("l_foot"), JOINT_NAMES.index("r_foot"))  # GMD: joints 10, 11
SKATE_HEIGHT_M = 0.05  # GMD thresh_height: the foot is in contact when below 5 cm in both frames of a step
SKATE_SPEED_M_PER_S = 0.50  # GMD thresh_vel: 0.5 m/s horizontal speed, i.e. 2.5 cm/frame at 20 fps
SKATE_AVG_WINDOW = 5  # GMD avg_window: the 5-frame moving average of the speed must also exceed it

# --- FlowMDM transition jerk ---
TRANSITION_WINDOW = 60  # FlowMDM: transition_length = 60 frames (3 s at 20 fps) in its HumanML3D evaluation

# --- Bailando beats ---
KINEMATIC_BEAT_SIGMA = 5.0  # Bailando calc_db: gaussian_filter(kinetic_vel, 5)
BEAT_ALIGN_SIGMA = 3.0  # Bailando BA: exp(-d^2 / 2 / 9), i.e. sigma = 3 frames


def _rng(rng: RngLike) -> np.random.Generator:
    return np.random.default_rng(rng)


def _as_2d(x: ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"{name} must be (N, D), got shape {a.shape}")
    return a


def _as_joints(joints: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(joints, dtype=np.float64)
    if a.ndim != 3 or a.shape[-1] != 3:
        raise ValueError(f"joints must be (T, J, 3), got shape {a.shape}")
    return a


# ----------------------------------------------------------------------------------------------------
# Embedding metrics (T2M / HumanML3D evaluation)
# ----------------------------------------------------------------------------------------------------


def frechet_distance(
    mu1: ArrayLike, sigma1: ArrayLike, mu2: ArrayLike, sigma2: ArrayLike, eps: float = FID_EPS
) -> float:
    """Fréchet distance between N(mu1, sigma1) and N(mu2, sigma2).

    d² = ‖μ₁ − μ₂‖² + Tr(Σ₁ + Σ₂ − 2 (Σ₁ Σ₂)^½), as T2M's `calculate_frechet_distance` (the
    Heusel et al. FID code, "stable version by Dougal J. Sutherland"): when `scipy.linalg.sqrtm` of the
    product is not finite (a near-singular product), `eps` is added to both diagonals and the root
    taken again; a complex root is accepted when its diagonal's imaginary part is within 1e-3 (then the
    real part is used), otherwise ValueError. The value is not clamped at 0, as in T2M.
    """
    m1 = np.atleast_1d(np.asarray(mu1, dtype=np.float64))
    m2 = np.atleast_1d(np.asarray(mu2, dtype=np.float64))
    s1 = np.atleast_2d(np.asarray(sigma1, dtype=np.float64))
    s2 = np.atleast_2d(np.asarray(sigma2, dtype=np.float64))
    if m1.shape != m2.shape:
        raise ValueError(f"mean vectors differ in shape: {m1.shape} vs {m2.shape}")
    if s1.shape != s2.shape or s1.shape != (m1.shape[0], m1.shape[0]):
        raise ValueError(f"covariances {s1.shape}, {s2.shape} do not match the mean dimension {m1.shape[0]}")
    diff = m1 - m2
    covmean = np.asarray(linalg.sqrtm(s1 @ s2))
    if not np.isfinite(covmean).all():
        offset = np.eye(s1.shape[0]) * eps
        covmean = np.asarray(linalg.sqrtm((s1 + offset) @ (s2 + offset)))
    if np.iscomplexobj(covmean):
        if not np.allclose(np.diagonal(covmean).imag, 0, atol=FID_IMAG_ATOL):
            raise ValueError(f"sqrtm(C1 C2) has an imaginary component {np.max(np.abs(covmean.imag)):.3g}")
        covmean = covmean.real
    return float(diff @ diff + np.trace(s1) + np.trace(s2) - 2.0 * np.trace(covmean))


def fid(real: ArrayLike, gen: ArrayLike, eps: float = FID_EPS) -> float:
    """FID between real (N, D) and generated (M, D) embeddings, as T2M computes it.

    Gaussian fits as T2M's `calculate_activation_statistics` (mean over rows, `np.cov(rowvar=False)`,
    i.e. ddof = 1), then `frechet_distance`. Needs at least two rows on each side.
    """
    r = _as_2d(real, "real")
    g = _as_2d(gen, "gen")
    if r.shape[1] != g.shape[1]:
        raise ValueError(f"embedding widths differ: {r.shape[1]} vs {g.shape[1]}")
    if len(r) < 2 or len(g) < 2:
        raise ValueError("FID needs at least two embeddings on each side")
    return frechet_distance(
        r.mean(axis=0),
        np.atleast_2d(np.cov(r, rowvar=False)),
        g.mean(axis=0),
        np.atleast_2d(np.cov(g, rowvar=False)),
        eps,
    )


def r_precision(
    text_emb: ArrayLike,
    motion_emb: ArrayLike,
    batch: int = R_PRECISION_BATCH,
    top_k: int = R_PRECISION_TOP_K,
    *,
    rng: RngLike,
) -> NDArray[np.float64]:
    """R-precision top-1..top-k of matched (text_i, motion_i) pairs, T2M protocol.

    As T2M's `evaluate_matching_score`: the pairs are shuffled (T2M's loader shuffles; here a seeded
    permutation) and cut into pools of `batch` = 32 pairs, the last incomplete pool dropped
    (`drop_last=True`). In each pool the Euclidean distance matrix has texts as rows and motions as
    columns (`euclidean_distance_matrix(text, motion)`); each text ranks the pool's motions by distance
    (`np.argsort(dist, axis=1)`, stable here) and scores a hit at k when its own motion is among the
    first k (`calculate_top_k`). Returns the (top_k,) hit rates over all pooled texts, non-decreasing in k.
    """
    t = _as_2d(text_emb, "text_emb")
    m = _as_2d(motion_emb, "motion_emb")
    if t.shape != m.shape:
        raise ValueError(f"text and motion embeddings must be matched pairs of one shape: {t.shape} vs {m.shape}")
    if not 1 <= top_k <= batch:
        raise ValueError(f"top_k must be in [1, batch], got {top_k}")
    n_batches = len(t) // batch
    if n_batches == 0:
        raise ValueError(f"R-precision needs at least one full batch of {batch} pairs, got {len(t)}")
    order = _rng(rng).permutation(len(t))
    hits = np.zeros(top_k)
    for b in range(n_batches):
        idx = order[b * batch : (b + 1) * batch]
        dist = cdist(t[idx], m[idx])
        ranked = np.argsort(dist, axis=1, kind="stable")[:, :top_k]
        hit_at = ranked == np.arange(batch)[:, None]  # (batch, top_k): own motion at rank j
        hits += np.cumsum(hit_at, axis=1).astype(bool).sum(axis=0)
    return hits / (n_batches * batch)


def mm_dist(text_emb: ArrayLike, motion_emb: ArrayLike) -> float:
    """MultiModal Distance: mean Euclidean distance ‖text_i − motion_i‖ over matched pairs.

    T2M's "Matching Score" (`dist_mat.trace() / all_size` in `evaluate_matching_score`), here over all
    the pairs given rather than over the complete R-precision pools.
    """
    t = _as_2d(text_emb, "text_emb")
    m = _as_2d(motion_emb, "motion_emb")
    if t.shape != m.shape or len(t) == 0:
        raise ValueError(f"text and motion embeddings must be non-empty matched pairs: {t.shape} vs {m.shape}")
    return float(np.linalg.norm(t - m, axis=1).mean())


def diversity(emb: ArrayLike, n_pairs: int = DIVERSITY_PAIRS, *, rng: RngLike) -> float:
    """Diversity: mean distance between random pairs of embeddings, as T2M's `calculate_diversity`.

    Two index sets of size `n_pairs` = 300 are drawn independently, each without replacement, and the
    mean of ‖emb[first_k] − emb[second_k]‖ is returned (a pair may repeat an index and count 0, as in
    T2M). T2M requires more embeddings than pairs (N > n_pairs).
    """
    e = _as_2d(emb, "emb")
    if len(e) <= n_pairs:
        raise ValueError(f"diversity needs more than {n_pairs} embeddings (T2M asserts N > n_pairs), got {len(e)}")
    g = _rng(rng)
    first = g.choice(len(e), n_pairs, replace=False)
    second = g.choice(len(e), n_pairs, replace=False)
    return float(np.linalg.norm(e[first] - e[second], axis=1).mean())


def multimodality(emb_per_prompt: ArrayLike, n_pairs: int = MULTIMODALITY_PAIRS, *, rng: RngLike) -> float:
    """MultiModality: mean distance between pairs of samples generated for the same prompt, T2M definition.

    `emb_per_prompt` is (P, K, D): K generations for each of P prompts. As T2M's
    `calculate_multimodality`, two index sets of size `n_pairs` = 10 are drawn from range(K), each
    without replacement and shared by all prompts, and the mean of ‖emb[p, first_k] − emb[p, second_k]‖
    over prompts and pairs is returned. T2M requires K > n_pairs.
    """
    e = np.asarray(emb_per_prompt, dtype=np.float64)
    if e.ndim != 3:
        raise ValueError(f"emb_per_prompt must be (P, K, D), got shape {e.shape}")
    if e.shape[1] <= n_pairs:
        raise ValueError(f"multimodality needs more than {n_pairs} samples per prompt (T2M), got {e.shape[1]}")
    g = _rng(rng)
    first = g.choice(e.shape[1], n_pairs, replace=False)
    second = g.choice(e.shape[1], n_pairs, replace=False)
    return float(np.linalg.norm(e[:, first] - e[:, second], axis=2).mean())


def accuracy(logits_or_pred: ArrayLike, labels: ArrayLike) -> float:
    """Classification accuracy of the content and style heads: fraction of predictions equal to labels.

    `logits_or_pred` is either (N, C) scores (the prediction is the argmax over C, as the recognition
    accuracy of action-to-motion evaluations) or (N,) predicted class indices; `labels` is (N,).
    """
    p = np.asarray(logits_or_pred)
    y = np.asarray(labels)
    if p.ndim == 2:
        p = np.argmax(p, axis=1)
    if p.ndim != 1 or y.shape != p.shape or len(y) == 0:
        raise ValueError(f"predictions {p.shape} and labels {y.shape} must be non-empty and of one length")
    return float(np.mean(p == y))


def mean_ci95(values: ArrayLike) -> tuple[float, float]:
    """Mean and 95% half-width over repeated evaluations, as T2M's `get_metric_statistics`.

    half_width = 1.96 · std / √n with the population standard deviation (`np.std`, ddof = 0), n the
    number of repeats. `values` is 1-D (one metric over repeats; call per column for R-precision).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 1 or len(v) == 0:
        raise ValueError(f"values must be a non-empty 1-D array, got shape {v.shape}")
    return float(v.mean()), float(CI95_Z * v.std() / np.sqrt(len(v)))


# ----------------------------------------------------------------------------------------------------
# Motion metrics on joint positions
# ----------------------------------------------------------------------------------------------------


def foot_skate_ratio(joints: ArrayLike, fps: float = FPS) -> float:
    """Foot-skating ratio, as GMD's `calculate_skating_ratio` (also used by OmniControl and others).

    Over the T−1 frame steps of one sequence, a foot (l_foot, r_foot: `SKATE_JOINTS`) skates at step t
    when (1) it is in contact: its height y is below `SKATE_HEIGHT_M` = 5 cm at both frames t and t+1;
    (2) its horizontal (XZ) speed ‖p_{t+1} − p_t‖·fps exceeds `SKATE_SPEED_M_PER_S` = 0.5 m/s
    (2.5 cm/frame at 20 fps); and (3) the 5-frame centred moving average of that speed (zero-padded at
    the ends, `uniform_filter1d(mode="constant")`) also exceeds it. The ratio is the fraction of steps
    at which either foot skates. Heights are measured from the floor at y = 0.
    """
    j = _as_joints(joints)
    if len(j) < 2:
        raise ValueError("foot skating needs at least two frames")
    feet = j[:, list(SKATE_JOINTS)]  # (T, 2, 3)
    speed = np.linalg.norm(np.diff(feet[..., [0, 2]], axis=0), axis=-1) * fps  # (T-1, 2) m/s
    speed_avg = uniform_filter1d(speed, size=SKATE_AVG_WINDOW, axis=0, mode="constant", origin=0)
    low = feet[..., 1] < SKATE_HEIGHT_M
    contact = low[:-1] & low[1:]
    skating = contact & (speed > SKATE_SPEED_M_PER_S) & (speed_avg > SKATE_SPEED_M_PER_S)
    return float(np.any(skating, axis=1).mean())


def jerk_curve(joints: ArrayLike) -> NDArray[np.float64]:
    """Per-frame jerk (T−3,) of one sequence, as FlowMDM's `calculate_jerk`.

    Third finite difference frame to frame, not divided by dt (units m/frame³):
    j_t = p_{t+3} − 3 p_{t+2} + 3 p_{t+1} − p_t; per joint the L1 norm over x, y, z; then the maximum
    over joints. Entry t covers frames t..t+3.
    """
    j = _as_joints(joints)
    if len(j) < 4:
        return np.zeros(0)
    third = np.diff(j, n=3, axis=0)  # (T-3, J, 3)
    return np.abs(third).sum(axis=-1).max(axis=-1)


def transition_window(seam: int, window: int = TRANSITION_WINDOW) -> tuple[int, int]:
    """Frames [start, stop) of the transition window centred on the first frame `seam` of the next segment.

    FlowMDM (`datasets_composition.py`): `window // 2` frames before the seam and `window − window // 2`
    from the seam on, i.e. `motion[seam − l_margin : seam + r_margin]`.
    """
    before = window // 2
    return seam - before, seam + window - before


def transition_jerk(
    sequences: Sequence[ArrayLike],
    seams: Sequence[Sequence[int]],
    window: int = TRANSITION_WINDOW,
    *,
    gt_jerk: float,
) -> dict:
    """Peak Jerk and Area Under the Jerk over transitions, as FlowMDM's `evaluate_jerk`.

    `seams[i]` lists the seam frames of `sequences[i]` (the first frame of each later segment). For each
    seam the `window`-frame slice `transition_window(seam, window)` is cut out (FlowMDM's
    `generated_transitions`); a seam whose window leaves the sequence is skipped (FlowMDM asserts it
    fits). The slice's `jerk_curve` has window − 3 entries (entry t covers window frames t..t+3); the
    curves are averaged over all kept transitions at each entry (`all_jerks.mean(axis=0)`).
    PJ = max of the averaged curve; AUJ = Σ |curve − gt_jerk| over its entries, `gt_jerk` being the
    mean jerk of real data (`mean_jerk`; FlowMDM fixes 0.033031 for HumanML3D).

    Returns {"peak_jerk": float, "auj": float, "curve": (window − 3,) array, "n_transitions": int,
    "n_skipped": int}. Raises ValueError when no transition window fits.
    """
    if window < 4:
        raise ValueError(f"the transition window needs at least 4 frames for a third difference, got {window}")
    if len(sequences) != len(seams):
        raise ValueError(f"{len(sequences)} sequences but {len(seams)} seam lists")
    curves = []
    skipped = 0
    for seq, seq_seams in zip(sequences, seams, strict=True):
        j = _as_joints(seq)
        for seam in seq_seams:
            start, stop = transition_window(int(seam), window)
            if start < 0 or stop > len(j):
                skipped += 1
                continue
            curves.append(jerk_curve(j[start:stop]))
    if not curves:
        raise ValueError(f"no transition window of {window} frames fits in its sequence ({skipped} skipped)")
    curve = np.mean(curves, axis=0)
    return {
        "peak_jerk": float(curve.max()),
        "auj": float(np.abs(curve - gt_jerk).sum()),
        "curve": curve,
        "n_transitions": len(curves),
        "n_skipped": skipped,
    }


def mean_jerk(sequences: Sequence[ArrayLike]) -> float:
    """GT_jerk for `transition_jerk`: the mean of `jerk_curve` over every frame of every real sequence.

    FlowMDM states its constants (0.033031 HumanML3D, 0.016383 BABEL) as "extracted from the GT"; here
    the per-frame jerk values of all sequences are pooled (frame-weighted). Sequences shorter than four
    frames contribute nothing.
    """
    values = [jerk_curve(s) for s in sequences]
    pooled = np.concatenate(values) if values else np.zeros(0)
    if pooled.size == 0:
        raise ValueError("mean jerk needs at least one sequence of four or more frames")
    return float(pooled.mean())


# ----------------------------------------------------------------------------------------------------
# Music to dance (Bailando's Beat Align Score)
# ----------------------------------------------------------------------------------------------------


def kinematic_beats(joints: ArrayLike, sigma: float = KINEMATIC_BEAT_SIGMA) -> NDArray[np.intp]:
    """Dance beats of one sequence, as Bailando's `calc_db`.

    Kinetic velocity v_t = mean over joints of ‖p_{t+1} − p_t‖ (T−1 values), smoothed by
    `scipy.ndimage.gaussian_filter` with σ = 5 frames (its defaults: reflect at the ends, truncate 4σ);
    the beats are its strict local minima (`argrelextrema(v, np.less)`). Returns the indices t into v,
    used as frame indices as Bailando does.
    """
    j = _as_joints(joints)
    if len(j) < 2:
        return np.zeros(0, dtype=np.intp)
    vel = np.linalg.norm(np.diff(j, axis=0), axis=-1).mean(axis=1)
    smooth = gaussian_filter(vel, sigma)
    return np.asarray(argrelextrema(smooth, np.less)[0], dtype=np.intp)


def beat_align_score(
    music_beats_frames: ArrayLike, dance_beats_frames: ArrayLike, sigma: float = BEAT_ALIGN_SIGMA
) -> float:
    """Beat Align Score, as Bailando's `BA`.

    For each music beat b the nearest dance beat at distance d = min |dance − b| frames scores
    exp(−d² / (2σ²)) with σ = 3 frames (Bailando: `/ 2 / 9`); the score is the mean over music beats.
    Empty music beats or empty dance beats give 0.0 (Bailando would divide by zero or take the min of
    an empty array; no beat to align is scored as no alignment).
    """
    music = np.asarray(music_beats_frames, dtype=np.float64).ravel()
    dance = np.asarray(dance_beats_frames, dtype=np.float64).ravel()
    if music.size == 0 or dance.size == 0:
        return 0.0
    d2 = np.min((dance[None, :] - music[:, None]) ** 2, axis=1)
    return float(np.exp(-d2 / (2.0 * sigma**2)).mean())
