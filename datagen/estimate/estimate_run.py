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
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from datagen.atomic_file import write_text_atomic
from datagen.render.rendered_task import DONE_NAME, TASK_FORMAT, load_rendered_task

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


def _shard_task_ids(path: Path) -> list[str]:
    """The render tasks whose pairs a shard holds."""
    from datagen.estimate.rendered_pair import task_id_of_clip
    from datagen.shards.reader import ShardReader

    with ShardReader(path) as reader:
        return sorted({task_id_of_clip(clip_id) for clip_id in reader.clip_ids})


def _pending_task_id(path: Path) -> str:
    """``<task>.h5`` or ``<task>@<fps>.h5`` -> the task id."""
    return path.stem.split("@", 1)[0]


def _pending_groups(pending_dir: Path) -> dict[float, list[tuple[Path, int]]]:
    """Pending files by frame rate: (path, number of clips) in name order."""
    from datagen.shards.reader import ShardReader

    groups: dict[float, list[tuple[Path, int]]] = {}
    for path in sorted(pending_dir.glob("*.h5")):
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


def _gather_ready(folder: Path, manifest: Manifest, settings: dict, clips_per_shard: int, final: bool) -> list[str]:
    """Gather pending clips into shards of ``clips_per_shard`` (and, when ``final``, the rest)."""
    made = []
    for group in _pending_groups(folder / ".pending").values():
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


def run_estimate(
    output_root: str | Path,
    shards_dir: str | Path,
    estimator_name: str = "mediapipe",
    gravity: str = "level",
    clips_per_shard: int = 64,
    on_task: Callable[[str, dict], None] | None = None,
    on_start: Callable[[int], None] | None = None,
    variants: int | None = None,
) -> EstimateReport:
    """Estimate every finished task under ``output_root`` not yet in ``shards_dir``'s manifest.

    ``variants``: K pairs per render, overriding each task's job (``[estimate] variants``).
    """
    from datagen.estimate.ground_frame import GRAVITY_CHOICES
    from datagen.estimate.mediapipe_pose import ESTIMATORS, make_estimator
    from datagen.estimate.rendered_pair import estimate_rendered_task, task_variants
    from datagen.farm.job import MAX_VARIANTS, estimate_settings_from_dict

    if gravity not in GRAVITY_CHOICES:
        raise ValueError(f"--gravity {gravity!r}: allowed {', '.join(GRAVITY_CHOICES)}")
    if estimator_name not in ESTIMATORS:
        raise ValueError(f"--estimator {estimator_name!r}: allowed {', '.join(ESTIMATORS)}")
    if not 1 <= clips_per_shard <= 100_000:
        raise ValueError(f"--clips-per-shard {clips_per_shard}: allowed 1 to 100000")
    if variants is not None and not 1 <= variants <= MAX_VARIANTS:
        raise ValueError(f"--variants {variants}: allowed 1 to {MAX_VARIANTS}")
    tasks = find_rendered_tasks(output_root)
    folder = Path(shards_dir)
    folder.mkdir(parents=True, exist_ok=True)
    pending_dir = folder / ".pending"
    pending_dir.mkdir(exist_ok=True)
    manifest = Manifest.load(folder)
    for path in sorted(folder.glob("shard-*.h5")):  # complete shards a killed run did not record
        if path.name not in manifest.shards:
            manifest.shards[path.name] = _shard_task_ids(path)
            manifest.save(folder)
    done_ids = manifest.tasks
    for path in pending_dir.glob("*.h5"):
        if _pending_task_id(path) in done_ids and not path.stem.count("@"):
            path.unlink()  # gathered, the run killed before removing it (other-rate files wait to be gathered)
    report = EstimateReport()
    todo = []
    for task_folder in tasks:
        task_id = json.loads((task_folder / "task.json").read_text())["task"]["task_id"]
        if task_id in done_ids or (pending_dir / f"{task_id}.h5").is_file():
            report.already += task_id in done_ids
        else:
            todo.append(task_folder)
    if on_start:
        on_start(len(todo))
    settings = {
        "estimator": estimator_name,
        "gravity": gravity,
        "output_root": str(Path(output_root).resolve()),
        "variants": variants,
    }
    estimator = make_estimator(estimator_name) if todo else None
    for task_folder in todo:
        try:
            task = load_rendered_task(task_folder)
            task_settings = estimate_settings_from_dict(
                task.info["job"].get("estimate"), f"{task_folder / 'task.json'} [job] estimate"
            )
            if variants is not None:
                task_settings = replace(task_settings, variants=variants)
            clips, timing = estimate_rendered_task(task, estimator, gravity, task_variants(task, task_settings))
        except (ValueError, OSError) as exc:  # no detection, a missing or corrupt frame: recorded, the rest go on
            task_id = task_folder.name  # a task folder is named by its task id
            manifest.failed[task_id] = str(exc)
            report.failed[task_id] = str(exc)
            manifest.save(folder)
            if on_task:
                on_task(task_id, {"failed": str(exc)})
            continue
        _write_pending(pending_dir, task, [(c, v["fps"]) for c, v in zip(clips, timing["variants"])])
        manifest.failed.pop(task.task_id, None)
        report.estimated.append(task.task_id)
        report.timings.append(timing)
        if on_task:
            on_task(task.task_id, timing)
        report.new_shards += _gather_ready(folder, manifest, settings, clips_per_shard, final=False)
    report.new_shards += _gather_ready(folder, manifest, settings, clips_per_shard, final=True)
    manifest.save(folder)
    return report
