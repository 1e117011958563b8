"""A render task's plan, built without Blender: deterministic, per-task draws, frames, camera, ground truth."""

import ast
import dataclasses
import inspect
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from datagen.farm.job import job_for_preset
from datagen.farm.sources import JobMotion
from datagen.farm.tasks import expand_tasks
from datagen.render import task_plan
from datagen.render.task_plan import TaskRenderPlan, plan_task_render
from datagen.scene.camera import project_points
from datagen.scene.hdri.bank import HdriEntry
from datagen.skeleton import JOINT_INDEX, NUM_JOINTS
from tests.fixtures import REPO_ROOT

LEG_JOINTS = {JOINT_INDEX[f"{s}_{p}"] for s in ("left", "right") for p in ("hip", "knee", "ankle")}


def fake_bank(folder: Path) -> list[HdriEntry]:
    """Four entries whose files do not exist: a plan only chooses among them, it reads none."""
    return [
        HdriEntry(f"hdri:{i:02d}", "sky", folder / f"env_{i:02d}.exr", 64, 32, mean_luminance=0.2 + 0.3 * i)
        for i in range(4)
    ]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny job with three tasks on two subjects, its motion, its tasks and a bank."""
    root = tmp_path_factory.mktemp("plan")
    job = job_for_preset("tiny", str(root / "renders"))
    job = dataclasses.replace(job, motion=dataclasses.replace(job.motion, clips=3))
    motion = JobMotion(job)
    tasks, _ = expand_tasks(job, motion.entries())
    return job, motion, tasks, fake_bank(root / "bank")


def plan_of(tiny, index: int, job=None) -> TaskRenderPlan:
    tiny_job, motion, tasks, bank = tiny
    task = tasks[index]
    return plan_task_render(job or tiny_job, task, motion.load(task.clip_id), bank)


def test_the_same_task_gives_the_same_plan(tiny):
    a, b = plan_of(tiny, 0), plan_of(tiny, 0)
    for name in ("rotations_quat_wxyz", "root_translation", "bone_rotations", "joints_3d", "joints_2d", "joint_depths"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_array_equal(a.camera.world_to_camera, b.camera.world_to_camera)
    np.testing.assert_array_equal(a.camera.intrinsics, b.camera.intrinsics)
    assert a.lighting == b.lighting and a.world_strength == b.world_strength
    assert a.ground == b.ground and a.preset == b.preset and a.passes == b.passes and a.paths == b.paths


def test_different_tasks_get_different_subjects_cameras_and_lighting(tiny):
    first, second, third = (plan_of(tiny, i) for i in range(3))
    assert (first.task.subject_id, second.task.subject_id, third.task.subject_id) == (0, 1, 0)
    assert np.abs(first.body.offsets - second.body.offsets).max() > 1e-3  # two bodies, two sizes
    assert first.body is third.body  # a job cycles through its subjects: the body is built once
    for other in (second, third):
        assert np.abs(first.camera.world_to_camera - other.camera.world_to_camera).max() > 1e-3
        assert first.lighting.rotation_z_radians != other.lighting.rotation_z_radians
        assert first.ground != other.ground
        assert first.paths.final != other.paths.final


def test_frames_and_output_paths(tiny):
    job, motion, tasks, _ = tiny
    plan = plan_of(tiny, 1)
    task = tasks[1]
    frames = job.motion.clip_frames
    assert plan.num_frames == frames and list(plan.render_frames) == list(range(1, frames + 1))
    assert plan.clip_frames == range(task.start_frame, task.start_frame + frames)
    assert 0 <= plan.clip_frames.start and plan.clip_frames.stop <= motion.load(task.clip_id).num_frames
    assert plan.scene_fps == 30 and plan.clip_fps == job.motion.fps
    assert plan.paths.final == Path(job.output_root) / job.name / task.task_id
    assert plan.paths.partial == plan.paths.final.with_name(f".{task.task_id}.partial")
    for inside in (plan.paths.frame_prefix, plan.paths.ground_truth, plan.paths.contact_sheet, plan.paths.task_json):
        assert inside.is_relative_to(plan.paths.partial)
    assert plan.paths.done_marker == plan.paths.final / "done.json"
    assert not Path(job.output_root).exists()  # planning writes nothing


def test_the_motion_is_the_task_window_of_the_clip_on_the_subject(tiny):
    _, motion, tasks, _ = tiny
    plan = plan_of(tiny, 2)
    clip = motion.load(tasks[2].clip_id)
    window = clip.rotations_quat_wxyz[plan.clip_frames.start : plan.clip_frames.stop]
    assert plan.rotations_quat_wxyz.shape == (plan.num_frames, NUM_JOINTS, 4)
    np.testing.assert_allclose(np.linalg.norm(plan.rotations_quat_wxyz, axis=-1), 1.0, atol=1e-9)
    # Rotations carry over, except the legs' foot-lock correction.
    kept = [j for j in range(NUM_JOINTS) if j not in LEG_JOINTS]
    dots = np.abs(np.sum(plan.rotations_quat_wxyz[:, kept] * window[:, kept], axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-6)
    np.testing.assert_allclose(plan.joints_3d[:, 0], plan.root_translation, atol=1e-12)  # pelvis at the root
    assert plan.joints_3d[..., 2].min() > -0.05  # on the floor, not under it


def test_the_camera_is_inside_the_configured_ranges_and_frames_the_subject(tiny):
    job = tiny[0]
    width, height = job.render.resolution
    for index in range(3):
        plan = plan_of(tiny, index)
        cam = plan.camera
        rotation, translation = cam.world_to_camera[:3, :3], cam.world_to_camera[:3, 3]
        centre = -rotation.T @ translation
        # The camera aims at the centre of the box around every joint and the top of the head.
        head, neck = plan.joints_3d[:, JOINT_INDEX["head"]], plan.joints_3d[:, JOINT_INDEX["neck"]]
        up = (head - neck) / np.linalg.norm(head - neck, axis=-1, keepdims=True)
        top = head + plan.body.head_top_m * up  # the top of this body's scalp
        points = np.concatenate([plan.joints_3d, top[:, None]], axis=1).reshape(-1, 3)
        target = 0.5 * (points.min(axis=0) + points.max(axis=0))
        to_target = target - centre
        along = to_target @ rotation[2]  # the optical axis (OpenCV z, forward)
        assert along > 0 and np.linalg.norm(to_target - along * rotation[2]) < 1e-9
        horizontal = np.linalg.norm((target - centre)[:2])
        assert job.camera.distance_m[0] - 1e-9 <= horizontal <= job.camera.distance_m[1] + 1e-9
        assert job.camera.height_m[0] - 1e-9 <= centre[2] <= job.camera.height_m[1] + 1e-9
        assert job.camera.focal_length_mm[0] - 1e-9 <= cam.focal_length_mm <= job.camera.focal_length_mm[1] + 1e-9
        assert (cam.image_width, cam.image_height) == (width, height) == plan.preset.resolution
        # Every joint of every frame is in front of the lens and inside the image.
        assert plan.joint_depths.min() > 0.5
        assert plan.joints_2d[..., 0].min() > 0 and plan.joints_2d[..., 0].max() < width
        assert plan.joints_2d[..., 1].min() > 0 and plan.joints_2d[..., 1].max() < height


def test_ground_truth_arrays_have_the_file_layout(tiny):
    plan = plan_of(tiny, 0)
    T, J = plan.num_frames, NUM_JOINTS
    visibility = np.ones((T, J), dtype=np.float32)
    arrays = plan.ground_truth_arrays(visibility)
    shapes = {k: (v.shape, v.dtype) for k, v in arrays.items()}
    f32, f64 = np.dtype(np.float32), np.dtype(np.float64)
    assert shapes == {
        "rotations_quat_wxyz": ((T, J, 4), f32),
        "root_translation": ((T, 3), f32),
        "rest_offsets": ((J, 3), f32),
        "joints_3d": ((T, J, 3), f32),
        "joints_2d": ((T, J, 2), f32),
        "visibility": ((T, J), f32),
        "intrinsics": ((3, 3), f64),
        "extrinsics_world_to_camera": ((T, 4, 4), f64),
    }
    assert list(arrays)[5] == "visibility"  # the file's order
    np.testing.assert_allclose(arrays["joints_2d"], project_points(plan.camera, plan.joints_3d), atol=1e-3)
    assert np.all(arrays["extrinsics_world_to_camera"] == plan.camera.world_to_camera)
    np.testing.assert_array_equal(arrays["rest_offsets"], plan.body.offsets.astype(np.float32))


def test_lighting_and_passes_follow_the_job(tiny):
    plan = plan_of(tiny, 0)
    entry = plan.lighting.entry
    assert entry in tiny[3]
    assert plan.world_strength == pytest.approx(plan.lighting.intensity_multiplier * 2.0**entry.suggested_exposure_ev)
    lo, hi = tiny[0].lighting.intensity
    assert lo <= plan.lighting.intensity_multiplier <= hi and 0 <= plan.lighting.rotation_z_radians < 2 * np.pi
    assert (plan.passes.normal, plan.passes.vector, plan.passes.object_index) == (True, True, True)
    job = tiny[0]
    workbench = dataclasses.replace(job, render=dataclasses.replace(job.render, engine="BLENDER_WORKBENCH"))
    other = plan_of(tiny, 0, job=workbench)
    assert other.preset.engine == "BLENDER_WORKBENCH" and not other.passes.object_index  # a Cycles-only pass
    np.testing.assert_array_equal(other.camera.world_to_camera, plan.camera.world_to_camera)


def test_each_choice_has_its_own_stream_so_camera_settings_leave_light_floor_and_hands_alone(tiny):
    job = tiny[0]
    plan = plan_of(tiny, 0)
    camera = dataclasses.replace(job.camera, person_height=(0.4, 0.5), partly_out=1.0, focal_length_mm=(30.0, 40.0))
    other = plan_of(tiny, 0, job=dataclasses.replace(job, camera=camera))
    assert np.abs(other.camera.world_to_camera - plan.camera.world_to_camera).max() > 1e-3
    assert other.lighting == plan.lighting and other.ground == plan.ground
    np.testing.assert_array_equal(other.bone_rotations, plan.bone_rotations)


def test_a_plan_is_frozen(tiny):
    plan = plan_of(tiny, 0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        plan.camera = None
    with pytest.raises(ValueError):
        plan.joints_3d[0, 0, 0] = 1.0


def test_the_plan_module_never_imports_blender():
    tree = ast.parse(inspect.getsource(task_plan))
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert not {m for m in imported if m.split(".")[0] in ("bpy", "bpy_extras", "mathutils")}
    code = "import sys, datagen.render.task_plan; print([m for m in ('bpy', 'mathutils') if m in sys.modules])"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO_ROOT, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
