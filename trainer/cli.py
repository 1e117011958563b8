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
    evaluate_cli.add_tune_detail_parser(sub)
    evaluate_cli.add_tune_heading_parser(sub)
    refine_cli.add_parser(sub)
    add_ensemble_parser(sub)
    add_ship_parser(sub)
    return parser


def add_ensemble_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "ensemble",
        help="average several trained refiners into one checkpoint",
        description="Write one checkpoint holding every CKPT's weights (files, e.g. RUN/checkpoints/best.pt, or run "
        "folders): it refines each window with every member and averages their outputs (6D rotations, root, "
        "contact probabilities). Everything that takes a checkpoint takes it (refine, eval, tune-detail, ship). "
        "Members must share the skeleton, frame rate, window, data split and contact head: runs trained on the "
        "same shards with the same [data] split and split_seed. An ensemble given as a CKPT gives its members (a new "
        "run joins a shipped ensemble; a run already in it is refused). Its detail gain starts at 1 (tune it with "
        "`trainer tune-detail`).",
    )
    p.add_argument("checkpoints", nargs="+", metavar="CKPT")
    p.add_argument("--out", type=Path, required=True, metavar="FILE.pt", help="the ensemble checkpoint to write")
    p.add_argument("--json", action="store_true", help="print the members (source, step, parameters) as JSON")
    p.set_defaults(func=run_ensemble, out_kind="file")


def run_ensemble(args: argparse.Namespace) -> int:
    import json

    from trainer.ensemble import make_ensemble

    state = make_ensemble(args.checkpoints, args.out)
    members = [{k: m.get(k) for k in ("source", "step", "parameters")} for m in state["members"]]
    if args.json:
        print(json.dumps({"out": str(args.out), "parameters": state["parameters"], "members": members}, indent=1))
    else:
        print(f"wrote {args.out}: {len(members)} members, {state['parameters']:,} parameters")
        for m in members:
            print(f"  {m['source']} (step {m['step']}, {m['parameters'] or 0:,} parameters)")
    return 0


def add_ship_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "ship",
        help="make a trained checkpoint the refiner shipped in the package, with its model card",
        description="Write CKPT (a checkpoint file, e.g. RUN/checkpoints/best.pt, or a run folder) slimmed to what "
        "refining and evaluating need into --out (trainer/shipped_model to replace the package's) as refiner.pt, with model_card.json and MODEL_CARD.md "
        "(SHA-256, config, steps, training time and machine, code version, the corpus per category, the "
        "held-out table, known limits). `make model` ends with it.",
    )
    p.add_argument("checkpoint", metavar="CKPT")
    corpus = p.add_mutually_exclusive_group()
    corpus.add_argument(
        "--corpus", nargs="+", metavar="DIR", help="the shards the run trained from (counted per category)"
    )
    p.add_argument("--corpus-recipe", default="", metavar="TEXT", help="how --corpus was made (e.g. `make corpus`)")
    corpus.add_argument(
        "--corpus-from-card",
        type=Path,
        metavar="CARD.json",
        help="carry the corpus (with its recipe) and the validation-selected checkpoint over from an earlier model "
        "card instead of counting --corpus (re-shipping the same weights, e.g. after `trainer tune-detail`, without "
        "the corpus); the held-out table comes from --heldout-report as always",
    )
    p.add_argument("--heldout-report", type=Path, metavar="REPORT_DIR", help="a `trainer eval` report of CKPT")
    p.add_argument("--heldout-command", default="", metavar="TEXT", help="the command that made that report")
    p.add_argument(
        "--notes", type=Path, metavar="FILE.json", help='{"limits": [...], "retrain": "...", "selection": "..."}'
    )
    # required: a bare `trainer ship CKPT` replaced the package's own refiner
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="where to write: a folder, or trainer/shipped_model to replace the refiner this checkout ships",
    )
    p.add_argument("--json", action="store_true", help="print the model card as JSON")
    p.set_defaults(func=run_ship, out_kind="folder")


def run_ship(args: argparse.Namespace) -> int:
    import json

    from trainer import shipped_model

    facts = json.loads(args.notes.read_text()) if args.notes else {}
    if args.corpus:
        facts["corpus"] = shipped_model.corpus_facts(args.corpus, args.corpus_recipe)
    if args.corpus_from_card:
        try:
            earlier = json.loads(args.corpus_from_card.read_text())
        except (OSError, ValueError) as exc:
            print(
                f"trainer ship: --corpus-from-card {args.corpus_from_card}: not readable JSON ({exc})", file=sys.stderr
            )
            return 2
        missing = [k for k in ("corpus", "selected_from") if not isinstance(earlier, dict) or k not in earlier]
        if missing:
            print(
                f"trainer ship: --corpus-from-card {args.corpus_from_card}: not a model card (no "
                f"{', '.join(missing)}; a trainer/shipped_model/model_card.json has both)",
                file=sys.stderr,
            )
            return 2
        facts["corpus"], facts["selected_from"] = earlier["corpus"], earlier["selected_from"]
    if args.heldout_report:
        facts["heldout"] = shipped_model.heldout_facts(args.heldout_report, args.heldout_command)
    card = shipped_model.ship(args.checkpoint, facts, args.out, args.heldout_report)
    if args.json:
        print(json.dumps(card, indent=1))
    else:
        print(f"shipped {card['selected_from']} (step {card['step']}) as {args.out}/"
              f"{card['file']}: {card['bytes'] / 2**20:.1f} MB, SHA-256 {card['sha256']}")  # fmt: skip
    return 0


def add_recipe_arguments(parser: argparse.ArgumentParser, default_preset: str) -> None:
    """``--preset`` and ``--config``: the recipe of the commands that train (fit, ablate)."""
    parser.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        help=f"model size and recipe (default {default_preset}; tiny for tests and CPU demos)",
    )
    parser.add_argument(
        "--config", type=Path, metavar="FILE.toml", help="overrides of the preset ([model] [data] [optim] [loss])"
    )
    # None when not given, so that `fit --resume` can tell a recipe asked for from the default
    parser.set_defaults(default_preset=default_preset)


def recipe_config(args: argparse.Namespace):
    """The config ``--preset`` (or the command's default) and ``--config`` make."""
    from trainer.config import load_config

    return load_config(args.preset or args.default_preset, args.config)


def refuse_unwritable_out(out: Path, kind: str) -> None:
    """Refuse, before any work, an ``--out`` that could only fail once the work is done: a file where a
    folder (``kind`` "folder") is written, a folder where a file is, or a path under a file. A command's
    parser names its kind with ``set_defaults(out_kind=...)``."""
    from datagen.atomic_file import refuse_a_file_in_the_way

    named = f"--out {out}"
    if kind == "folder" and out.exists() and not out.is_dir():
        raise ValueError(f"{named}: a file, where this command writes a folder")
    if kind == "file" and out.is_dir():
        raise ValueError(f"{named}: a folder, where this command writes a file: name the file (e.g. {out / 'NAME.pt'})")
    refuse_a_file_in_the_way(out, named)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        if getattr(args, "out_kind", None) and args.out is not None:
            refuse_unwritable_out(args.out, args.out_kind)
        return args.func(args)
    except (ValueError, OSError) as exc:  # bad input, a missing file, a full disk: said in one line
        print(f"trainer: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
