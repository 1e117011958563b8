"""Procedural motion generation speed against real time, and the clean-motion quality check's.

Generates ``--clips`` clips (``generate_clip(None, seed, i)``: the categories in turn) and
reports frames generated per second, as a multiple of real time (the clips' own frame
rate) and against forward kinematics of the same frames (the in-run baseline: every
generated frame is posed through it at least once). The same for ``motion_quality``, per
clip and on one long clip of ``--long-frames`` frames (the generated clips end to end),
which is what the motion library computes for every clip it adds. Each figure is the
median of ``--repeats`` runs.

    .venv/bin/python benchmarks/procedural.py [--clips 40] [--seed 3] [--repeats 3] [--long-frames 5000]
        [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import defaultdict

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.metrics import motion_quality
from datagen.motion.procedural import CATEGORY_ORDER, generate_clip


def _median_seconds(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(count: int, seed: int, repeats: int, long_frames: int) -> dict:
    clips = [generate_clip(None, seed=seed, index=i) for i in range(count)]  # warm-up, and the clips measured
    frames = sum(c.num_frames for c in clips)
    fps = clips[0].fps
    generate_s = _median_seconds(lambda: [generate_clip(None, seed=seed, index=i) for i in range(count)], repeats)
    fk_s = _median_seconds(
        lambda: [forward_kinematics(c.rotations_quat_wxyz, c.offsets, c.root_translation) for c in clips], repeats
    )
    quality_s = _median_seconds(
        lambda: [motion_quality(c.rotations_quat_wxyz, c.root_translation, c.offsets, c.fps) for c in clips], repeats
    )

    by_category = defaultdict(list)
    for i, clip in enumerate(clips):
        by_category[clip.category].append(i)
    categories = {}
    for category in [c for c in CATEGORY_ORDER if c in by_category]:
        indices = by_category[category]
        n = sum(clips[i].num_frames for i in indices)
        seconds = _median_seconds(lambda ix=indices: [generate_clip(None, seed=seed, index=i) for i in ix], repeats)
        categories[category] = {
            "clips": len(indices),
            "frames": n,
            "frames_per_s": n / seconds,
            "x_real_time": n / seconds / fps,
        }

    # One long clip: the generated clips end to end, cut to long_frames (tiled if they are shorter).
    reps = -(-long_frames // frames)
    q = np.concatenate([c.rotations_quat_wxyz for c in clips] * reps)[:long_frames]
    root = np.concatenate([c.root_translation for c in clips] * reps)[:long_frames]
    long_fk_s = _median_seconds(lambda: forward_kinematics(q, clips[0].offsets, root), repeats)
    long_quality_s = _median_seconds(lambda: motion_quality(q, root, clips[0].offsets, fps), repeats)

    return {
        "clips": count,
        "frames": frames,
        "fps": fps,
        "repeats": repeats,
        "generate": {
            "frames_per_s": frames / generate_s,
            "x_real_time": frames / generate_s / fps,
            "cost_vs_forward_kinematics": generate_s / fk_s,
            "by_category": categories,
        },
        "motion_quality": {
            "frames_per_s": frames / quality_s,
            "x_real_time": frames / quality_s / fps,
            "cost_vs_forward_kinematics": quality_s / fk_s,
            "long_clip": {
                "frames": long_frames,
                "seconds": long_quality_s,
                "frames_per_s": long_frames / long_quality_s,
                "x_real_time": long_frames / long_quality_s / fps,
                "cost_vs_forward_kinematics": long_quality_s / long_fk_s,
            },
        },
        "baseline_forward_kinematics_frames_per_s": frames / fk_s,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clips", type=int, default=40, help="clips generated (default 40)")
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure; the median is kept (default 3)")
    parser.add_argument("--long-frames", type=int, default=5000, help="frames of the long quality clip (default 5000)")
    parser.add_argument("--quick", action="store_true", help="8 clips, one run, a 1000-frame long clip")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    if args.quick:
        args.clips, args.repeats, args.long_frames = 8, 1, 1000
    out = {"benchmark": "procedural", **measure(args.clips, args.seed, args.repeats, args.long_frames)}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    gen, quality = out["generate"], out["motion_quality"]
    print(f"{out['clips']} clips, {out['frames']} frames at {out['fps']:g} fps (median of {out['repeats']})")
    print(
        f"generate: {gen['frames_per_s']:.0f} frames/s, {gen['x_real_time']:.0f}x real time, "
        f"{gen['cost_vs_forward_kinematics']:.1f}x the cost of forward kinematics"
    )
    for category, row in gen["by_category"].items():
        print(
            f"  {category:<11}{row['clips']:>3} clips {row['frames_per_s']:>8.0f} frames/s {row['x_real_time']:>6.0f}x"
        )
    long = quality["long_clip"]
    print(
        f"motion_quality: {quality['frames_per_s']:.0f} frames/s ({quality['x_real_time']:.0f}x real time, "
        f"{quality['cost_vs_forward_kinematics']:.1f}x forward kinematics); one {long['frames']}-frame clip "
        f"{long['seconds'] * 1e3:.0f} ms ({long['x_real_time']:.0f}x real time)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
