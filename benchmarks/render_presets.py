"""The cheapest faithful render preset: MediaPipe's raw error on cheaper renders against ``production``.

    .venv/bin/python benchmarks/render_presets.py [--json] [--work build/bench-presets]
        [--frames 8] [--candidates production,demo,...] [--tolerance 0.10]

The same 12 procedural clips (3 per category, ``render_likeness.KINDS``) are rendered by
one job per candidate preset. The jobs differ only in their ``[render]`` table, so every
candidate films the same bodies, worlds, cameras and framing (a clip's image size is drawn
by index from a list of the same aspects, so a lower resolution is the same picture with
fewer pixels). Each candidate's renders go through ``datagen estimate`` (MediaPipe, the
unvaried frames), and these raw error statistics are compared with ``production``'s on
the same clips:

- MPJPE and acceleration error (``datagen.metrics.clip_metrics``, on the subject's body),
- per-joint error (the mean over the 12 key joints of each joint's relative deviation),
- detection rate (frames where MediaPipe found a person; a clip never detected counts all
  its frames as misses),
- left/right swap rate (``datagen.metrics.left_right_swap_rate``).

A candidate is *faithful* when each statistic is within ``--tolerance`` (relative) of
production's; for the swap rate, whose values are a few percent, within the tolerance or
one percentage point, whichever is larger. Its cost is the tasks' own render seconds per
frame (Blender's, without start-up) over production's, measured in this run. Results:
``<work>/result.json`` (and, with ``--save``, ``benchmarks/render_presets.json``).

EEVEE is not a candidate: through Mesa's software GL here it costs ~60 s a frame in
shader builds, more than ``production``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from render_likeness import KEY_JOINTS, KINDS, raw_clip_errors, run, write_library

ROOT = Path(__file__).resolve().parent.parent
RESULT = ROOT / "benchmarks" / "render_presets.json"
STATS = ("mpjpe_mm", "acceleration_error_mm", "per_joint_mm", "detection_rate", "swap_rate")

DEMO_SIZES = ((384, 216), (320, 240), (256, 256))
SMALL_SIZES = ((288, 162), (240, 180), (192, 192))
PRODUCTION_SIZES = ((768, 432), (640, 480), (512, 512))
# Each candidate's [render] table: engine, sizes (same aspects in the same order), samples,
# denoise (False, or OpenImageDenoise's quality), bounces.
CANDIDATES = {
    "production": ("CYCLES", PRODUCTION_SIZES, 32, "high", 6),
    "demo": ("CYCLES", DEMO_SIZES, 16, "high", 4),
    "demo-8spp-2b": ("CYCLES", DEMO_SIZES, 8, "high", 2),
    "demo-4spp-1b": ("CYCLES", DEMO_SIZES, 4, "high", 1),
    "demo-4spp-noisy": ("CYCLES", DEMO_SIZES, 4, False, 2),
    "small-8spp-2b": ("CYCLES", SMALL_SIZES, 8, "high", 2),
    "workbench": ("BLENDER_WORKBENCH", DEMO_SIZES, 8, False, 0),
    "demo-16spp-fastdn": ("CYCLES", DEMO_SIZES, 16, "fast", 2),
    "demo-32spp-noisy": ("CYCLES", DEMO_SIZES, 32, False, 2),
    "small-16spp-2b": ("CYCLES", SMALL_SIZES, 16, "high", 2),
    "demo-8spp-2b-fastdn": ("CYCLES", DEMO_SIZES, 8, "fast", 2),
    "demo-8spp-1b-fastdn": ("CYCLES", DEMO_SIZES, 8, "fast", 1),
    "prodres-8spp-fastdn": ("CYCLES", PRODUCTION_SIZES, 8, "fast", 2),
    "prodres-16spp-noisy": ("CYCLES", PRODUCTION_SIZES, 16, False, 2),
}


def candidate_job(
    name: str, work: Path, library: Path, frames: int, hdri_bank: Path, clips: int = len(KINDS), order: str = "balanced"
) -> str:
    """The ``demo`` job with this candidate's [render] table: the same tasks for every candidate."""
    from dataclasses import replace

    from datagen.farm.job import (
        RENDER_PASSES,
        LightingSettings,
        MotionSettings,
        RenderSettings,
        SubjectSettings,
        job_for_preset,
        job_toml,
    )

    engine, sizes, samples, denoise, bounces = CANDIDATES[name]
    passes = RENDER_PASSES if engine == "CYCLES" else tuple(p for p in RENDER_PASSES if p != "object_index")
    job = job_for_preset("demo", str(work / "renders"))
    job = replace(
        job,
        name="presets",  # one name: the same task ids (and seeds) in every candidate
        motion=MotionSettings(library=str(library), clips=clips, clip_frames=frames, order=order),
        subjects=SubjectSettings(count=8),
        lighting=LightingSettings(hdri_bank=str(hdri_bank)),
        render=RenderSettings(
            preset="production" if name == "production" else "demo",
            engine=engine,
            resolution=sizes,
            samples=samples,
            denoise=bool(denoise),
            denoise_quality=denoise or "high",
            max_bounces=bounces,
            passes=passes,
        ),
    )
    return job_toml(job)


