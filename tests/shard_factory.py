"""Clips with every field filled, for shard tests (float32 arrays, so round trips are exact)."""

from __future__ import annotations

import numpy as np
from conftest import random_quat_wxyz

from datagen.shards import Camera, Clip, Motion
from datagen.skeleton import canonical_rest_offsets


def full_clip(
    rng: np.random.Generator,
    clip_id: str = "clip-0000",
    num_frames: int = 40,
    category: str = "locomotion",
    subject: str = "body:0001",
    with_optional: bool = True,
    stream: bool = False,
) -> Clip:
    f32 = np.float32
    T = num_frames
    K = np.array([[500.0, 0, 128], [0, 500.0, 128], [0, 0, 1]])
    extrinsics = np.tile(np.eye(4), (T, 1, 1))
    extrinsics[:, :3, 3] = rng.normal(size=3)
    return Clip(
        clip_id=clip_id,
        subject_id=subject,
        performer_id="cmu:07",
        category=category,
        motion_source="cmu/07_01.bvh",
        seed=int(rng.integers(2**40)),
        estimator_name="mediapipe-blazepose",
        estimator_version="0.10.21",
        gravity_mode="level",
        hdri_id="hdri:07",
        rest_offsets=(canonical_rest_offsets() * rng.uniform(0.9, 1.1)).astype(f32),
        canonical_offsets=canonical_rest_offsets().astype(f32),
        noisy=Motion(random_quat_wxyz(rng, (T, 24), f32), rng.normal(size=(T, 3)).astype(f32)),
        noisy_confidence=rng.uniform(size=(T, 24)).astype(f32),
        clean=None if stream else Motion(random_quat_wxyz(rng, (T, 24), f32), rng.normal(size=(T, 3)).astype(f32)),
        camera=Camera(K, extrinsics, 256, 256) if with_optional else None,
        landmarks=rng.normal(size=(T, 33, 5)).astype(f32) if with_optional else None,
        ground_truth_2d=rng.uniform(0, 256, (T, 24, 2)).astype(f32) if with_optional else None,
        ground_truth_2d_visibility=rng.uniform(size=(T, 24)).astype(f32) if with_optional else None,
    )
