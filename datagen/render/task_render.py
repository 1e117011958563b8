"""Rendering one task: the scene built from the task's seed, every frame as multilayer EXR,
and the task's ground truth beside the frames.

Output, under ``<output_root>/<job name>/<task_id>/`` (format version 1)::

    frames/frame_0001.exr ...   multilayer EXR, one part per pass: ViewLayer.Combined (RGBA),
                                ViewLayer.Depth (Z, metres along the view axis),
                                ViewLayer.Normal, ViewLayer.Vector, ViewLayer.Object Index
                                (the subject is index 1)
    ground_truth.npz            clean rotations_quat_wxyz (T, J, 4), root_translation (T, 3),
                                rest_offsets (J, 3), joints_3d (T, J, 3), joints_2d (T, J, 2)
                                pixels, visibility (T, J) in {0, 1}, intrinsics (3, 3),
                                extrinsics_world_to_camera (T, 4, 4)
    contact_sheet.png           a few frames with the ground-truth skeleton drawn on
    task.json                   ids (task, clip, performer, subject, HDRI), category, seed,
                                view transform, lighting, the resolved task and job, timings
    done.json                   written last, atomically: the task is complete

Work happens in ``.<task_id>.partial/``, renamed to ``<task_id>/`` before ``done.json``
is written, so nothing half-written ever looks finished.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from datagen.atomic_file import write_text_atomic
from datagen.farm.job import JobSpec
from datagen.farm.tasks import RenderTask
from datagen.kinematics import forward_kinematics
from datagen.motion.clip import MotionClip
from datagen.motion.subject_motion import motion_on_subject
from datagen.render.rendered_task import DONE_NAME, TASK_FORMAT, TASK_FORMAT_VERSION, display_srgb, read_pass
from datagen.render.task_contact_sheet import sheet_frames, write_task_contact_sheet
from datagen.scene.body import build_body_mesh, sample_appearance, sample_body_shape
from datagen.scene.camera import CameraRanges, point_depths, project_points, sample_camera
from datagen.scene.hdri.image_files import read_hdri
from datagen.scene.hdri.lighting import sample_lighting
from datagen.scene.render_preset import RenderPreset
from datagen.version import code_version

# A joint counts as visible when it is in the frame and at most this far behind the
# surface the depth pass sees at its pixel (joints sit inside the body).
VISIBILITY_DEPTH_TOLERANCE_M = 0.12
SUBJECT_CACHE_SIZE = 8  # bodies a worker keeps (a job cycles through its subjects)


@functools.lru_cache(maxsize=SUBJECT_CACHE_SIZE)
def subject_body(subject_id: int):
    """(appearance, mesh) of a subject: deterministic from its id, a few seconds to build, so kept."""
    shape = sample_body_shape(subject_id)
    appearance = sample_appearance(subject_id, shape)
    return appearance, build_body_mesh(shape, appearance)


def task_dir(job: JobSpec, task: RenderTask) -> Path:
    return Path(job.output_root) / job.name / task.task_id


def is_done(job: JobSpec, task: RenderTask) -> bool:
    return (task_dir(job, task) / DONE_NAME).is_file()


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
    import bpy

    from datagen.render.blender_camera import add_camera
    from datagen.render.rig import build_subject, keyframe_motion
    from datagen.render.scene_builder import GroundLook, add_ground, apply_render_preset, reset_scene, set_world_hdri

    final = task_dir(job, task)
    if (final / DONE_NAME).is_file():
        return final
    partial = final.with_name(f".{task.task_id}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    shutil.rmtree(final, ignore_errors=True)  # a folder without done.json is unfinished
    (partial / "frames").mkdir(parents=True)
    timings: dict[str, float] = {}
    start = time.perf_counter()

    # -- everything random, from the task's seed, in a fixed order -----------------------
    rng = np.random.default_rng(task.seed)
    appearance, mesh = subject_body(task.subject_id)
    window = slice(task.start_frame, task.start_frame + task.num_frames)
    q, root = motion_on_subject(
        clip.rotations_quat_wxyz[window], clip.root_translation[window], clip.offsets, mesh.offsets, clip.fps
    )
    joints = forward_kinematics(q, mesh.offsets, root).positions  # (T, J, 3)
    r = job.render
    c = job.camera
    ranges = CameraRanges(
        distance_m=c.distance_m,
        height_m=c.height_m,
        focal_length_mm=c.focal_length_mm,
        sensor_width_mm=c.sensor_width_mm,
        image_width=r.resolution[0],
        image_height=r.resolution[1],
    )
    camera = sample_camera(rng, ranges, joints)
    lighting = sample_lighting(rng, bank, job.lighting.intensity)
    ground = GroundLook.sample(rng)
    timings["plan_s"] = time.perf_counter() - start

    # -- the scene ------------------------------------------------------------------
    t0 = time.perf_counter()
    preset = RenderPreset(
        r.preset, r.engine, tuple(r.resolution), r.samples, r.denoise, threads=job.executor.threads_per_worker
    )
    scene = reset_scene()
    apply_render_preset(scene, preset)
    arm, _ = build_subject(scene, mesh, appearance)
    keyframe_motion(arm, q, root, mesh.joint_positions[0])
    add_ground(scene, ground)
    entry = lighting.entry
    read_hdri(entry.path)  # read whole and checked finite first: Blender may take a damaged file without a word
    set_world_hdri(
        scene,
        str(entry.path),
        lighting.rotation_z_radians,
        lighting.intensity_multiplier * 2.0**entry.suggested_exposure_ev,
    )
    add_camera(scene, camera)
    layer = scene.view_layers[0]
    layer.use_pass_z = True  # always: depth decides the ground-truth visibility
    layer.use_pass_normal = "normal" in r.passes
    layer.use_pass_vector = "vector" in r.passes
    layer.use_pass_object_index = "object_index" in r.passes and r.engine == "CYCLES"
    scene.render.use_motion_blur = False  # the Vector pass needs it off
    scene.render.use_persistent_data = True  # 3x faster frames: Cycles keeps its scene between frames
    settings = scene.render.image_settings
    settings.media_type = "MULTI_LAYER_IMAGE"  # bpy 5.0: before choosing multilayer EXR
    settings.file_format = "OPEN_EXR_MULTILAYER"
    settings.color_depth = "32"
    scene.frame_start, scene.frame_end = 1, task.num_frames
    scene.render.fps = int(round(clip.fps))
    scene.render.filepath = str(partial / "frames" / "frame_")
    timings["scene_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    bpy.ops.render.render(animation=True)
    timings["render_s"] = time.perf_counter() - t0
    timings["render_s_per_frame"] = timings["render_s"] / task.num_frames

    # -- ground truth ---------------------------------------------------------------------
    frames = sorted((partial / "frames").glob("frame_*.exr"))
    if len(frames) != task.num_frames:
        raise RuntimeError(f"{task.task_id}: rendered {len(frames)} frames of {task.num_frames}")
    pixels = project_points(camera, joints)  # (T, J, 2)
    depths = point_depths(camera, joints)  # (T, J)
    visibility = np.stack(
        [joint_visibility(pixels[t], depths[t], read_pass(f, "Depth")[..., 0]) for t, f in enumerate(frames)]
    )
    np.savez_compressed(
        partial / "ground_truth.npz",
        rotations_quat_wxyz=q.astype(np.float32),
        root_translation=root.astype(np.float32),
        rest_offsets=mesh.offsets.astype(np.float32),
        joints_3d=joints.astype(np.float32),
        joints_2d=pixels.astype(np.float32),
        visibility=visibility,
        intrinsics=camera.intrinsics,
        extrinsics_world_to_camera=np.tile(camera.world_to_camera, (task.num_frames, 1, 1)),
    )
    timings["total_s"] = time.perf_counter() - start
    info = {
        "format": TASK_FORMAT,
        "format_version": TASK_FORMAT_VERSION,
        "generator_version": code_version(),
        "task": task.to_dict(),
        "job": job.resolved(),
        "subject_id": f"body:{task.subject_id:04d}",
        "hdri_id": entry.id,
        "hdri_kind": entry.kind,
        "hdri_rotation_z": lighting.rotation_z_radians,
        "hdri_intensity": lighting.intensity_multiplier,
        "view_transform": preset.view_transform,
        "fps": clip.fps,
        "frames": [f.name for f in frames],
        "image_size": list(r.resolution),
        "timings": timings,
    }
    shown = sheet_frames(task.num_frames)
    write_task_contact_sheet(
        [display_srgb(read_pass(frames[t], "Combined")[..., :3], preset.view_transform) for t in shown],
        shown,
        pixels[shown],
        visibility[shown],
        partial / "contact_sheet.png",
        title=task.task_id,
    )
    write_text_atomic(partial / "task.json", json.dumps(info, indent=1) + "\n")
    os.replace(partial, final)
    write_text_atomic(final / DONE_NAME, json.dumps({"task_id": task.task_id, "frames": len(frames)}) + "\n")
    return final
