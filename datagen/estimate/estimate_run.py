"""``datagen estimate``: every finished render task not yet estimated becomes a paired clip.

SHARDS_DIR holds::

    manifest.json          which task is in which shard, and tasks that could not be paired
    shard-000000.h5 ...    schema v1 pairs, up to ``clips_per_shard`` clips each, immutable
    .pending/<task>.h5     a task's pairs estimated but not yet gathered into a shard
    .pending/<task>@<fps>.h5   its pairs at another frame rate (dropped-frame variants)

A task makes K pairs (``[estimate] variants`` of its job, or ``--variants``): the estimate
on its frames and on K-1 image-space variants. They are written to ``.pending/`` as soon as
the task is estimated (atomically; the file at the task's own rate last, as the mark that
the task is done), so a killed run loses at most the task in progress. Pending pairs are
gathered into a numbered shard, one frame rate per shard, once there are
``clips_per_shard`` of them and at the end of a run: the shard renamed into place, then
the manifest rewritten, then the pending files removed. A shard on disk that the manifest
does not list (a run killed between those steps) is adopted on the next run, never
rewritten.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from datagen.atomic_file import write_text_atomic
from datagen.render.rendered_task import DONE_NAME, TASK_FORMAT, load_rendered_task

if TYPE_CHECKING:
    from datagen.farm.job import EstimateSettings

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "mocap-refinery/shard-manifest"
SHARD_PATTERN = "shard-{:06d}.h5"


def find_rendered_tasks(output_root: str | Path) -> list[Path]:
    """Finished task folders under a render output root (``<root>/<job>/<task>/``), a job folder, or one task."""
    root = Path(output_root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: no such folder (the render job's output root)")
    found = []
    for done in sorted([*root.glob(DONE_NAME), *root.glob(f"*/{DONE_NAME}"), *root.glob(f"*/*/{DONE_NAME}")]):
        info = done.parent / "task.json"
        if info.is_file() and not done.parent.name.startswith("."):
            try:
                if json.loads(info.read_text()).get("format") == TASK_FORMAT:
                    found.append(done.parent)
            except (json.JSONDecodeError, OSError):
                continue
    return found


@dataclass
class Manifest:
    shards: dict[str, list[str]] = field(default_factory=dict)  # shard file name -> task ids
    failed: dict[str, str] = field(default_factory=dict)  # task id -> why it has no pair

    @property
    def tasks(self) -> set[str]:
        return {t for ids in self.shards.values() for t in ids}

    @classmethod
    def load(cls, folder: Path) -> Manifest:
        path = folder / MANIFEST_NAME
        if not path.is_file():
            return cls()
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc}); move it aside to rebuild it from the shards") from None
        if data.get("format") != MANIFEST_FORMAT:
            raise ValueError(f"{path}: format {data.get('format')!r}, expected {MANIFEST_FORMAT!r}")
        return cls(dict(data.get("shards", {})), dict(data.get("failed", {})))

    def save(self, folder: Path) -> None:
        data = {"format": MANIFEST_FORMAT, "version": 1, "shards": self.shards, "failed": self.failed}
        text = json.dumps(data, indent=1, sort_keys=True) + "\n"
        path = folder / MANIFEST_NAME
        if path.is_file() and path.read_text() == text:  # unchanged: keep its time, so `make calibrate` is not redone
            return
        write_text_atomic(path, text)


@dataclass
class EstimateReport:
    estimated: list[str] = field(default_factory=list)
    already: int = 0
    failed: dict[str, str] = field(default_factory=dict)
    new_shards: list[str] = field(default_factory=list)
    timings: list[dict] = field(default_factory=list)
    wall_s: float = 0.0  # from the stage's start to its finish (with rendering, the whole run)
    workers: set[str] = field(default_factory=set)  # where the tasks ran

    def summary(self) -> dict:
        """JSON-ready: renders estimated, pairs and pair-frames made, detection, per-stage speed."""
        total = lambda key: sum(t[key] for t in self.timings)  # noqa: E731
        frames, estimate_s, fit_s, vary_s = total("frames"), total("estimate_s"), total("fit_s"), total("vary_s")
        return {
            "estimated": len(self.estimated),
            "pairs": sum(len(t["variants"]) for t in self.timings),
            "pair_frames": sum(v["frames"] for t in self.timings for v in t["variants"]),
            "undetected_variants": sum(len(t.get("undetected_variants", ())) for t in self.timings),
            "already_estimated": self.already,
            "failed": self.failed,
            "new_shards": self.new_shards,
            "frames": frames,
            "detected_frames": total("detected"),
            "estimator_frames_per_s": frames / estimate_s if estimate_s else None,
            "fit_frames_per_s": frames / fit_s if fit_s else None,
            "variant_frames_per_s": frames / vary_s if vary_s else None,
            "workers": sorted(self.workers),
            "wall_s": round(self.wall_s, 1),
            "pairs_per_hour": self._per_hour(sum(len(t["variants"]) for t in self.timings)),
            "pair_frames_per_hour": self._per_hour(sum(v["frames"] for t in self.timings for v in t["variants"])),
        }

    def _per_hour(self, count: int) -> float | None:
        return round(3600.0 * count / self.wall_s, 1) if self.wall_s > 0 else None

    def describe(self, shards_dir) -> str:
        """The summary in a few lines for people."""
        s = self.summary()
        lines = [
            f"{s['estimated']} renders estimated into {s['pairs']} pairs ({s['detected_frames']}/{s['frames']} "
            f"frames detected), {self.already} already in {shards_dir}, {len(self.failed)} failed; "
            f"new shards: {', '.join(self.new_shards) or 'none'}"
        ]
        if s["estimator_frames_per_s"]:
            lines.append(
                f"estimator {s['estimator_frames_per_s']:.1f} frames/s, fit {s['fit_frames_per_s']:.0f} frames/s "
                "(per worker)"
            )
        if s["pair_frames_per_hour"]:
            lines.append(
                f"{s['pair_frames']} pair-frames in {s['wall_s']:.0f} s: {s['pairs_per_hour']:.0f} pairs, "
                f"{s['pair_frames_per_hour']:.0f} pair-frames per hour"
            )
        lines += [f"  failed {task_id}: {why}" for task_id, why in self.failed.items()]
        return "\n".join(lines)


def _shard_task_ids(path: Path) -> list[str]:
    """The render tasks whose pairs a shard holds."""
    from datagen.estimate.rendered_pair import task_id_of_clip
    from datagen.shards.reader import ShardReader

    with ShardReader(path) as reader:
        return sorted({task_id_of_clip(clip_id) for clip_id in reader.clip_ids})


def _pending_task_id(path: Path) -> str:
    """``<task>.h5`` or ``<task>@<fps>.h5`` -> the task id."""
    return path.stem.split("@", 1)[0]


def _pending_groups(pending_dir: Path, finished: set[str]) -> dict[float, list[tuple[Path, int]]]:
    """Pending files of ``finished`` tasks by frame rate: (path, number of clips) in name order."""
    from datagen.shards.reader import ShardReader

    groups: dict[float, list[tuple[Path, int]]] = {}
    for path in sorted(pending_dir.glob("*.h5")):
        if _pending_task_id(path) not in finished:
            continue
        with ShardReader(path, check=False) as reader:
            groups.setdefault(reader.header.fps, []).append((path, reader.header.num_clips))
    return groups


def _gather(folder: Path, manifest: Manifest, pending: list[Path], settings: dict) -> str:
    """Write the clips of ``pending`` shards (one frame rate) into the next numbered shard; its name."""
    from datagen.shards.reader import read_shard
    from datagen.shards.writer import ShardWriter

    index = 0
    while SHARD_PATTERN.format(index) in manifest.shards or (folder / SHARD_PATTERN.format(index)).exists():
        index += 1
    name = SHARD_PATTERN.format(index)
    clips, fps, jobs = [], None, {}
    for path in pending:
        header, read = read_shard(path)
        fps = header.fps if fps is None else fps
        if header.fps != fps:
            raise ValueError(f"{path}: {header.fps} fps, the other clips of {name} have {fps}")
        jobs.update(header.job.get("render_jobs", {}))
        clips += read
    with ShardWriter(folder / name, fps=fps, job={"estimate": settings, "render_jobs": jobs}) as writer:
        for clip in clips:
            writer.add_clip(clip)
    manifest.shards[name] = sorted({_pending_task_id(p) for p in pending})
    manifest.save(folder)
    for path in pending:
        path.unlink(missing_ok=True)
    return name


def _gather_ready(
    folder: Path, manifest: Manifest, settings: dict, clips_per_shard: int, final: bool, finished: set[str]
) -> list[str]:
    """Gather the pending clips of ``finished`` tasks into shards of ``clips_per_shard`` (and,
    when ``final``, the rest): never a file of a task a worker is still writing."""
    made = []
    for group in _pending_groups(folder / ".pending", finished).values():
        batch, count = [], 0
        for path, clips in group:
            batch.append(path)
            count += clips
            if count >= clips_per_shard:
                made.append(_gather(folder, manifest, batch, settings))
                batch, count = [], 0
        if batch and final:
            made.append(_gather(folder, manifest, batch, settings))
    return made


def _write_pending(pending_dir: Path, task, clips: list) -> None:
    """The task's pairs, one file per frame rate; the one at the task's own rate last (the done mark)."""
    from datagen.shards.writer import ShardWriter

    own_fps = float(task.info["fps"])
    by_fps: dict[float, list] = {}
    for clip, fps in clips:
        by_fps.setdefault(fps, []).append(clip)
    job = {"render_jobs": {task.info["job"]["name"]: task.info["job"]}}
    for fps in sorted(by_fps, key=lambda f: f == own_fps):
        name = f"{task.task_id}.h5" if fps == own_fps else f"{task.task_id}@{fps:g}.h5"
        with ShardWriter(pending_dir / name, fps=fps, job=job) as writer:
            for clip in by_fps[fps]:
                writer.add_clip(clip)


@dataclass(frozen=True)
class EstimateRequest:
    """What a worker needs to estimate one render: overrides of the task's ``[estimate]`` table."""

    estimator_name: str = "mediapipe"
    gravity: str = "level"
    variants: int | None = None
    variant_kinds: tuple[str, ...] | None = None
    ops_per_variant: int | None = None

    def settings_for(self, task) -> EstimateSettings:
        """The task's recorded ``[estimate]`` table with this request's overrides."""
        from datagen.farm.job import check_estimate_settings, estimate_settings_from_dict

        where = f"{task.folder / 'task.json'} [job] estimate"
        settings = estimate_settings_from_dict(task.info["job"].get("estimate"), where)
        overrides = {
            k: v for k in ("variants", "variant_kinds", "ops_per_variant") if (v := getattr(self, k)) is not None
        }
        if "variant_kinds" in overrides and "variant_weights" not in overrides:
            overrides["variant_weights"] = ()  # the job's weights were for its own kinds
        if overrides:
            settings = replace(settings, **overrides)
            check_estimate_settings("the command line", settings)
        return settings


