"""Rendering one task: the scene built from the task's seed, every frame as multilayer EXR,
and the task's ground truth beside the frames.

Three steps: ``plan_task_render`` (``task_plan``, no Blender) decides everything,
``build_scene`` and ``render_frames`` apply the plan in Blender, ``write_task_outputs``
writes the ground truth and sidecars beside the rendered frames.

Output, under ``<output_root>/<job name>/<task_id>/`` (format version 1)::

    frames/frame_0001.exr ...   multilayer EXR, one part per pass: ViewLayer.Combined (RGBA),
                                ViewLayer.Depth (Z, metres along the view axis),
                                ViewLayer.Normal, ViewLayer.Vector, ViewLayer.Object Index
                                (the subject is index 1)
    ground_truth.npz            clean rotations_quat_wxyz (T, J, 4), root_translation (T, 3),
                                rest_offsets (J, 3), joints_3d (T, J, 3), joints_2d (T, J, 2)
                                pixels, visibility (T, J) in {0, 1}, intrinsics (3, 3),
                                extrinsics_world_to_camera (T, 4, 4), one per frame (a
                                handheld camera's differ)
    contact_sheet.png           a few frames with the ground-truth skeleton drawn on
    task.json                   ids (task, clip, performer, subject, HDRI), category, seed,
                                view transform, lighting, image_size (this task's drawn
                                [width, height]), the camera's framing, the resolved task
                                and job, timings
    done.json                   written last, atomically: the task is complete

Work happens in ``.<task_id>.partial/``, renamed to ``<task_id>/`` before ``done.json``
is written, so nothing half-written ever looks finished.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from datagen.atomic_file import write_text_atomic
from datagen.farm.job import JobSpec
from datagen.farm.tasks import RenderTask, task_is_done
from datagen.motion.clip import MotionClip
from datagen.render.blender_camera import add_camera
from datagen.render.rendered_task import TASK_FORMAT, TASK_FORMAT_VERSION, display_srgb, read_pass
from datagen.render.rig import build_subject, keyframe_motion
from datagen.render.scene_builder import add_ground, apply_render_preset, reset_scene, set_world_hdri
from datagen.render.task_contact_sheet import sheet_frames, write_task_contact_sheet
from datagen.render.task_plan import TaskPaths, TaskRenderPlan, plan_task_render
from datagen.scene.body.phenotype import body_subject_key
from datagen.scene.hdri.image_files import read_hdri
from datagen.version import code_version

# A joint counts as visible when it is in the frame and at most this far behind the
# surface the depth pass sees at its pixel (joints sit inside the body).
VISIBILITY_DEPTH_TOLERANCE_M = 0.12


def joint_visibility(pixels: np.ndarray, depths: np.ndarray, depth_map: np.ndarray) -> np.ndarray:
    """(J,) 1 where a joint at ``pixels`` (J, 2) and camera depth ``depths`` (J,) is seen."""
    h, w = depth_map.shape
    col, row = np.floor(pixels[:, 0]).astype(int), np.floor(pixels[:, 1]).astype(int)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h) & (depths > 0)
    surface = np.full(len(pixels), -np.inf)
    surface[inside] = depth_map[row[inside], col[inside]]
    return (inside & (depths - surface <= VISIBILITY_DEPTH_TOLERANCE_M)).astype(np.float32)


def render_task(task: RenderTask, job: JobSpec, clip: MotionClip, bank: list) -> Path:
    """Render ``task`` (skipped when already done); returns its output folder."""
    paths = TaskPaths.of(job, task)
    if task_is_done(job, task):
        return paths.final
    start_partial_folder(paths)
    timings: dict[str, float] = {}
    start = time.perf_counter()
    plan = plan_task_render(job, task, clip, bank)
    timings["plan_s"] = time.perf_counter() - start

    t0 = time.perf_counter()
    build_scene(plan)
    timings["scene_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    render_frames()
    timings["render_s"] = time.perf_counter() - t0
    timings["render_s_per_frame"] = timings["render_s"] / plan.num_frames

    write_task_outputs(plan, timings, start)
    return paths.final


def start_partial_folder(paths: TaskPaths) -> None:
    """An empty work folder; a leftover one, or a final folder without done.json, is unfinished and goes."""
    shutil.rmtree(paths.partial, ignore_errors=True)
    shutil.rmtree(paths.final, ignore_errors=True)
    paths.frames_dir.mkdir(parents=True)


def build_scene(plan: TaskRenderPlan):
    """The plan as a Blender scene, set to write every frame as multilayer EXR. Returns the scene."""
    scene = reset_scene()
    apply_render_preset(scene, plan.preset)
    arm, _ = build_subject(scene, plan.body)
    keyframe_motion(arm, plan.body, plan.bone_rotations, plan.root_translation)
    add_ground(scene, plan.ground)
    entry = plan.lighting.entry
    read_hdri(entry.path)  # read whole and checked finite first: Blender may take a damaged file without a word
    set_world_hdri(scene, str(entry.path), plan.lighting.rotation_z_radians, plan.world_strength)
    add_camera(scene, plan.camera_track, first_frame=plan.render_frames[0])  # keyframed per frame when it drifts
    layer = scene.view_layers[0]
    layer.use_pass_z = True  # always: depth decides the ground-truth visibility
    layer.use_pass_normal = plan.passes.normal
    layer.use_pass_vector = plan.passes.vector
    layer.use_pass_object_index = plan.passes.object_index
    scene.render.use_motion_blur = False  # the Vector pass needs it off
    scene.render.use_persistent_data = True  # 3x faster frames: Cycles keeps its scene between frames
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"  # bpy 5.0: before choosing multilayer EXR
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    scene.frame_start, scene.frame_end = plan.render_frames[0], plan.render_frames[-1]
    scene.render.fps = plan.scene_fps
    scene.render.filepath = str(plan.paths.frame_prefix)
    return scene


def render_frames() -> None:
    """Render the current scene's animation to its output path."""
    import bpy

    bpy.ops.render.render(animation=True)


