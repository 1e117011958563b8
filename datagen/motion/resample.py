"""Resampling a motion to another frame rate: slerp for rotations, linear for translation."""

from __future__ import annotations

import numpy as np

from datagen.rotations import make_quat_continuous, slerp_quat_wxyz


def resample_times(num_frames: int, source_fps: float, target_fps: float) -> np.ndarray:
    """(T',) source-frame positions (fractional indices) of the target frames, covering the clip."""
    duration = (num_frames - 1) / source_fps
    count = int(np.floor(duration * target_fps + 1e-6)) + 1  # frame times are printed rounded
    return np.arange(count) * (source_fps / target_fps)


def resample_motion(
    rotations_quat_wxyz: np.ndarray, root_translation: np.ndarray, source_fps: float, target_fps: float
) -> tuple[np.ndarray, np.ndarray]:
    """(T, J, 4), (T, 3) at ``source_fps`` -> (T', J, 4), (T', 3) at ``target_fps``."""
    T = rotations_quat_wxyz.shape[0]
    if abs(source_fps - target_fps) < 1e-6 * target_fps or T < 2:
        return rotations_quat_wxyz.copy(), root_translation.copy()
    return interpolate_motion(rotations_quat_wxyz, root_translation, resample_times(T, source_fps, target_fps))


def interpolate_motion(
    rotations_quat_wxyz: np.ndarray, root_translation: np.ndarray, positions: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(T, J, 4), (T, 3) sampled at fractional frame ``positions`` (T',), clamped to [0, T-1]."""
    T = rotations_quat_wxyz.shape[0]
    pos = np.clip(np.asarray(positions, dtype=np.float64), 0.0, T - 1)
    if T < 2:
        return rotations_quat_wxyz[np.zeros(len(pos), int)].copy(), root_translation[np.zeros(len(pos), int)].copy()
    i0 = np.minimum(np.floor(pos).astype(int), T - 2)
    frac = pos - i0
    q = make_quat_continuous(rotations_quat_wxyz, axis=0)
    rotations = slerp_quat_wxyz(q[i0], q[i0 + 1], frac[:, None])  # one weight per frame, for every joint
    translation = root_translation[i0] * (1 - frac[:, None]) + root_translation[i0 + 1] * frac[:, None]
    return rotations, translation
