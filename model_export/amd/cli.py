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
    from .export import DEFAULT_OUT, export_model
    from .train import TRAIN_ROOT

    checkpoint = Path(args.checkpoint) if args.checkpoint else TRAIN_ROOT / "shipped"
    path = export_model(checkpoint, Path(args.out) if args.out else DEFAULT_OUT)
    print(f"exported {path}")
    return 0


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

    st = sub.add_parser("train", help="train the duration network and the denoiser (CPU, CUDA or torchrun DDP)")
    st.add_argument("--config", default="shipped", help="a name in amd/configs/ or a .json path (default shipped)")
    st.add_argument("--out", default=None, help="output folder (default .cache/train/<config name>/)")
    st.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    st.add_argument("--max-minutes", type=float, default=None, help="stop cleanly with a checkpoint after M minutes")
    st.add_argument("--threads", type=int, default=0, help="torch threads per process on CPU (default: CPU count)")
    st.set_defaults(func=_train)

    se = sub.add_parser("export", help="export a checkpoint to the content-addressed model folder (ONNX)")
    se.add_argument("--checkpoint", default=None, help="training out folder (default .cache/train/shipped)")
    se.add_argument("--out", default=None, help="models root (default models/)")
    se.set_defaults(func=_export)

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
