"""One rendered task -> K paired clips: the estimator on its frames and on K-1 image-space
variants of them (``datagen.estimate.image_variants``), each fit paired with the clean motion.

Both motions are expressed in the clip's ground frame (``datagen.estimate.ground_frame``);
the stored camera extrinsics map that frame to the camera, frame by frame, so projecting
frame t's clean joints with frame t's extrinsics gives the task's ``joints_2d[t]``.

A handheld camera turns a little during the clip. The ground frame is that of frame 0's
camera, fixed to the world: the clean motion stays the true motion, and the shard's
camera record keeps every frame's pose (T, 4, 4). The estimate is built as a real user's
would be, from the images alone with one camera-to-ground transform for the whole clip
(the clip's gravity mode: ``level``, the default, from the images; ``known``, frame 0's
calibration), so the camera's drift shows up in it as
motion of the body: an error the refiner learns to remove, as it must on real footage.

A variant changes the images only, never the estimated stream: a flipped variant pairs the
estimate with the clean motion, body and camera reflected left to right; a dropped-frame
variant with the clean motion at the frames it kept; a crop with the new intrinsics and 2D
ground truth. Its record (``ImageVariant.to_dict()``) goes into the clip's ``variant``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from datagen.estimate.ground_frame import (
    VIEW_CHOICES,
    ground_from_camera,
    ground_from_world,
    root_in_camera,
    turned_onto_viewing_ray,
)
from datagen.estimate.image_variants import ImageVariant, VariedFrames, apply_variant, sample_variant
from datagen.estimate.landmark_fit import FittedPose, fit_landmarks
from datagen.estimate.landmark_track import LandmarkTrack, fill_missing
from datagen.estimate.mediapipe_pose import PoseEstimator
from datagen.farm.job import EstimateSettings
from datagen.mirror import mirror_motion
from datagen.render.rendered_task import RenderedTask
from datagen.rotations import matrix_to_quat_wxyz, quat_wxyz_multiply
from datagen.shards.schema import Camera, Clip, Motion
from datagen.skeleton import canonical_rest_offsets


def to_uint8(srgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) display sRGB in [0, 1] -> (H, W, 3) uint8."""
    return np.clip(np.round(srgb * 255.0), 0, 255).astype(np.uint8)


def clean_in_ground_frame(
    rotations_quat_wxyz: np.ndarray, root_translation: np.ndarray, ground_from_world_matrix: np.ndarray
) -> Motion:
    """The ground-truth motion (world frame) moved rigidly into the ground frame."""
    R, t = ground_from_world_matrix[:3, :3], ground_from_world_matrix[:3, 3]
    q = rotations_quat_wxyz.astype(np.float64).copy()
    q[:, 0] = quat_wxyz_multiply(matrix_to_quat_wxyz(R), q[:, 0])
    return Motion(q.astype(np.float32), (root_translation @ R.T + t).astype(np.float32))


def fit_track(
    track: LandmarkTrack,
    intrinsics: np.ndarray,
    gravity: str,
    world_to_camera: np.ndarray | None = None,
    view: str = "camera",
) -> tuple[FittedPose, LandmarkTrack, np.ndarray]:
    """The estimator's track fitted on the canonical body in the ground frame.

    ``view`` (``VIEW_CHOICES``): the landmarks in the estimator's camera axes, or turned onto the
    viewing ray (both of its angles, or one). Returns the fit, the track with undetected frames
    filled in, and the (4, 4) ground-from-camera transform the gravity mode gave.
    """
    if view not in VIEW_CHOICES:
        raise ValueError(f"view {view!r}: allowed {', '.join(VIEW_CHOICES)}")
    filled = fill_missing(track)
    world = filled.world
    root_cam = root_in_camera(world, filled.pixels, filled.visibility, intrinsics)
    if view != "camera":
        world = turned_onto_viewing_ray(world, root_cam, {"ray": "both", "ray-yaw": "yaw", "ray-pitch": "pitch"}[view])
        root_cam = root_in_camera(world, filled.pixels, filled.visibility, intrinsics)  # for the turned landmarks
    transform = ground_from_camera(world, root_cam, filled.visibility, gravity, world_to_camera)
    points = (world + root_cam[:, None, :]) @ transform[:3, :3].T + transform[:3, 3]
    fit = fit_landmarks(points, filled.visibility, canonical_rest_offsets())
    return replace(fit, confidence=fit.confidence * track.detected[:, None]), filled, transform


