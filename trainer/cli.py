"""The ``trainer`` command: train, evaluate and apply refiners from shards."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from trainer import __version__
from trainer.config import PRESETS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="trainer",
        description=(
            "mocap-refinery trainer: learns a refiner from paired HDF5 shards and applies it to "
            "any estimator's output. Inspect shards with `datagen shards info|check`."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    # each stage's parsers live in its own cli module (imported here: they load torch lazily)
    from trainer.evaluate import cli as evaluate_cli
    from trainer.refine import cli as refine_cli
    from trainer.train import cli as train_cli

    train_cli.add_parser(sub)
    evaluate_cli.add_parser(sub)
    evaluate_cli.add_ablate_parser(sub)
    refine_cli.add_parser(sub)
    return parser


def add_recipe_arguments(parser: argparse.ArgumentParser, default_preset: str) -> None:
    """``--preset`` and ``--config``: the recipe of the commands that train (fit, ablate)."""
    parser.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default=default_preset,
        help=f"model size and recipe (default {default_preset}; tiny for tests and CPU demos)",
    )
    parser.add_argument(
        "--config", type=Path, metavar="FILE.toml", help="overrides of the preset ([model] [data] [optim] [loss])"
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except (ValueError, OSError) as exc:  # bad input, a missing file, a full disk: said in one line
        print(f"trainer: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
