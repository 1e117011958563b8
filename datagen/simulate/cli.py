"""``datagen calibrate`` (the estimator's noise model from real pairs) and ``datagen simulate``
(paired shards from a motion library with that noise, or like real shards: the same clips
with simulated noise, to check the simulator against the real estimator per category)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from datagen.categories import CATEGORIES


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    calibrate = subparsers.add_parser(
        "calibrate",
        help="fit a noise model of the real estimator from paired shards",
        description="Fit per-joint rotation bias and spread, per-clip offsets, temporal autocorrelation, the "
        "extra error of low-confidence joints, dropout and low-confidence bursts, left/right swaps and "
        "root translation error from real pairs; write them as JSON for `datagen simulate`. Shards at "
        "several frame rates (dropped-frame variants): fitted at the one with the most paired frames, the "
        "others skipped.",
    )
    calibrate.add_argument("paths", nargs="+", metavar="SHARDS", help="shard files, or directories searched for *.h5")
    calibrate.add_argument("--out", type=Path, required=True, metavar="NOISE.json")
    calibrate.add_argument("--json", action="store_true", help="print a summary as JSON")
    calibrate.set_defaults(func=run_calibrate)

    simulate = subparsers.add_parser(
        "simulate",
        help="paired shards from a motion library (or like real shards) with noise from a calibrated model",
        description="Make N paired clips, each a window of a library clip on its own sampled body, with a noisy "
        "stream drawn from the noise model (estimator simulated:<source>). Without --noise, the "
        "documented default model (calibrated on MediaPipe over our renders) is used. With --like REAL "
        "instead of LIB and --clips: one simulated pair per real pair clip, on its own clean motion and body "
        "(id <real id>:sim), so that `datagen shards report REAL OUT` compares the simulator with the real "
        "estimator on the same clips, per category; --faithful-only that report's JSON then draws library "
        "clips of the faithful categories only.",
    )
    simulate.add_argument("library", nargs="?", metavar="LIB", help='a motion library folder, or "procedural"')
    simulate.add_argument(
        "--like",
        nargs="+",
        metavar="REAL",
        help="real paired shards (files or folders): simulate each of their clips instead of library clips",
    )
    simulate.add_argument("--noise", type=Path, metavar="NOISE.json", help="noise model from `datagen calibrate`")
    simulate.add_argument("--out", type=Path, required=True, metavar="SHARDS_DIR")
    simulate.add_argument("--clips", type=int, metavar="N", help="simulated clips from LIB (not with --like)")
    simulate.add_argument("--seed", type=int, default=0, metavar="S")
    simulate.add_argument("--frames", type=int, help="frames per clip from LIB (default 120; --like: the real clip's)")
    simulate.add_argument(
        "--categories",
        metavar="C1,C2",
        help=f"draw only library clips of these categories ({', '.join(CATEGORIES)})",
    )
    simulate.add_argument(
        "--faithful-only",
        type=Path,
        metavar="REPORT.json",
        help="draw only the categories where `datagen shards report --json` (real shards against --like shards "
        "of them) found this noise model faithful; none faithful: no pairs are made",
    )
    simulate.add_argument("--clips-per-shard", type=int, default=64, metavar="N")
    simulate.add_argument("--json", action="store_true", help="print the summary as JSON")
    simulate.set_defaults(func=run_simulate_command)


def run_calibrate(args: argparse.Namespace) -> int:
    from datagen.shards.reader import read_shard
    from datagen.shards.validator import find_shard_files
    from datagen.simulate.noise_model import fit_noise_model

    # The error's temporal statistics belong to one frame rate: the model is fitted at the one
    # with the most paired frames (the rendered rate; dropped-frame variants have their own).
    by_fps: dict[float, list] = {}
    for path in find_shard_files(args.paths):
        header, shard_clips = read_shard(path)
        by_fps.setdefault(float(header.fps), []).extend(shard_clips)
    frames = lambda clips: sum(c.num_frames for c in clips if c.clean is not None)  # noqa: E731
    fps = max(by_fps, key=lambda f: (frames(by_fps[f]), f))
    clips = by_fps[fps]
    skipped = {f: len(c) for f, c in sorted(by_fps.items()) if f != fps}
    model = fit_noise_model(clips, fps)
    model.save(args.out)
    summary = {
        "out": str(args.out),
        "source": model.source,
        "clips": model.clips,
        "frames": model.frames,
        "fps": model.fps,
        "dropout_rate": model.dropout_rate,
        "swap_rate": model.swap_rate,
        "skipped_clips_by_fps": {f"{f:g}": n for f, n in skipped.items()},
    }
    note = "".join(f"; skipped {n} clips at {f:g} fps" for f, n in skipped.items())
    print(
        json.dumps(summary, indent=2)
        if args.json
        else f"wrote {args.out}: {model.source}, {model.clips} clips, {model.frames} frames at {model.fps:g} fps; "
        f"dropout {100 * model.dropout_rate:.1f}% of frames, swaps {100 * model.swap_rate:.2f}%{note}"
    )
    return 0


def run_simulate_command(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from datagen.simulate.pairs import parse_categories, run_simulate, run_simulate_like

    if args.like is not None:
        given = [
            name
            for name, value in (
                ("LIB", args.library),
                ("--clips", args.clips),
                ("--frames", args.frames),
                ("--categories", args.categories),
                ("--faithful-only", args.faithful_only),
            )
            if value is not None
        ]
        if given:
            raise ValueError(
                f"--like simulates each clip of the real shards as it is: drop {', '.join(given)} "
                "(those choose and restrict library clips)"
            )
        with tqdm(desc="simulating like the real pairs", unit="clip", disable=None) as bar:
            report = run_simulate_like(
                args.like, args.noise, args.out, args.seed, args.clips_per_shard, on_clip=lambda _: bar.update(1)
            )
        labels = {"stream": "streams", "simulated": "simulated already", "other_fps": "at another frame rate"}
        left_out = ", ".join(f"{n} {labels[why]}" for why, n in report.skipped.items() if n)
        what = f"{report.clips} simulated clips like the real pairs of {' '.join(args.like)}" + (
            f" (real clips skipped: {left_out})" if left_out else ""
        )
    else:
        if args.library is None or args.clips is None:
            raise ValueError("give a motion library LIB and --clips N, or --like REAL_SHARDS")
        categories = None if args.categories is None else parse_categories(args.categories)
        with tqdm(total=args.clips, desc="simulating", unit="clip", disable=None) as bar:
            report = run_simulate(
                args.library,
                args.noise,
                args.out,
                args.clips,
                args.seed,
                120 if args.frames is None else args.frames,
                args.clips_per_shard,
                on_clip=lambda _: bar.update(1),
                categories=categories,
                faithful_only=args.faithful_only,
            )
        what = f"{report.clips} simulated clips"
    summary = {
        "out": str(args.out),
        "clips": report.clips,
        "categories": report.categories,
        "new_shards": report.shards,
        "kept_shards": report.kept,
        "removed_shards": report.removed,
        "reason": report.reason,
        "skipped_real_clips": report.skipped,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    elif report.reason:
        print(
            f"no simulated clips: {report.reason}"
            + (f"; removed {', '.join(report.removed)}" if report.removed else "")
        )
    else:
        drawn = f" (categories {', '.join(report.categories)})" if report.categories is not None else ""
        removed = f", {len(report.removed)} stale removed" if report.removed else ""
        print(f"{what} in {args.out}{drawn}: {len(report.shards)} shards written, {len(report.kept)} kept{removed}")
    return 0
