"""``trainer refine``: a trained refiner applied to any estimator's output, written as BVH, USD, npz or HDF5."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from trainer.refine.motion_export import FORMATS, SUFFIXES, format_of, output_paths, write_clip, write_h5
from trainer.refine.motion_input import (
    BVH_SUFFIXES,
    FRAMES,
    INPUT_SUFFIXES,
    LAYOUTS,
    MAPPING_SUFFIXES,
    SHARD_SUFFIXES,
    ignored_options,
)
from trainer.refine.refiner import DEFAULT_OVERLAP
from trainer.refine.smpl_layout import UP_AXES


class _PathsFormatter(argparse.HelpFormatter):
    """Usage says ``[CKPT] INPUT`` once: ``nargs="+"`` would print ``[CKPT] INPUT [[CKPT] INPUT ...]``."""

    def _format_args(self, action, default_metavar):
        if action.dest == "paths":
            return PATHS_METAVAR
        return super()._format_args(action, default_metavar)


PATHS_METAVAR = "[CKPT] INPUT"


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "refine",
        formatter_class=_PathsFormatter,
        help="refine an estimator's output (shards, AMASS/SMPL npz, VIBE/HMR 2.0/WHAM/TRAM, BVH) -> BVH/USD/npz/h5",
        description="Refine motion with a trained refiner. INPUT is one of this project's shards (pairs or "
        "`datagen estimate --video` streams), an AMASS-style npz, the SMPL output of a camera-frame "
        "estimator (VIBE, HMR 2.0, WHAM, TRAM) or a BVH file; the layout is told from the file unless "
        "--layout names it. Clips of any length are refined in overlapping windows cross-faded into "
        "one another; other frame rates are resampled in and out. One clip goes to OUTPUT, several "
        "to OUTPUT/<clip>.<format> (h5 keeps them in one shard); OUTPUT an existing folder or ending in / "
        "means OUTPUT/<clip>.<format>. Without CKPT the refiner shipped in the "
        "package refines (its model card: trainer/shipped_model/MODEL_CARD.md).",
    )
    p.add_argument(
        "paths",
        nargs="+",
        metavar=PATHS_METAVAR,
        help="CKPT: a run folder (its latest checkpoint), a folder holding refiner.pt (as trainer ship writes, "
        "e.g. trainer/shipped_model) or a checkpoint file (default: the refiner shipped in the package); "
        f"INPUT: the motion to refine, one file ({INPUT_SUFFIXES}); the checkpoint comes first",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="OUTPUT",
        help="output file (the format's suffix is added where the name has none) or folder (an existing one or "
        "a path ending in /: OUTPUT/<clip>.<format>, one file per clip; a name without a suffix is one too "
        "for several clips); checked before refining",
    )
    p.add_argument(
        "--format",
        choices=FORMATS,
        help=f"output format (default: from OUTPUT's suffix: {', '.join(SUFFIXES)}; needed for a folder); "
        "it must agree with OUTPUT's suffix",
    )
    p.add_argument("--layout", default="auto", choices=LAYOUTS, help="input layout (default: told from the file)")
    p.add_argument(
        "--up",
        choices=tuple(UP_AXES),
        help="the input's up axis: z (AMASS), y (Y-up world), -y (camera frame, Y down); default: the layout's own "
        "(a shard or BVH carries its own: ignored there, with a warning)",
    )
    p.add_argument(
        "--frame", choices=FRAMES, help="WHAM: its world (default) or camera output (other layouts: ignored, warned)"
    )
    p.add_argument(
        "--fps",
        type=float,
        help="the input's frame rate: overrides an AMASS npz's mocap_framerate and is needed where it has none "
        "(refused without); the hmr2, vibe, wham and tram layouts record none and take 30 without it; a shard "
        "or BVH carries its own (ignored there, with a warning)",
    )
    p.add_argument(
        "--overlap",
        type=float,
        default=DEFAULT_OVERLAP,
        help=f"share of a window the next one overlaps, 0 to below 1 (default {DEFAULT_OVERLAP})",
    )
    p.add_argument("--clip", nargs="+", metavar="ID", help="refine only these clips of INPUT (default: all)")
    p.add_argument("--causal", action="store_true", help="stream frame by frame from past frames only (a causal run)")
    p.add_argument(
        "--no-foot-lock",
        dest="foot_lock",
        action="store_false",
        help="leave planted feet as the network refines them (default: feet the contact head calls planted are "
        "pinned, by moving the root in xy and then by two-bone IK on the input's body; models without a contact "
        "head and --causal never lock)",
    )
    p.add_argument(
        "--move-root",
        dest="keep_placement",
        action="store_false",
        help="apply the refiner's whole root correction (default: its slow part is given back, so the actor "
        "stays where the estimator put them and only the root's fast motion changes; the depth correction "
        "it learned on renders does not carry over to a camera it does not know)",
    )
    p.add_argument(
        "--no-heading-correction",
        dest="heading_correction",
        action="store_false",
        help="leave the body's heading as the network refines it (default: a model with a heading correction, "
        "trainer tune-heading, turns the body back by the estimator's mean yaw error at its heading relative "
        "to the camera; only for a shard or stream input, which records its camera, from the estimator the "
        "correction was fitted on)",
    )
    p.add_argument(
        "--detail-gain",
        type=float,
        metavar="G",
        help="scale the refined joint rotations' detail (their deviation from a Gaussian trend) by G instead of "
        "the gain validation chose for the model (its card; 1: the network's output as it is): above it the "
        "fast limbs keep more of their speed, for more jitter and error (the trade: docs/model-selection.md)",
    )
    p.add_argument(
        "--detail-sigma",
        type=float,
        metavar="FRAMES",
        help="the trend's Gaussian sigma for --detail-gain, frames (default: the model's)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=run)


def _looks_swapped(checkpoint: Path, input_path: Path) -> bool:
    """CKPT names a motion file (a shard, npz, pickle, BVH), or INPUT a checkpoint file or folder."""
    motion = SHARD_SUFFIXES + MAPPING_SUFFIXES + BVH_SUFFIXES
    return checkpoint.suffix.lower() in motion or input_path.suffix.lower() in (".pt", ".pth") or input_path.is_dir()


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from trainer.refine.motion_input import load_input
    from trainer.refine.refiner import Refiner

    if len(args.paths) > 2:
        raise ValueError(f"give {PATHS_METAVAR}: {len(args.paths)} paths given ({' '.join(args.paths)})")
    args.checkpoint = args.paths[0] if len(args.paths) == 2 else None
    args.input = Path(args.paths[-1])
    fmt = format_of(args.out, args.format)  # OUTPUT against --format before anything is read
    try:
        refiner = Refiner.load(args.checkpoint)  # the checkpoint first: a bad one should not cost a long read
    except (ValueError, FileNotFoundError) as exc:
        if args.checkpoint is None or not _looks_swapped(Path(args.checkpoint), args.input):
            raise
        raise type(exc)(
            f"{exc}; of the two paths the first is CKPT (a run folder or checkpoint file) and the second INPUT "
            f"(the motion to refine): swapped? try `trainer refine {args.input} {args.checkpoint} ...`"
        ) from None
    if args.detail_gain is not None or args.detail_sigma is not None:
        refiner.with_detail_gain(args.detail_gain, args.detail_sigma)
    config = refiner.network.config
    detail = {"gain": config.detail_gain, "sigma": config.detail_sigma, "root_sigma": config.root_sigma}
    if args.causal and not refiner.causal:
        raise ValueError(f"--causal: {refiner.path} is not a causal model (train with [model] causal = true)")
    if not 0 <= args.overlap < 1:
        raise ValueError(f"--overlap {args.overlap}: allowed 0 up to below 1")
    clips = load_input(args.input, args.layout, args.up, args.frame or "world", args.fps)
    for note in ignored_options(clips[0].layout, args.up, args.frame, args.fps):
        print(f"trainer refine: warning: {note}", file=sys.stderr)
    if args.clip:
        unknown = sorted(set(args.clip) - {c.clip_id for c in clips})
        if unknown:
            raise ValueError(
                f"--clip {unknown[0]}: not in {args.input}; its clips: "
                f"{', '.join(c.clip_id for c in clips[:20])}{' ...' if len(clips) > 20 else ''}"
            )
        clips = [c for c in clips if c.clip_id in set(args.clip)]
    paths = output_paths(args.out, fmt, clips, args.input)  # every output path checked before any refining
    results, rows = [], []
    for clip in tqdm(clips, desc="refining", unit="clip", disable=len(clips) < 2, file=sys.stderr):
        start = time.perf_counter()
        q, root, contacts = refiner.refine_with_contacts(
            clip.rotations_quat_wxyz,
            clip.root_translation,
            clip.fps,
            clip.confidence,
            args.overlap,
            causal=args.causal,
            foot_lock=args.foot_lock,
            offsets=clip.offsets,
            keep_placement=args.keep_placement,
            camera_forward=clip.camera_forward if args.heading_correction else None,
            estimator=clip.estimator,
        )
        seconds = time.perf_counter() - start
        results.append((q, root))
        rows.append(
            {
                "clip": clip.clip_id,
                "frames": clip.num_frames,
                "fps": clip.fps,
                "seconds": seconds,
                "frames_per_s": clip.num_frames / max(seconds, 1e-9),
                "foot_lock": bool(args.foot_lock and contacts is not None),
                "heading_correction": bool(
                    args.heading_correction
                    and not args.causal
                    and refiner.heading_correction_for(clip.camera_forward, clip.estimator, clip.num_frames)
                ),
                "planted_share": None if contacts is None else float(contacts.mean()),
            }
        )
    if fmt == "h5":
        paths[0].parent.mkdir(parents=True, exist_ok=True)
        write_h5(
            paths[0],
            clips,
            results,
            {
                "checkpoint": refiner.path,
                "input": str(args.input),
                "overlap": args.overlap,
                "causal": args.causal,
                "foot_lock": args.foot_lock,
                "keep_placement": args.keep_placement,
                "heading_correction": args.heading_correction,
                "detail_gain": detail["gain"],
                "detail_sigma": detail["sigma"],
                "root_sigma": detail["root_sigma"],
            },
        )
    else:
        for path, clip, (q, root) in zip(paths, clips, results):
            write_clip(path, fmt, clip, q, root)
    for k, row in enumerate(rows):
        row["out"] = str(paths[0] if fmt == "h5" else paths[k])
    if args.json:
        print(
            json.dumps(
                {"checkpoint": refiner.path, "format": fmt, "causal": args.causal, "detail": detail, "clips": rows},
                indent=2,
            )
        )
    else:
        for row in rows:
            print(
                f"{row['clip']}: {row['frames']} frames at {row['fps']:g} fps refined at {row['frames_per_s']:.0f} "
                f"frames/s -> {row['out']}"
            )
    return 0
