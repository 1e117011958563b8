"""What a job draws from: its motion clips and its HDRI bank (built on first use)."""

from __future__ import annotations

from pathlib import Path

from datagen.farm.job import JobSpec
from datagen.motion.clip import MotionClip

PROCEDURAL_LIBRARY_SIZE = 16  # clips generated for a "procedural" job (cycled through by its tasks)


class JobMotion:
    """The job's motion clips: what task expansion needs, read from the library's index, and
    each clip's motion loaded only when a task renders it, so one unreadable clip file (or one
    with NaN in it) fails the tasks that use it and no other."""

    def __init__(self, job: JobSpec):
        self.library = None
        self._loaded: dict[str, MotionClip] = {}
        if job.motion.library == "procedural":
            from datagen.motion.procedural import generate_library

            clips = generate_library(max(PROCEDURAL_LIBRARY_SIZE, 4), job.motion.procedural_seed, fps=job.motion.fps)
            self._loaded = {c.clip_id: c for c in clips}
            self._entries = list(clips)
        else:
            from datagen.motion.library import MotionLibrary

            self.library = MotionLibrary(job.motion.library)
            self._entries = self.library.entries()

    def entries(self) -> list:
        """Every clip's id, num_frames, category, performer_id and source, in clip-id order."""
        return sorted(self._entries, key=lambda e: e.clip_id)

    def load(self, clip_id: str) -> MotionClip:
        """The clip's motion; raises ``LibraryError`` (naming the file) for an unreadable clip."""
        if clip_id not in self._loaded:
            self._loaded[clip_id] = self.library.load(clip_id)
        return self._loaded[clip_id]


def job_hdri_bank(job: JobSpec) -> list:
    """The job's HDRI bank entries (its ``[lighting] environments``, or all), building the
    procedural bank first when the folder has none."""
    from datagen.scene.hdri import build_bank
    from datagen.scene.hdri.bank import load_bank

    bank = load_bank(job.lighting.hdri_bank) if Path(job.lighting.hdri_bank).is_dir() else []
    if not bank:
        build_bank(job.lighting.hdri_bank)
        bank = load_bank(job.lighting.hdri_bank)
    wanted = job.lighting.environments
    if not wanted:
        return bank
    ids = [entry.id for entry in bank]
    missing = [w for w in wanted if w not in ids]
    if missing:
        raise ValueError(
            f"[lighting] environments: {missing[0]!r} is not in the bank at {job.lighting.hdri_bank}; "
            f"its environments: {', '.join(ids)}"
        )
    return [entry for entry in bank if entry.id in wanted]
