"""``datagen calibrate`` (the estimator's noise model from real pairs) and ``datagen simulate``
(paired shards from a motion library with that noise)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    calibrate = subparsers.add_parser(
        "calibrate",
        help="fit a noise model of the real estimator from paired shards",
        description="Fit per-joint rotation bias and spread, per-clip offsets, temporal autocorrelation, the "
        "extra error of low-confidence joints, dropout and low-confidence bursts, left/right swaps and "
        "root translation error from real pairs; write them as JSON for `datagen simulate`.",
    )
    calibrate.add_argument("paths", nargs="+", metavar="SHARDS", help="shard files, or directories searched for *.h5")
    calibrate.add_argument("--out", type=Path, required=True, metavar="NOISE.json")
    calibrate.add_argument("--json", action="store_true", help="print a summary as JSON")
    calibrate.set_defaults(func=run_calibrate)

    simulate = subparsers.add_parser(
        "simulate",
        help="paired shards from a motion library with noise from a calibrated model",
        description="Make N paired clips, each a window of a library clip on its own sampled body, with a noisy "
        "stream drawn from the noise model (estimator simulated:<source>). Without --noise, the "
        "documented default model (calibrated on MediaPipe over our renders) is used.",
    )
    simulate.add_argument("library", metavar="LIB", help='a motion library folder, or "procedural"')
    simulate.add_argument("--noise", type=Path, metavar="NOISE.json", help="noise model from `datagen calibrate`")
    simulate.add_argument("--out", type=Path, required=True, metavar="SHARDS_DIR")
    simulate.add_argument("--clips", type=int, required=True, metavar="N")
    simulate.add_argument("--seed", type=int, default=0, metavar="S")
    simulate.add_argument("--frames", type=int, default=120, help="frames per clip (default 120)")
    simulate.add_argument("--clips-per-shard", type=int, default=64, metavar="N")
    simulate.add_argument("--json", action="store_true", help="print the summary as JSON")
    simulate.set_defaults(func=run_simulate_command)


def run_calibrate(args: argparse.Namespace) -> int:
    from datagen.shards.reader import read_shard
    from datagen.shards.validator import find_shard_files
    from datagen.simulate.noise_model import fit_noise_model

    clips, fps = [], None
    for path in find_shard_files(args.paths):
        header, shard_clips = read_shard(path)
        if fps is not None and abs(header.fps - fps) > 1e-6:
            raise ValueError(
                f"{path}: {header.fps} fps, the other shards have {fps}: calibrate one frame rate at a time"
            )
        fps = header.fps
        clips += shard_clips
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
    }
    print(
        json.dumps(summary, indent=2)
        if args.json
        else f"wrote {args.out}: {model.source}, {model.clips} clips, {model.frames} frames at {model.fps:g} fps; "
        f"dropout {100 * model.dropout_rate:.1f}% of frames, swaps {100 * model.swap_rate:.2f}%"
    )
    return 0


def run_simulate_command(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from datagen.simulate.pairs import run_simulate

    with tqdm(total=args.clips, desc="simulating", unit="clip", disable=None) as bar:
        report = run_simulate(
            args.library,
            args.noise,
            args.out,
            args.clips,
            args.seed,
            args.frames,
            args.clips_per_shard,
            on_clip=lambda _: bar.update(1),
        )
    summary = {"out": str(args.out), "clips": report.clips, "new_shards": report.shards, "kept_shards": report.kept}
    print(
        json.dumps(summary, indent=2)
        if args.json
        else f"{report.clips} simulated clips in {args.out}: {len(report.shards)} shards written, {len(report.kept)} kept"
    )
    return 0
