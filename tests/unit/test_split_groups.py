"""Split groups (datagen.split_groups) and the farm's report of a job's groups before it renders."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from types import SimpleNamespace

from datagen.farm.job import JobSpec, MotionSettings, SubjectSettings, job_toml
from datagen.farm.tasks import expand_tasks, split_groups_summary
from datagen.motion.bvh_export import write_smpl24_bvh
from datagen.split_groups import clip_groups, largest_group
from tests.fixtures.bvh import walk_clip


def test_clips_sharing_a_body_or_a_performer_are_one_group_transitively():
    subjects = ["b1", "b2", "b3", "b4", "b1"]
    performers = ["p1", "p2", "p3", "p2", "p3"]  # b1 joins p1 and p3; p2 joins b2 and b4
    assert clip_groups(subjects, performers) == [0, 1, 0, 1, 0]
    assert largest_group(subjects, performers) == (2, 3)
    assert largest_group([], []) == (0, 0)


def _tasks(clips: int, bodies: int):
    job = JobSpec(motion=MotionSettings(clips=clips, clip_frames=4), subjects=SubjectSettings(count=bodies))
    entries = [
        SimpleNamespace(
            clip_id=f"clip-{k}", num_frames=40, category="locomotion", performer_id=f"cmu:{k % 2}", source="x"
        )
        for k in range(4)
    ]
    return expand_tasks(job, entries)[0]


def test_a_job_whose_bodies_carry_several_performers_is_warned_about():
    fine = split_groups_summary(_tasks(clips=8, bodies=8))
    assert fine == {"groups": 2, "largest": 4, "clips": 8, "warning": None}
    joined = split_groups_summary(_tasks(clips=8, bodies=3))  # body 0 gets clips 0, 3 and 6: both performers
    assert joined["groups"] == 1 and joined["largest"] == 8
    assert "bodies carry clips of several performers" in joined["warning"]


def test_render_check_reports_the_split_groups_of_the_job(tmp_path):
    mocap = tmp_path / "mocap"
    for name in ("10_01", "10_02", "11_01", "11_02"):
        write_smpl24_bvh(mocap / f"{name}.bvh", *walk_clip(40, seed=len(name)), 30.0)
    library = tmp_path / "library"
    subprocess.run(
        [sys.executable, "-m", "datagen", "motions", "import", str(mocap), "--out", str(library)], check=True
    )
    base = JobSpec(output_root=str(tmp_path / "renders"))
    job = replace(base, motion=replace(base.motion, library=str(library), clips=8, clip_frames=16))

    def check(bodies: int) -> tuple[dict, str]:
        path = tmp_path / "job.toml"
        path.write_text(job_toml(replace(job, subjects=replace(job.subjects, count=bodies))))
        command = [sys.executable, "-m", "datagen", "render", "check", str(path)]
        text = subprocess.run(command, capture_output=True, text=True, check=True).stdout
        report = subprocess.run([*command, "--json"], capture_output=True, text=True, check=True).stdout
        return json.loads(report)["split_groups"], text

    groups, text = check(bodies=8)
    assert (groups["groups"], groups["warning"]) == (2, None)
    assert "split groups (clips sharing a body or a performer stay in one split): 2" in text
    groups, text = check(bodies=2)
    assert groups["groups"] == 1 and "warning: one split would hold most of this job" in text
