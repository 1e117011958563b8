"""Small analytic example clips: a valid shard without any rendering, for checking an
install, a loader or the shard format itself (``datagen shards example``).

The clean motion is a walk-like swing of hips, knees, shoulders and elbows with the
root walking along a gently turning path; the noisy stream is the clean one with
Gaussian rotation jitter and translation noise. This is not estimator noise: real
pairs come from the render and estimate stages.
"""

from __future__ import annotations

import numpy as np

from datagen.rotations import axis_angle_to_quat_wxyz, quat_wxyz_about_z, quat_wxyz_multiply
from datagen.shards.schema import Clip, Motion
from datagen.skeleton import JOINT_INDEX, NUM_JOINTS, canonical_pelvis_height, canonical_rest_offsets

EXAMPLE_SOURCE = "analytic-example"
EXAMPLE_ESTIMATOR = "gaussian-jitter"


def example_motion(num_frames: int, fps: float, rng: np.random.Generator, body_scale: float = 1.0) -> Motion:
    """A walk-like clean motion: (T, J, 4) local quat_wxyz and (T, 3) root translation.

    ``body_scale`` scales the canonical body's stature (pelvis height and stride).
    """
    t = np.arange(num_frames) / fps
    cadence = rng.uniform(0.8, 1.1)  # strides per second
    phase = 2 * np.pi * cadence * t
    swing = rng.uniform(0.35, 0.55)
    axis_angle = np.zeros((num_frames, NUM_JOINTS, 3))
    # Hips flex about the body's left-right (x) axis in opposition; knees bend on the back swing.
    axis_angle[:, JOINT_INDEX["left_hip"], 0] = -swing * np.sin(phase)
    axis_angle[:, JOINT_INDEX["right_hip"], 0] = swing * np.sin(phase)
    axis_angle[:, JOINT_INDEX["left_knee"], 0] = 0.6 * np.clip(np.sin(phase - 1.2), 0, None)
    axis_angle[:, JOINT_INDEX["right_knee"], 0] = 0.6 * np.clip(-np.sin(phase - 1.2), 0, None)
    # Arms down from the T-pose (about the forward axis) and swinging against the legs.
    axis_angle[:, JOINT_INDEX["left_shoulder"], 1] = 1.2
    axis_angle[:, JOINT_INDEX["right_shoulder"], 1] = -1.2
    axis_angle[:, JOINT_INDEX["left_shoulder"], 0] = 0.4 * swing * np.sin(phase)
    axis_angle[:, JOINT_INDEX["right_shoulder"], 0] = -0.4 * swing * np.sin(phase)
    axis_angle[:, JOINT_INDEX["left_elbow"], 2] = -0.3  # forearms bend forward (-Y)
    axis_angle[:, JOINT_INDEX["right_elbow"], 2] = 0.3
    axis_angle[:, JOINT_INDEX["spine1"], 2] = 0.05 * np.sin(phase)
    local = axis_angle_to_quat_wxyz(axis_angle)

    turn_rate = rng.uniform(-0.3, 0.3)  # rad/s
    heading = rng.uniform(-np.pi, np.pi) + turn_rate * t
    local[:, 0] = quat_wxyz_multiply(quat_wxyz_about_z(heading), local[:, 0])
    speed = 1.3 * cadence * body_scale
    forward = np.stack([np.sin(heading), -np.cos(heading)], axis=-1)  # the body faces -Y at yaw 0
    xy = np.cumsum(forward * speed / fps, axis=0)
    z = body_scale * (canonical_pelvis_height() - 0.03 + 0.02 * np.cos(2 * phase))
    return Motion(local, np.concatenate([xy, z[:, None]], axis=-1))


def jitter_motion(
    clean: Motion, rng: np.random.Generator, rotation_sigma: float = 0.05, translation_sigma: float = 0.01
) -> Motion:
    """The clean motion with per-frame Gaussian rotation (radians) and translation (metres) noise."""
    noise = axis_angle_to_quat_wxyz(rng.normal(0, rotation_sigma, clean.rotations_quat_wxyz.shape[:-1] + (3,)))
    rotations = quat_wxyz_multiply(clean.rotations_quat_wxyz, noise)
    rotations /= np.linalg.norm(rotations, axis=-1, keepdims=True)
    translation = clean.root_translation + rng.normal(0, translation_sigma, clean.root_translation.shape)
    return Motion(rotations, translation)


def example_clip(index: int, num_frames: int = 120, fps: float = 30.0, seed: int = 0) -> Clip:
    """Example clip number ``index``; deterministic in (seed, index)."""
    rng = np.random.default_rng([seed, index])
    body_scale = rng.uniform(0.9, 1.1)
    clean = example_motion(num_frames, fps, rng, body_scale)
    noisy = jitter_motion(clean, rng)
    offsets = canonical_rest_offsets() * body_scale
    return Clip(
        clip_id=f"example-{index:04d}",
        subject_id=f"example:{index % 4:02d}",
        performer_id=f"example:{index:04d}",
        category="locomotion",
        motion_source=EXAMPLE_SOURCE,
        seed=int(seed * 1_000_003 + index),
        estimator_name=EXAMPLE_ESTIMATOR,
        estimator_version="1",
        gravity_mode="none",
        hdri_id="none",
        rest_offsets=offsets,
        canonical_offsets=canonical_rest_offsets(),
        noisy=noisy,
        noisy_confidence=rng.uniform(0.6, 1.0, (num_frames, NUM_JOINTS)),
        clean=clean,
    )
