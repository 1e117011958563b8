"""The farm's scheduling loop (``datagen.farm.executor.run_tasks``) on an in-process worker pool.

``FakePool`` implements the ``WorkerPool`` protocol the local and Ray pools implement: slots
that start a worker (which reports ``{"status": "ready"}``), take one task index at a time and
report its record, or die (a ``None`` record); ``kill`` replaces a slot's worker and whatever
the old one still sends is dropped. Time is simulated: the loop's clock is the pool's, and
waiting for an event moves it to the next event or by the whole timeout, so a 30-minute task
timeout costs nothing. A worker that finishes a task writes the files a real one does
(``tests.fixtures.farm.write_finished_task``) before reporting it.
"""

from __future__ import annotations

import heapq
import itertools
import json
from types import SimpleNamespace

import pytest

from datagen.farm import executor
from datagen.farm.executor import STARTUP_TIMEOUT_S, WorkerStartError, job_status, run_tasks
from datagen.farm.job import JobSpec
from datagen.farm.tasks import RenderTask, job_folder
from datagen.render.rendered_task import DONE_NAME
from tests.fixtures.farm import farm_job, farm_tasks, write_finished_task

START = 100.0  # the fake clock's reading when a test begins


class FakeClock:
    def __init__(self, now: float = START):
        self.now = now

    def __call__(self) -> float:
        return self.now


class FakePool:
    """A ``WorkerPool`` whose workers follow a script.

    ``tries``: task index -> the outcome of each successive try, each one of ``"done"``,
    ``"fail"`` (a failed record), ``"die"`` (the worker dies mid-task), ``"hang"`` (it never
    answers) or ``"skipped"``; a task without a script is done. ``durations``: task index ->
    seconds a try takes (default 2). ``starts``: slot -> the outcome of each successive
    worker start, ``"ready"`` (default), ``"die"`` or ``"hang"``; a worker takes
    ``startup_s`` to get ready.
    """

    def __init__(
        self,
        job: JobSpec,
        tasks: list[RenderTask],
        clock: FakeClock,
        tries: dict[int, list[str]] | None = None,
        durations: dict[int, float] | None = None,
        starts: dict[int, list[str]] | None = None,
        startup_s: float = 5.0,
    ):
        self.job, self.clock, self.startup_s = job, clock, startup_s
        self.tasks = {t.index: t for t in tasks}
        self.tries = {k: list(v) for k, v in (tries or {}).items()}
        self.durations = durations or {}
        self.starts = {k: list(v) for k, v in (starts or {}).items()}
        self.generation: dict[int, int] = {}
        self.queue: list = []  # (due, seq, slot, generation, record, task that record finishes)
        self.seq = itertools.count()
        self.started: list[int] = []  # slot of every worker started, in order
        self.submitted: list[tuple[int, int]] = []  # (slot, task index), in order
        self.killed: list[tuple[int, float]] = []  # (slot, time)
        self.closed = False

    def _at(self, delay: float, slot: int, record: dict | None, task: RenderTask | None = None) -> None:
        heapq.heappush(self.queue, (self.clock.now + delay, next(self.seq), slot, self.generation[slot], record, task))

    def start(self, slot: int) -> None:
        self.generation[slot] = self.generation.get(slot, 0) + 1
        self.started.append(slot)
        outcome = self.starts.get(slot, []).pop(0) if self.starts.get(slot) else "ready"
        if outcome == "ready":
            self._at(self.startup_s, slot, {"status": "ready"})
        elif outcome == "die":
            self._at(self.startup_s, slot, None)

    def submit(self, slot: int, index: int) -> None:
        self.submitted.append((slot, index))
        task = self.tasks[index]
        outcome = self.tries.get(index, []).pop(0) if self.tries.get(index) else "done"
        seconds = self.durations.get(index, 2.0)
        record = {"task_id": task.task_id, "index": index, "seconds": seconds, "rss_mb": 100.0}
        if outcome in ("done", "skipped"):
            self._at(seconds, slot, {**record, "status": outcome}, task if outcome == "done" else None)
        elif outcome == "fail":
            tried = sum(1 for _, i in self.submitted if i == index)
            self._at(seconds, slot, {**record, "status": "failed", "error": f"RuntimeError: try {tried} broke"})
        elif outcome == "die":
            self._at(seconds, slot, None)
        else:
            assert outcome == "hang", outcome

    def next_event(self, timeout_s: float):
        assert timeout_s > 0
        while self.queue and self.queue[0][0] <= self.clock.now + timeout_s:
            due, _, slot, gen, record, task = heapq.heappop(self.queue)
            if gen != self.generation[slot]:
                continue  # from a worker already replaced
            self.clock.now = max(self.clock.now, due)
            if task is not None:
                write_finished_task(self.job, task, record["seconds"])
            return slot, record
        self.clock.now += timeout_s
        return None

    def kill(self, slot: int) -> None:
        self.killed.append((slot, self.clock.now))
        self.generation[slot] += 1

    def describe(self, slot: int) -> str:
        return f"fake worker {slot}"

    def close(self) -> None:
        self.closed = True


