"""The networks: torch recovery against the numpy reference, the denoiser's masking, guidance, gradients, export."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np
import pytest
import torch
from amd.core.features import features_to_joints as numpy_features_to_joints  # noqa: E402
from amd.core.skeleton import FEATURE_SLICES, N_FEATURES  # noqa: E402
from amd.data import prepare as prep  # noqa: E402
from amd.model import (  # noqa: E402
    Denoiser,
    DenoiserConfig,
    LossWeights,
    features_to_joints,
    forward_flops,
    motion_losses,
)
from amd.model.denoiser import grow_overlap  # noqa: E402

TINY = DenoiserConfig(width=32, depth=2, heads=2, prev_frames=16, max_frames=48, dropout=0.0)
OVERLAP = dataclasses.replace(TINY, out_overlap=2)
ADALN = dataclasses.replace(OVERLAP, adaln=True)
HEADS = pytest.mark.parametrize("cfg", [TINY, OVERLAP, ADALN], ids=["own-frames", "overlap-2", "adaln"])


def _prepared_folder() -> Path:
    """The prepared folder of the current corpus and code (a no-op once `amd prepare` has run)."""
    return prep.prepare(quiet=True)


@pytest.fixture(scope="module")
def real_features() -> tuple[np.ndarray, dict]:
    path = _prepared_folder()
    with np.load(path / "motion.npz", mmap_mode="r") as m:
        features = m["features"]
    with np.load(path / "stats.npz") as s:
        stats = {"mean": s["mean"], "std": s["std"]}
    return np.asarray(features), stats


def test_torch_recovery_matches_numpy_within_1e5_m_on_real_features(real_features):
    features, _ = real_features
    rng = np.random.default_rng(0)
    starts = rng.integers(0, len(features) - 196, 16)
    batch = np.stack([features[s : s + 196] for s in starts])  # (16, 196, 263) float32, crossing takes too
    want = np.stack([numpy_features_to_joints(b) for b in batch])
    got64 = features_to_joints(torch.from_numpy(batch).double()).numpy()
    got32 = features_to_joints(torch.from_numpy(batch)).numpy()
    assert np.abs(got64 - want).max() <= 1e-5
    assert np.abs(got32 - want).max() <= 1e-5, "float32, as training runs it"


def test_torch_recovery_matches_numpy_on_random_features(real_features):
    _, stats = real_features
    rng = np.random.default_rng(1)
    for scale in ("unit", "corpus"):
        z = rng.normal(size=(4, 120, N_FEATURES))
        f = z if scale == "unit" else stats["mean"] + stats["std"] * z
        want = np.stack([numpy_features_to_joints(x) for x in f])
        got = features_to_joints(torch.from_numpy(f)).numpy()  # float64 in, float64 out
        assert np.abs(got - want).max() <= 1e-5, scale
    f32 = (stats["mean"] + stats["std"] * rng.normal(size=(4, 120, N_FEATURES))).astype(np.float32)
    want = np.stack([numpy_features_to_joints(x) for x in f32])
    assert np.abs(features_to_joints(torch.from_numpy(f32)).numpy() - want).max() <= 1e-5


def _inputs(cfg: DenoiserConfig, b: int = 3, f: int = 48, seed: int = 0) -> dict:
    g = torch.Generator().manual_seed(seed)
    text = torch.nn.functional.normalize(torch.randn(b, 384, generator=g), dim=-1)
    prev_mask = torch.ones(b, cfg.prev_frames)
    prev_mask[0] = 0  # a first segment
    prev_mask[1, : cfg.prev_frames // 2 + 1] = 0  # a short previous motion, right-aligned, partial token
    text_prev = torch.nn.functional.normalize(torch.randn(b, 384, generator=g), dim=-1)
    text_prev[0] = 0
    music_mask = torch.zeros(b, f)
    music_mask[-1] = 1
    return {
        "x_t": torch.randn(b, f, N_FEATURES, generator=g),
        "t": torch.tensor([999, 500, 3])[:b],
        "prev_motion": torch.randn(b, cfg.prev_frames, N_FEATURES, generator=g),
        "prev_mask": prev_mask,
        "text_prev": text_prev,
        "text_cur": text,
        "length": torch.tensor([48, 40, 44])[:b],
        "music": torch.randn(b, f, cfg.n_music, generator=g),
        "music_mask": music_mask,
    }


def _model(cfg: DenoiserConfig = TINY, seed: int = 0) -> Denoiser:
    torch.manual_seed(seed)
    m = Denoiser(cfg).eval()
    with torch.no_grad():  # the music linear starts at zero; give it weights so its masking is tested
        m.music_in.weight.normal_(std=0.5)
        for block in m.blocks:  # and so do adaLN's linears: give them weights so the condition is tested
            if block.ada is not None:
                block.ada[1].weight.normal_(std=0.5)
                block.ada[1].bias.normal_(std=0.5)
    return m


@HEADS
def test_output_shape_and_padded_frames_are_zero(cfg):
    m, x = _model(cfg), _inputs(cfg)
    with torch.no_grad():
        y = m(**x)
    assert y.shape == (3, 48, N_FEATURES)
    assert torch.all(y[1, 40:] == 0) and torch.all(y[2, 44:] == 0)
    assert y[0].abs().sum() > 0


@HEADS
def test_padding_masked_prev_and_masked_music_change_no_valid_output(cfg):
    m, x = _model(cfg), _inputs(cfg)
    with torch.no_grad():
        base = m(**x)
        changed = dict(x)
        g = torch.Generator().manual_seed(5)
        changed["x_t"] = x["x_t"].clone()
        changed["x_t"][1, 40:] = 100 * torch.randn(8, N_FEATURES, generator=g)  # padding
        changed["prev_motion"] = x["prev_motion"].clone()
        changed["prev_motion"][0] = torch.randn(cfg.prev_frames, N_FEATURES, generator=g)  # no prev at all
        changed["prev_motion"][1, : cfg.prev_frames // 2 + 1] = 50.0  # the masked left part
        changed["text_prev"] = x["text_prev"].clone()
        changed["text_prev"][0] = torch.randn(384, generator=g)  # masked with the prev motion
        changed["music"] = x["music"].clone()
        changed["music"][:2] = torch.randn(2, 48, cfg.n_music, generator=g)  # music masked in rows 0, 1
        changed["music"][2, 44:] = 9.0  # row 2's padding
        after = m(**changed)
    for row, n in enumerate((48, 40, 44)):
        assert torch.allclose(after[row, :n], base[row, :n], atol=1e-5), row
    with torch.no_grad():  # and what is not masked does matter
        live = dict(x)
        live["prev_motion"] = x["prev_motion"].clone()
        live["prev_motion"][1, -1] += 1.0
        live["music"] = x["music"].clone()
        live["music"][2, 0] += 1.0
        moved = m(**live)
    assert not torch.allclose(moved[1, :40], base[1, :40], atol=1e-4)
    assert not torch.allclose(moved[2, :44], base[2, :44], atol=1e-4)


@HEADS
def test_batch_rows_are_independent_and_length_padding_is_free(cfg):
    m, x = _model(cfg), _inputs(cfg)
    with torch.no_grad():
        full = m(**x)
        one = {k: v[1:2] for k, v in x.items()}
        one = {**one, "x_t": one["x_t"][:, :40], "music": one["music"][:, :40], "music_mask": one["music_mask"][:, :40]}
        alone = m(**one)
    assert torch.allclose(alone[0], full[1, :40], atol=1e-5)


def test_cfg_null_text_differs_from_conditioned():
    m, x = _model(), _inputs(TINY)
    with torch.no_grad():
        cond = m(**x)
        again = m(**x)
        null = m(**{**x, "text_cur": torch.zeros_like(x["text_cur"])})
    assert torch.equal(cond, again)
    for row, n in enumerate((48, 40, 44)):
        # random weights at init scale (0.02): the text moves outputs of ~0.1 by ~1e-4, far above rounding
        assert (cond[row, :n] - null[row, :n]).abs().max() > 1e-5, row


def test_adaln_blocks_start_as_the_identity_and_then_carry_the_text():
    torch.manual_seed(0)
    fresh, x = Denoiser(ADALN).eval(), _inputs(ADALN)
    other = {**x, "text_cur": torch.roll(x["text_cur"], 1, dims=0), "prev_motion": x["prev_motion"] + 1.0}
    with torch.no_grad():
        # zero gates: no block adds anything, so no token hears another and the output reads x_t alone
        assert torch.allclose(fresh(**x), fresh(**other), atol=1e-6)
        trained = _model(ADALN)
        plain = Denoiser(dataclasses.replace(ADALN, adaln=False)).eval()
        plain.load_state_dict({k: v for k, v in trained.state_dict().items() if ".ada." not in k})
        with_text, without = trained(**x), plain(**x)
    assert (with_text - without).abs().max() > 1e-3  # the modulation changes every block's output


def test_gradients_reach_every_parameter_through_the_losses():
    cfg = DenoiserConfig(width=32, depth=2, heads=2, prev_frames=16, max_frames=48, dropout=0.1)
    m = _model(cfg).train()
    x = _inputs(cfg)
    target = torch.randn(3, 48, N_FEATURES)
    target[..., slice(*FEATURE_SLICES["foot_contact"])] = (torch.rand(3, 48, 4) > 0.5).float()
    mask = (torch.arange(48)[None] < x["length"][:, None]).float()
    terms = motion_losses(m(**x), target, mask, torch.zeros(N_FEATURES), torch.ones(N_FEATURES), LossWeights())
    terms["loss"].backward()
    missing = [n for n, p in m.named_parameters() if p.grad is None or not torch.any(p.grad != 0)]
    assert not missing, f"no gradient reaches {missing}"
    for k, v in terms.items():
        assert torch.isfinite(v) and v > 0, k


def test_losses_are_zero_at_the_target_and_masked_by_length():
    g = torch.Generator().manual_seed(0)
    target = torch.randn(2, 24, N_FEATURES, generator=g)
    mask = torch.ones(2, 24)
    mask[1, 16:] = 0
    zero = motion_losses(target, target, mask, torch.zeros(N_FEATURES), torch.ones(N_FEATURES), LossWeights())
    assert all(float(v) == 0.0 for k, v in zero.items() if k not in ("foot_sliding", "loss"))
    pred = target.clone()
    pred[1, 16:] += 5.0  # only padded frames differ
    padded = motion_losses(pred, target, mask, torch.zeros(N_FEATURES), torch.ones(N_FEATURES), LossWeights())
    for k in ("features", "root_height", "positions", "rotations", "velocities"):
        assert float(padded[k]) == 0.0, k
    assert float(padded["foot_sliding"]) == float(zero["foot_sliding"]) > 0  # the target's own feet move a little


def test_flops_formula_is_facts_section_12():
    # 4 condition tokens + 11 prev + 49 current = 64 tokens: FACTS.md's 256/2/64 row, 0.42 GFLOP
    cfg = DenoiserConfig(width=256, depth=2, heads=4, prev_frames=44)
    f = forward_flops(cfg)
    d, n, layers = 256, 64, 2
    assert f["tokens"] == n
    assert f["transformer"] == layers * 2 * (24 * d * d * n + 4 * n * n * d)
    assert round(f["transformer"] / 1e9, 2) == 0.42
    assert f["total"] > f["transformer"]


@HEADS
def test_tiny_denoiser_exports_to_onnx_and_onnxruntime_agrees(cfg):
    import onnxruntime as ort

    m, x = _model(cfg), _inputs(cfg, b=2)
    names = list(x)
    buf = io.BytesIO()
    torch.onnx.export(
        m,
        tuple(x.values()),
        buf,
        input_names=names,
        output_names=["x0"],
        dynamic_axes={"x_t": {1: "frames"}, "music": {1: "frames"}, "music_mask": {1: "frames"}, "x0": {1: "frames"}},
        opset_version=17,
        dynamo=False,
    )
    sess = ort.InferenceSession(buf.getvalue(), providers=["CPUExecutionProvider"])
    for frames in (48, 40):
        feeds = {k: v.numpy() for k, v in x.items()}
        for k in ("x_t", "music", "music_mask"):
            feeds[k] = np.ascontiguousarray(feeds[k][:, :frames])
        feeds["length"] = np.minimum(feeds["length"], frames)
        (got,) = sess.run(["x0"], feeds)
        with torch.no_grad():
            want = m(**{k: torch.from_numpy(v) for k, v in feeds.items()}).numpy()
        assert np.abs(got - want).max() < 1e-4, frames


def test_overlap_head_grown_from_a_parent_predicts_what_the_parent_does():
    parent = _model(TINY)
    child = Denoiser(OVERLAP).eval()
    child.load_state_dict(grow_overlap(parent.state_dict(), OVERLAP))
    x = _inputs(TINY)
    with torch.no_grad():
        assert torch.equal(child(**x), parent(**x))
    with pytest.raises(ValueError, match="rows"):
        grow_overlap(child.state_dict(), OVERLAP)  # already grown


def test_overlap_head_writes_across_token_boundaries_and_only_there():
    # A head whose rows are all zero but one token's right tail: that token's neighbour gets it, no one else.
    m = _model(OVERLAP)
    k, o, c = OVERLAP.frames_per_token, OVERLAP.out_overlap, N_FEATURES
    with torch.no_grad():
        m.motion_out.weight.zero_()
        m.motion_out.bias.zero_()
        m.motion_out.bias[(o + k) * c : (o + k + 1) * c] = 1.0  # the first tail frame of every token
        y = m(**_inputs(OVERLAP))
    lit = (y[0].abs().sum(dim=-1) > 0).nonzero().flatten().tolist()
    assert lit == list(range(k, 48, k)), "frame 0 of every token but the first, from its left neighbour"
    lit = (y[1].abs().sum(dim=-1) > 0).nonzero().flatten().tolist()
    assert lit == list(range(k, 40, k)), "row 1 is 40 frames long: its padded tokens write nothing"


def test_joint_velocity_loss_sees_a_jump_that_per_frame_terms_barely_see():
    g = torch.Generator().manual_seed(3)
    target = torch.randn(1, 24, N_FEATURES, generator=g) * 0.01
    mask = torch.ones(1, 24)
    heights = slice(FEATURE_SLICES["ric"][0] + 1, FEATURE_SLICES["ric"][1], 3)  # y of ric: not turned by the heading
    jump = target.clone()
    jump[:, 12:, heights] += 0.05  # every joint 5 cm higher from frame 12 on
    drift = target.clone()
    drift[:, :, heights] += 0.05  # the same offset everywhere: no jump
    w = LossWeights()
    step, flat = (
        motion_losses(p, target, mask, torch.zeros(N_FEATURES), torch.ones(N_FEATURES), w) for p in (jump, drift)
    )
    assert float(flat["joint_velocities"]) < 1e-12
    assert float(step["joint_velocities"]) > 1e-5
    assert float(step["positions"]) < float(flat["positions"]), "per frame the jump is the smaller error"
