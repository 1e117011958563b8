"""``datagen estimate``: MediaPipe on rendered tasks, fitted and paired into shards."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from datagen.estimate.image_variants import VARIANT_KINDS


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "estimate",
        help="run the pose estimator on rendered tasks and write paired shards",
        description="For every finished render task under OUTPUT_ROOT not yet estimated: run MediaPipe BlazePose "
        "(tracking mode, a fresh tracker each time) on its frames and on K-1 image-space variants of them "
        "(flips, crops, blur, noise, colour, JPEG and H.264, dropped frames, occluders: the job's [estimate] "
        "table), fit the landmarks to smpl24 rotations on the canonical body, and pair each with the clean "
        "ground truth in schema v1 shards in SHARDS_DIR: K pairs per render. A rerun adds new shards for "
        "new tasks only; a killed run resumes.",
    )
    p.add_argument(
        "output_root",
        type=Path,
        metavar="OUTPUT_ROOT",
        nargs="?",
        help="a render job's output root (or one job's folder, or one task's folder)",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="SHARDS_DIR|FILE.h5",
        help="folder of shards and manifest.json; with --video, the stream file to write",
    )
    video = p.add_argument_group("footage (instead of OUTPUT_ROOT)")
    video.add_argument(
        "--video",
        type=Path,
        metavar="FILE.mp4|FRAMES_DIR",
        help="estimate a video file or a folder of frames into a noisy-only stream file",
    )
    video.add_argument("--fov", type=float, metavar="DEG", help="horizontal field of view (default 65)")
    video.add_argument("--focal-mm", type=float, metavar="F", help="lens focal length, mm (with --sensor-mm)")
    video.add_argument("--sensor-mm", type=float, metavar="S", help="sensor width, mm (with --focal-mm)")
    video.add_argument("--fps", type=float, help="frame rate (default: the video's; 30 for a frames folder)")
    p.add_argument("--estimator", default="mediapipe", help="pose estimator (default mediapipe)")
    p.add_argument(
        "--gravity",
        choices=("level", "known"),
        default="level",
        help="level: assume a level camera of unknown height, as on real footage (default); "
        "known: use the calibrated camera rotation and height",
    )
    p.add_argument("--clips-per-shard", type=int, default=64, metavar="N", help="clips per shard (default 64)")
    p.add_argument(
        "--variants",
        type=int,
        metavar="K",
        help="pairs per render: the estimate on the frames as rendered plus K-1 image-space variants "
        "(default: each task's job, [estimate] variants; 1: no variants)",
    )
    p.add_argument(
        "--variant-kinds",
        metavar="KIND,KIND",
        help=f"kinds a variant draws from, comma-separated (default: the job's); {', '.join(VARIANT_KINDS)}",
    )
    p.add_argument(
        "--ops-per-variant", type=int, metavar="N", help="kinds combined in one variant (default: the job's)"
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="MediaPipe worker processes (or Ray actors); 0: this process (default: one per core)",
    )
    p.add_argument("--executor", choices=("local", "ray"), default="local", help="local processes or a Ray cluster")
    p.add_argument("--address", default="", metavar="ADDRESS", help="Ray cluster address (empty: start a local one)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if (args.video is None) == (args.output_root is None):
        raise ValueError("give OUTPUT_ROOT (rendered tasks) or --video FILE.mp4|FRAMES_DIR, one of them")
    if args.video is not None:
        return run_video(args)
    if args.fov or args.focal_mm or args.sensor_mm or args.fps:
        raise ValueError("--fov, --focal-mm, --sensor-mm and --fps go with --video; renders record their camera")
    # named by this command's own options (the stage's checks speak of `render run`'s --estimate-workers)
    if args.workers is not None and not 0 <= args.workers <= 1024:
        raise ValueError(f"--workers {args.workers}: allowed 0 (this process) to 1024")
    if args.ops_per_variant is not None and args.ops_per_variant < 1:
        raise ValueError(f"--ops-per-variant {args.ops_per_variant}: allowed 1 or more (kinds combined in one variant)")
    kinds = tuple(k for k in args.variant_kinds.split(",") if k) if args.variant_kinds is not None else None
    unknown = [k for k in kinds or () if k not in VARIANT_KINDS]
    if unknown or kinds == ():
        raise ValueError(
            f"--variant-kinds {args.variant_kinds!r}: allowed a comma-separated list of {', '.join(VARIANT_KINDS)}"
        )
    from tqdm import tqdm

    from datagen.estimate.estimate_run import run_estimate

    bar = None

    def start(count: int) -> None:
        nonlocal bar
        bar = tqdm(total=count, desc="estimating", unit="render", disable=None)

    def step(task_id: str, timing: dict) -> None:
        bar.update(1)
        if "frames" in timing:
            pairs = len(timing["variants"])
            bar.set_postfix_str(f"{task_id}: {pairs} pairs, {timing['detected']}/{timing['frames']} frames detected")

    report = run_estimate(
        args.output_root,
        args.out,
        args.estimator,
        args.gravity,
        args.clips_per_shard,
        on_task=step,
        on_start=start,
        variants=args.variants,
        variant_kinds=kinds,
        ops_per_variant=args.ops_per_variant,
        workers=args.workers,
        executor=args.executor,
        address=args.address,
    )
    if bar is not None:
        bar.close()
    summary = report.summary() | {"shards_dir": str(args.out)}
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(report.describe(args.out))
    return 1 if report.failed else 0


def run_video(args: argparse.Namespace) -> int:
    from datagen.atomic_file import refuse_a_file_in_the_way
    from datagen.estimate.mediapipe_pose import make_estimator
    from datagen.estimate.video_stream import estimate_video

    if args.out.suffix != ".h5":
        raise ValueError(f"--out {args.out}: with --video, the stream file to write (ending in .h5)")
    # made or refused now, not after the whole video has been decoded and estimated
    if args.out.is_dir():
        raise ValueError(f"--out {args.out}: is a folder; give the stream file to write, e.g. {args.out / 'clip.h5'}")
    refuse_a_file_in_the_way(args.out, f"--out {args.out}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    summary = estimate_video(
        args.video, args.out, make_estimator(args.estimator), args.fov, args.focal_mm, args.sensor_mm, args.fps
    )
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(
            f"{args.video}: {summary['frames']} frames at {summary['fps']:g} fps, {summary['detected_frames']} "
            f"with a detection; focal {summary['focal_px']:.0f} px, camera {summary['camera_height_m']:.2f} m "
            f"above the floor; wrote {args.out}"
        )
    return 0 if summary["detected_frames"] else 1