@pytest.fixture
def clock(monkeypatch) -> FakeClock:
    """The scheduler's clock (its deadlines and its elapsed seconds) is the fake pool's."""
    clock = FakeClock()
    monkeypatch.setattr(executor, "time", SimpleNamespace(monotonic=clock, perf_counter=clock))
    return clock


def run(job: JobSpec, tasks: list[RenderTask], clock: FakeClock, **script):
    pool = FakePool(job, tasks, clock, **script)
    seen: list[dict] = []
    report = run_tasks(job, tasks, pool, on_record=seen.append)
    return report, pool, seen


def ids(tasks: list[RenderTask], *indices: int) -> list[str]:
    return [tasks[i].task_id for i in indices]


def failures_file(job: JobSpec) -> dict:
    return json.loads((job_folder(job) / "failures.json").read_text())


def test_tasks_are_handed_out_in_the_planned_order_and_each_is_recorded_once(tmp_path, clock):
    job = farm_job(tmp_path, clips=5)
    tasks = farm_tasks(job)
    report, pool, seen = run(job, tasks, clock)
    assert pool.started == [0] and [i for _, i in pool.submitted] == [0, 1, 2, 3, 4]
    assert report.done == ids(tasks, 0, 1, 2, 3, 4) and report.skipped == [] and report.failed == {}
    assert report.retried == {}
    assert [r["task_id"] for r in report.records] == report.done and seen == report.records
    assert report.seconds == 5.0 + 5 * 2.0  # one worker's startup, then five 2-second tasks back to back
    assert pool.closed and failures_file(job) == {}
    assert all((job_folder(job) / t.task_id / DONE_NAME).is_file() for t in tasks)
    status = job_status(job, tasks)
    assert (status["done"], status["failed"], status["pending"], status["frames_done"]) == (5, 0, 0, 20)


def test_a_free_worker_takes_the_next_task_so_a_fast_worker_takes_more(tmp_path, clock):
    job = farm_job(tmp_path, clips=6, workers=2)
    tasks = farm_tasks(job)
    report, pool, _ = run(job, tasks, clock, durations={0: 7.0})
    assert pool.started == [0, 1]
    assert [i for _, i in pool.submitted] == [0, 1, 2, 3, 4, 5]  # the planned order, whichever slot is free
    # Slot 1 renders tasks 1-4 (2 s each) while slot 0 renders task 0 (7 s), then takes task 5.
    assert pool.submitted == [(0, 0), (1, 1), (1, 2), (1, 3), (1, 4), (0, 5)]
    # Records in the order the tasks finished, each naming its own task.
    assert [r["index"] for r in report.records] == [1, 2, 3, 0, 4, 5]
    assert all(r["task_id"] == tasks[r["index"]].task_id for r in report.records)
    assert report.done == ids(tasks, 1, 2, 3, 0, 4, 5) and report.seconds == 5.0 + 7.0 + 2.0


def test_more_workers_than_tasks_starts_one_worker_per_task(tmp_path, clock):
    job = farm_job(tmp_path, clips=2, workers=8)
    report, pool, _ = run(job, farm_tasks(job), clock)
    assert sorted(pool.started) == [0, 1] and len(report.done) == 2


def test_a_task_that_fails_once_is_retried_and_reported_in_retried(tmp_path, clock):
    job = farm_job(tmp_path, clips=4, attempts=2)
    tasks = farm_tasks(job)
    report, pool, seen = run(job, tasks, clock, tries={1: ["fail", "done"]})
    assert [i for _, i in pool.submitted] == [0, 1, 2, 3, 1]  # the retry goes to the back of the queue
    assert report.done == ids(tasks, 0, 2, 3, 1) and report.failed == {}
    assert report.retried == {tasks[1].task_id: ["RuntimeError: try 1 broke; fake worker 0"]}
    assert [r["status"] for r in report.records] == ["done", "failed", "done", "done", "done"]
    assert [r["index"] for r in seen] == [0, 2, 3, 1]  # a try that is retried is not a finished task
    assert pool.started == [0] and failures_file(job) == {}


