"""Task expansion: a job becomes a deterministic list of tasks, one rendered clip each.

Task ``i`` has the stable id ``<job name>-<i:06d>`` and a seed derived from
(job seed, i) alone, so adding clips to a job never changes the tasks it already had.
Each task names its motion (a library clip, cycled through in id order, and a window of
``clip_frames`` frames in it chosen by the task's seed) and its subject (cycled through
the job's subject ids). Everything else random (camera, HDRI, its turn and intensity,
the floor) the worker draws from the task's seed, in a fixed order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from datagen.farm.job import JobSpec
from datagen.motion.clip import MotionClip
from datagen.motion.library import LibraryEntry
from datagen.render.rendered_task import DONE_NAME
from datagen.split_groups import largest_group


@dataclass(frozen=True)
class RenderTask:
    task_id: str
    index: int
    seed: int
    clip_id: str
    category: str
    performer_id: str
    motion_source: str
    start_frame: int
    num_frames: int
    subject_id: int

    def to_dict(self) -> dict:
        return asdict(self)


def job_folder(job: JobSpec) -> Path:
    """Where a job's tasks are rendered: ``<output_root>/<job name>/``."""
    return Path(job.output_root) / job.name


def task_folder(job: JobSpec, task: RenderTask) -> Path:
    """A finished task's folder: ``<output_root>/<job name>/<task_id>/``."""
    return job_folder(job) / task.task_id


def task_is_done(job: JobSpec, task: RenderTask) -> bool:
    """True once the task's folder holds ``done.json``, written last."""
    return (task_folder(job, task) / DONE_NAME).is_file()


def task_seed(job_seed: int, index: int) -> int:
    """A 63-bit seed from (job seed, task index) only."""
    return int(np.random.SeedSequence([job_seed, index]).generate_state(2, np.uint64)[0] >> np.uint64(1))


def expand_tasks(job: JobSpec, clips: Sequence[MotionClip | LibraryEntry]) -> tuple[list[RenderTask], list[str]]:
    """The job's tasks, and the ids of library clips skipped as shorter than ``clip_frames``.

    ``clips`` need only say what a clip is (id, num_frames, category, performer_id, source):
    library index entries will do, so no clip is loaded to plan the job."""
    frames = job.motion.clip_frames
    usable = sorted((c for c in clips if c.num_frames >= frames), key=lambda c: c.clip_id)
    skipped = sorted(c.clip_id for c in clips if c.num_frames < frames)
    if not usable:
        raise ValueError(
            f"no library clip has the {frames} frames a task needs ([motion] clip_frames); "
            f"{len(clips)} clips, the longest has {max((c.num_frames for c in clips), default=0)}"
        )
    by_category: dict[str, list] = {}
    for c in usable:
        by_category.setdefault(c.category, []).append(c)
    categories = sorted(by_category)
    tasks = []
    for i in range(job.motion.clips):
        if job.motion.order == "balanced":  # category i mod n, then that category's clips in turn
            pool = by_category[categories[i % len(categories)]]
            clip = pool[(i // len(categories)) % len(pool)]
        else:
            clip = usable[i % len(usable)]
        seed = task_seed(job.seed, i)
        start = int(np.random.default_rng(seed).integers(0, clip.num_frames - frames + 1))
        tasks.append(
            RenderTask(
                task_id=f"{job.name}-{i:06d}",
                index=i,
                seed=seed,
                clip_id=clip.clip_id,
                category=clip.category,
                performer_id=clip.performer_id,
                motion_source=clip.source,
                start_frame=start,
                num_frames=frames,
                subject_id=job.subjects.first_id + i % job.subjects.count,
            )
        )
    return tasks, skipped


def split_groups_summary(tasks: Sequence[RenderTask]) -> dict:
    """The trainer's split groups among the tasks' clips: {"groups", "largest" (clips in the
    largest group), "clips", "warning" (None, or why one split would hold most of the job)}.
    Clips sharing a body or a performer stay in one split (datagen.split_groups), so a body
    rendered with clips of several performers joins all their clips."""
    subjects, performers = [f"body:{t.subject_id}" for t in tasks], [t.performer_id for t in tasks]
    count, largest = largest_group(subjects, performers)
    warning = None
    if len(tasks) >= 3 and largest > len(tasks) / 2:
        by_body: dict[str, set[str]] = {}
        for subject, performer in zip(subjects, performers):
            by_body.setdefault(subject, set()).add(performer)
        shared = sum(len(p) > 1 for p in by_body.values())
        warning = "one split would hold most of this job: " + (
            f"{shared} bodies carry clips of several performers; keep [subjects] count at least [motion] clips, "
            "or give further clips a job of their own with new bodies (first_id)"
            if shared
            else "its clips share a performer; add clips of other performers"
        )
    return {"groups": count, "largest": largest, "clips": len(tasks), "warning": warning}


def split_groups_line(summary: dict) -> str:
    """``split_groups_summary`` as one line."""
    line = (
        f"split groups (clips sharing a body or a performer stay in one split): {summary['groups']}, "
        f"the largest {summary['largest']} of {summary['clips']} clips"
    )
    return line + (f"; warning: {summary['warning']}" if summary["warning"] else "")
