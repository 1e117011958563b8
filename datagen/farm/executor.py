"""What every executor shares: the scheduling loop over a pool of render workers.

A pool (local processes or Ray actors) runs ``datagen.render.worker.TaskRunner`` in each
of its slots. The loop hands each ready slot one task at a time (so fast workers take
more), kills a slot whose task runs past ``[executor] task_timeout_s`` and starts a fresh
worker there, retries a failed task up to ``[executor] attempts`` tries in all, and
records a task that keeps failing in ``<output_root>/<job>/failures.json`` with its
error while the rest of the job goes on.
"""

from __future__ import annotations

import json
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from datagen.atomic_file import write_text_atomic
from datagen.farm.job import JobSpec
from datagen.farm.tasks import RenderTask, job_folder, task_folder, task_is_done

# A worker loads Blender and the job before its first task; that does not count
# against the per-task timeout, but a worker that never gets ready is given up on.
STARTUP_TIMEOUT_S = 900.0


class WorkerPool(Protocol):
    """Slots 0..n-1, each running one worker; events are (slot, record) where a record is a
    worker's task record, ``{"status": "ready"}`` once it has started, or None when it died."""

    def start(self, slot: int) -> None: ...

    def submit(self, slot: int, index: int) -> None: ...

    def next_event(self, timeout_s: float) -> tuple[int, dict | None] | None: ...

    def kill(self, slot: int) -> None: ...

    def describe(self, slot: int) -> str: ...

    def close(self) -> None: ...


class WorkerStartError(RuntimeError):
    """A worker died or hung before taking its first task, more times than ``attempts`` allows."""


@dataclass
class RunReport:
    done: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # task id -> error
    retried: dict[str, list[str]] = field(default_factory=dict)  # task id -> errors of the tries that were retried
    seconds: float = 0.0
    records: list[dict] = field(default_factory=list)  # every finished task's record, in order


def _comparable(resolved: dict) -> dict:
    """A resolved job without what may change between runs of the same job: the executor, the
    estimate stage's settings (they change no render), the spelling of paths, and the number
    of clips (task i depends on (seed, i) alone, so a job grows)."""
    out = {k: v for k, v in resolved.items() if k not in ("executor", "estimate")}
    out["motion"] = {k: v for k, v in out["motion"].items() if k != "clips"}
    out["output_root"] = str(Path(out["output_root"]).resolve())
    out["lighting"] = {**out["lighting"], "hdri_bank": str(Path(out["lighting"]["hdri_bank"]).resolve())}
    if out["motion"]["library"] != "procedural":
        out["motion"] = {**out["motion"], "library": str(Path(out["motion"]["library"]).resolve())}
    return json.loads(json.dumps(out))  # tuples as lists, as task.json holds them


def check_done_tasks_match(job: JobSpec, tasks: list[RenderTask]) -> None:
    """Refuse to go on when a finished task was rendered from a different job description:
    skipping it would mix two jobs' outputs under one name."""
    want = _comparable(job.resolved())
    for task in tasks:
        info = task_folder(job, task) / "task.json"
        if not task_is_done(job, task) or not info.is_file():
            continue
        have = _comparable(json.loads(info.read_text())["job"])
        for where, then, now in _differences(have, want):
            raise ValueError(
                f"{info}: this task was rendered from a different job ({where} differs: {then!r} then, "
                f"{now!r} now); give the changed job a new name or output_root, or delete "
                f"{job_folder(job)} to render it again"
            )


def _differences(have: dict, want: dict):
    """(``[table] field`` or field, old value, new value) for every field that differs. A field
    the old record lacks (a task rendered before the field existed) had the field's default."""
    defaults = json.loads(json.dumps(JobSpec().resolved()))
    for key, value in want.items():
        if isinstance(value, dict):
            old = {**defaults.get(key, {}), **have.get(key, {})}
            yield from ((f"[{key}] {k}", old.get(k), v) for k, v in value.items() if old.get(k) != v)
        elif have.get(key, defaults.get(key)) != value:
            yield key, have.get(key), value