def test_a_task_that_always_fails_is_failed_after_the_configured_attempts_and_the_others_finish(tmp_path, clock):
    job = farm_job(tmp_path, clips=4, attempts=3)
    tasks = farm_tasks(job)
    report, pool, seen = run(job, tasks, clock, tries={2: ["fail"] * 5})
    assert [i for _, i in pool.submitted].count(2) == 3
    assert report.done == ids(tasks, 0, 1, 3)
    assert report.failed == {tasks[2].task_id: "RuntimeError: try 3 broke; fake worker 0"}
    assert report.retried[tasks[2].task_id] == [
        "RuntimeError: try 1 broke; fake worker 0",
        "RuntimeError: try 2 broke; fake worker 0",
    ]
    assert [(r["index"], r["status"]) for r in seen] == [(0, "done"), (1, "done"), (3, "done"), (2, "failed")]
    assert failures_file(job) == report.failed and not (job_folder(job) / tasks[2].task_id).exists()
    status = job_status(job, tasks)
    assert (status["done"], status["failed"], status["pending"]) == (3, 1, 0)

    # Run again with the cause gone: only the failed task is rendered, and failures.json empties.
    again, pool, _ = run(job, tasks, clock)
    assert [i for _, i in pool.submitted] == [2] and again.done == ids(tasks, 2)
    assert again.skipped == ids(tasks, 0, 1, 3) and failures_file(job) == {}


def test_one_attempt_means_no_retry(tmp_path, clock):
    job = farm_job(tmp_path, clips=2, attempts=1)
    tasks = farm_tasks(job)
    report, pool, _ = run(job, tasks, clock, tries={0: ["fail", "done"]})
    assert [i for _, i in pool.submitted] == [0, 1] and report.retried == {}
    assert list(report.failed) == ids(tasks, 0) and report.done == ids(tasks, 1)


def test_a_task_past_its_timeout_is_killed_and_retried_on_a_fresh_worker(tmp_path, clock):
    job = farm_job(tmp_path, clips=3, attempts=2, task_timeout_s=60.0)
    tasks = farm_tasks(job)
    report, pool, _ = run(job, tasks, clock, tries={1: ["hang", "done"]})
    # Task 1 is handed out once task 0 is done (5 s startup + 2 s) and killed 60 s later.
    assert pool.killed == [(0, START + 5.0 + 2.0 + 60.0)]
    assert pool.started == [0, 0] and [i for _, i in pool.submitted] == [0, 1, 2, 1]
    assert report.retried == {tasks[1].task_id: ["timed out after 60 s while rendering it; fake worker 0"]}
    assert report.done == ids(tasks, 0, 2, 1) and report.failed == {}


def test_a_task_that_keeps_timing_out_fails_while_the_other_worker_goes_on(tmp_path, clock):
    job = farm_job(tmp_path, clips=5, workers=2, attempts=2, task_timeout_s=30.0)
    tasks = farm_tasks(job)
    # Task 0 takes 45 s: each try is killed at 30 s, and the record its killed worker would
    # have sent at 45 s never counts (it would land while the retry is running).
    report, pool, seen = run(job, tasks, clock, durations={0: 45.0})
    assert report.failed == {tasks[0].task_id: "timed out after 30 s while rendering it; fake worker 0"}
    assert report.retried == {tasks[0].task_id: ["timed out after 30 s while rendering it; fake worker 0"]}
    assert report.done == ids(tasks, 1, 2, 3, 4) and [r["index"] for r in seen] == [1, 2, 3, 4]
    assert [s for s, i in pool.submitted if i != 0] == [1, 1, 1, 1]  # slot 1 rendered the rest meanwhile
    # Killed 30 s after each hand-out: 5 s startup + 30 s, then a fresh worker's 5 s startup + 30 s.
    assert pool.killed == [(0, START + 35.0), (0, START + 70.0)] and pool.started == [0, 1, 0]
    assert report.seconds == 70.0 and not (job_folder(job) / tasks[0].task_id).exists()


def test_a_worker_that_dies_mid_task_is_replaced_and_its_task_retried(tmp_path, clock):
    job = farm_job(tmp_path, clips=3, attempts=2)
    tasks = farm_tasks(job)
    report, pool, _ = run(job, tasks, clock, tries={0: ["die", "done"]})
    assert pool.started == [0, 0] and pool.killed == []
    assert report.retried == {tasks[0].task_id: ["the worker died while rendering it; fake worker 0"]}
    assert [i for _, i in pool.submitted] == [0, 1, 2, 0] and report.done == ids(tasks, 1, 2, 0)
    assert report.failed == {} and all((job_folder(job) / t.task_id / DONE_NAME).is_file() for t in tasks)


