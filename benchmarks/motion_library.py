"""Motion library figures: BVH import speed, retarget bone-direction error per category,
and clean-motion quality (foot skating, penetration, joint limits) of imported CMU clips
against procedurally generated ones.

Import speed is given in source frames/s and output (30 fps) frames/s, split into the
stages (parse, retarget, quality metrics), with parsing as the in-run baseline.

    .venv/bin/python benchmarks/motion_library.py [--cmu ../shared/motions/cmu] [--generated 40] [--json]
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from datagen.metrics import motion_quality
from datagen.motion.bvh import read_bvh
from datagen.motion.bvh_mapping import detect_mapping
from datagen.motion.retarget import retarget_bvh

DEFAULT_CMU = Path(__file__).resolve().parent.parent.parent / "shared" / "motions" / "cmu"
QUALITY_KEYS = ("foot_skating_mm_per_frame", "floor_penetration_mm", "joint_limit_violation_fraction")


def summarize(values: dict[str, list[float]]) -> dict:
    return {k: {"mean": float(np.mean(v)), "max": float(np.max(v)), "clips": len(v)} for k, v in sorted(values.items())}


def cmu_figures(cmu: Path) -> dict:
    rows = list(csv.DictReader((cmu / "index.tsv").open(), delimiter="\t"))
    timing = defaultdict(float)
    source_frames = output_frames = 0
    bone_error = defaultdict(list)
    quality = {k: defaultdict(list) for k in QUALITY_KEYS}
    for row in rows:
        t0 = time.perf_counter()
        bvh = read_bvh(cmu / f"{row['clip']}.bvh")
        t1 = time.perf_counter()
        result = retarget_bvh(bvh, detect_mapping(bvh.joint_names), 30.0, source_fps=float(row["fps"]))
        t2 = time.perf_counter()
        q = motion_quality(result.rotations_quat_wxyz, result.root_translation, result.offsets, 30.0)
        t3 = time.perf_counter()
        timing["parse_s"] += t1 - t0
        timing["retarget_s"] += t2 - t1
        timing["quality_s"] += t3 - t2
        source_frames += bvh.num_frames
        output_frames += result.rotations_quat_wxyz.shape[0]
        bone_error[row["category"]].append(result.bone_direction_error_deg)
        for k in QUALITY_KEYS:
            quality[k][row["category"]].append(q[k])
    total = sum(timing.values())
    return {
        "clips": len(rows),
        "source_frames": source_frames,
        "output_frames": output_frames,
        "import_source_frames_per_s": source_frames / total,
        "import_output_frames_per_s": output_frames / total,
        "seconds": dict(timing),
        "stage_cost_vs_parse": {k: v / timing["parse_s"] for k, v in timing.items()},
        "bone_direction_error_deg_by_category": summarize(bone_error),
        "quality_by_category": {k: summarize(v) for k, v in quality.items()},
    }


def generated_figures(count: int, seed: int) -> dict:
    from datagen.motion.procedural import generate_library

    start = time.perf_counter()
    clips = generate_library(count, seed)
    seconds = time.perf_counter() - start
    quality = {k: defaultdict(list) for k in QUALITY_KEYS}
    for clip in clips:
        q = motion_quality(clip.rotations_quat_wxyz, clip.root_translation, clip.offsets, clip.fps)
        for k in QUALITY_KEYS:
            quality[k][clip.category].append(q[k])
    frames = sum(c.num_frames for c in clips)
    return {
        "clips": len(clips),
        "frames": frames,
        "generate_frames_per_s": frames / seconds,
        "quality_by_category": {k: summarize(v) for k, v in quality.items()},
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--cmu", type=Path, default=DEFAULT_CMU, help="CMU folder with index.tsv (default ../shared/motions/cmu)"
    )
    parser.add_argument("--generated", type=int, default=40, help="procedural clips to generate (default 40)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = {"benchmark": "motion_library"}
    if (args.cmu / "index.tsv").is_file():
        out["cmu"] = cmu_figures(args.cmu)
    else:
        out["cmu"] = {"skipped": f"{args.cmu} has no index.tsv"}
    out["generated"] = generated_figures(args.generated, args.seed)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    cmu = out["cmu"]
    if "clips" in cmu:
        print(
            f"CMU import: {cmu['clips']} clips, {cmu['source_frames']} source frames -> {cmu['output_frames']} at 30 fps"
        )
        print(
            f"  {cmu['import_source_frames_per_s']:.0f} source frames/s ({cmu['import_output_frames_per_s']:.0f} output frames/s); "
            "stage cost vs parsing: " + ", ".join(f"{k[:-2]} {v:.2f}x" for k, v in cmu["stage_cost_vs_parse"].items())
        )
        print(
            "  bone-direction error (deg) by category: "
            + ", ".join(
                f"{c} mean {v['mean']:.2f} max {v['max']:.2f}"
                for c, v in cmu["bone_direction_error_deg_by_category"].items()
            )
        )
    gen = out["generated"]
    print(f"generated: {gen['clips']} clips, {gen['frames']} frames, {gen['generate_frames_per_s']:.0f} frames/s")
    print(f"{'clean-motion quality':<34}{'category':<12}{'CMU mean':>10}{'CMU max':>10}{'gen mean':>10}{'gen max':>10}")
    for key in QUALITY_KEYS:
        cats = sorted(set(gen["quality_by_category"][key]) | set(cmu.get("quality_by_category", {}).get(key, {})))
        for c in cats:
            a = cmu.get("quality_by_category", {}).get(key, {}).get(c, {})
            b = gen["quality_by_category"][key].get(c, {})
            print(
                f"{key:<34}{c:<12}{a.get('mean', float('nan')):>10.3f}{a.get('max', float('nan')):>10.3f}"
                f"{b.get('mean', float('nan')):>10.3f}{b.get('max', float('nan')):>10.3f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