def clip_stats(shards: Path, renders: Path) -> dict[str, dict]:
    """Per task id: frames, detected frames, MPJPE, acceleration error, per-joint error, swap rate."""
    from datagen.metrics import left_right_swap_rate
    from datagen.shards.reader import read_shard
    from datagen.shards.validator import find_shard_files
    from datagen.skeleton import JOINT_INDEX

    key = [JOINT_INDEX[j] for j in KEY_JOINTS]
    out = {}
    for path in find_shard_files([shards]):
        header, clips = read_shard(path)
        for c in clips:
            m, pred, true, per_joint = raw_clip_errors(c, header.fps)
            out[c.clip_id] = {
                "category": c.category,
                "frames": c.num_frames,
                "detected": int((c.noisy_confidence.max(axis=1) > 0).sum()),
                "mpjpe_mm": m["mpjpe_mm"],
                "acceleration_error_mm": m["acceleration_error_mm"],
                "per_joint_mm": per_joint[key].tolist(),
                "swap_rate": left_right_swap_rate(pred, true),
            }
    manifest = json.loads((shards / "manifest.json").read_text())
    for task_id in manifest.get("failed", {}):  # never detected: every frame a miss
        gt = np.load(next(renders.glob(f"*/{task_id}")) / "ground_truth.npz")
        out[task_id] = {"frames": len(gt["visibility"]), "detected": 0}
    return out


def pooled(stats: dict[str, dict], clips: list[str]) -> dict:
    """The candidate's statistics over ``clips`` (errors over the clips it estimated, frame-weighted)."""
    rows = [stats[c] for c in clips]
    scored = [r for r in rows if "mpjpe_mm" in r]
    w = np.array([r["frames"] for r in scored], float)
    mean = lambda k: float(np.sum([r[k] * n for r, n in zip(scored, w)]) / w.sum())  # noqa: E731
    return {
        "mpjpe_mm": mean("mpjpe_mm"),
        "acceleration_error_mm": mean("acceleration_error_mm"),
        "per_joint_mm": np.average([r["per_joint_mm"] for r in scored], axis=0, weights=w).tolist(),
        "detection_rate": sum(r["detected"] for r in rows) / sum(r["frames"] for r in rows),
        "swap_rate": mean("swap_rate"),
    }


def deviations(candidate: dict, reference: dict) -> dict:
    """Relative deviation of each statistic from the reference's (per joint: mean of the joints' deviations)."""
    rel = lambda a, b: abs(a - b) / max(abs(b), 1e-9)  # noqa: E731
    out = {k: rel(candidate[k], reference[k]) for k in ("mpjpe_mm", "acceleration_error_mm", "detection_rate")}
    out["per_joint_mm"] = float(
        np.mean([rel(a, b) for a, b in zip(candidate["per_joint_mm"], reference["per_joint_mm"])])
    )
    out["swap_rate"] = rel(candidate["swap_rate"], reference["swap_rate"])
    out["swap_rate_points"] = abs(candidate["swap_rate"] - reference["swap_rate"])
    return out


def is_faithful(dev: dict, tolerance: float) -> bool:
    swap_ok = dev["swap_rate"] <= tolerance or dev["swap_rate_points"] <= 0.01
    return swap_ok and all(
        dev[k] <= tolerance for k in ("mpjpe_mm", "acceleration_error_mm", "per_joint_mm", "detection_rate")
    )


def render_candidate(name: str, work: Path, library: Path, frames: int, clips: int, order: str) -> None:
    """Render the candidate's first ``clips`` tasks (a job grows: finished tasks are kept)."""
    folder = work / name
    folder.mkdir(parents=True, exist_ok=True)
    job = folder / "job.toml"
    job.write_text(candidate_job(name, folder, library, frames, work / "hdri_bank", clips, order))
    run(["render", "run", job], folder, ROOT, folder / "log.txt")


