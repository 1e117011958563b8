"""The local executor: persistent render workers on this machine.

Each slot is a ``python -m datagen.render.worker JOB.toml --serve`` process fed task
indices on stdin; everything it prints besides its task records (Blender's own log,
tracebacks, a crash) goes to ``<output_root>/<job>/logs/worker-<slot>-<n>.log``, one file
per process started.
"""

from __future__ import annotations

import json
import queue
import subprocess
import sys
import threading
from pathlib import Path

from datagen.farm.executor import RunReport, run_tasks
from datagen.farm.job import JobSpec
from datagen.farm.tasks import RenderTask, job_folder

RECORD_PREFIX = "@task "  # datagen.render.worker's task lines (it cannot be imported here: bpy)


class LocalWorkerPool:
    def __init__(self, job_file: Path, job: JobSpec):
        self.job_file = Path(job_file)
        self.logs = job_folder(job) / "logs"
        self.procs: dict[int, subprocess.Popen] = {}
        self.generation: dict[int, int] = {}
        self.log_paths: dict[int, Path] = {}
        self.events: queue.Queue = queue.Queue()
        self.started = 0

    def start(self, slot: int) -> None:
        self.logs.mkdir(parents=True, exist_ok=True)
        self.started += 1
        gen = self.generation[slot] = self.generation.get(slot, 0) + 1
        log_path = self.log_paths[slot] = self.logs / f"worker-{slot}-{gen}.log"
        log = open(log_path, "w")  # noqa: SIM115 - the worker writes to it until it is replaced or closed
        proc = subprocess.Popen(
            [sys.executable, "-m", "datagen.render.worker", str(self.job_file), "--serve"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
            bufsize=1,
        )
        self.procs[slot] = proc
        threading.Thread(target=self._read, args=(slot, gen, proc, log), daemon=True).start()

    def _read(self, slot: int, gen: int, proc: subprocess.Popen, log) -> None:
        with log:
            for line in proc.stdout:
                if line.startswith(RECORD_PREFIX):
                    record = json.loads(line[len(RECORD_PREFIX) :])
                    if record.get("traceback"):  # kept with the rest of the worker's log
                        log.write(f"task {record.get('task_id')} failed:\n{record['traceback']}")
                        log.flush()
                    self.events.put((slot, gen, record))
                else:
                    log.write(line)
                    log.flush()
            proc.wait()
            log.write(f"\n[worker exited with code {proc.returncode}]\n")
        self.events.put((slot, gen, None))

    def submit(self, slot: int, index: int) -> None:
        proc = self.procs[slot]
        try:
            proc.stdin.write(f"{index}\n")
            proc.stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # it died; its reader reports that

    def next_event(self, timeout_s: float):
        try:
            slot, gen, record = self.events.get(timeout=timeout_s)
        except queue.Empty:
            return None
        if gen != self.generation.get(slot):
            return self.next_event(0.0) if not self.events.empty() else None  # a killed worker's last words
        return slot, record

    def kill(self, slot: int) -> None:
        proc = self.procs.get(slot)
        if proc and proc.poll() is None:
            proc.kill()
            proc.wait()
        self.generation[slot] = self.generation.get(slot, 0) + 1  # ignore whatever it still sends

    def describe(self, slot: int) -> str:
        proc = self.procs.get(slot)
        code = proc.poll() if proc else None
        return (f"exit code {code}, " if code is not None else "") + f"log {self.log_paths.get(slot)}"

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                try:
                    proc.stdin.close()  # end of tasks: the worker exits
                except OSError:
                    pass
        for proc in self.procs.values():
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def run_local(job_file: Path, job: JobSpec, tasks: list[RenderTask], on_record=None) -> RunReport:
    """Render every task of ``tasks`` not yet done with ``[executor] workers`` local processes."""
    return run_tasks(job, tasks, LocalWorkerPool(job_file, job), on_record)
