"""What one render task will be, decided before Blender is touched.

``plan_task_render`` takes the job, the task and its inputs (the motion clip, the HDRI
bank) and decides everything the render and its ground truth need: the subject's body,
the motion on that body, the camera, the lighting and floor, the render settings, the
frames, the output paths and every ground-truth array the rendered pixels do not
decide (visibility needs the rendered depth pass). Every random choice comes from the
task's seed, drawn in a fixed order, so the same task always gives the same plan.

Pure numpy: nothing here touches Blender, so a plan can be built and checked anywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from datagen.farm.job import JobSpec
from datagen.farm.tasks import RenderTask, task_folder
from datagen.kinematics import forward_kinematics
from datagen.motion.clip import MotionClip
from datagen.motion.subject_motion import motion_on_subject
from datagen.render.rendered_task import DONE_NAME
from datagen.scene.body.subject import SubjectBody, subject_body
from datagen.scene.camera import CameraRanges, CameraTrack, PinholeCamera, sample_camera_track
from datagen.scene.floor import GroundLook
from datagen.scene.hdri.bank import HdriEntry
from datagen.scene.hdri.lighting import LightingSample, sample_lighting
from datagen.scene.render_preset import RenderPreset

# Seed-sequence tags: each of a task's choices draws from a stream of its own seeded by
# (task seed, tag), so a change to one (a camera setting, the number of a sampler's
# attempts) never moves another.
CAMERA_STREAM = 0xCA3
LIGHTING_STREAM = 0x1167
FLOOR_STREAM = 0xF100
HANDS_STREAM = 0x4A4D


def task_rng(task: RenderTask, stream: int) -> np.random.Generator:
    """The Generator of one of a task's choices."""
    return np.random.default_rng([task.seed, stream])


@dataclass(frozen=True)
class TaskPaths:
    """Where a task's outputs go. Work happens in ``partial``, renamed to ``final`` when complete."""

    final: Path
    partial: Path

    @classmethod
    def of(cls, job: JobSpec, task: RenderTask) -> TaskPaths:
        final = task_folder(job, task)
        return cls(final, final.with_name(f".{task.task_id}.partial"))

    @property
    def frames_dir(self) -> Path:
        return self.partial / "frames"

    @property
    def frame_prefix(self) -> Path:
        """Blender's output path: it appends the 4-digit frame number and ``.exr``."""
        return self.frames_dir / "frame_"

    @property
    def ground_truth(self) -> Path:
        return self.partial / "ground_truth.npz"

    @property
    def contact_sheet(self) -> Path:
        return self.partial / "contact_sheet.png"

    @property
    def task_json(self) -> Path:
        return self.partial / "task.json"

    @property
    def done_marker(self) -> Path:
        """Written last, into the renamed folder."""
        return self.final / DONE_NAME


@dataclass(frozen=True)
class RenderPasses:
    """The view layer's passes beside Combined; Depth is always on (it decides visibility)."""

    normal: bool
    vector: bool
    object_index: bool  # Cycles only


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no single truth value
class TaskRenderPlan:
    """Everything one task's render decides, before any of it is rendered.

    Arrays (read-only), T = task.num_frames, J = 24 smpl24 joints, on the subject's skeleton:
        rotations_quat_wxyz: (T, J, 4) local rotations; root_translation: (T, 3) pelvis, metres.
        bone_rotations: (T, B, 3, 3) the body's B Anny bones, turned from their rest frames
            (world axes): the smpl24 pose plus the hands' finger poses.
        joints_3d: (T, J, 3) world joint positions; joints_2d: (T, J, 2) their pixels and
        joint_depths: (T, J) their depth along the view axis, metres, each frame through that
        frame's camera pose (``camera_track``: fixed, or drifting when handheld).
    """

    job: JobSpec
    task: RenderTask
    paths: TaskPaths
    body: SubjectBody
    rotations_quat_wxyz: np.ndarray
    root_translation: np.ndarray
    bone_rotations: np.ndarray
    joints_3d: np.ndarray
    camera_track: CameraTrack  # the lens, the drawn image size and a pose per frame
    joints_2d: np.ndarray
    joint_depths: np.ndarray
    lighting: LightingSample
    world_strength: float  # the HDRI's background strength: its exposure times the drawn intensity
    ground: GroundLook
    preset: RenderPreset
    passes: RenderPasses
    clip_frames: range  # the window of the source clip that is rendered
    render_frames: range  # Blender's frame numbers, 1..T
    clip_fps: float

    def __post_init__(self) -> None:
        for name in (
            "rotations_quat_wxyz",
            "root_translation",
            "bone_rotations",
            "joints_3d",
            "joints_2d",
            "joint_depths",
        ):
            getattr(self, name).setflags(write=False)

    @property
    def num_frames(self) -> int:
        return len(self.render_frames)

    @property
    def camera(self) -> PinholeCamera:
        """The lens, the image size and frame 0's pose."""
        return self.camera_track.camera

    @property
    def scene_fps(self) -> int:
        """Blender's whole-number frame rate."""
        return int(round(self.clip_fps))

    def ground_truth_arrays(self, visibility: np.ndarray) -> dict[str, np.ndarray]:
        """The arrays of ``ground_truth.npz``, in file order, given ``visibility`` (T, J) in {0, 1}."""
        return {
            "rotations_quat_wxyz": self.rotations_quat_wxyz.astype(np.float32),
            "root_translation": self.root_translation.astype(np.float32),
            "rest_offsets": self.body.offsets.astype(np.float32),
            "joints_3d": self.joints_3d.astype(np.float32),
            "joints_2d": self.joints_2d.astype(np.float32),
            "visibility": visibility,
            "intrinsics": self.camera.intrinsics,
            "extrinsics_world_to_camera": np.array(self.camera_track.world_to_camera),
        }


