"""The local executor: persistent render workers on this machine.

Pending tasks are dealt round-robin to ``workers`` worker processes
(``python -m datagen.blender.worker``); each renders its share one task after another in
one Blender process, its log in ``<output_root>/<job>/logs/``. Failed tasks are retried up to ``attempts`` times in all; a task
that keeps failing is recorded in ``<output_root>/<job>/failures.json`` with its error
while the others go on.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from datagen.atomic_file import write_text_atomic
from datagen.farm.job import JobSpec
from datagen.farm.tasks import RenderTask

RECORD_PREFIX = "@task "  # datagen.blender.worker's task lines (it cannot be imported here: bpy)


@dataclass
class RunReport:
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # task id -> error
    seconds: float = 0.0


def job_folder(job: JobSpec) -> Path:
    return Path(job.output_root) / job.name


def run_local(job_file: Path, job: JobSpec, tasks: list[RenderTask], on_record=None) -> RunReport:
    """Render every task of ``tasks`` not yet done; ``on_record(record)`` is called per finished task."""
    report = RunReport()
    start = time.perf_counter()
    pending = [t for t in tasks if not (job_folder(job) / t.task_id / "done.json").is_file()]
    report.skipped = [t.task_id for t in tasks if t not in pending]
    for attempt in range(job.executor.attempts):
        if not pending:
            break
        shares = [pending[k::job.executor.workers] for k in range(job.executor.workers)]
        logs = job_folder(job) / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        procs = []
        for k, share in enumerate(shares):
            if not share:
                continue
            # Blender's own log and any crash go to a file an operator can read.
            with open(logs / f"worker-{k}-attempt-{attempt + 1}.log", "w") as log:
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "datagen.blender.worker", str(job_file), "--tasks",
                     *(str(t.index) for t in share)], stdout=subprocess.PIPE, stderr=log, text=True))
        failed_now: dict[str, str] = {}
        for proc in procs:
            for line in proc.stdout:
                if not line.startswith(RECORD_PREFIX):
                    continue
                record = json.loads(line[len(RECORD_PREFIX):])
                if record["status"] == "failed":
                    failed_now[record["task_id"]] = record.get("error", "unknown error")
                elif record["status"] == "done":
                    report.done.append(record["task_id"])
                if on_record:
                    on_record(record)
            proc.wait()
        by_id = {t.task_id: t for t in pending}
        unfinished = [t for t in pending if not (job_folder(job) / t.task_id / "done.json").is_file()]
        for t in unfinished:  # a worker that died leaves its tasks without a record
            failed_now.setdefault(t.task_id, "the worker exited before finishing it")
        pending = [by_id[i] for i in failed_now]
        report.failed = failed_now
    report.seconds = time.perf_counter() - start
    job_folder(job).mkdir(parents=True, exist_ok=True)
    write_text_atomic(job_folder(job) / "failures.json", json.dumps(report.failed, indent=1) + "\n")
    return report


def job_status(job: JobSpec, tasks: list[RenderTask]) -> dict:
    """Counts of done, failed (with reasons) and pending tasks, and rendered frames per second."""
    folder = job_folder(job)
    failures = {}
    if (folder / "failures.json").is_file():
        failures = json.loads((folder / "failures.json").read_text())
    done, render_s, frames = [], 0.0, 0
    for t in tasks:
        info = folder / t.task_id / "task.json"
        if (folder / t.task_id / "done.json").is_file() and info.is_file():
            done.append(t.task_id)
            timings = json.loads(info.read_text())["timings"]
            render_s += timings["total_s"]
            frames += t.num_frames
    failed = {k: v for k, v in failures.items() if k not in done}
    return {"job": job.name, "tasks": len(tasks), "done": len(done), "failed": len(failed), "failures": failed,
            "pending": len(tasks) - len(done) - len(failed), "frames_done": frames,
            "frames_per_second": frames / render_s if render_s else 0.0}
