"""``trainer eval``: metrics and a report for a trained refiner against the raw stream and baselines;
``trainer headline``: the report's few numbers that matter, raw against refined."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "eval",
        help="evaluate a run against raw, filters and a SmoothNet-style baseline; write metrics.json and a report",
        description="Evaluate the run's refiner on a split (default test: subjects and performers never seen in "
                    "training) against the raw estimator stream, One-Euro, Savitzky-Golay and Gaussian filters "
                    "(tuned on the validation split) and a SmoothNet-style MLP trained on the same split and budget. "
                    "Writes REPORT_DIR/metrics.json and REPORT_DIR/report.html with its PNGs.",
    )
    p.add_argument("run", type=Path, metavar="RUN", help="a run folder (its latest checkpoint) or a checkpoint file")
    p.add_argument("--shards", nargs="+", required=True, metavar="DIR", help="the shards the run was trained from")
    p.add_argument("--out", type=Path, required=True, metavar="REPORT_DIR")
    p.add_argument("--split", default="test", choices=("train", "val", "test", "heldout"),
                   help="which clips: the run's test split (default), or heldout: clips it never split whose "
                        "subjects and performers it never trained on (give their shards with the training ones)")
    p.add_argument("--smoothnet-steps", type=int, metavar="N", help="training steps of the SmoothNet-style baseline "
                                                                     "(default: as many as the run)")
    p.add_argument("--json", action="store_true", help="print the summary table as JSON")
    p.set_defaults(func=run)
    h = subparsers.add_parser(
        "headline", help="print an eval report's headline: raw vs refined MPJPE and acceleration error",
        description="Read REPORT_DIR/metrics.json (from `trainer eval`) and print raw against refined MPJPE, "
                    "acceleration error and foot skating over all clips, the ratios, and the best baseline on each.")
    h.add_argument("report", type=Path, metavar="REPORT_DIR")
    h.add_argument("--json", action="store_true", help="print the headline as JSON")
    h.set_defaults(func=run_headline)


HEADLINE_METRICS = (("mpjpe_mm", "MPJPE", "mm"), ("acceleration_error_mm", "acceleration error", "mm/frame^2"),
                    ("foot_skating_mm_per_frame", "foot skating", "mm/frame"))


def headline(result: dict) -> dict:
    """Raw, refined, their ratio and the best baseline, for each headline metric over all clips."""
    table = {m: result["metrics"][m]["all"] for m in result["methods"]}
    baselines = [m for m in table if m not in ("raw", "refiner")]
    rows = {}
    for key, _, _ in HEADLINE_METRICS:
        best = min(baselines, key=lambda m: table[m][key]) if baselines else None
        rows[key] = {"raw": table["raw"][key], "refiner": table["refiner"][key],
                     "ratio": table["refiner"][key] / max(table["raw"][key], 1e-12),
                     "best_baseline": best, "best_baseline_value": table[best][key] if best else None}
    first = next(iter(table.values()))
    return {"split": result["split"], "clips": first["clips"], "frames": first["frames"], "step": result["step"],
            "metrics": rows}


def run_headline(args: argparse.Namespace) -> int:
    path = args.report / "metrics.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no metrics.json (run `trainer eval RUN --out {args.report}` first)")
    try:
        result = json.loads(path.read_text())
        summary = headline(result)
    except (json.JSONDecodeError, KeyError, TypeError, StopIteration) as exc:
        raise ValueError(f"{path}: not a `trainer eval` metrics.json ({exc!r})") from None
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"headline ({summary['split']} split: {summary['clips']} clips, {summary['frames']} frames; "
          f"refiner at step {summary['step']}):")
    for key, name, unit in HEADLINE_METRICS:
        row = summary["metrics"][key]
        best = f"; best baseline {row['best_baseline']} {row['best_baseline_value']:.2f}" if row["best_baseline"] else ""
        print(f"  {name:<19} raw {row['raw']:7.2f} -> refined {row['refiner']:7.2f} {unit} ({row['ratio']:.2f}x raw{best})")
    return 0


def run(args: argparse.Namespace) -> int:
    import sys

    from trainer.evaluate import evaluate_run

    result = evaluate_run(args.run, args.shards, args.out, args.split, args.smoothnet_steps,
                          on_progress=lambda m: print(m, file=sys.stderr))
    table = {m: result["metrics"][m]["all"] for m in result["methods"]}
    if args.json:
        print(json.dumps({"out": str(args.out), "all": table, "over_smoothing": result["over_smoothing"]}, indent=2))
        return 0
    print(f"{'method':<15} {'MPJPE':>7} {'PA':>7} {'accel':>7} {'skating':>8}   ({len(result['clips'])} {args.split} clips)")
    for method, m in table.items():
        print(f"{method:<15} {m['mpjpe_mm']:7.1f} {m['pa_mpjpe_mm']:7.1f} {m['acceleration_error_mm']:7.2f} "
              f"{m['foot_skating_mm_per_frame']:8.2f}")
    flag = result["over_smoothing"]
    print(f"over-smoothing: refined speed {flag['speed_ratio']:.2f}x clean on the fastest clips"
          + (" - FLAGGED" if flag["flagged"] else ""))
    print(f"report: {args.out / 'report.html'}")
    return 0
