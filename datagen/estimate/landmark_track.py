"""A clip's estimator output: 33 landmarks per frame, with frames that had no detection.

Frames are never dropped: clean and noisy streams stay frame-aligned. ``fill_missing``
interpolates the landmarks of undetected frames linearly between the nearest detected
ones (held at the ends) and gives them visibility 0.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from datagen.estimate.blazepose import NUM_LANDMARKS

# The shard's ``landmarks`` dataset stores these channels per landmark.
LANDMARK_CHANNELS = ("u_px", "v_px", "x_m", "y_m", "z_m", "visibility")


@dataclass(frozen=True)
class LandmarkTrack:
    """pixels (T, 33, 2) (u right, v down); world (T, 33, 3) metres, hip-centred, camera axes
    (x right, y down, z away from the camera); visibility (T, 33) in [0, 1]; detected (T,) bool."""

    pixels: np.ndarray
    world: np.ndarray
    visibility: np.ndarray
    detected: np.ndarray

    def __post_init__(self) -> None:
        T = len(self.detected)
        for name, shape in (
            ("pixels", (T, NUM_LANDMARKS, 2)),
            ("world", (T, NUM_LANDMARKS, 3)),
            ("visibility", (T, NUM_LANDMARKS)),
        ):
            if getattr(self, name).shape != shape:
                raise ValueError(f"LandmarkTrack.{name}: shape {getattr(self, name).shape}, expected {shape}")

    @property
    def num_frames(self) -> int:
        return len(self.detected)

    def as_array(self) -> np.ndarray:
        """(T, 33, 6) float32 in ``LANDMARK_CHANNELS`` order."""
        return np.concatenate([self.pixels, self.world, self.visibility[..., None]], -1).astype(np.float32)

    @classmethod
    def from_array(cls, landmarks: np.ndarray, detected: np.ndarray) -> LandmarkTrack:
        """The track a shard's ``landmarks`` (T, 33, 6) store (``as_array``), with (T,) ``detected``."""
        landmarks = np.asarray(landmarks, np.float64)
        return cls(landmarks[..., :2], landmarks[..., 2:5], landmarks[..., 5], np.asarray(detected, bool))


def fill_missing(track: LandmarkTrack) -> LandmarkTrack:
    """The track with undetected frames interpolated from detected neighbours, visibility 0 there.

    Raises ValueError when no frame has a detection (nothing to interpolate from).
    """
    found = np.flatnonzero(track.detected)
    if len(found) == 0:
        raise ValueError(f"no detection in any of the {track.num_frames} frames")
    if len(found) == track.num_frames:
        return track
    t = np.arange(track.num_frames)

    def interpolate(values: np.ndarray) -> np.ndarray:
        flat = values.reshape(len(values), -1)
        out = np.stack([np.interp(t, found, flat[found, k]) for k in range(flat.shape[1])], axis=1)
        return out.reshape(values.shape)

    visibility = track.visibility.copy()
    visibility[~track.detected] = 0.0
    return replace(track, pixels=interpolate(track.pixels), world=interpolate(track.world), visibility=visibility)
