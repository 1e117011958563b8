"""A task plan's camera: the image size drawn per task from the job, and ground truth that
follows a drifting camera frame by frame."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from datagen.farm.job import job_for_preset
from datagen.farm.sources import JobMotion
from datagen.farm.tasks import expand_tasks
from datagen.render.task_plan import plan_task_render
from datagen.scene.camera import project_points
from datagen.scene.hdri.bank import HdriEntry

SIZES = ((96, 54), (80, 60), (64, 64))


@pytest.fixture(scope="module")
def handheld(tmp_path_factory):
    """Six 12-frame tasks of a tiny job on one body whose clips mix sizes, all handheld, some partly out."""
    root = tmp_path_factory.mktemp("plan-camera")
    job = job_for_preset("tiny", str(root / "renders"))
    job = dataclasses.replace(
        job,
        motion=dataclasses.replace(job.motion, clips=6, clip_frames=12),
        subjects=dataclasses.replace(job.subjects, count=1),  # one body to build
        camera=dataclasses.replace(job.camera, handheld=1.0, handheld_deg=3.0, partly_out=0.5),
        render=dataclasses.replace(job.render, resolution=SIZES),
    )
    motion = JobMotion(job)
    tasks, _ = expand_tasks(job, motion.entries())
    bank = [
        HdriEntry(f"hdri:{i:02d}", "sky", Path(root) / f"env_{i:02d}.exr", 64, 32, mean_luminance=0.3) for i in range(2)
    ]
    plans = [plan_task_render(job, task, motion.load(task.clip_id), bank) for task in tasks]
    return job, motion, tasks, bank, plans


def test_each_task_draws_its_image_size_from_the_job_and_renders_at_it(handheld):
    job, motion, tasks, bank, plans = handheld
    sizes = [(p.camera.image_width, p.camera.image_height) for p in plans]
    assert set(sizes) <= set(SIZES) and len(set(sizes)) >= 2
    for plan, size in zip(plans, sizes):
        assert plan.preset.resolution == size
        np.testing.assert_allclose(plan.camera.intrinsics[:2, 2], np.array(size) / 2)
    again = plan_task_render(job, tasks[3], motion.load(tasks[3].clip_id), bank)
    assert (again.camera.image_width, again.camera.image_height) == sizes[3]  # fixed by the task's seed
    np.testing.assert_array_equal(again.camera_track.world_to_camera, plans[3].camera_track.world_to_camera)


def test_ground_truth_2d_follows_a_drifting_camera_frame_by_frame(handheld):
    *_, plans = handheld
    for plan in plans:
        track = plan.camera_track
        assert not track.is_fixed
        arrays = plan.ground_truth_arrays(np.ones(plan.joints_2d.shape[:2], dtype=np.float32))
        extrinsics = arrays["extrinsics_world_to_camera"]
        assert extrinsics.shape == (plan.num_frames, 4, 4)
        np.testing.assert_array_equal(extrinsics, track.world_to_camera)
        assert np.abs(extrinsics[-1] - extrinsics[0]).max() > 1e-4  # one pose per frame, and they differ
        k = arrays["intrinsics"]
        for t in range(plan.num_frames):
            # Frame t's joints through frame t's extrinsics, by hand.
            cam = (extrinsics[t, :3, :3] @ plan.joints_3d[t].T).T + extrinsics[t, :3, 3]
            uv = cam[:, :2] / cam[:, 2:] * k[0, 0] + k[:2, 2]
            np.testing.assert_allclose(plan.joints_2d[t], uv, atol=1e-9)
            np.testing.assert_allclose(plan.joint_depths[t], cam[:, 2], atol=1e-12)
        # Frame 0's camera would put the last frame's joints elsewhere: the drift is in the truth.
        frozen = project_points(plan.camera, plan.joints_3d[-1])
        assert np.abs(frozen - plan.joints_2d[-1]).max() > 0.05


def test_partly_out_tasks_have_joints_outside_their_frame(handheld):
    *_, plans = handheld
    outs = [p for p in plans if p.camera_track.out_of_frame]
    assert outs, [p.camera_track.out_of_frame for p in plans]
    for plan in outs:
        w, h = plan.camera.image_width, plan.camera.image_height
        uv = plan.joints_2d
        outside = (uv[..., 0] < 0) | (uv[..., 0] > w) | (uv[..., 1] < 0) | (uv[..., 1] > h)
        assert outside.any()
    for plan in plans:
        if not plan.camera_track.out_of_frame:
            w, h = plan.camera.image_width, plan.camera.image_height
            assert plan.joints_2d[..., 0].min() > 0 and plan.joints_2d[..., 0].max() < w
            assert plan.joints_2d[..., 1].min() > 0 and plan.joints_2d[..., 1].max() < h
