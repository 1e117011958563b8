"""Estimate-stage figures: MediaPipe and fit speed, the raw estimator's error per category,
and how closely the calibrated simulator reproduces it.

    .venv/bin/python benchmarks/estimate.py [--json] [--work build/bench-estimate] [--clips 16] [--frames 32]

Renders (or reuses, when already done) a procedural job of ``--clips`` clips x ``--frames``
frames at 256 px, 8 spp, on 8 subjects, through the real local executor; runs
``datagen estimate`` on it (MediaPipe BlazePose + the fit), ``datagen shards report``,
then ``datagen calibrate`` and ``datagen simulate`` (8 simulated clips per real one, the
same length) and the report comparing the two.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def datagen(*args, cwd: Path) -> dict:
    result = subprocess.run(
        [sys.executable, "-m", "datagen", *map(str, args), "--json"], capture_output=True, text=True, cwd=cwd
    )
    if result.returncode != 0:
        raise RuntimeError(f"datagen {' '.join(map(str, args))} failed:\n{result.stderr[-3000:]}")
    return json.loads(result.stdout)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--work", type=Path, default=ROOT / "build" / "bench-estimate")
    parser.add_argument("--clips", type=int, default=16)
    parser.add_argument("--frames", type=int, default=32)
    args = parser.parse_args()
    from datagen.farm.job import job_for_preset, job_toml

    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    text = job_toml(job_for_preset("tiny", str(work / "renders")))
    for old, new in (
        ('name = "tiny-job"', 'name = "estimate-bench"'),
        ("resolution = [128, 128]", "resolution = [256, 256]"),
        ("clip_frames = 4", f"clip_frames = {args.frames}"),
        ("\nclips = 2\n", f"\nclips = {args.clips}\n"),
        ("\ncount = 2\n", "\ncount = 8\n"),
        ('hdri_bank = "hdri_bank"', f'hdri_bank = "{work / "hdri_bank"}"'),
    ):
        text = text.replace(old, new, 1)
    job = work / "job.toml"
    if not job.is_file() or job.read_text() != text:
        job.write_text(text)
    start = time.perf_counter()
    render = datagen("render", "run", job, cwd=work)
    render_s = time.perf_counter() - start
    shutil.rmtree(work / "shards", ignore_errors=True)
    estimate = datagen("estimate", work / "renders", "--out", work / "shards", cwd=work)
    real = datagen("shards", "report", work / "shards", cwd=work)
    calibration = datagen("calibrate", work / "shards", "--out", work / "noise.json", cwd=work)
    shutil.rmtree(work / "sim", ignore_errors=True)
    datagen(
        "simulate",
        "procedural",
        "--noise",
        work / "noise.json",
        "--out",
        work / "sim",
        "--clips",
        8 * args.clips,
        "--frames",
        args.frames,
        "--seed",
        1,
        cwd=work,
    )
    both = datagen("shards", "report", work / "shards", work / "sim", cwd=work)
    out = {
        "benchmark": "estimate",
        "render": {**render, "wall_s": round(render_s, 1)},
        "estimator_frames_per_s": estimate["estimator_frames_per_s"],
        "fit_frames_per_s": estimate["fit_frames_per_s"],
        "frames": estimate["frames"],
        "detected_frames": estimate["detected_frames"],
        "raw_estimator": real["estimators"],
        "calibration": calibration,
        "simulated": {k: v for k, v in both["estimators"].items() if k.startswith("simulated:")},
        "comparison": both.get("comparison", {}),
        "work": str(work),
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(
        f"MediaPipe {out['estimator_frames_per_s']:.1f} frames/s, fit {out['fit_frames_per_s']:.0f} frames/s; "
        f"{out['detected_frames']}/{out['frames']} frames detected"
    )
    for name, est in {**real["estimators"], **out["simulated"]}.items():
        print(name)
        for category, row in [*est["categories"].items(), ("all", est["all"])]:
            print(
                f"  {category:<11} {row['clips']:>4} clips  MPJPE {row['mpjpe_mm']:6.1f}  PA {row['pa_mpjpe_mm']:6.1f}  "
                f"accel {row['acceleration_error_mm']:6.1f}  skating {row['foot_skating_mm_per_frame']:6.1f}"
            )
    for name, cmp in out["comparison"].items():
        print(
            f"{name}: per-joint error mean ratio worst {cmp['worst_mean_ratio']:.2f}, spread ratio worst "
            f"{cmp['worst_spread_ratio']:.2f}, autocorrelation lags 1-5 within {cmp['worst_autocorrelation_difference']:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
