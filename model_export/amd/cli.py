"""`amd`: the project's jobs as subcommands."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path


def _prepare(args: argparse.Namespace) -> int:
    from .data.prepare import prepare
    from .data.studio_data import write_studio_data

    out = prepare(Path(args.data_dir) if args.data_dir else None, workers=args.workers)
    written = write_studio_data(out)
    print(f"studio data: {written}")
    return 0


def _serve(args: argparse.Namespace) -> int:
    from amd_server.server import serve
    from amd_server.settings import Settings

    s = Settings.from_env()
    serve(
        Settings(
            host=args.host or s.host,
            port=args.port or s.port,
            static_dir=Path(args.static) if args.static else s.static_dir,
        )
    )
    return 0


def _bench_server(args: argparse.Namespace) -> int:
    from .bench_server import bench

    return bench(Path(args.model_dir) if args.model_dir else None, args.phase_s)


def _train(args: argparse.Namespace) -> int:
    from .train import load_config, train

    cfg = load_config(args.config)
    if args.threads:
        cfg = dataclasses.replace(cfg, threads=args.threads)
    train(cfg, Path(args.out) if args.out else None, resume=args.resume, max_minutes=args.max_minutes)
    return 0


def _vectors(args: argparse.Namespace) -> int:
    from .vectors import write_vectors

    for path in write_vectors(Path(args.out)):
        print(f"wrote {path}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from .export import DEFAULT_OUT, export_model, reexport_model
    from .train import TRAIN_ROOT

    out = Path(args.out) if args.out else DEFAULT_OUT
    if args.from_model:
        if args.checkpoint:
            raise SystemExit("amd export: give --checkpoint or --from-model, not both")
        path = reexport_model(Path(args.from_model), out)
    else:
        path = export_model(Path(args.checkpoint) if args.checkpoint else TRAIN_ROOT / "budget", out)
    print(f"exported {path}")
    return 0


def _generate(args: argparse.Namespace) -> int:
    from .generate import generate_command

    return generate_command(args)


def _train_evaluator(args: argparse.Namespace) -> int:
    from .eval.train_evaluator import EVAL_ROOT, load_evaluator_config, resolve_data_dir, train_evaluator

    overrides = {"data_dir": args.data_dir} if args.data_dir else {}
    cfg = load_evaluator_config(args.config, **overrides)
    out = Path(args.out) if args.out else None
    if out is None:
        from .eval.data import load_eval_data

        out = EVAL_ROOT / "evaluator" / cfg.run_key(load_eval_data(resolve_data_dir(cfg)).key)
    train_evaluator(cfg, out)
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from .eval.evaluate import main_evaluate

    return main_evaluate(args)


def _bench_sampler(args: argparse.Namespace) -> int:
    from .eval.bench_sampler import main_bench_sampler

    return main_bench_sampler(args)


def _vocabulary(args: argparse.Namespace) -> int:
    from .eval.vocabulary_eval import main_vocabulary

    return main_vocabulary(args)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="amd", description="AMD Studio: mocap -> features -> model -> studio")
    sub = p.add_subparsers(dest="command", required=True)

    sp = sub.add_parser("prepare", help="convert the corpus into training data (cached)")
    sp.add_argument("--data-dir", help="corpus folder (default: $AMD_DATA_DIR or ../shared/data)")
    sp.add_argument("--workers", type=int, default=None, help="processes (default: 2)")
    sp.set_defaults(func=_prepare)

    ss = sub.add_parser("serve", help="serve the studio and the API")
    ss.add_argument("--host", default=None, help="bind address (default 127.0.0.1)")
    ss.add_argument("--port", type=int, default=None, help="port (default 8000)")
    ss.add_argument("--static", default=None, help="built studio folder (default web/dist)")
    ss.set_defaults(func=_serve)

    sb = sub.add_parser("bench-server", help="bounded load run on 127.0.0.1: p50/p99/throughput, overload 503s")
    sb.add_argument("--model-dir", default=None, help="model version folder (default $AMD_MODEL_DIR or current)")
    sb.add_argument("--phase-s", type=float, default=12.0, help="seconds per phase (6 phases; default 12)")
    sb.set_defaults(func=_bench_server)

    st = sub.add_parser("train", help="train the duration network and the denoiser (CPU, CUDA or torchrun DDP)")
    st.add_argument(
        "--config", default="budget", help="a name in amd/configs/ or a .json path (default budget: the shipped model)"
    )
    st.add_argument("--out", default=None, help="output folder (default .cache/train/<config name>/)")
    st.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    st.add_argument("--max-minutes", type=float, default=None, help="stop cleanly with a checkpoint after M minutes")
    st.add_argument("--threads", type=int, default=0, help="torch threads per process on CPU (default: CPU count)")
    st.set_defaults(func=_train)

    se = sub.add_parser("export", help="export a checkpoint to the content-addressed model folder (ONNX)")
    se.add_argument("--checkpoint", default=None, help="training out folder (default .cache/train/budget)")
    se.add_argument("--out", default=None, help="models root (default models/)")
    se.add_argument(
        "--from-model",
        default=None,
        help="an exported model folder: the same files under this code's sampling and grounding defaults",
    )
    se.set_defaults(func=_export)

    sg = sub.add_parser("generate", help="generate a clip from prompts with the exported ONNX model (no torch)")
    sg.add_argument("--prompt", action="append", required=True, help="a block's prompt; repeat for more blocks")
    sg.add_argument("--seconds", action="append", type=float, help="a block's duration (default: the duration net)")
    sg.add_argument("--mode", action="append", help="seam mode amd|J|I|F: once for every seam, or once per seam")
    sg.add_argument("--seed", type=int, default=0, help="every block's seed (default 0)")
    sg.add_argument("--model", default=None, help="model directory (default models/<current.json version>)")
    sg.add_argument("--threads", type=int, default=1, help="onnxruntime threads (default 1)")
    sg.add_argument("--music", default=None, help="a track's analysis JSON (what POST /api/music/analyze returns)")
    sg.add_argument("--out", required=True, help="clip JSON to write (replaced only when generation succeeds)")
    sg.set_defaults(func=_generate)

    sx = sub.add_parser("train-evaluator", help="train the evaluator (real TRAIN split, early-stopped on VAL), frozen")
    sx.add_argument("--config", default=None, help="evaluator config .json (default amd/eval/evaluator.json)")
    sx.add_argument("--data-dir", default=None, help="prepared folder (default: the current prepared data)")
    sx.add_argument("--out", default=None, help="folder (default .cache/eval/evaluator/<run key>/)")
    sx.set_defaults(func=_train_evaluator)

    sq = sub.add_parser("evaluate", help="the paper's Table 1 on the test split -> results/metrics.json, metrics.md")
    sq.add_argument("--model", default=None, help="model folder or models root (default models/, current.json)")
    sq.add_argument("--out", default=None, help="results folder (default results/)")
    sq.add_argument("--repeats", type=int, default=20, help="repeats of every metric (default 20)")
    sq.add_argument("--mm-repeats", type=int, default=5, help="repeats of multimodality (default 5)")
    sq.add_argument("--single-items", type=int, default=128, help="test windows per repeat (default 128)")
    sq.add_argument("--compound-items", type=int, default=48, help="test compound pairs per repeat (default 48)")
    sq.add_argument("--mm-prompts", type=int, default=10, help="single prompts for multimodality (default 10)")
    sq.add_argument("--mm-compound-prompts", type=int, default=6, help="compound pairs for multimodality (default 6)")
    sq.add_argument("--seed", type=int, default=0, help="draws of items, captions and noise seeds (default 0)")
    sq.add_argument("--dance-repeats", type=int, default=5, help="repeats of the dance section (default 5; 0 = skip)")
    sq.add_argument(
        "--vocabulary-limit", type=int, default=128, help="held-out phrasings generated for the vocabulary section"
    )
    sq.add_argument(
        "--previous", default=None, help="metrics.json of the model this one replaces or was fine-tuned from"
    )
    sq.add_argument("--backend", choices=("auto", "ort", "torch"), default="auto", help="denoiser (default auto)")
    sq.add_argument("--threads", type=int, default=2, help="threads / sessions (default 2)")
    sq.add_argument("--checkpoint", default=None, help="training folder of the model, for --backend torch")
    sq.add_argument("--evaluator-config", default=None, help="evaluator config .json (default amd/eval/evaluator.json)")
    sq.add_argument("--data-dir", default=None, help="prepared folder (default: the current prepared data)")
    sq.set_defaults(func=_evaluate)

    sb = sub.add_parser("bench-sampler", help="steps x guidance w against quality and time -> results/sampler_table.md")
    sb.add_argument("--model", default=None, help="model folder or models root (default models/, current.json)")
    sb.add_argument("--out", default=None, help="results folder (default results/)")
    sb.add_argument("--steps", default="5,10,20,50", help="comma-separated step counts (default 5,10,20,50)")
    sb.add_argument("--w", default="1.5,2.5,4", help="comma-separated guidance weights (default 1.5,2.5,4)")
    sb.add_argument("--items", type=int, default=128, help="test windows of the fixed subset (default 128)")
    sb.add_argument("--backend", choices=("auto", "ort", "torch"), default="auto", help="denoiser for quality")
    sb.add_argument("--threads", type=int, default=2, help="threads / sessions for the quality runs (default 2)")
    sb.add_argument("--checkpoint", default=None, help="training folder of the model, for --backend torch")
    sb.add_argument("--evaluator-config", default=None, help="evaluator config .json")
    sb.add_argument("--data-dir", default=None, help="prepared folder (default: the current prepared data)")
    sb.set_defaults(func=_bench_sampler)

    sw = sub.add_parser("vocabulary", help="issue 8's measured vocabulary section: the badge and known-prompt accuracy")
    sw.add_argument("--model", default=None, help="model folder or models root (default models/, current.json)")
    sw.add_argument("--out", default=None, help="JSON to write (default: print only)")
    sw.add_argument("--limit", type=int, default=256, help="held-out phrasings to generate, 0 = all (default 256)")
    sw.add_argument("--seed", type=int, default=0, help="draw of the phrasings and noise seeds (default 0)")
    sw.add_argument("--backend", choices=("auto", "ort", "torch"), default="auto", help="denoiser (default auto)")
    sw.add_argument("--threads", type=int, default=2, help="threads / sessions (default 2)")
    sw.add_argument("--checkpoint", default=None, help="training folder of the model, for --backend torch")
    sw.add_argument("--evaluator-config", default=None, help="evaluator config .json (default amd/eval/evaluator.json)")
    sw.add_argument("--data-dir", default=None, help="prepared folder (default: the current prepared data)")
    sw.set_defaults(func=_vocabulary)

    sv = sub.add_parser("vectors", help="write the cross-language golden vectors")
    sv.add_argument("--out", default="testdata", help="folder (default testdata)")
    sv.set_defaults(func=_vectors)

    args = p.parse_args(argv)
    try:
        return int(args.func(args))
    except (FileNotFoundError, ValueError, RuntimeError) as e:  # RuntimeError: e.g. a refused clip store
        print(f"amd {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
