"""``trainer ablate``: retrain with each loss term removed in turn and tabulate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "ablate", help="retrain with each loss term removed in turn; tabulate each term's contribution",
        description="Train the full loss and then each of its five terms at weight 0 (same preset, config, seed, "
                    "split and steps) into OUT/<run>/, and write OUT/ablation.json with each run's validation "
                    "MPJPE and loss terms. Runs already finished in OUT are kept.")
    p.add_argument("--shards", nargs="+", required=True, metavar="DIR")
    p.add_argument("--out", type=Path, required=True, metavar="OUT")
    p.add_argument("--preset", choices=("tiny", "small", "scaled"), default="tiny")
    p.add_argument("--config", type=Path, metavar="FILE.toml")
    p.add_argument("--max-steps", type=int, default=300, metavar="N", help="steps per run (default 300)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from trainer.ablate import run_ablation
    from trainer.config import load_config

    if args.max_steps < 1:
        raise ValueError(f"--max-steps {args.max_steps}: allowed 1 or more")
    table = run_ablation(args.shards, args.out, load_config(args.preset, args.config), args.max_steps,
                         on_run=lambda name: print(f"training {name}", file=sys.stderr))
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    print(f"{'run':<16} {'val MPJPE':>10} {'change':>8} {'accel term':>11} {'change':>9}   ({table['steps']} steps each)")
    for r in table["runs"]:
        print(f"{r['run']:<16} {r['mpjpe_mm']:10.1f} {r['mpjpe_change_mm']:+8.1f} {r['acceleration']:11.5f} "
              f"{r['acceleration_change']:+9.5f}")
    return 0