def write_task_outputs(plan: TaskRenderPlan, timings: dict[str, float], start: float) -> None:
    """After the render: ground truth (visibility from the depth pass), contact sheet and task.json,
    then the folder renamed to its final name and done.json written. ``start``: the task's
    ``time.perf_counter()`` start, for the total time."""
    paths, task = plan.paths, plan.task
    frames = sorted(paths.frames_dir.glob("frame_*.exr"))
    if len(frames) != plan.num_frames:
        raise RuntimeError(f"{task.task_id}: rendered {len(frames)} frames of {plan.num_frames}")
    visibility = np.stack(
        [
            joint_visibility(plan.joints_2d[t], plan.joint_depths[t], read_pass(f, "Depth")[..., 0])
            for t, f in enumerate(frames)
        ]
    )
    np.savez_compressed(paths.ground_truth, **plan.ground_truth_arrays(visibility))
    timings["total_s"] = time.perf_counter() - start
    shown = sheet_frames(plan.num_frames)
    write_task_contact_sheet(
        [display_srgb(read_pass(frames[t], "Combined")[..., :3], plan.preset.view_transform) for t in shown],
        shown,
        plan.joints_2d[shown],
        visibility[shown],
        paths.contact_sheet,
        title=task.task_id,
    )
    write_text_atomic(paths.task_json, json.dumps(task_info(plan, [f.name for f in frames], timings), indent=1) + "\n")
    os.replace(paths.partial, paths.final)
    write_text_atomic(paths.done_marker, json.dumps({"task_id": task.task_id, "frames": len(frames)}) + "\n")


def task_info(plan: TaskRenderPlan, frame_names: list[str], timings: dict[str, float]) -> dict:
    """task.json's content: ids, the resolved task and job, the plan's draws, the frames, timings."""
    lighting = plan.lighting
    return {
        "format": TASK_FORMAT,
        "format_version": TASK_FORMAT_VERSION,
        "generator_version": code_version(),
        "task": plan.task.to_dict(),
        "job": plan.job.resolved(),
        "subject_id": body_subject_key(plan.task.subject_id),
        "phenotype": plan.body.phenotype.to_dict(),
        "appearance": plan.body.appearance.to_dict(),
        "hdri_id": lighting.entry.id,
        "hdri_kind": lighting.entry.kind,
        "hdri_source": lighting.entry.source,
        "floor": plan.ground.kind,
        "hdri_rotation_z": lighting.rotation_z_radians,
        "hdri_intensity": lighting.intensity_multiplier,
        "view_transform": plan.preset.view_transform,
        "fps": plan.clip_fps,
        "frames": frame_names,
        "image_size": [plan.camera.image_width, plan.camera.image_height],  # this task's drawn size
        "camera": {
            "focal_length_mm": plan.camera.focal_length_mm,
            "sensor_width_mm": plan.camera.sensor_width_mm,
            "handheld": not plan.camera_track.is_fixed,
            "out_of_frame": plan.camera_track.out_of_frame,
            "person_height_fraction": plan.camera_track.person_height_fraction,
        },
        "timings": timings,
    }
