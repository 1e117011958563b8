"""Render farm figures, every one through the real local executor (``run_local``).

    .venv/bin/python benchmarks/farm.py [--json] [--skip-presets] [--memory-tasks 20]

- overhead: a job's wall time (executor + worker start + every task's scene build,
  ground truth and contact sheet) against the sum of its frames' pure render times
  (``bpy.ops.render.render`` over the clip, from each task's timings), measured in the
  same run; target at most 1.10x. Reported for a short tiny-preset job (where per-task
  costs dominate) and a demo-preset job (256 px, 16 spp, denoised, 48 frames a clip).
- frames per second per preset: one task per preset, render time only and end to end.
- worker memory: resident set size of one worker after each of ``--memory-tasks`` tasks
  (64 px, 1 spp, 2 frames each) in one process.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from datagen.farm.job import job_for_preset, job_toml, load_job
from datagen.farm.local_executor import run_local
from datagen.farm.sources import JobMotion, job_hdri_bank
from datagen.farm.tasks import expand_tasks, job_folder


def run_job(work: Path, name: str, preset: str, bank: Path, clips: int, frames: int, **render) -> dict:
    text = job_toml(job_for_preset(preset, str(work / name)))
    text = text.replace('hdri_bank = "hdri_bank"', f'hdri_bank = "{bank}"')
    text = text.replace(f"clips = {job_for_preset(preset).motion.clips}\n", f"clips = {clips}\n", 1)
    text = text.replace(f"clip_frames = {job_for_preset(preset).motion.clip_frames}\n", f"clip_frames = {frames}\n", 1)
    for key, value in render.items():
        text = text.replace(f"\n{key} = ", f"\n{key} = {json.dumps(value)}\n# was: ", 1)
    job_file = work / f"{name}.toml"
    job_file.write_text(text)
    job = load_job(job_file)
    tasks, _ = expand_tasks(job, JobMotion(job).entries())
    job_hdri_bank(job)
    start = time.perf_counter()
    report = run_local(job_file, job, tasks)
    wall = time.perf_counter() - start
    if report.failed:
        raise RuntimeError(f"{name}: tasks failed: {report.failed}")
    timings = [json.loads((job_folder(job) / t.task_id / "task.json").read_text())["timings"] for t in tasks]
    render_s = sum(t["render_s"] for t in timings)
    return {
        "preset": preset,
        "tasks": len(tasks),
        "frames_per_task": frames,
        "resolution": list(job.render.resolution),
        "samples": job.render.samples,
        "wall_s": round(wall, 2),
        "render_s": round(render_s, 2),
        "overhead_ratio": round(wall / render_s, 3),
        "render_frames_per_s": round(len(tasks) * frames / render_s, 3),
        "end_to_end_frames_per_s": round(len(tasks) * frames / wall, 3),
        "per_task_s": {
            k: round(sum(t[k] for t in timings) / len(timings), 3) for k in ("plan_s", "scene_s", "render_s", "total_s")
        },
        "rss_mb": [r.get("rss_mb") for r in report.records],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--skip-presets", action="store_true", help="skip frames per second per preset")
    parser.add_argument("--memory-tasks", type=int, default=20)
    args = parser.parse_args()
    from datagen.scene.hdri import build_bank

    work = Path(tempfile.mkdtemp(prefix="farm-bench-"))
    bank = work / "bank"
    build_bank(bank, count=6, width=256)
    out: dict = {"benchmark": "farm"}

    memory = run_job(work, "memory", "tiny", bank, args.memory_tasks, 2, resolution=[64, 64], samples=1)
    rss = memory["rss_mb"]
    out["worker_memory"] = {
        "tasks": len(rss),
        "rss_mb_after_1": rss[0],
        "rss_mb_after_2": rss[1],
        "rss_mb_after_last": rss[-1],
        "growth_mb_per_task_after_2": round((rss[-1] - rss[1]) / max(len(rss) - 2, 1), 2),
        "rss_mb": rss,
    }
    out["overhead"] = {
        "tiny_short": run_job(work, "overhead-tiny", "tiny", bank, 3, 8),
        "demo": run_job(work, "overhead-demo", "demo", bank, 2, 48),
    }
    if not args.skip_presets:
        out["presets"] = {
            p: run_job(work, f"preset-{p}", p, bank, 1, n)
            for p, n in (("tiny", 8), ("demo", 4), ("production", 2), ("preview", 4))
        }
    out["work_dir"] = str(work)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    m = out["worker_memory"]
    print(
        f"worker memory: {m['rss_mb_after_1']:.0f} MiB after 1 task, {m['rss_mb_after_2']:.0f} after 2, "
        f"{m['rss_mb_after_last']:.0f} after {m['tasks']} ({m['growth_mb_per_task_after_2']:+.2f} MiB/task)"
    )
    for name, r in out["overhead"].items():
        print(
            f"overhead {name}: {r['tasks']} tasks x {r['frames_per_task']} frames, wall {r['wall_s']:.1f} s vs "
            f"pure render {r['render_s']:.1f} s = {r['overhead_ratio']:.3f}x"
        )
    for name, r in out.get("presets", {}).items():
        print(
            f"preset {name:<10} {r['resolution'][0]}x{r['resolution'][1]} {r['samples']:>3} spp: "
            f"{r['render_frames_per_s']:.3f} frames/s rendering, {r['end_to_end_frames_per_s']:.3f} end to end"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