def refit_clip(clip: Clip, view: str = "camera") -> FittedPose:
    """A shard clip's noisy stream made again from the landmarks it stores, by ``fit_track`` with its
    intrinsics, gravity mode and frame-0 camera (``view="camera"`` gives its stored ``noisy`` motion and
    confidence); a frame counts as detected where the stored confidence is above 0."""
    detected = clip.noisy_confidence.max(axis=1) > 0
    track = LandmarkTrack.from_array(clip.landmarks, detected)
    camera = clip.camera
    fit, _, _ = fit_track(track, camera.intrinsics, clip.gravity_mode, camera.extrinsics_world_to_camera[0], view)
    return fit


# A horizontal image flip is the reflection x -> -x in camera axes; the flipped pair's
# world is the clean one reflected through the ground frame's YZ plane (``datagen.mirror``).
REFLECT_X = np.diag([-1.0, 1.0, 1.0, 1.0])
# Seed-sequence tag of a task's image-space variants (see datagen.render.task_plan's streams).
VARIANT_STREAM = 0x7A41A7


def variant_clip_id(task_id: str, index: int) -> str:
    """The clip id of variant ``index`` of a render: the task id for the unvaried estimate."""
    return task_id if index == 0 else f"{task_id}:v{index}"


def task_id_of_clip(clip_id: str) -> str:
    """The render task a clip was estimated from (inverse of :func:`variant_clip_id`)."""
    return clip_id.split(":v", 1)[0]


def task_variants(task: RenderedTask, settings: EstimateSettings) -> list[ImageVariant]:
    """The task's ``settings.variants`` image-space variants, the unvaried one first: from (task seed, k) alone."""
    seed = int(task.info["task"]["seed"])
    weights = settings.variant_weights or None
    return [
        sample_variant(
            np.random.default_rng([seed, VARIANT_STREAM, k]),
            k,
            settings.variant_kinds,
            weights,
            settings.ops_per_variant,
            task.image_size,
            float(task.info["fps"]),
            joints_2d=task.ground_truth["joints_2d"],  # crops and occluders aimed at the person
        )
        for k in range(settings.variants)
    ]


def pair_from_track(
    task: RenderedTask,
    track: LandmarkTrack,
    estimator_name: str,
    estimator_version: str,
    gravity: str,
    variant: ImageVariant | None = None,
    varied: VariedFrames | None = None,
) -> Clip:
    """The paired clip of ``task`` from the estimator's ``track`` over its frames, or over the
    frames of an image-space ``variant`` (``varied``: its frames' geometry, from ``apply_variant``)."""
    gt = task.ground_truth
    # Frame 0's camera: the ground frame and the one calibration a real user would have.
    ground = ground_from_world(gt["extrinsics_world_to_camera"][0].astype(np.float64))
    clean = clean_in_ground_frame(gt["rotations_quat_wxyz"], gt["root_translation"], ground)
    camera_from_ground = gt["extrinsics_world_to_camera"].astype(np.float64) @ np.linalg.inv(ground)
    rest = gt["rest_offsets"].astype(np.float32)
    intrinsics, (width, height) = gt["intrinsics"].astype(np.float64), task.image_size
    joints_2d, visibility = gt["joints_2d"], gt["visibility"]
    if varied is not None:
        kept = varied.frame_indices  # a dropped-frame variant keeps every k-th frame
        clean = Motion(clean.rotations_quat_wxyz[kept], clean.root_translation[kept])
        camera_from_ground = camera_from_ground[kept]
        if varied.flipped:
            q, root, rest = mirror_motion(clean.rotations_quat_wxyz, clean.root_translation, rest)
            clean = Motion(q, root)
            camera_from_ground = REFLECT_X @ camera_from_ground @ REFLECT_X
        intrinsics, (width, height) = varied.intrinsics, varied.image_size
        joints_2d, visibility = varied.joints_2d, varied.visibility
    if track.num_frames != clean.num_frames:
        raise ValueError(f"{task.folder}: the estimator returned {track.num_frames} frames for {clean.num_frames}")
    # In the ground frame, frame 0's camera is its own calibration (gravity "known").
    fit, filled, _ = fit_track(track, intrinsics, gravity, camera_from_ground[0])
    info, t = task.info, task.info["task"]
    return Clip(
        clip_id=variant_clip_id(t["task_id"], variant.index if variant is not None else 0),
        subject_id=info["subject_id"],
        performer_id=t["performer_id"],
        category=t["category"],
        motion_source=t["motion_source"],
        seed=int(t["seed"]) & ((1 << 63) - 1),
        estimator_name=estimator_name,
        estimator_version=estimator_version,
        gravity_mode=gravity,
        hdri_id=info["hdri_id"],
        rest_offsets=rest.astype(np.float32),
        canonical_offsets=canonical_rest_offsets().astype(np.float32),
        noisy=Motion(fit.rotations_quat_wxyz.astype(np.float32), fit.root_translation.astype(np.float32)),
        noisy_confidence=fit.confidence.astype(np.float32),
        clean=Motion(clean.rotations_quat_wxyz.astype(np.float32), clean.root_translation.astype(np.float32)),
        camera=Camera(intrinsics, camera_from_ground, int(width), int(height)),
        landmarks=filled.as_array(),
        ground_truth_2d=np.asarray(joints_2d, np.float32),
        ground_truth_2d_visibility=np.asarray(visibility, np.float32),
        variant=variant.to_dict() if variant is not None else None,
    )


