"""Schema v1 of the paired-motion shard: names, allowed values, and the in-memory records.

A shard is one HDF5 file (``*.h5``)::

    /                      attrs: schema, schema_version, kind, skeleton, up_axis, units,
                                  fps, rotation, generator_version, job (JSON), num_clips
    /skeleton/joint_names  (J,)  fixed-length ASCII
    /skeleton/parents      (J,)  int32, -1 for the root
    /skeleton/mirror_indices (J,) int32
    /clips/<clip_id>/      attrs: clip_id, subject_id, performer_id, category,
                                  motion_source, seed, estimator_name, estimator_version,
                                  gravity_mode, hdri_id, num_frames,
                                  variant (JSON, optional: the image-space variant the
                                  estimate ran on, ``datagen.estimate.image_variants``)
        rest_offsets            (J, 3)    float32  the subject's body, metres
        canonical_offsets       (J, 3)    float32  the body the estimator fit used
        clean/rotations_quat_wxyz  (T, J, 4) float32  (pairs only)
        clean/root_translation     (T, 3)    float32  (pairs only)
        noisy/rotations_quat_wxyz  (T, J, 4) float32
        noisy/root_translation     (T, 3)    float32
        noisy/confidence           (T, J)    float32  in [0, 1]
        camera/intrinsics               (3, 3)    float64  pixels   (optional group)
        camera/extrinsics_world_to_camera (T, 4, 4) float64, OpenCV camera axes
        landmarks               (T, L, C) float32  raw estimator output (optional)
        ground_truth_2d         (T, J, 2) float32  projected clean joints, pixels (optional)
        ground_truth_2d_visibility (T, J) float32  (optional, with ground_truth_2d)

Every dataset is chunked (along time where it has one) with the fletcher32 checksum on.
A *stream* shard (``kind="stream"``) has the same layout with no ``clean`` group: an
estimator's output with nothing to pair it with, which ``trainer refine`` reads.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

SCHEMA_NAME = "mocap-refinery/pairs"
SCHEMA_VERSION = 1
SUPPORTED_SCHEMA_VERSIONS = (1,)

KIND_PAIRS = "pairs"
KIND_STREAM = "stream"
KINDS = (KIND_PAIRS, KIND_STREAM)

# level: a level camera was assumed; known: calibrated gravity; none: the noisy stream
# did not come through a camera (simulated or analytic noise).
GRAVITY_MODES = ("level", "known", "none")
COMPRESSIONS = ("lzf", "gzip", "none")

UP_AXIS = "Z"
UNITS = "m"
ROTATION_FORMAT = "quat_wxyz"

# Group names in HDF5 may not contain '/', and '.' alone is special.
CLIP_ID_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.:+-]{0,127}$")

ROOT_ATTRS = (
    "schema", "schema_version", "kind", "skeleton", "up_axis", "units", "fps",
    "rotation", "generator_version", "job", "num_clips",
)  # fmt: skip
CLIP_STR_ATTRS = (
    "clip_id", "subject_id", "performer_id", "category", "motion_source",
    "estimator_name", "estimator_version", "gravity_mode", "hdri_id",
)  # fmt: skip
CLIP_INT_ATTRS = ("seed", "num_frames")
CLIP_VARIANT_ATTR = "variant"  # JSON object; absent: the estimate ran on the rendered frames as they are

MOTION_ROTATIONS = "rotations_quat_wxyz"
MOTION_TRANSLATION = "root_translation"
NOISY_CONFIDENCE = "confidence"
CAMERA_INTRINSICS = "intrinsics"
CAMERA_EXTRINSICS = "extrinsics_world_to_camera"

# Frames per chunk along time: ~100 kB rotation chunks read fast and compress well.
TIME_CHUNK = 256


@dataclass(frozen=True)
class Motion:
    """A motion track: ``rotations_quat_wxyz`` (T, J, 4) local, ``root_translation`` (T, 3) metres."""

    rotations_quat_wxyz: np.ndarray
    root_translation: np.ndarray

    @property
    def num_frames(self) -> int:
        return int(self.rotations_quat_wxyz.shape[0])


@dataclass(frozen=True)
class Camera:
    """``intrinsics`` (3, 3) in pixels; ``extrinsics_world_to_camera`` (T, 4, 4), OpenCV axes
    (x right, y down, z forward); image size in pixels."""

    intrinsics: np.ndarray
    extrinsics_world_to_camera: np.ndarray
    image_width: int
    image_height: int


@dataclass(frozen=True)
class Clip:
    """One clip of a shard: metadata, bodies, the noisy stream and (for pairs) the clean one.

    Identifiers are namespaced by source (``body:0042``, ``cmu:07``), so a split by
    subject and by performer never mixes sources by accident.
    """

    clip_id: str
    subject_id: str
    performer_id: str
    category: str
    motion_source: str
    seed: int
    estimator_name: str
    estimator_version: str
    gravity_mode: str
    hdri_id: str
    rest_offsets: np.ndarray  # (J, 3) the subject's body
    canonical_offsets: np.ndarray  # (J, 3) the body the estimator fit used
    noisy: Motion
    noisy_confidence: np.ndarray  # (T, J)
    clean: Motion | None = None
    camera: Camera | None = None
    landmarks: np.ndarray | None = None  # (T, L, C)
    ground_truth_2d: np.ndarray | None = None  # (T, J, 2)
    ground_truth_2d_visibility: np.ndarray | None = None  # (T, J)
    variant: dict | None = None  # the image-space variant's record (``ImageVariant.to_dict()``)

    @property
    def num_frames(self) -> int:
        return self.noisy.num_frames


@dataclass(frozen=True)
class ShardHeader:
    """The root attributes and skeleton of a shard."""

    schema_version: int
    kind: str
    skeleton: str
    fps: float
    generator_version: str
    job: dict = field(default_factory=dict)
    joint_names: tuple[str, ...] = ()
    parents: tuple[int, ...] = ()
    mirror_indices: tuple[int, ...] = ()
    num_clips: int = 0


class ShardError(Exception):
    """A shard cannot be written or read; the message names the file and what is wrong."""
