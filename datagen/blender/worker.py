"""A render worker: renders a job's tasks one after another in one Blender process.

    python -m datagen.blender.worker JOB.toml [--tasks 0 3 7]

Tasks already done (``done.json`` present) are skipped; an unfinished one is redone from
scratch. The scene is reset between tasks. Prints one line per task, "@task " and JSON:
{"task_id", "status": "done" | "skipped" | "failed", "seconds", "error"}.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import traceback

from datagen.farm.job import load_job
from datagen.farm.sources import job_clips, job_hdri_bank
from datagen.farm.tasks import expand_tasks

# Blender prints its own log to stdout too; task records are the lines with this prefix.
RECORD_PREFIX = "@task "


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("job")
    parser.add_argument("--tasks", type=int, nargs="*", help="task indices (default: all)")
    args = parser.parse_args(argv)

    from datagen.blender.task_render import is_done, render_task

    job = load_job(args.job)
    clips = job_clips(job)
    tasks, _ = expand_tasks(job, clips)
    by_clip = {c.clip_id: c for c in clips}
    bank = job_hdri_bank(job)
    wanted = tasks if args.tasks is None else [tasks[i] for i in args.tasks]
    failed = 0
    for task in wanted:
        start = time.perf_counter()
        record = {"task_id": task.task_id}
        if is_done(job, task):
            record["status"] = "skipped"
        else:
            try:
                render_task(task, job, by_clip[task.clip_id], bank)
                record["status"] = "done"
            except Exception as exc:  # one task failing must not stop the others
                failed += 1
                record.update(status="failed", error=f"{type(exc).__name__}: {exc}",
                              traceback=traceback.format_exc(limit=5))
        record["seconds"] = round(time.perf_counter() - start, 2)
        print(RECORD_PREFIX + json.dumps(record), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
