"""A render worker: renders a job's tasks one after another in one Blender process.

    python -m datagen.render.worker JOB.toml [--tasks 0 3 7]   render these (default: all), then exit
    python -m datagen.render.worker JOB.toml --serve            read task indices from stdin, one per line

Tasks already done (``done.json`` present) are skipped; an unfinished one is redone from
scratch. The scene is reset between tasks. Prints one line per task, "@task " and JSON:
{"task_id", "index", "status": "done" | "skipped" | "failed", "seconds", "rss_mb", "error"};
with ``--serve`` first {"status": "ready"} once the job is loaded. The same
``TaskRunner`` runs inside the Ray executor's actors.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import traceback

from datagen.farm.job import JobSpec, load_job
from datagen.farm.sources import JobMotion, job_hdri_bank
from datagen.farm.tasks import expand_tasks, task_is_done

# Blender prints its own log to stdout too; task records are the lines with this prefix.
RECORD_PREFIX = "@task "


def resident_memory_mb() -> float:
    """This process's resident set size now, MiB (Linux /proc; 0 where unavailable)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return 0.0


class TaskRunner:
    """A job loaded once (its tasks, HDRI bank; each clip on first use); ``run(index)`` renders one task
    and reports it."""

    def __init__(self, job: JobSpec):
        self.job = job
        self.motion = JobMotion(self.job)
        self.tasks, _ = expand_tasks(self.job, self.motion.entries())
        self.bank = job_hdri_bank(self.job)

    def run(self, index: int) -> dict:
        """The task's record; never raises for a failing task (one must not stop the others)."""
        from datagen.render.task_render import render_task

        start = time.perf_counter()
        if not 0 <= index < len(self.tasks):
            return {
                "task_id": None,
                "index": index,
                "status": "failed",
                "seconds": 0.0,
                "error": f"task index {index}: the job has tasks 0 to {len(self.tasks) - 1}",
            }
        task = self.tasks[index]
        record = {"task_id": task.task_id, "index": index}
        if task_is_done(self.job, task):
            record["status"] = "skipped"
        else:
            try:
                render_task(task, self.job, self.motion.load(task.clip_id), self.bank)
                record["status"] = "done"
            except Exception as exc:
                record.update(
                    status="failed", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc(limit=5)
                )
        record["seconds"] = round(time.perf_counter() - start, 3)
        record["rss_mb"] = round(resident_memory_mb(), 1)
        return record


def emit(record: dict) -> None:
    print(RECORD_PREFIX + json.dumps(record), flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("job")
    parser.add_argument("--tasks", type=int, nargs="*", help="task indices (default: all)")
    parser.add_argument("--serve", action="store_true", help="take task indices from stdin until it closes")
    args = parser.parse_args(argv)

    runner = TaskRunner(load_job(args.job))
    failed = 0
    if args.serve:
        emit({"status": "ready", "tasks": len(runner.tasks), "rss_mb": round(resident_memory_mb(), 1)})
        for line in sys.stdin:
            if line.strip():
                record = runner.run(int(line))
                failed += record["status"] == "failed"
                emit(record)
        return 1 if failed else 0
    for index in range(len(runner.tasks)) if args.tasks is None else args.tasks:
        record = runner.run(index)
        failed += record["status"] == "failed"
        emit(record)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