_ESTIMATORS: dict[str, object] = {}  # one estimator per worker process, loaded on its first task


def estimate_task_to_pending(task_folder: str, pending_dir: str, request: EstimateRequest) -> dict:
    """Estimate one finished render into ``pending_dir``: what a worker process or actor runs.

    Returns ``{"task_id", "timing"}``, or ``{"task_id", "failed": why}`` for a task that cannot
    be paired (no detection, a missing or corrupt frame): recorded, the other tasks go on.
    """
    from datagen.estimate.mediapipe_pose import make_estimator
    from datagen.estimate.rendered_pair import estimate_rendered_task, task_variants

    folder = Path(task_folder)
    worker = f"process {os.getpid()} on {os.uname().nodename}"
    try:
        task = load_rendered_task(folder)
        if request.estimator_name not in _ESTIMATORS:
            _ESTIMATORS[request.estimator_name] = make_estimator(request.estimator_name)
        estimator = _ESTIMATORS[request.estimator_name]
        variants = task_variants(task, request.settings_for(task))
        clips, timing = estimate_rendered_task(task, estimator, request.gravity, variants)
        _write_pending(Path(pending_dir), task, [(c, v["fps"]) for c, v in zip(clips, timing["variants"])])
    except (ValueError, OSError) as exc:  # a task folder is named by its task id
        return {"task_id": folder.name, "failed": str(exc), "worker": worker}
    return {"task_id": task.task_id, "timing": timing, "worker": worker}


