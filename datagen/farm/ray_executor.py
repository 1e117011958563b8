"""The Ray executor: the same scheduling loop, with Ray actors as the worker slots.

Each actor holds one ``datagen.render.worker.TaskRunner`` (Blender inside the actor's
process) and renders one task per call. The job is shipped with absolute paths, and its
output root must be a folder every node sees at that path (a shared file system);
every node needs this package installed (``make setup``). An actor asks Ray for
``threads_per_worker`` CPUs (1 when that is 0, "all cores"), so size ``workers`` to the
cluster. With ``[executor] address`` empty a local Ray instance is started for the run.
"""

from __future__ import annotations

import os

from datagen.farm.executor import RunReport, run_tasks
from datagen.farm.job import JobSpec
from datagen.farm.tasks import RenderTask


class RenderActor:
    """Ray actor body: a loaded job, rendering the task indices it is given."""

    def __init__(self, job: JobSpec):
        from datagen.render.worker import TaskRunner

        self.runner = TaskRunner(job)

    def ready(self) -> dict:
        return {"status": "ready", "node": os.uname().nodename, "pid": os.getpid()}

    def run(self, index: int) -> dict:
        return self.runner.run(index)


class RayWorkerPool:
    def __init__(self, job: JobSpec, address: str):
        import ray

        self.owns_connection = not ray.is_initialized()
        if self.owns_connection:
            # Blender's log stays in Ray's worker logs instead of flooding this terminal.
            ray.init(address=address or None, log_to_driver=False, include_dashboard=False)
        self.ray = ray
        self.job = job
        cpus = job.executor.threads_per_worker or 1
        self.actor_class = ray.remote(num_cpus=cpus, max_restarts=0, max_task_retries=0)(RenderActor)
        self.actors: dict[int, object] = {}
        self.calls: dict[object, tuple[int, int]] = {}  # object ref -> (slot, generation)
        self.generation: dict[int, int] = {}
        self.errors: dict[int, str] = {}

    def start(self, slot: int) -> None:
        gen = self.generation[slot] = self.generation.get(slot, 0) + 1
        actor = self.actors[slot] = self.actor_class.remote(self.job)
        self.calls[actor.ready.remote()] = (slot, gen)

    def submit(self, slot: int, index: int) -> None:
        self.calls[self.actors[slot].run.remote(index)] = (slot, self.generation[slot])

    def next_event(self, timeout_s: float):
        if not self.calls:
            return None
        done, _ = self.ray.wait(list(self.calls), num_returns=1, timeout=timeout_s)
        if not done:
            return None
        slot, gen = self.calls.pop(done[0])
        try:
            record = self.ray.get(done[0])
        except self.ray.exceptions.RayError as exc:  # the actor died (crash, OOM kill, node lost)
            self.errors[slot] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
            record = None
        if gen != self.generation.get(slot):
            return None  # from an actor already replaced
        return slot, record

    def kill(self, slot: int) -> None:
        actor = self.actors.pop(slot, None)
        if actor is not None:
            self.ray.kill(actor, no_restart=True)
        self.generation[slot] = self.generation.get(slot, 0) + 1

    def describe(self, slot: int) -> str:
        return f"Ray actor: {self.errors.get(slot, 'see the Ray worker logs (/tmp/ray/session_latest/logs)')}"

    def close(self) -> None:
        for actor in self.actors.values():
            self.ray.kill(actor, no_restart=True)
        self.actors.clear()
        if self.owns_connection:
            self.ray.shutdown()


def run_ray(job: JobSpec, tasks: list[RenderTask], address: str = "", on_record=None) -> RunReport:
    """Render every task of ``tasks`` not yet done with ``[executor] workers`` Ray actors."""
    job = job.with_absolute_paths(os.getcwd())
    return run_tasks(job, tasks, RayWorkerPool(job, address), on_record)
