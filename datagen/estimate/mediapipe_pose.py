"""The MediaPipe BlazePose estimator (GHUM full model, bundled in ``mediapipe==0.10.21``).

Runs in tracking mode over a clip (``static_image_mode=False``, its landmark smoothing
on), as a video pipeline would. ``model_complexity=1`` is the only model the wheel
carries; 0 and 2 try to download and fail offline.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterable
from typing import Protocol

import numpy as np

from datagen.estimate.blazepose import NUM_LANDMARKS
from datagen.estimate.landmark_track import LandmarkTrack


@contextlib.contextmanager
def native_stderr_silenced():
    """File descriptor 2 to /dev/null for the block (native libraries' logging, not Python's)."""
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


class PoseEstimator(Protocol):
    """Frames of one clip (and the camera's intrinsics) -> per-frame landmarks with confidences."""

    name: str
    version: str

    def track(self, frames: Iterable[np.ndarray], intrinsics: np.ndarray | None = None) -> LandmarkTrack:
        """frames: (H, W, 3) uint8 display sRGB, in order; intrinsics (3, 3) pixels, for
        estimators that use them (BlazePose does not: its 3D is metric but camera-free)."""
        ...


class MediaPipePose:
    name = "mediapipe-blazepose-full"

    def __init__(self, min_detection_confidence: float = 0.5, min_tracking_confidence: float = 0.5):
        import mediapipe

        self.version = mediapipe.__version__
        self.min_detection_confidence = min_detection_confidence
        self.min_tracking_confidence = min_tracking_confidence

    def track(self, frames: Iterable[np.ndarray], intrinsics: np.ndarray | None = None) -> LandmarkTrack:
        import mediapipe as mp

        pixels, world, visibility, detected = [], [], [], []
        with native_stderr_silenced():  # TFLite and absl print a dozen start-up lines on fd 2
            pose = mp.solutions.pose.Pose(
                static_image_mode=False,
                model_complexity=1,
                smooth_landmarks=True,
                enable_segmentation=False,
                min_detection_confidence=self.min_detection_confidence,
                min_tracking_confidence=self.min_tracking_confidence,
            )
        with pose:
            for k, frame in enumerate(frames):
                if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
                    raise ValueError(
                        f"MediaPipePose.track: frames must be (H, W, 3) uint8, got {frame.shape} {frame.dtype}"
                    )
                h, w = frame.shape[:2]
                if k == 0:
                    with native_stderr_silenced():
                        result = pose.process(np.ascontiguousarray(frame))
                else:
                    result = pose.process(np.ascontiguousarray(frame))
                if result.pose_landmarks is None or result.pose_world_landmarks is None:
                    pixels.append(np.zeros((NUM_LANDMARKS, 2)))
                    world.append(np.zeros((NUM_LANDMARKS, 3)))
                    visibility.append(np.zeros(NUM_LANDMARKS))
                    detected.append(False)
                    continue
                image_lm = result.pose_landmarks.landmark
                world_lm = result.pose_world_landmarks.landmark
                pixels.append([[p.x * w, p.y * h] for p in image_lm])
                world.append([[p.x, p.y, p.z] for p in world_lm])
                visibility.append([p.visibility for p in image_lm])
                detected.append(True)
        return LandmarkTrack(
            np.asarray(pixels, np.float64).reshape(-1, NUM_LANDMARKS, 2),
            np.asarray(world, np.float64).reshape(-1, NUM_LANDMARKS, 3),
            np.clip(np.asarray(visibility, np.float64).reshape(-1, NUM_LANDMARKS), 0, 1),
            np.asarray(detected, bool),
        )


ESTIMATORS = {"mediapipe": MediaPipePose}


def make_estimator(name: str) -> PoseEstimator:
    try:
        return ESTIMATORS[name]()
    except KeyError:
        raise ValueError(f"--estimator {name!r}: allowed {', '.join(ESTIMATORS)}") from None