def camera_ranges(job: JobSpec) -> CameraRanges:
    """The job's camera settings and image sizes as the camera sampler's ranges."""
    c, r = job.camera, job.render
    return CameraRanges(
        distance_m=c.distance_m,
        height_m=c.height_m,
        focal_length_mm=c.focal_length_mm,
        sensor_width_mm=c.sensor_width_mm,
        image_sizes=r.image_sizes,
        person_height_fraction=c.person_height,
        partly_out_probability=c.partly_out,
        handheld_probability=c.handheld,
        handheld_amplitude_rad=float(np.radians(c.handheld_deg)),
    )


def plan_task_render(job: JobSpec, task: RenderTask, clip: MotionClip, bank: list[HdriEntry]) -> TaskRenderPlan:
    """Decide ``task``'s render: deterministic from the task (its seed, subject and clip window)."""
    body = subject_body(task.subject_id)
    clip_frames = range(task.start_frame, task.start_frame + task.num_frames)
    window = slice(clip_frames.start, clip_frames.stop)
    q, root = motion_on_subject(
        clip.rotations_quat_wxyz[window], clip.root_translation[window], clip.offsets, body.offsets, clip.fps
    )
    fk = forward_kinematics(q, body.offsets, root)
    joints = fk.positions
    bones = body.bone_rotations(fk.rotations, task_rng(task, HANDS_STREAM), clip.fps)
    ranges = replace(camera_ranges(job), head_top_m=body.head_top_m)  # this body's scalp
    camera = sample_camera_track(task_rng(task, CAMERA_STREAM), ranges, joints, clip.fps)
    lighting = sample_lighting(task_rng(task, LIGHTING_STREAM), bank, job.lighting.intensity)
    # A shadow catcher under a photographic map, a material floor otherwise.
    ground = GroundLook.sample(task_rng(task, FLOOR_STREAM), lighting.entry.source)
    r = job.render
    return TaskRenderPlan(
        job=job,
        task=task,
        paths=TaskPaths.of(job, task),
        body=body,
        rotations_quat_wxyz=q,
        root_translation=root,
        bone_rotations=bones,
        joints_3d=joints,
        camera_track=camera,
        joints_2d=camera.project(joints),
        joint_depths=camera.depths(joints),
        lighting=lighting,
        world_strength=lighting.intensity_multiplier * 2.0**lighting.entry.suggested_exposure_ev,
        ground=ground,
        preset=RenderPreset(  # this clip's drawn image size
            r.preset,
            r.engine,
            (camera.image_width, camera.image_height),
            r.samples,
            r.denoise,
            threads=job.executor.threads_per_worker,
            max_bounces=r.max_bounces,
            denoise_quality=r.denoise_quality,
        ),
        passes=RenderPasses(
            normal="normal" in r.passes,
            vector="vector" in r.passes,
            object_index="object_index" in r.passes and r.engine == "CYCLES",
        ),
        clip_frames=clip_frames,
        render_frames=range(1, task.num_frames + 1),
        clip_fps=clip.fps,
    )
