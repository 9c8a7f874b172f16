"""`amd evaluate` and `amd bench-sampler` end to end with a tiny random-weight model on a synthetic prepared folder:
the JSON layout of issue 3, determinism, GT against itself, the markdown, the denoiser backends."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from amd.core.timeline import Conditioning
from amd.eval.evaluate import METRICS, Protocol, evaluate
from amd.eval.generation import OrtDenoiser, TorchDenoiser, load_exported, make_denoiser, parity
from test_evaluator import TINY_EVALUATOR, all_strings, make_eval_prepared

PROTOCOL = Protocol(
    repeats=2, mm_repeats=1, single_items=32, compound_items=16, mm_prompts=2, mm_compound_prompts=2, mm_samples=11,
    vocabulary_limit=8,
)  # fmt: skip
# issue 3's layout, plus issue 8's vocabulary section (the synthetic data has no dance: no dance section)
ROOT_KEYS = {"model", "evaluator", "repeats", "single", "compound", "heldout_phrasings", "duration", "vocabulary"}


@pytest.fixture(scope="module")
def setup_dirs(tmp_path_factory) -> dict[str, Path]:
    """A tiny exported model (its checkpoint kept), a synthetic prepared folder, an evaluator config, a cache."""
    from amd.export import export_model
    from amd.text_encoder import EmbeddingCache
    from amd.tiny_model import write_checkpoint

    base = tmp_path_factory.mktemp("evaluate")
    ckpt = write_checkpoint(base / "tiny", seed=0)
    other = write_checkpoint(base / "tiny1", seed=1)
    model = export_model(ckpt, base / "models")
    cache = base / "embeddings.sqlite"
    EmbeddingCache(path=cache).get_many(all_strings())
    evcfg = base / "evaluator.json"
    evcfg.write_text(json.dumps(TINY_EVALUATOR))
    return {
        "base": base,
        "model": model,
        "ckpt": ckpt,
        "other_ckpt": other,
        "data": make_eval_prepared(base / "prepared"),
        "cache": cache,
        "evcfg": evcfg,
        "evdir": base / "evaluator",
    }


def _run(d: dict[str, Path], out: Path, backend: str = "ort") -> dict:
    return evaluate(
        d["model"],
        out,
        PROTOCOL,
        backend=backend,
        threads=2,
        checkpoint=d["ckpt"],
        evaluator_config=d["evcfg"],
        data_dir=d["data"],
        embedding_cache=str(d["cache"]),
        log=lambda s: None,
        evaluator_dir=d["evdir"],
    )


@pytest.fixture(scope="module")
def first(setup_dirs) -> tuple[dict, Path]:
    out = setup_dirs["base"] / "results1"
    return _run(setup_dirs, out), out


def test_metrics_json_has_exactly_the_layout_of_issue_3(setup_dirs, first):
    result, out = first
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk == result
    assert set(result) == ROOT_KEYS
    assert list(result["single"]) == ["GT", "AMD"]
    assert list(result["heldout_phrasings"]) == ["GT", "AMD"]
    assert list(result["compound"]) == ["GT", "AMD", "J", "I", "F"]
    for table in ("single", "heldout_phrasings", "compound"):
        for row, per in result[table].items():
            assert set(per) <= set(METRICS)
            for name, v in per.items():
                assert set(v) == {"mean", "ci95"} and np.isfinite(v["mean"]) and v["ci95"] >= 0, (table, row, name)
    base = set(METRICS) - {"multimodality", "peak_jerk", "auj"}
    assert set(result["single"]["GT"]) == base and set(result["single"]["AMD"]) == base | {"multimodality"}
    assert set(result["compound"]["GT"]) == base | {"peak_jerk", "auj"}
    for mode in ("AMD", "J", "I", "F"):
        assert set(result["compound"][mode]) == set(METRICS)
    assert set(result["duration"]) >= {"top1", "within1", "baseline_top1", "baseline_within1"}
    assert result["repeats"]["metrics"] == 2 and result["repeats"]["multimodality"] == 1
    assert result["model"]["version"] == setup_dirs["model"].name
    assert len(result["evaluator"]["sha256"]) == 64
    voc = result["vocabulary"]
    acc = voc["content_accuracy"]
    assert acc["all"]["n"] == min(8, acc["phrasings"]["of"]) > 0 and voc["evaluator"] == result["evaluator"]["sha256"]
    assert 0.0 <= voc["badge"]["all_prompts"]["roc_auc"] <= 1.0


def test_the_headline_figures_go_into_the_models_manifest_and_its_files_stay_valid(setup_dirs, first):
    from amd.export import check_model_dir

    result, _ = first
    manifest = check_model_dir(setup_dirs["model"])  # the files and their hashes are untouched
    ev = manifest["evaluation"]
    assert ev["evaluator_sha256"] == result["evaluator"]["sha256"] and ev["repeats"] == 2
    assert ev["single"]["AMD"]["fid"] == result["single"]["AMD"]["fid"]
    assert ev["compound"]["AMD"]["auj"] == result["compound"]["AMD"]["auj"]
    assert ev["duration"] == result["duration"]
    assert ev["vocabulary"]["known_content_acc"] == result["vocabulary"]["content_accuracy"]["known"]


def test_text_only_figures_are_compared_with_the_previous_models(first):
    from amd.eval.evaluate import compare_to_previous

    result, _ = first
    same = compare_to_previous(result, result)
    assert same["of"] > 20 and same["overlapping"] == same["of"]
    moved = json.loads(json.dumps(result))
    moved["single"]["AMD"]["fid"] = {"mean": result["single"]["AMD"]["fid"]["mean"] + 100.0, "ci95": 0.0}
    other = compare_to_previous(result, moved)
    assert other["overlapping"] == other["of"] - 1 and not other["figures"]["single"]["AMD"]["fid"]["overlap"]


def test_a_second_run_writes_the_same_metrics_json(setup_dirs, first):
    _, out1 = first
    out2 = setup_dirs["base"] / "results2"
    _run(setup_dirs, out2)
    assert (out2 / "metrics.json").read_text() == (out1 / "metrics.json").read_text()


def test_gt_against_the_whole_test_set_has_fid_zero_and_generated_rows_do_not(first):
    result, _ = first  # 32 test windows, 32 per repeat: every repeat's GT is the reference set itself
    assert abs(result["single"]["GT"]["fid"]["mean"]) < 1e-6
    assert abs(result["heldout_phrasings"]["GT"]["fid"]["mean"]) < 1e-6
    assert result["single"]["AMD"]["fid"]["mean"] > 1e-3  # random weights: far from real motion
    # the same real motion under its own caption is ranked better than under held-out phrasings or not at all
    assert result["single"]["GT"]["content_acc"] == result["heldout_phrasings"]["GT"]["content_acc"]


def test_markdown_names_the_model_the_evaluator_the_sizes_and_every_goal(first):
    result, out = first
    md = (out / "metrics.md").read_text()
    assert result["model"]["version"] in md and result["evaluator"]["sha256"][:16] in md
    assert "32 test windows" in md and "16 test compound pairs" in md
    for goal in ("FID(AMD) < FID(F) < FID(I) < FID(J)", "peak_jerk", "auj", "r_precision_top3", "foot skating",
                 "held-out phrasings", "duration"):  # fmt: skip
        assert goal in md
    assert md.count("| GT |") == 3 and "| J |" in md


def test_ort_batch_items_equal_the_same_items_run_alone(setup_dirs):
    model = load_exported(setup_dirs["model"])
    den = OrtDenoiser(model, threads=2)
    g = np.random.default_rng(0)
    p, d = model.shape.prev_frames, model.shape.n_features
    cond = Conditioning(
        g.normal(size=(3, p, d)),
        np.ones((3, p)),
        g.normal(size=(3, 384)),
        g.normal(size=(3, 384)),
        np.array([48, 80, 40]),
    )
    x = g.normal(size=(3, 80, d))
    u, c = den(x, 300, cond)
    for b in range(3):
        one = Conditioning(*(np.asarray(a)[b : b + 1] for a in vars(cond).values()))
        ub, cb = den(x[b : b + 1], 300, one)
        n = int(cond.length[b])
        np.testing.assert_array_equal(u[b, :n], ub[0, :n])
        np.testing.assert_array_equal(c[b, :n], cb[0, :n])


def test_torch_backend_is_used_only_when_the_checkpoint_is_the_export(setup_dirs):
    model = load_exported(setup_dirs["model"])
    assert isinstance(make_denoiser(model, "auto", 1, setup_dirs["ckpt"], log=lambda s: None), OrtDenoiser)
    same = make_denoiser(model, "torch", 1, setup_dirs["ckpt"], log=lambda s: None)
    assert isinstance(same, TorchDenoiser)
    assert parity(OrtDenoiser(model), same, model) <= 1e-4
    with pytest.raises(ValueError, match="not the exported model"):
        make_denoiser(model, "torch", 1, setup_dirs["other_ckpt"], log=lambda s: None)


def test_bench_sampler_writes_the_steps_by_w_table(setup_dirs):
    from amd.eval.bench_sampler import bench_sampler

    out = setup_dirs["base"] / "bench"
    rows = bench_sampler(
        setup_dirs["model"],
        out,
        steps_list=(2, 4),
        w_list=(1.5, 2.5),
        items=32,
        backend="ort",
        threads=2,
        evaluator_config=setup_dirs["evcfg"],
        data_dir=setup_dirs["data"],
        embedding_cache=str(setup_dirs["cache"]),
        log=lambda s: None,
        evaluator_dir=setup_dirs["evdir"],
    )
    assert [(r["steps"], r["w"]) for r in rows] == [("real", ""), (2, 1.5), (2, 2.5), (4, 1.5), (4, 2.5)]
    assert abs(rows[0]["fid"]) < 1e2 and all(r["seconds_per_segment"] > 0 for r in rows[1:])
    assert rows[1]["seconds_per_segment"] == rows[2]["seconds_per_segment"]  # timed once per step count
    md = (out / "sampler_table.md").read_text()
    assert md.count("\n| 2 |") == 2 and md.count("\n| 4 |") == 2 and "ORT, 1 thread" in md


def test_cli_has_evaluate_train_evaluator_and_bench_sampler():
    for cmd, flag in (("evaluate", "--repeats"), ("train-evaluator", "--config"), ("bench-sampler", "--steps")):
        r = subprocess.run([sys.executable, "-m", "amd.cli", cmd, "--help"], capture_output=True, text=True)
        assert r.returncode == 0 and flag in r.stdout, r.stderr