def test_a_worker_dying_on_the_last_try_fails_the_task_without_starting_another_worker(tmp_path, clock):
    job = farm_job(tmp_path, clips=1, attempts=1)
    tasks = farm_tasks(job)
    report, pool, seen = run(job, tasks, clock, tries={0: ["die"]})
    assert pool.started == [0] and report.done == [] and seen == []
    assert report.failed == {tasks[0].task_id: "the worker died while rendering it; fake worker 0"}


def test_a_worker_that_dies_before_its_first_task_is_restarted_then_given_up_on(tmp_path, clock):
    job = farm_job(tmp_path / "a", clips=2, attempts=2)
    tasks = farm_tasks(job)
    report, pool, _ = run(job, tasks, clock, starts={0: ["die"]})
    assert pool.started == [0, 0] and report.done == ids(tasks, 0, 1) and report.retried == {}

    job = farm_job(tmp_path / "b", clips=2, attempts=2)
    with pytest.raises(WorkerStartError, match="worker 0 the worker died before taking a task, 2 times; fake worker 0"):
        run(job, farm_tasks(job), clock, starts={0: ["die", "die"]})

    job = farm_job(tmp_path / "c", clips=2, attempts=2)
    pool = FakePool(job, farm_tasks(job), clock, starts={0: ["hang", "hang"]})
    start = clock.now
    with pytest.raises(WorkerStartError, match=f"did not start within {STARTUP_TIMEOUT_S:g} s before taking a task, 2"):
        run_tasks(job, farm_tasks(job), pool)
    assert pool.closed and pool.killed == [(0, start + STARTUP_TIMEOUT_S), (0, start + 2 * STARTUP_TIMEOUT_S)]


def test_finished_tasks_are_skipped_and_left_as_they_are(tmp_path, clock):
    job = farm_job(tmp_path, clips=4)
    tasks = farm_tasks(job)
    kept = {i: write_finished_task(job, tasks[i], seconds=7.0) for i in (0, 2)}
    before = {i: (folder / DONE_NAME).stat().st_mtime_ns for i, folder in kept.items()}
    # A folder without done.json is an unfinished task: it is rendered again.
    (job_folder(job) / tasks[1].task_id).mkdir()
    report, pool, _ = run(job, tasks, clock)
    assert report.skipped == ids(tasks, 0, 2) and report.done == ids(tasks, 1, 3)
    assert [i for _, i in pool.submitted] == [1, 3]
    assert {i: (folder / DONE_NAME).stat().st_mtime_ns for i, folder in kept.items()} == before

    again, pool, _ = run(job, tasks, clock)
    assert pool.started == [] and pool.closed and again.skipped == ids(tasks, 0, 1, 2, 3) and again.done == []


def test_a_job_grown_by_a_clip_renders_only_the_new_task(tmp_path, clock):
    job = farm_job(tmp_path, clips=2)
    run(job, farm_tasks(job), clock)
    grown = farm_job(tmp_path, clips=3, workers=2)  # more clips and other executor settings: the same job
    tasks = farm_tasks(grown)
    report, pool, _ = run(grown, tasks, clock)
    assert report.skipped == ids(tasks, 0, 1) and [i for _, i in pool.submitted] == [2]


def test_tasks_rendered_from_a_different_job_are_refused_before_any_worker_starts(tmp_path, clock):
    from dataclasses import replace

    job = farm_job(tmp_path, clips=2)
    tasks = farm_tasks(job)
    write_finished_task(job, tasks[0], rendered_from=replace(job, seed=job.seed + 1))
    pool = FakePool(job, tasks, clock)
    with pytest.raises(ValueError, match=r"rendered from a different job \(seed differs: 1 then, 0 now\)"):
        run_tasks(job, tasks, pool)
    assert pool.started == []


def test_a_worker_reporting_a_task_already_done_counts_it_as_skipped(tmp_path, clock):
    job = farm_job(tmp_path, clips=2)
    tasks = farm_tasks(job)
    report, _, seen = run(job, tasks, clock, tries={1: ["skipped"]})
    assert report.done == ids(tasks, 0) and report.skipped == ids(tasks, 1)
    assert [r["status"] for r in seen] == ["done", "skipped"]