class EstimateStage:
    """The estimate stage over a shards folder: renders go in, K pairs each come out.

    ``add`` hands a finished render to a worker (``workers`` MediaPipe processes on this
    machine, or Ray actors with ``executor="ray"``; ``workers=0`` estimates in this process),
    ``poll`` records what workers finished and gathers full shards, ``finish`` waits for
    the rest and gathers what is left. ``datagen estimate`` adds every finished render of an
    output root; ``datagen render run --estimate`` adds each render as it finishes, so the
    estimate of task N runs while task N+1 renders.
    """

    def __init__(
        self,
        shards_dir: str | Path,
        request: EstimateRequest = EstimateRequest(),
        clips_per_shard: int = 64,
        workers: int = 0,
        executor: str = "local",
        address: str = "",
        on_task: Callable[[str, dict], None] | None = None,
        description: dict | None = None,
    ):
        from datagen.estimate.ground_frame import GRAVITY_CHOICES
        from datagen.estimate.mediapipe_pose import ESTIMATORS
        from datagen.farm.job import MAX_VARIANTS

        if request.gravity not in GRAVITY_CHOICES:
            raise ValueError(f"--gravity {request.gravity!r}: allowed {', '.join(GRAVITY_CHOICES)}")
        if request.estimator_name not in ESTIMATORS:
            raise ValueError(f"--estimator {request.estimator_name!r}: allowed {', '.join(ESTIMATORS)}")
        if not 1 <= clips_per_shard <= 100_000:
            raise ValueError(f"--clips-per-shard {clips_per_shard}: allowed 1 to 100000")
        if request.variants is not None and not 1 <= request.variants <= MAX_VARIANTS:
            raise ValueError(f"--variants {request.variants}: allowed 1 to {MAX_VARIANTS}")
        if not 0 <= workers <= 1024:
            raise ValueError(f"--estimate-workers {workers}: allowed 0 (this process) to 1024")
        if executor not in ("local", "ray"):
            raise ValueError(f"estimate executor {executor!r}: allowed local, ray")
        self.folder = Path(shards_dir)
        self.request, self.clips_per_shard = request, clips_per_shard
        self.workers, self.executor, self.address = workers, executor, address
        self.on_task = on_task
        self.settings = {"estimator": request.estimator_name, "gravity": request.gravity} | (description or {})
        self.settings |= {k: v for k, v in asdict(request).items() if k not in ("estimator_name", "gravity") and v}
        self.folder.mkdir(parents=True, exist_ok=True)
        self.pending_dir = self.folder / ".pending"
        self.pending_dir.mkdir(exist_ok=True)
        self.manifest = Manifest.load(self.folder)
        for path in sorted(self.folder.glob("shard-*.h5")):  # complete shards a killed run did not record
            if path.name not in self.manifest.shards:
                self.manifest.shards[path.name] = _shard_task_ids(path)
                self.manifest.save(self.folder)
        done_ids = self.manifest.tasks
        self.finished: set[str] = set()  # tasks whose pending pairs are complete: these may be gathered
        for path in self.pending_dir.glob("*.h5"):
            task_id = _pending_task_id(path)
            if task_id in done_ids and "@" not in path.stem:
                path.unlink()  # gathered, the run killed before removing it (other-rate files wait to be gathered)
            elif (self.pending_dir / f"{task_id}.h5").is_file() or task_id in done_ids:
                self.finished.add(task_id)
            else:
                path.unlink()  # a task killed between its files: estimated again
        self.report = EstimateReport()
        self.started = time.perf_counter()
        self.submitted: set[str] = set()
        self.pool = None

    def is_done(self, task_id: str) -> bool:
        return task_id in self.manifest.tasks or task_id in self.finished

    def add(self, task_folder: str | Path) -> bool:
        """Hand one finished render to a worker; False when it is already estimated (or handed)."""
        task_folder = Path(task_folder)
        task_id = json.loads((task_folder / "task.json").read_text())["task"]["task_id"]
        if task_id in self.submitted or self.is_done(task_id):
            self.report.already += task_id in self.manifest.tasks
            return False
        self.submitted.add(task_id)
        if self.workers == 0:
            self._record(estimate_task_to_pending(str(task_folder), str(self.pending_dir), self.request))
            return True
        if self.pool is None:
            from datagen.farm.estimate_pool import make_estimate_pool

            self.pool = make_estimate_pool(self.executor, self.workers, self.address)
        self.pool.submit(str(task_folder), str(self.pending_dir), self.request)
        return True

    def poll(self, timeout_s: float = 0.0) -> None:
        """Record the workers' finished tasks (waiting up to ``timeout_s`` for one) and gather full shards."""
        if self.pool is not None:
            for outcome in self.pool.finished(timeout_s):
                self._record(outcome)

    @property
    def outstanding(self) -> int:
        return self.pool.outstanding if self.pool is not None else 0

    def _record(self, outcome: dict) -> None:
        task_id = outcome["task_id"]
        if "worker" in outcome:
            self.report.workers.add(outcome["worker"])
        if "failed" in outcome:
            self.manifest.failed[task_id] = outcome["failed"]
            self.report.failed[task_id] = outcome["failed"]
            self.manifest.save(self.folder)
        else:
            self.manifest.failed.pop(task_id, None)
            self.finished.add(task_id)
            self.report.estimated.append(task_id)
            self.report.timings.append(outcome["timing"])
        if self.on_task:
            self.on_task(task_id, outcome.get("timing", {"failed": outcome.get("failed")}))
        self.report.new_shards += self._gather(final=False)

    def _gather(self, final: bool) -> list[str]:
        return _gather_ready(self.folder, self.manifest, self.settings, self.clips_per_shard, final, self.finished)

    def finish(self) -> EstimateReport:
        """Wait for every task handed out, gather the rest into shards, stop the workers."""
        try:
            while self.outstanding:
                self.poll(timeout_s=1.0)
        finally:
            if self.pool is not None:
                self.pool.close()
                self.pool = None
        self.report.new_shards += self._gather(final=True)
        self.manifest.save(self.folder)
        self.report.wall_s = time.perf_counter() - self.started
        return self.report


