"""``datagen shards``: check, describe and make example shards."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tqdm import tqdm

from datagen.shards.schema import COMPRESSIONS, ShardError


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    shards = subparsers.add_parser(
        "shards",
        help="check, describe or make example paired-motion shards (HDF5)",
        description="Work with paired-motion shards (schema v1, *.h5).",
    )
    sub = shards.add_subparsers(dest="shards_command", required=True, metavar="COMMAND")

    check = sub.add_parser(
        "check",
        help="validate shards fully; exit 1 if any is bad",
        description=(
            "Read every byte of each shard (verifying the fletcher32 checksums) and check the "
            "schema, shapes, finite values, unit quaternions and clean/noisy frame alignment. "
            "Prints each problem as FILE: clip CLIP: WHAT. Exit 0 when every shard is valid, "
            "1 otherwise, 2 on bad arguments."
        ),
    )
    check.add_argument("paths", nargs="+", metavar="PATH", help="shard files, or directories searched for *.h5")
    check.add_argument("--json", action="store_true", help="print one JSON report instead of text")
    check.set_defaults(func=run_check)

    info = sub.add_parser(
        "info",
        help="clips, frames, subjects, categories, estimator, fps, schema version",
        description="Summarise shards from their attributes (no motion arrays are read).",
    )
    info.add_argument("paths", nargs="+", metavar="PATH", help="shard files, or directories searched for *.h5")
    info.add_argument("--json", action="store_true", help="print JSON: one entry per shard plus totals")
    info.set_defaults(func=run_info)

    report = sub.add_parser(
        "report",
        help="noisy-vs-clean error per estimator and category (the raw estimator's row)",
        description="MPJPE, PA-MPJPE, acceleration error and foot skating of the noisy stream against the clean "
        "motion, per estimator and category. Given real and simulated shards together, compares their "
        "error statistics (per-joint rotation error mean and spread, autocorrelation at lags 1-5) and, per "
        "category, each metric's ratio simulated / real: a category is faithful when every ratio is within "
        "the tolerance of 1 (`faithful_categories` in the JSON, read by `datagen simulate --faithful-only`). "
        "Compare real shards with `datagen simulate --like` shards of them: the same clips.",
    )
    report.add_argument("paths", nargs="+", metavar="PATH", help="shard files, or directories searched for *.h5")
    report.add_argument("--json", action="store_true", help="print JSON")
    report.add_argument(
        "--tolerance",
        type=float,
        metavar="FRACTION",
        help="a category is faithful when every ratio is within this of 1 (default "
        "datagen.shards.report.SIMULATOR_TOLERANCE, 0.1: 10%%)",
    )
    report.add_argument(
        "--out", metavar="REPORT.json", help="also write the JSON report to this file (whole or not at all)"
    )
    report.set_defaults(func=run_report)

    example = sub.add_parser(
        "example",
        help="write a small valid shard of analytic example motion",
        description=(
            "Write a shard of analytic walk-like clips with Gaussian jitter as the 'noisy' stream. "
            "For checking an install, a data loader or the format; real pairs come from rendering "
            "and estimation."
        ),
    )
    example.add_argument("out", metavar="OUT.h5", help="shard file to write")
    example.add_argument("--clips", type=int, default=4, help="number of clips (default 4)")
    example.add_argument("--frames", type=int, default=120, help="frames per clip (default 120)")
    example.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    example.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    example.add_argument("--compression", choices=COMPRESSIONS, default="lzf", help="dataset compression (default lzf)")
    example.set_defaults(func=run_example)


def run_check(args: argparse.Namespace) -> int:
    from datagen.shards.validator import ShardProblem, ShardReport, find_shard_files, validate_shard

    # Every path is checked: one that is missing (or a folder without shards) is a bad entry, not the end.
    entries: list[Path | ShardReport] = []
    for raw in args.paths:
        try:
            entries += find_shard_files([raw])
        except ShardError as exc:
            entries.append(
                ShardReport(
                    Path(raw), problems=[ShardProblem(Path(raw), None, str(exc).removeprefix(f"{Path(raw)}: "))]
                )
            )
    reports = [
        e if isinstance(e, ShardReport) else validate_shard(e)
        for e in tqdm(entries, desc="checking shards", unit="shard", disable=None, leave=False)
    ]
    bad = [r for r in reports if not r.ok]
    if args.json:
        print(
            json.dumps(
                {
                    "ok": not bad,
                    "shards": [
                        {
                            "path": str(r.path),
                            "ok": r.ok,
                            "clips": r.num_clips,
                            "frames": r.num_frames,
                            "first_bad_clip": r.first_bad_clip,
                            "problems": [{"clip": p.clip_id, "message": p.message} for p in r.problems],
                        }
                        for r in reports
                    ],
                },
                indent=2,
            )
        )
    else:
        for r in reports:
            if r.ok:
                print(f"ok   {r.path}: {r.num_clips} clips, {r.num_frames} frames")
            else:
                print(
                    f"BAD  {r.path}: {len(r.problems)} problem{'s' if len(r.problems) != 1 else ''}"
                    + (f", first bad clip {r.first_bad_clip}" if r.first_bad_clip else "")
                )
                for p in r.problems:
                    print(f"     {p}")
        print(f"{len(reports) - len(bad)} of {len(reports)} shards valid")
    return 1 if bad else 0


def run_report(args: argparse.Namespace) -> int:
    from datagen.shards.report import SIMULATOR_TOLERANCE, format_report, pairs_report
    from datagen.shards.validator import find_shard_files

    tolerance = SIMULATOR_TOLERANCE if args.tolerance is None else args.tolerance
    if not tolerance >= 0:  # checked here, before the shards are read, and named as the option
        raise ValueError(f"--tolerance {tolerance}: expected a fraction >= 0 (0.10: within 10%)")
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.is_dir():
            raise ValueError(f"--out {out}: is a folder; give the report file to write, e.g. {out / 'report.json'}")
        out.parent.mkdir(parents=True, exist_ok=True)  # created when missing, as shards and job files are
    report = pairs_report(find_shard_files(args.paths), tolerance=tolerance)
    text = json.dumps(report, indent=2)
    if out is not None:
        from datagen.atomic_file import write_text_atomic

        write_text_atomic(out, text + "\n")
    print(text if args.json else format_report(report))
    return 0


def run_info(args: argparse.Namespace) -> int:
    from datagen.shards.summary import combine_summaries, summarize_shard
    from datagen.shards.validator import find_shard_files

    summaries = [summarize_shard(p) for p in find_shard_files(args.paths)]
    total = combine_summaries(summaries)
    if args.json:
        print(json.dumps({"shards": summaries, "total": total}, indent=2))
        return 0
    for s in summaries:
        cats = ", ".join(f"{k} {v}" for k, v in s["categories"].items())
        ests = ", ".join(f"{k} ({v} clips)" for k, v in s["estimators"].items())
        print(f"{s['path']}  ({s['bytes'] / 1e6:.2f} MB, schema v{s['schema_version']}, {s['kind']}, {s['skeleton']})")
        print(f"  clips {s['clips']}, frames {s['frames']} ({s['seconds']:.1f} s at {s['fps']:g} fps)")
        print(f"  subjects {s['subjects']}, performers {s['performers']}")
        print(f"  categories: {cats}")
        print(f"  estimator: {ests}; gravity: {', '.join(s['gravity_modes'])}")
        print(f"  generator: {s['generator_version']}")
    if len(summaries) > 1:
        cats = ", ".join(f"{k} {v}" for k, v in total["categories"].items())
        print(
            f"total: {total['shards']} shards, {total['clips']} clips, {total['frames']} frames, "
            f"{total['subjects']} subjects, {total['performers']} performers; {cats}"
        )
    return 0


def run_example(args: argparse.Namespace) -> int:
    from datagen.shards.example import example_clip
    from datagen.shards.writer import ShardWriter

    if args.clips < 1 or args.frames < 1:
        raise ShardError(f"--clips and --frames must be at least 1 (got {args.clips}, {args.frames})")
    job = {
        "command": "datagen shards example",
        "clips": args.clips,
        "frames": args.frames,
        "fps": args.fps,
        "seed": args.seed,
    }
    with ShardWriter(args.out, fps=args.fps, job=job, compression=args.compression) as writer:
        for i in tqdm(range(args.clips), desc="writing example clips", unit="clip", disable=None, leave=False):
            writer.add_clip(example_clip(i, args.frames, args.fps, args.seed))
    print(f"wrote {args.out}: {args.clips} example clips x {args.frames} frames")
    return 0
