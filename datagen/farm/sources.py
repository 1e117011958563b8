"""What a job draws from: its motion clips and its HDRI bank (built on first use)."""

from __future__ import annotations

from datagen.farm.job import JobSpec
from datagen.motion.clip import MotionClip

PROCEDURAL_LIBRARY_SIZE = 16  # clips generated for a "procedural" job (cycled through by its tasks)


def job_clips(job: JobSpec) -> list[MotionClip]:
    """The clips the job's tasks take their motion from, in a fixed order."""
    if job.motion.library == "procedural":
        from datagen.motion.procedural import generate_library

        return generate_library(max(PROCEDURAL_LIBRARY_SIZE, 4), job.motion.procedural_seed, fps=job.motion.fps)
    from datagen.motion.library import MotionLibrary

    library = MotionLibrary(job.motion.library)
    return [library.load(e.clip_id) for e in sorted(library.entries(), key=lambda e: e.clip_id)]


def job_hdri_bank(job: JobSpec) -> list:
    """The job's HDRI bank entries, building the procedural bank first when the folder has none."""
    from datagen.hdri import build_bank
    from datagen.hdri.bank import load_bank

    from pathlib import Path

    bank = load_bank(job.lighting.hdri_bank) if Path(job.lighting.hdri_bank).is_dir() else []
    if not bank:
        build_bank(job.lighting.hdri_bank)
        bank = load_bank(job.lighting.hdri_bank)
    return bank
