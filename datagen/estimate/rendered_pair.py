"""One rendered task -> one paired clip: the estimator on its frames, the fit, the clean motion.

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
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from datagen.estimate.ground_frame import ground_from_camera, ground_from_world, root_in_camera
from datagen.estimate.landmark_fit import FittedPose, fit_landmarks
from datagen.estimate.landmark_track import LandmarkTrack, fill_missing
from datagen.estimate.mediapipe_pose import PoseEstimator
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
    track: LandmarkTrack, intrinsics: np.ndarray, gravity: str, world_to_camera: np.ndarray | None = None
) -> tuple[FittedPose, LandmarkTrack, np.ndarray]:
    """The estimator's track fitted on the canonical body in the ground frame.

    Returns the fit, the track with undetected frames filled in, and the (4, 4)
    ground-from-camera transform the gravity mode gave.
    """
    filled = fill_missing(track)
    root_cam = root_in_camera(filled.world, filled.pixels, filled.visibility, intrinsics)
    transform = ground_from_camera(filled.world, root_cam, filled.visibility, gravity, world_to_camera)
    points = (filled.world + root_cam[:, None, :]) @ transform[:3, :3].T + transform[:3, 3]
    fit = fit_landmarks(points, filled.visibility, canonical_rest_offsets())
    return replace(fit, confidence=fit.confidence * track.detected[:, None]), filled, transform


def pair_from_track(
    task: RenderedTask, track: LandmarkTrack, estimator_name: str, estimator_version: str, gravity: str
) -> Clip:
    """The paired clip of ``task`` from the estimator's ``track`` over its frames."""
    gt = task.ground_truth
    if track.num_frames != len(gt["rotations_quat_wxyz"]):
        raise ValueError(
            f"{task.folder}: the estimator returned {track.num_frames} frames for {len(gt['rotations_quat_wxyz'])}"
        )
    # Frame 0's camera: the ground frame and the one calibration a real user would have.
    world_to_camera = gt["extrinsics_world_to_camera"][0].astype(np.float64)
    fit, filled, _ = fit_track(track, gt["intrinsics"], gravity, world_to_camera)
    canonical = canonical_rest_offsets()
    ground = ground_from_world(world_to_camera)
    clean = clean_in_ground_frame(gt["rotations_quat_wxyz"], gt["root_translation"], ground)
    camera_from_ground = gt["extrinsics_world_to_camera"].astype(np.float64) @ np.linalg.inv(ground)
    info, t = task.info, task.info["task"]
    confidence = fit.confidence
    return Clip(
        clip_id=t["task_id"],
        subject_id=info["subject_id"],
        performer_id=t["performer_id"],
        category=t["category"],
        motion_source=t["motion_source"],
        seed=int(t["seed"]) & ((1 << 63) - 1),
        estimator_name=estimator_name,
        estimator_version=estimator_version,
        gravity_mode=gravity,
        hdri_id=info["hdri_id"],
        rest_offsets=gt["rest_offsets"].astype(np.float32),
        canonical_offsets=canonical.astype(np.float32),
        noisy=Motion(fit.rotations_quat_wxyz.astype(np.float32), fit.root_translation.astype(np.float32)),
        noisy_confidence=confidence.astype(np.float32),
        clean=clean,
        camera=Camera(gt["intrinsics"].astype(np.float64), camera_from_ground, *task.image_size),
        landmarks=filled.as_array(),
        ground_truth_2d=gt["joints_2d"].astype(np.float32),
        ground_truth_2d_visibility=gt["visibility"].astype(np.float32),
    )


def estimate_rendered_task(task: RenderedTask, estimator: PoseEstimator, gravity: str = "level") -> tuple[Clip, dict]:
    """Run ``estimator`` over the task's frames and pair its fit with the ground truth.

    Returns the clip and timings: ``read_s`` (EXR to sRGB), ``estimate_s``, ``fit_s``, ``detected``.
    """
    start = time.perf_counter()
    frames = [to_uint8(task.display_frame(t)) for t in range(len(task.frame_paths))]
    width, height = task.image_size
    for path, frame in zip(task.frame_paths, frames):
        if frame.shape[:2] != (height, width):  # the intrinsics and the ground truth are in this size's pixels
            raise ValueError(
                f"{path}: {frame.shape[1]}x{frame.shape[0]} pixels; task.json image_size says {width}x{height}"
            )
    read_s = time.perf_counter() - start
    start = time.perf_counter()
    track = estimator.track(frames, task.ground_truth["intrinsics"])
    estimate_s = time.perf_counter() - start
    start = time.perf_counter()
    clip = pair_from_track(task, track, estimator.name, estimator.version, gravity)
    fit_s = time.perf_counter() - start
    return clip, {
        "read_s": read_s,
        "estimate_s": estimate_s,
        "fit_s": fit_s,
        "frames": len(frames),
        "detected": int(track.detected.sum()),
    }
