"""The committed corpus jobs (configs/corpus) against the trainer's split: no body shared by two
jobs or by two CMU performers (the split keeps a body's clips together, so one shared body
joins two performers' clips in one split group, and all five CMU subjects could land in one split)."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from collections import defaultdict
from pathlib import Path

import pytest

from datagen.farm.job import load_job
from datagen.farm.tasks import expand_tasks
from datagen.motion.library import MotionLibrary
from datagen.split_groups import clip_groups
from tests.fixtures import CORPUS_JOB_FILES


def _bodies(path: Path) -> set[int]:
    """The subject ids a job file's clips are rendered on (its libraries need not exist)."""
    job = tomllib.loads(path.read_text())
    first, count = job["subjects"]["first_id"], job["subjects"]["count"]
    return {first + i % count for i in range(job["motion"]["clips"])}


def test_no_two_corpus_jobs_share_a_body():
    # (the held-out set shares none with them either: tests/integration/test_heldout_set.py)
    assert len(CORPUS_JOB_FILES) >= 2
    for path in CORPUS_JOB_FILES:
        for other in CORPUS_JOB_FILES:
            assert other == path or not _bodies(path) & _bodies(other), f"{path.name} and {other.name} share bodies"


@pytest.mark.needs_shared
def test_every_cmu_performer_of_the_corpus_is_a_split_group_of_its_own(shared_dir, tmp_path, monkeypatch):
    # the libraries as make corpus makes them (CORPUS_PROCEDURAL=160, seed 1400; every CMU subject but 2),
    # where the jobs read them (build/corpus/..., relative to the working folder)
    monkeypatch.chdir(tmp_path)
    cmu = [str(p) for p in sorted((shared_dir / "motions" / "cmu").glob("*.bvh")) if not p.name.startswith("02_")]
    libraries = {
        "cmu-library": ["import", *cmu],
        "procedural-library": ["generate", "--count", "160", "--seed", "1400"],
    }
    for name, args in libraries.items():
        command = [sys.executable, "-m", "datagen", "motions", args[0], *args[1:], "--out", f"build/corpus/{name}"]
        subprocess.run(command, check=True, capture_output=True)
    tasks = []
    for path in CORPUS_JOB_FILES:
        job = load_job(path)
        library = MotionLibrary(job.motion.library)
        tasks += expand_tasks(job, library.entries())[0]
    assert {t.subject_id for t in tasks} == set().union(*map(_bodies, CORPUS_JOB_FILES))
    groups = clip_groups([str(t.subject_id) for t in tasks], [t.performer_id for t in tasks])
    performers_in_group = defaultdict(set)
    for task, group in zip(tasks, groups):
        if task.performer_id.startswith("cmu:"):
            performers_in_group[group].add(task.performer_id)
    groups_of_cmu = {g: sorted(p) for g, p in performers_in_group.items()}
    assert len(groups_of_cmu) >= 5, f"CMU subjects 1, 3, 6, 7 and 8 in {len(groups_of_cmu)} group(s): {groups_of_cmu}"
    joined = {g: p for g, p in groups_of_cmu.items() if len(p) > 1}
    assert not joined, f"CMU performers joined by a shared body: {joined}"
