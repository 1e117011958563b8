"""The estimate stage on the farm's executors: MediaPipe in persistent workers.

A pool runs ``datagen.estimate.estimate_run.estimate_task_to_pending`` on finished renders:
``local``, in worker processes on this machine (as many as the cores allow: MediaPipe runs
a frame on about one core); ``ray``, in Ray actors on a cluster whose nodes see the render
output root and the shards folder. Each worker loads its estimator on its first task and
keeps it: a render's K estimates, and the next render's, reuse it.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from collections.abc import Iterator


def _estimate(task_folder: str, pending_dir: str, request) -> dict:
    from datagen.estimate.estimate_run import estimate_task_to_pending

    return estimate_task_to_pending(task_folder, pending_dir, request)


def _failure(task_folder: str, exc: BaseException) -> dict:
    """A worker that died or raised: its task is recorded as failed, the rest go on."""
    return {"task_id": os.path.basename(task_folder), "failed": f"estimate worker: {type(exc).__name__}: {exc}"}


class LocalEstimatePool:
    """``workers`` spawned processes (not forked: MediaPipe and Blender threads do not survive a fork)."""

    def __init__(self, workers: int):
        context = multiprocessing.get_context("spawn")
        self.executor = concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context)
        self.futures: dict[concurrent.futures.Future, str] = {}

    def submit(self, task_folder: str, pending_dir: str, request) -> None:
        self.futures[self.executor.submit(_estimate, task_folder, pending_dir, request)] = task_folder

    @property
    def outstanding(self) -> int:
        return len(self.futures)

    def finished(self, timeout_s: float) -> Iterator[dict]:
        """The outcomes of tasks done by now (waiting up to ``timeout_s`` for the first)."""
        if not self.futures:
            return
        done, _ = concurrent.futures.wait(self.futures, timeout=timeout_s, return_when="FIRST_COMPLETED")
        for future in done:
            task_folder = self.futures.pop(future)
            try:
                yield future.result()
            except Exception as exc:  # the process died (BrokenProcessPool) or the code raised
                yield _failure(task_folder, exc)

    def close(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


class EstimateActor:
    """Ray actor body: one estimator, estimating the renders it is given."""

    def run(self, task_folder: str, pending_dir: str, request) -> dict:
        import ray

        outcome = _estimate(task_folder, pending_dir, request)
        outcome["worker"] = f"ray actor {ray.get_runtime_context().get_actor_id()[:12]}"
        return outcome


class RayEstimatePool:
    """``workers`` Ray actors of one CPU each, fed round robin."""

    def __init__(self, workers: int, address: str = ""):
        import ray

        self.ray = ray
        self.owns_connection = not ray.is_initialized()
        if self.owns_connection:
            ray.init(address=address or None, log_to_driver=False, include_dashboard=False)
        actor_class = ray.remote(num_cpus=1, max_restarts=1, max_task_retries=0)(EstimateActor)
        self.actors = [actor_class.remote() for _ in range(workers)]
        self.calls: dict[object, str] = {}
        self.next_actor = 0

    def submit(self, task_folder: str, pending_dir: str, request) -> None:
        actor = self.actors[self.next_actor % len(self.actors)]
        self.next_actor += 1
        self.calls[actor.run.remote(task_folder, pending_dir, request)] = task_folder

    @property
    def outstanding(self) -> int:
        return len(self.calls)

    def finished(self, timeout_s: float) -> Iterator[dict]:
        if not self.calls:
            return
        done, _ = self.ray.wait(list(self.calls), num_returns=1, timeout=timeout_s)
        more, _ = self.ray.wait(list(self.calls), num_returns=len(self.calls), timeout=0)
        for ref in dict.fromkeys([*done, *more]):
            task_folder = self.calls.pop(ref)
            try:
                yield self.ray.get(ref)
            except Exception as exc:  # the actor died (RayActorError) or the code raised (RayTaskError)
                yield _failure(task_folder, exc)

    def close(self) -> None:
        for actor in self.actors:
            self.ray.kill(actor)
        if self.owns_connection:
            self.ray.shutdown()


def make_estimate_pool(executor: str, workers: int, address: str = ""):
    """A pool of ``workers`` estimate workers on the ``local`` machine or a ``ray`` cluster."""
    if executor == "ray":
        return RayEstimatePool(workers, address)
    return LocalEstimatePool(workers)