def estimate_candidate(name: str, work: Path) -> dict:
    folder = work / name
    try:
        run(
            ["estimate", folder / "renders", "--out", folder / "shards", "--variants", "1"],
            folder,
            ROOT,
            folder / "log.txt",
        )
    except RuntimeError:  # a clip never detected fails its task: a measured miss
        if not (folder / "shards" / "manifest.json").is_file():
            raise
    timings = [json.loads(p.read_text())["timings"] for p in (folder / "renders").glob("*/*/task.json")]
    return {
        "render_s_per_frame": float(np.mean([t["render_s_per_frame"] for t in timings])),
        "clips": clip_stats(folder / "shards", folder / "renders"),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--work", type=Path, default=ROOT / "build" / "bench-presets")
    parser.add_argument("--frames", type=int, default=8, help="frames per clip (default 8)")
    parser.add_argument("--candidates", default=",".join(CANDIDATES), help="comma-separated, production among them")
    parser.add_argument("--tolerance", type=float, default=0.10)
    parser.add_argument("--render-only", action="store_true", help="render every candidate, estimate later")
    parser.add_argument("--no-render", action="store_true", help="estimate and compare what is rendered so far")
    parser.add_argument(
        "--order",
        choices=("balanced", "sorted"),
        default="balanced",
        help="balanced: every prefix of the clips mixes the categories (default); sorted: the library's "
        "order (3 idle, 3 locomotion, 3 dynamic, 3 edge-case), how benchmarks/render_presets.json was made",
    )
    parser.add_argument("--save", action="store_true", help=f"also write {RESULT.relative_to(ROOT)}")
    parser.add_argument("--clips", type=int, default=len(KINDS), help=f"clips per candidate (default {len(KINDS)})")
    parser.add_argument("--round-clips", type=int, default=3, help="clips per candidate per round (default 3)")
    args = parser.parse_args()
    names = args.candidates.split(",")
    unknown = [n for n in names if n not in CANDIDATES]
    if unknown or "production" not in names:
        parser.error(f"--candidates: allowed {', '.join(CANDIDATES)}, production among them; got {args.candidates}")

    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    library = work / "library"
    write_library(library)
    if not (work / "hdri_bank" / "manifest.json").is_file():
        run(["assets", "--out", work], work, ROOT, work / "log.txt")
    names = ["production", *(n for n in names if n != "production")]
    # In rounds of a few clips per candidate, so every candidate renders under the same load.
    for clips in range(args.round_clips, args.clips + args.round_clips, args.round_clips) if not args.no_render else ():
        for name in names:
            render_candidate(name, work, library, args.frames, min(clips, args.clips), args.order)
            print(f"{name}: {min(clips, args.clips)} of {args.clips} clips rendered", file=sys.stderr)
    if args.render_only:
        return 0
    measured = {name: estimate_candidate(name, work) for name in names}
    reference = measured["production"]
    # The clips every candidate rendered (all of them, unless the rounds were cut short).
    clips = sorted(set.intersection(*(set(m["clips"]) for m in measured.values())))
    ref = pooled(reference["clips"], clips)
    table = {}
    for name, m in measured.items():
        stats = pooled(m["clips"], clips)
        dev = deviations(stats, ref)
        table[name] = {
            "render": dict(zip(("engine", "sizes", "samples", "denoise", "max_bounces"), CANDIDATES[name])),
            "render_s_per_frame": round(m["render_s_per_frame"], 3),
            "cost_vs_production": round(m["render_s_per_frame"] / reference["render_s_per_frame"], 4),
            **{k: stats[k] for k in STATS if k != "per_joint_mm"},
            "deviation": {k: round(v, 4) for k, v in dev.items()},
            "faithful": is_faithful(dev, args.tolerance),
        }
    faithful = [n for n in table if table[n]["faithful"]]
    cheapest = min(faithful, key=lambda n: table[n]["render_s_per_frame"])
    result = {
        "benchmark": "render_presets",
        "clips": len(clips),
        "categories": sorted({reference["clips"][c].get("category", "?") for c in clips}),
        "frames_per_clip": args.frames,
        "tolerance": args.tolerance,
        "cheapest_faithful": cheapest,
        "candidates": table,
    }
    text = json.dumps(result, indent=1) + "\n"
    (work / "result.json").write_text(text)
    if args.save:
        RESULT.write_text(text)
    if args.json:
        print(text)
        return 0
    print(f"{len(clips)} clips x {args.frames} frames; within {args.tolerance:.0%} of production; cheapest: {cheapest}")
    print(f"{'candidate':<17} {'s/frame':>8} {'cost':>6} {'MPJPE':>6} {'accel':>6} {'det':>6} {'swap':>6}  faithful")
    for name, row in table.items():
        d = row["deviation"]
        print(
            f"{name:<17} {row['render_s_per_frame']:8.2f} {row['cost_vs_production']:6.3f} "
            f"{row['mpjpe_mm']:6.1f} {row['acceleration_error_mm']:6.1f} {row['detection_rate']:6.3f} "
            f"{row['swap_rate']:6.3f}  {'yes' if row['faithful'] else 'no'} "
            f"(dev MPJPE {d['mpjpe_mm']:.1%}, accel {d['acceleration_error_mm']:.1%}, joints {d['per_joint_mm']:.1%}, "
            f"det {d['detection_rate']:.1%}, swap {d['swap_rate_points']:.3f})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