def run_estimate(
    output_root: str | Path,
    shards_dir: str | Path,
    estimator_name: str = "mediapipe",
    gravity: str = "level",
    clips_per_shard: int = 64,
    on_task: Callable[[str, dict], None] | None = None,
    on_start: Callable[[int], None] | None = None,
    variants: int | None = None,
    variant_kinds: tuple[str, ...] | None = None,
    ops_per_variant: int | None = None,
    workers: int | None = None,
    executor: str = "local",
    address: str = "",
) -> EstimateReport:
    """Estimate every finished task under ``output_root`` not yet in ``shards_dir``'s manifest.

    ``variants``, ``variant_kinds``, ``ops_per_variant`` override each task's job (its
    ``[estimate]`` table); ``workers`` MediaPipe processes (0: this process; None: one per
    core, this process when there is one render or one core) or Ray actors.
    """
    request = EstimateRequest(estimator_name, gravity, variants, variant_kinds, ops_per_variant)
    tasks = find_rendered_tasks(output_root)
    if workers is None:
        workers = min(os.cpu_count() or 1, len(tasks))
        workers = 0 if workers <= 1 and executor == "local" else workers
    stage = EstimateStage(
        shards_dir,
        request,
        clips_per_shard,
        workers,
        executor,
        address,
        on_task,
        {"output_root": str(Path(output_root).resolve())},
    )
    ids = [json.loads((t / "task.json").read_text())["task"]["task_id"] for t in tasks]
    todo = [t for t, task_id in zip(tasks, ids) if not stage.is_done(task_id)]
    stage.report.already = sum(task_id in stage.manifest.tasks for task_id in ids)
    if on_start:
        on_start(len(todo))
    try:
        for task_folder in todo:
            stage.add(task_folder)
            stage.poll()
    finally:
        report = stage.finish()
    return report
