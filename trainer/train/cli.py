"""``trainer fit``: train a refiner from paired shards."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from trainer.cli import add_recipe_arguments, recipe_config
from trainer.config import BAD_SHARDS


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fit",
        help="train a refiner from paired shards",
        description="Train the per-joint, per-frame transformer refiner on paired shards. Writes RUN/ with "
        "checkpoints/ (step-numbered, the previous kept, `latest`), config.json, split.json, "
        "metrics.jsonl and tensorboard/. Under torchrun it trains data-parallel.",
    )
    p.add_argument("--shards", nargs="+", required=True, metavar="DIR", help="shard files or folders of *.h5")
    p.add_argument("--out", type=Path, required=True, metavar="RUN", help="the run folder to write")
    add_recipe_arguments(p, default_preset="small")
    p.add_argument(
        "--max-steps", type=int, metavar="N", help="stop after N steps; 0 writes the untrained (identity) model"
    )
    p.add_argument(
        "--max-minutes",
        type=float,
        metavar="M",
        help="size a new run by time: it measures its first steps and trains only as many as fit M minutes "
        "(the schedule follows that length); overrides [optim] max_minutes",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its latest checkpoint, with its own config and length (--preset and "
        "--config, when given, must make the run's config; --max-steps and --max-minutes are ignored, with a warning)",
    )
    p.add_argument(
        "--init",
        type=Path,
        metavar="CKPT",
        help="start from these weights (a checkpoint or run folder), e.g. to fine-tune with other loss weights",
    )
    p.add_argument(
        "--bad-shards",
        choices=BAD_SHARDS,
        help="a shard failing its checks: refuse (stop, naming it) or skip it with a warning; overrides "
        "[data] bad_shards, also when resuming",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run, out_kind="folder")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from trainer.train.fit import fit

    if args.max_steps is not None and args.max_steps < 0:
        raise ValueError(f"--max-steps {args.max_steps}: allowed 0 or more")
    if args.max_minutes is not None and args.max_minutes <= 0:
        raise ValueError(f"--max-minutes {args.max_minutes}: allowed above 0")
    if args.resume and args.init:
        raise ValueError("--resume continues a run with its own weights: drop --init")
    config = recipe_config(args)
    bar = None

    def step(done: int, total: int, row: dict) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, initial=done - 1, desc="training", unit="step", disable=None)
        if bar.total != total:  # a time budget sized the run
            bar.total = total
        bar.update(1)
        bar.set_postfix(loss=f"{row['loss']:.4f}", lr=f"{row['lr']:.2e}")

    summary = fit(
        args.shards,
        args.out,
        config,
        resume=args.resume,
        # the same command again with --resume is fine; a recipe other than the run's is refused
        resume_recipe_given=args.preset is not None or args.config is not None,
        init=args.init,
        max_steps=args.max_steps,
        on_step=step,
        bad_shards=args.bad_shards,
        max_minutes=args.max_minutes,
    )
    if bar is not None:
        bar.close()
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"{summary['run']}: {summary['steps']} of {summary['total_steps']} steps, {summary['parameters']:,} "
            f"parameters; {summary['train_clips']}/{summary['val_clips']}/{summary['test_clips']} train/val/test clips "
            f"({summary['train_windows']} training windows, {summary['skipped_short_clips']} clips too short)"
            + (f"; {len(summary['bad_shards_skipped'])} bad shards skipped" if summary["bad_shards_skipped"] else "")
        )
    return 0
