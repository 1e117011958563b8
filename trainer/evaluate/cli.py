"""``trainer eval``: metrics and a report for a trained refiner against the raw stream and baselines;
``trainer headline``: the report's few numbers that matter, raw against refined; ``trainer ablate``:
retrain with each loss term removed in turn and tabulate."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from datagen.categories import CATEGORIES
from trainer.cli import add_recipe_arguments, recipe_config


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "eval",
        help="evaluate a run against raw, filters and a SmoothNet-style baseline; write metrics.json and a report",
        description="Evaluate the run's refiner on a split (default test: subjects and performers never seen in "
        "training) against the raw estimator stream, One-Euro, Savitzky-Golay and Gaussian filters "
        "(tuned on the run's validation split) and a SmoothNet-style MLP trained on the run's training split for as "
        "many steps as the run (or reused from --baselines). "
        "Writes REPORT_DIR/metrics.json, REPORT_DIR/report.html with its PNGs and REPORT_DIR/baselines.pt (for "
        "--baselines).",
    )
    p.add_argument(
        "run",
        type=Path,
        metavar="RUN",
        help="a run folder (its latest checkpoint) or a checkpoint file: RUN/checkpoints/best.pt is the one "
        "validation chose",
    )
    p.add_argument(
        "--shards",
        nargs="+",
        required=True,
        metavar="DIR",
        help="the shards the run was trained from; with --split heldout the held-out shards too (or those alone "
        "with --baselines)",
    )
    p.add_argument("--out", type=Path, required=True, metavar="REPORT_DIR")
    p.add_argument(
        "--split",
        default="test",
        choices=("train", "val", "test", "heldout"),
        help="which clips: the run's test split (default), or heldout: clips it never split whose "
        "subjects and performers it never trained on (give their shards with the training ones)",
    )
    p.add_argument(
        "--smoothnet-steps",
        type=int,
        metavar="N",
        help="training steps of the SmoothNet-style baseline (default: as many as the run)",
    )
    p.add_argument(
        "--baselines",
        type=Path,
        metavar="FILE.pt",
        help="the filters' tuning and the SmoothNet-style baseline of an earlier evaluation (its REPORT/"
        "baselines.pt, or the shipped trainer/shipped_model/baselines.pt) instead of tuning and training them "
        "on the run's validation and training clips: scores a model without its training corpus",
    )
    p.add_argument("--json", action="store_true", help="print the summary table as JSON")
    p.set_defaults(func=run, out_kind="folder")
    h = subparsers.add_parser(
        "headline",
        help="print an eval report's headline: raw vs refined MPJPE and acceleration error",
        description="Read REPORT_DIR/metrics.json (from `trainer eval`) and print raw against refined MPJPE, "
        "acceleration error and foot skating over all clips, the ratios, and the best baseline on each.",
    )
    h.add_argument("report", type=Path, metavar="REPORT_DIR")
    h.add_argument("--json", action="store_true", help="print the headline as JSON")
    h.set_defaults(func=run_headline)


def add_tuning_arguments(p: argparse.ArgumentParser, checkpoint_help: str, out_help: str) -> None:
    """CKPT, --shards and --out: what every tuning step over a trained refiner takes."""
    p.add_argument("checkpoint", type=Path, metavar="CKPT", help=checkpoint_help)
    p.add_argument("--shards", nargs="+", required=True, metavar="DIR", help="the shards the run was trained from")
    p.add_argument("--out", type=Path, required=True, metavar="OUT.pt", help=out_help)


def add_tune_detail_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "tune-detail",
        help="pick a trained refiner's detail gain on its validation split; write a checkpoint that refines with it",
        description="Refine CKPT's validation clips whole with a grid of detail gains (the refined joint rotations' "
        "deviation from a Gaussian trend scaled back up: the velocity and acceleration terms make a trained refiner "
        "undershoot fast motion) and trends; keep the lowest mean MPJPE (with --min-speed-ratio, among the grid "
        "points that keep at least that share of the true limb speed on the fastest quarter of the clips, or of "
        "--speed-category's clips), then the root's low-pass (the lowest acceleration error among those that keep "
        "0.9 of the true root's fast speed), and write OUT: CKPT with [model] detail_gain, detail_sigma and "
        "root_sigma set and both grids recorded (MPJPE, acceleration error, speed ratios). `make model` runs it "
        "between `trainer fit` and `trainer eval`.",
    )
    add_tuning_arguments(
        p,
        "a checkpoint file (e.g. RUN/checkpoints/best.pt, the one validation chose) or a run folder (its latest)",
        "the tuned checkpoint to write",
    )
    p.add_argument(
        "--min-speed-ratio",
        type=float,
        default=0.0,
        metavar="R",
        help="choose among the grid points whose refined limb speed on the fastest quarter of the validation clips "
        "is at least R times the truth (e.g. 0.85, trainer eval's over-smoothing threshold): less damping for "
        "some MPJPE and acceleration error (default 0: the lowest MPJPE)",
    )
    p.add_argument(
        "--speed-category",
        choices=[c for c in CATEGORIES if c != "unknown"],
        default=None,
        metavar="CATEGORY",
        help="check --min-speed-ratio on the fastest quarter of this category's validation clips only ("
        + ", ".join(c for c in CATEGORIES if c != "unknown")
        + "; default: all clips). `make model` uses locomotion: over all clips the fastest quarter takes in "
        "edge-case and dynamic clips whose refined stream keeps much of their raw jitter's speed",
    )
    p.add_argument("--json", action="store_true", help="print the tuning (best and grids) as JSON")
    p.set_defaults(func=run_tune_detail, out_kind="file")


def run_tune_detail(args: argparse.Namespace) -> int:
    from trainer.evaluate.detail_tuning import tune_checkpoint

    if args.min_speed_ratio < 0:
        print(f"trainer tune-detail: --min-speed-ratio {args.min_speed_ratio:g}: allowed 0 or more", file=sys.stderr)
        return 2
    tuning = tune_checkpoint(
        args.checkpoint,
        args.shards,
        args.out,
        args.min_speed_ratio,
        on_progress=lambda m: print(m, file=sys.stderr),
        speed_category=args.speed_category,
    )
    if args.json:
        print(json.dumps(tuning, indent=2))
        return 0
    print(
        f"{'gain':>5} {'sigma':>5} {'MPJPE':>7} {'accel':>7} {'speed':>6}   ({tuning['tuned_on_clips']} validation clips)"
    )
    for row in tuning["grid"]:
        mark = " <- best" if (row["gain"], row["sigma"]) == (tuning["best"]["gain"], tuning["best"]["sigma"]) else ""
        print(
            f"{row['gain']:5.2f} {row['sigma']:5.1f} {row['mpjpe_mm']:7.2f} {row['acceleration_error_mm']:7.2f} "
            f"{row['speed_ratio']:6.2f}{mark}"
        )
    root = tuning["root"]
    print(f"{'root sigma':>10} {'accel':>7} {'root speed':>10}")
    for row in root["grid"]:
        mark = " <- best" if row["root_sigma"] == root["best"] else ""
        print(f"{row['root_sigma']:10.1f} {row['acceleration_error_mm']:7.2f} {row['root_speed_ratio']:10.2f}{mark}")
    print(
        f"wrote {args.out} (detail gain {tuning['best']['gain']:g}, trend sigma {tuning['best']['sigma']:g} frames: "
        f"{tuning['rule']}; root low-pass sigma {root['best']:g} frames: {root['rule']})"
    )
    return 0


def add_tune_heading_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "tune-heading",
        help="fit the estimator's heading bias (by heading relative to the camera) on a refiner's training clips; "
        "write a checkpoint that corrects it",
        description="Refine CKPT's training clips, fit the refined pelvis's yaw error against the clean motion as a "
        "Fourier series (orders 0 to 3) of the refined heading relative to the camera (the estimator compresses "
        "depth, so a body side-on to the camera comes out turned towards facing it; the network cannot see the "
        "camera in its turned windows), score each order and no correction on the validation clips by MPJPE, and "
        "write OUT: CKPT with the lowest one (none, when no order helps) and the grid recorded. trainer refine "
        "applies it to shard and stream inputs (they record their camera) from the estimator it was fitted on. "
        "`make model` runs it after `trainer tune-detail`.",
    )
    add_tuning_arguments(
        p,
        "a checkpoint file (e.g. the tuned.pt of trainer tune-detail) or a run folder (its latest)",
        "the checkpoint to write",
    )
    p.add_argument("--json", action="store_true", help="print the tuning (grid, chosen order) as JSON")
    p.set_defaults(func=run_tune_heading, out_kind="file")


def run_tune_heading(args: argparse.Namespace) -> int:
    from trainer.evaluate.heading_tuning import tune_heading_checkpoint

    tuning = tune_heading_checkpoint(
        args.checkpoint, args.shards, args.out, on_progress=lambda m: print(m, file=sys.stderr)
    )
    if args.json:
        print(json.dumps(tuning, indent=2))
        return 0
    print(
        f"{'order':>5} {'MPJPE':>7} {'yaw error':>9}   (fitted on {tuning['fitted_on_frames']} frames of "
        f"{tuning['fitted_on_clips']} training clips; scored on {tuning['tuned_on_clips']} validation clips)"
    )
    for row in tuning["grid"]:
        mark = " <- chosen" if row["order"] == tuning["order"] else ""
        name = "none" if row["order"] is None else str(row["order"])
        print(f"{name:>5} {row['mpjpe_mm']:7.2f} {row['yaw_error_deg']:8.2f}°{mark}")
    chosen = "no correction" if tuning["order"] is None else f"order {tuning['order']}"
    print(f"wrote {args.out} ({chosen}, for {tuning['estimator']}: {tuning['rule']})")
    return 0


def run_headline(args: argparse.Namespace) -> int:
    from trainer.evaluate.headline import HEADLINE_METRICS, read_headline, refiner_words

    summary = read_headline(args.report)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(
        f"headline ({summary['split']} split: {summary['clips']} clips, {summary['frames']} frames; "
        f"{refiner_words(summary)}{', foot lock on' if summary['refined'] == 'refiner_foot_lock' else ''}):"
    )
    for key, name, unit in HEADLINE_METRICS:
        row = summary["metrics"][key]
        best = (
            f"; best baseline {row['best_baseline']} {row['best_baseline_value']:.2f}" if row["best_baseline"] else ""
        )
        print(
            f"  {name:<19} raw {row['raw']:7.2f} -> refined {row['refiner']:7.2f} {unit} ({row['ratio']:.2f}x raw{best})"
        )
    return 0


def percent(fraction: float | None) -> str:
    """A share as a percentage; "n/a" where it is undefined (a precision with no foot ever called planted)."""
    return "n/a" if fraction is None else f"{fraction:.1%}"


def run(args: argparse.Namespace) -> int:
    from trainer.evaluate.evaluation import evaluate_run

    if args.smoothnet_steps is not None and args.smoothnet_steps < 0:
        raise ValueError(f"--smoothnet-steps {args.smoothnet_steps}: allowed 0 or more")
    if args.baselines is not None and args.smoothnet_steps is not None:
        print(
            f"trainer eval: warning: --smoothnet-steps {args.smoothnet_steps} ignored: --baselines "
            f"{args.baselines} brings its own trained SmoothNet-style baseline",
            file=sys.stderr,
        )
    result = evaluate_run(
        args.run,
        args.shards,
        args.out,
        args.split,
        args.smoothnet_steps,
        on_progress=lambda m: print(m, file=sys.stderr),
        baselines=args.baselines,
    )
    table = {m: result["metrics"][m]["all"] for m in result["methods"]}
    if args.json:
        summary = {"out": str(args.out), "posed_on": result["posed_on"], "all": table}
        summary["contact_head"] = result["contact_head"]
        print(json.dumps(summary | {"over_smoothing": result["over_smoothing"]}, indent=2))
        return 0
    print(
        f"{'method':<18} {'MPJPE':>7} {'PA':>7} {'accel':>7} {'skating':>8}   ({len(result['clips'])} {args.split} "
        f"clips; posed on: {result['posed_on']})"
    )
    for method, m in table.items():
        print(
            f"{method:<18} {m['mpjpe_mm']:7.1f} {m['pa_mpjpe_mm']:7.1f} {m['acceleration_error_mm']:7.2f} "
            f"{m['foot_skating_mm_per_frame']:8.2f}"
        )
    contact = (result.get("contact_head") or {}).get("all")
    if contact:
        print(
            f"contact head: {contact['accuracy']:.1%} of {contact['foot_frames']} foot-frames called right "
            f"(precision {percent(contact['precision'])}, recall {percent(contact['recall'])})"
        )
    flag = result["over_smoothing"]
    print(
        f"over-smoothing: refined speed {flag['speed_ratio']:.2f}x clean on the fastest clips"
        + (
            f" (the clean motion through the model's output low-pass: {flag['low_pass_ceiling']:.2f}x)"
            if flag.get("low_pass_ceiling") is not None
            else ""
        )
        + (" - FLAGGED" if flag["flagged"] else "")
    )
    print(f"report: {args.out / 'report.html'}")
    return 0


def add_ablate_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "ablate",
        help="retrain with each loss term removed in turn; tabulate each term's contribution",
        description="Train the full loss and then each of its five terms at weight 0 (same preset, config, seed, "
        "split and steps) into OUT/<run>/, and write OUT/ablation.json with each run's validation "
        "MPJPE and loss terms. Runs already finished in OUT are kept.",
    )
    p.add_argument("--shards", nargs="+", required=True, metavar="DIR")
    p.add_argument("--out", type=Path, required=True, metavar="OUT")
    add_recipe_arguments(p, default_preset="tiny")
    p.add_argument("--max-steps", type=int, default=300, metavar="N", help="steps per run (default 300)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run_ablate, out_kind="folder")


def run_ablate(args: argparse.Namespace) -> int:
    from trainer.evaluate.ablate import run_ablation

    if args.max_steps < 1:
        raise ValueError(f"--max-steps {args.max_steps}: allowed 1 or more")
    table = run_ablation(
        args.shards,
        args.out,
        recipe_config(args),
        args.max_steps,
        on_run=lambda name: print(f"training {name}", file=sys.stderr),
    )
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    print(
        f"{'run':<16} {'val MPJPE':>10} {'change':>8} {'accel term':>11} {'change':>9}   ({table['steps']} steps each)"
    )
    for r in table["runs"]:
        print(
            f"{r['run']:<16} {r['mpjpe_mm']:10.1f} {r['mpjpe_change_mm']:+8.1f} {r['acceleration']:11.5f} "
            f"{r['acceleration_change']:+9.5f}"
        )
    return 0
