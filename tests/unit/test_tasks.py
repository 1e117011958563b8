import dataclasses

import pytest

from datagen.farm.job import JobSpec, MotionSettings, SubjectSettings
from datagen.farm.tasks import expand_tasks, task_seed
from datagen.motion.procedural import generate_library


@pytest.fixture(scope="module")
def clips():
    return generate_library(6, seed=1)


def job(clips=5, frames=24, subjects=3, seed=9):
    return JobSpec(
        name="t",
        seed=seed,
        motion=MotionSettings(clips=clips, clip_frames=frames),
        subjects=SubjectSettings(count=subjects, first_id=100),
    )


def test_tasks_are_deterministic_with_stable_ids_and_seeds(clips):
    a, _ = expand_tasks(job(), clips)
    b, _ = expand_tasks(job(), clips)
    assert a == b
    assert [t.task_id for t in a] == [f"t-{i:06d}" for i in range(5)]
    assert len({t.seed for t in a}) == 5
    # Growing the job keeps the tasks it had; another job seed changes every seed.
    more, _ = expand_tasks(job(clips=9), clips)
    assert more[:5] == a
    other, _ = expand_tasks(job(seed=10), clips)
    assert not {t.seed for t in other} & {t.seed for t in a}
    assert task_seed(9, 3) == a[3].seed


def test_tasks_cycle_clips_and_subjects_with_windows_inside_the_clip(clips):
    tasks, skipped = expand_tasks(job(clips=12, frames=24), clips)
    by_id = {c.clip_id: c for c in clips}
    assert skipped == []
    assert len({t.clip_id for t in tasks}) == 6 and {t.subject_id for t in tasks} == {100, 101, 102}
    for t in tasks:
        clip = by_id[t.clip_id]
        assert 0 <= t.start_frame <= clip.num_frames - 24 and t.num_frames == 24
        assert t.category == clip.category and t.performer_id == clip.performer_id


def test_clips_too_short_are_skipped_and_named(clips):
    shortest = min(c.num_frames for c in clips)
    tasks, skipped = expand_tasks(job(frames=shortest + 1), clips)
    assert skipped and all(t.clip_id not in skipped for t in tasks)
    with pytest.raises(ValueError, match="no library clip has the 100000 frames"):
        expand_tasks(dataclasses.replace(job(), motion=MotionSettings(clips=2, clip_frames=100_000)), clips)


def test_balanced_order_gives_each_category_an_equal_share_whatever_the_library_holds(clips):
    from collections import Counter

    lopsided = [c for c in clips if c.category != "idle"] + [c for c in clips if c.category == "idle"][:1]
    spec = dataclasses.replace(
        job(clips=12, frames=24), motion=MotionSettings(clips=12, clip_frames=24, order="balanced")
    )
    tasks, _ = expand_tasks(spec, lopsided)
    categories = sorted({c.category for c in lopsided})
    counts = Counter(t.category for t in tasks)
    assert set(counts) == set(categories) and len(set(counts.values())) == 1, counts
    # Within a category its clips take turns; the sorted order would repeat the library's mix.
    for category in categories:
        pool = sorted(c.clip_id for c in lopsided if c.category == category)
        used = [t.clip_id for t in tasks if t.category == category]
        assert used == [pool[k % len(pool)] for k in range(len(used))]
    sorted_tasks, _ = expand_tasks(job(clips=12, frames=24), lopsided)
    assert Counter(t.category for t in sorted_tasks) != counts or len(categories) == 1
