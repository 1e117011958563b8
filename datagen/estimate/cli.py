"""``datagen estimate``: MediaPipe on rendered tasks, fitted and paired into shards."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "estimate",
        help="run the pose estimator on rendered tasks and write paired shards",
        description="For every finished render task under OUTPUT_ROOT not yet estimated: run MediaPipe BlazePose "
                    "(tracking mode) on its frames, fit the landmarks to smpl24 rotations on the canonical body, "
                    "and pair them with the clean ground truth in schema v1 shards in SHARDS_DIR. A rerun adds new "
                    "shards for new tasks only; a killed run resumes.",
    )
    p.add_argument("output_root", type=Path, metavar="OUTPUT_ROOT",
                   help="a render job's output root (or one job's folder, or one task's folder)")
    p.add_argument("--out", type=Path, required=True, metavar="SHARDS_DIR", help="folder of shards and manifest.json")
    p.add_argument("--estimator", default="mediapipe", help="pose estimator (default mediapipe)")
    p.add_argument("--gravity", choices=("level", "known"), default="level",
                   help="level: assume a level camera of unknown height, as on real footage (default); "
                        "known: use the calibrated camera rotation and height")
    p.add_argument("--clips-per-shard", type=int, default=64, metavar="N", help="clips per shard (default 64)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from datagen.estimate.estimate_run import run_estimate

    bar = None

    def start(count: int) -> None:
        nonlocal bar
        bar = tqdm(total=count, desc="estimating", unit="clip", disable=None)

    def step(task_id: str, timing: dict) -> None:
        bar.update(1)
        if "frames" in timing:
            bar.set_postfix_str(f"{task_id}: {timing['detected']}/{timing['frames']} frames detected")

    report = run_estimate(args.output_root, args.out, args.estimator, args.gravity, args.clips_per_shard,
                          on_task=step, on_start=start)
    if bar is not None:
        bar.close()
    frames = sum(t["frames"] for t in report.timings)
    detected = sum(t["detected"] for t in report.timings)
    estimate_s = sum(t["estimate_s"] for t in report.timings)
    fit_s = sum(t["fit_s"] for t in report.timings)
    summary = {"estimated": len(report.estimated), "already_estimated": report.already, "failed": report.failed,
               "new_shards": report.new_shards, "frames": frames, "detected_frames": detected,
               "estimator_frames_per_s": frames / estimate_s if estimate_s else None,
               "fit_frames_per_s": frames / fit_s if fit_s else None, "shards_dir": str(args.out)}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{len(report.estimated)} clips estimated ({detected}/{frames} frames detected), "
              f"{report.already} already in {args.out}, {len(report.failed)} failed; "
              f"new shards: {', '.join(report.new_shards) or 'none'}")
        if estimate_s:
            print(f"estimator {summary['estimator_frames_per_s']:.1f} frames/s, fit {summary['fit_frames_per_s']:.0f} frames/s")
        for task_id, why in report.failed.items():
            print(f"  failed {task_id}: {why}")
    return 1 if report.failed else 0
