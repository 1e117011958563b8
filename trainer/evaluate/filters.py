"""Filter baselines: what a user would otherwise reach for to clean an estimator's stream.

Each smooths a clip's motion channels over time: the 6D rotation of every joint (then
re-orthonormalised) and the root translation. One-Euro (Casiez et al. 2012: a low-pass
whose cutoff rises with speed), Savitzky-Golay (local polynomial fit) and Gaussian
smoothing. ``trainer.evaluate.evaluation.tune_filters`` picks each filter's parameters on validation clips.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import savgol_filter

from datagen.rotations import quat_wxyz_to_rot6d, rot6d_to_quat_wxyz


def one_euro(
    x: np.ndarray, fps: float, min_cutoff: float = 1.0, beta: float = 0.0, d_cutoff: float = 1.0
) -> np.ndarray:
    """(T, ...) signal -> filtered (T, ...); cutoffs in Hz, run forward in time (causal)."""
    x = np.asarray(x, dtype=np.float64)
    out = np.empty_like(x)
    dt = 1.0 / fps
    alpha = lambda cutoff: 1.0 / (1.0 + 1.0 / (2 * math.pi * cutoff * dt))  # noqa: E731
    previous, derivative = x[0], np.zeros_like(x[0])
    out[0] = previous
    for t in range(1, len(x)):
        raw_derivative = (x[t] - previous) / dt
        derivative = derivative + alpha(d_cutoff) * (raw_derivative - derivative)
        cutoff = min_cutoff + beta * np.abs(derivative)
        previous = previous + alpha(cutoff) * (x[t] - previous)
        out[t] = previous
    return out


def savitzky_golay(x: np.ndarray, window: int = 9, order: int = 2) -> np.ndarray:
    """(T, ...) -> filtered; the window shrinks (odd, > order) for clips shorter than it."""
    T = len(x)
    w = min(window, T if T % 2 else T - 1)
    if w <= order:
        return np.asarray(x, dtype=np.float64).copy()
    return savgol_filter(x, w, order, axis=0, mode="interp")


def gaussian(x: np.ndarray, sigma: float = 2.0) -> np.ndarray:
    return gaussian_filter1d(np.asarray(x, dtype=np.float64), sigma, axis=0, mode="nearest")


@dataclass(frozen=True)
class FilterSpec:
    name: str
    grid: tuple[dict, ...]  # parameter sets tried on the validation split
    apply: Callable[..., np.ndarray]  # (x (T, C), fps, **params) -> (T, C)


FILTERS = (
    FilterSpec(
        "one_euro",
        tuple({"min_cutoff": c, "beta": b} for c in (0.5, 1.0, 2.0, 4.0, 8.0) for b in (0.0, 0.1, 0.5, 2.0)),
        lambda x, fps, **p: one_euro(x, fps, **p),
    ),
    FilterSpec(
        "savitzky_golay",
        tuple({"window": w, "order": o} for w in (5, 9, 15, 21, 31) for o in (2, 3)),
        lambda x, fps, **p: savitzky_golay(x, **p),
    ),
    FilterSpec(
        "gaussian",
        tuple({"sigma": s} for s in (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0)),
        lambda x, fps, **p: gaussian(x, **p),
    ),
)


def filter_motion(
    quat_wxyz: np.ndarray, root: np.ndarray, spec: FilterSpec, params: dict, fps: float
) -> tuple[np.ndarray, np.ndarray]:
    """A clip (T, J, 4) quat_wxyz and (T, 3) metres, filtered: its 6D rotations and root smoothed
    together, the 6D re-orthonormalised back to quat_wxyz."""
    rot6d = quat_wxyz_to_rot6d(quat_wxyz)
    T, J, _ = rot6d.shape
    channels = np.concatenate([rot6d.reshape(T, J * 6), root], axis=1)
    smoothed = spec.apply(channels, fps, **params)
    return rot6d_to_quat_wxyz(smoothed[:, : J * 6].reshape(T, J, 6)), smoothed[:, J * 6 :]