def read_display_frames(task: RenderedTask) -> list[np.ndarray]:
    """(H, W, 3) uint8 display sRGB of every frame, checked against the size task.json records."""
    frames = [to_uint8(task.display_frame(t)) for t in range(len(task.frame_paths))]
    width, height = task.image_size
    for path, frame in zip(task.frame_paths, frames):
        if frame.shape[:2] != (height, width):  # the intrinsics and the ground truth are in this size's pixels
            raise ValueError(
                f"{path}: {frame.shape[1]}x{frame.shape[0]} pixels; task.json image_size says {width}x{height}"
            )
    return frames


def estimate_rendered_task(
    task: RenderedTask,
    estimator: PoseEstimator,
    gravity: str = "level",
    variants: Sequence[ImageVariant] = (),
) -> tuple[list[Clip], dict]:
    """Run ``estimator`` over the task's frames, once per image-space variant (from a fresh
    tracker each time; none given: the frames as rendered), and pair each fit with the ground truth.

    Returns the clips, one per variant, and timings: ``read_s`` (EXR to sRGB), ``vary_s``,
    ``estimate_s``, ``fit_s`` (summed over variants), ``frames`` (estimated, over variants),
    ``detected``, per pair made ``variants`` (label, frames, detected, fps), and the labels of
    ``undetected_variants``: variants in which the estimator found nobody make no pair.
    A ValueError when no variant has a detection.
    """
    start = time.perf_counter()
    frames = read_display_frames(task)
    read_s = time.perf_counter() - start
    gt = task.ground_truth
    timing = {"read_s": read_s, "vary_s": 0.0, "estimate_s": 0.0, "fit_s": 0.0, "frames": 0, "detected": 0}
    timing["variants"], timing["undetected_variants"] = [], []
    clips = []
    for variant in variants or (None,):
        start = time.perf_counter()
        varied = None
        if variant is not None and variant.ops:
            varied = apply_variant(
                variant, frames, gt["intrinsics"], gt["joints_2d"], gt["visibility"], float(task.info["fps"])
            )
        timing["vary_s"] += time.perf_counter() - start
        start = time.perf_counter()
        track = estimator.track(varied.frames if varied else frames, varied.intrinsics if varied else gt["intrinsics"])
        timing["estimate_s"] += time.perf_counter() - start
        label = variant.label if variant is not None else "none"
        fps = varied.fps if varied else float(task.info["fps"])
        detected = int(track.detected.sum())
        timing["frames"] += track.num_frames
        timing["detected"] += detected
        if not detected:  # this variant hid the person from the estimator: no pair from it, the others stand
            timing["undetected_variants"].append(label)
            continue
        start = time.perf_counter()
        clips.append(pair_from_track(task, track, estimator.name, estimator.version, gravity, variant, varied))
        timing["fit_s"] += time.perf_counter() - start
        timing["variants"].append({"label": label, "frames": track.num_frames, "detected": detected, "fps": fps})
    if not clips:
        raise ValueError(f"{task.folder}: no detection in any of the {len(frames)} frames, in any of its variants")
    return clips, timing