def run_tasks(
    job: JobSpec, tasks: list[RenderTask], pool: WorkerPool, on_record: Callable[[dict], None] | None = None
) -> RunReport:
    """Render every task of ``tasks`` not yet done on ``pool``; ``on_record`` sees each finished task."""
    check_done_tasks_match(job, tasks)
    report = RunReport()
    start = time.perf_counter()
    pending = deque(t for t in tasks if not task_is_done(job, t))
    report.skipped = [t.task_id for t in tasks if task_is_done(job, t)]
    timeout = job.executor.task_timeout_s
    tries: Counter[str] = Counter()
    start_failures: Counter[int] = Counter()
    running: dict[int, RenderTask | None] = {}
    ready: set[int] = set()
    deadline: dict[int, float] = {}

    def launch(slot: int) -> None:
        running[slot] = None
        ready.discard(slot)
        deadline[slot] = time.monotonic() + STARTUP_TIMEOUT_S
        pool.start(slot)

    def fail(task: RenderTask, error: str) -> None:
        tries[task.task_id] += 1
        if tries[task.task_id] < job.executor.attempts:
            report.retried.setdefault(task.task_id, []).append(error)
            pending.append(task)
        else:
            report.failed[task.task_id] = error

    def lost(slot: int, why: str) -> None:
        """The worker in ``slot`` is gone (died or killed): fail its task, start another if needed."""
        task = running.get(slot)
        if task is None:
            start_failures[slot] += 1
            if start_failures[slot] >= job.executor.attempts:
                raise WorkerStartError(
                    f"worker {slot} {why} before taking a task, {start_failures[slot]} times; {pool.describe(slot)}"
                )
        else:
            fail(task, f"{why} while rendering it; {pool.describe(slot)}")
        running[slot] = None
        if pending:
            launch(slot)
        else:
            running.pop(slot)
            deadline.pop(slot)

    try:
        for slot in range(min(job.executor.workers, len(pending))):
            launch(slot)
        while running:
            for slot in sorted(ready):
                if running.get(slot) is None and pending:
                    task = pending.popleft()
                    running[slot] = task
                    deadline[slot] = time.monotonic() + timeout
                    pool.submit(slot, task.index)
            idle = [s for s in ready if running.get(s) is None]
            if not pending and idle:  # nothing left to hand out: let idle workers go
                for slot in idle:
                    running.pop(slot)
                    deadline.pop(slot)
                    ready.discard(slot)
                if not running:
                    break
            event = pool.next_event(max(0.05, min(deadline.values()) - time.monotonic()))
            if event is None:
                now = time.monotonic()
                for slot in [s for s, d in deadline.items() if d <= now]:
                    pool.kill(slot)
                    lost(
                        slot,
                        f"timed out after {timeout:g} s"
                        if running[slot]
                        else f"did not start within {STARTUP_TIMEOUT_S:g} s",
                    )
                continue
            slot, record = event
            if slot not in running:
                continue
            if record is None:
                lost(slot, "the worker died")
                continue
            if record.get("status") == "ready":
                ready.add(slot)
                deadline[slot] = float("inf")
                continue
            task = running[slot]
            running[slot] = None
            deadline[slot] = float("inf")
            if task is None:
                continue
            report.records.append(record)
            if record["status"] == "failed":
                fail(task, f"{record.get('error', 'unknown error')}; {pool.describe(slot)}")
            else:
                (report.done if record["status"] == "done" else report.skipped).append(task.task_id)
                report.failed.pop(task.task_id, None)
            if on_record and (record["status"] != "failed" or task.task_id in report.failed):
                on_record(record)
    finally:
        pool.close()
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
        info = task_folder(job, t) / "task.json"
        if task_is_done(job, t) and info.is_file():
            done.append(t.task_id)
            render_s += json.loads(info.read_text())["timings"]["total_s"]
            frames += t.num_frames
    failed = {k: v for k, v in failures.items() if k not in done}
    return {
        "job": job.name,
        "tasks": len(tasks),
        "done": len(done),
        "failed": len(failed),
        "failures": failed,
        "pending": len(tasks) - len(done) - len(failed),
        "frames_done": frames,
        "frames_per_second": frames / render_s if render_s else 0.0,
    }
