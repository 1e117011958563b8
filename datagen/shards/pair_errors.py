"""The error of a paired clip's noisy stream against its clean motion, as channels over time,
and the statistics of it that a simulated estimator must reproduce.

Channels (``CHANNELS`` = 24 x 3 + 3): each joint's local rotation error as axis-angle (noisy
relative to clean, radians), then the root translation error (metres). ``datagen calibrate``
fits its noise model to these channels; ``datagen shards report`` sets the statistics of two
estimators (a real one and its simulation) side by side.
"""

from __future__ import annotations

import numpy as np

from datagen.rotations import quat_wxyz_conjugate, quat_wxyz_multiply, quat_wxyz_to_axis_angle
from datagen.skeleton import NUM_JOINTS

CHANNELS = NUM_JOINTS * 3 + 3  # joint rotation axes, then the root translation axes


def pair_errors(clean_q: np.ndarray, clean_root: np.ndarray, noisy_q: np.ndarray, noisy_root: np.ndarray) -> np.ndarray:
    """(T, CHANNELS) error channels of a pair: local rotation errors (axis-angle) then root translation."""
    rel = quat_wxyz_multiply(quat_wxyz_conjugate(clean_q.astype(np.float64)), noisy_q.astype(np.float64))
    rotation = quat_wxyz_to_axis_angle(rel).reshape(len(clean_q), -1)
    return np.concatenate([rotation, (noisy_root - clean_root).astype(np.float64)], axis=1)


def lagged_products(x: np.ndarray, max_lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Sums of lagged products (max_lag + 1, C) and their counts of a (T, C) zero-mean series."""
    T = len(x)
    sums = np.zeros((max_lag + 1, x.shape[1]))
    counts = np.zeros(max_lag + 1)
    for lag in range(min(max_lag, T - 1) + 1):
        sums[lag] = np.sum(x[lag:] * x[: T - lag], axis=0)
        counts[lag] = T - lag
    return sums, counts


def error_statistics(clips: list, lags: int = 5) -> dict:
    """The statistics a simulator must reproduce, from paired clips.

    Returns per-joint ``mean_deg`` (mean geodesic rotation error), ``spread_deg`` (RMS over
    the axes of the axis-angle error's spread around each clip's mean, pooled) as (24,)
    lists, ``root_spread_m`` (3,), and ``autocorrelation`` (lags 1..``lags``) of the
    within-clip rotation error, averaged over joints and axes.
    """
    pairs = [c for c in clips if c.clean is not None]
    if not pairs:
        raise ValueError("error statistics need paired clips")
    angles, within, counts = [], [], 0
    sums = np.zeros((lags + 1, CHANNELS))
    lag_counts = np.zeros(lags + 1)
    for clip in pairs:
        e = pair_errors(
            clip.clean.rotations_quat_wxyz,
            clip.clean.root_translation,
            clip.noisy.rotations_quat_wxyz,
            clip.noisy.root_translation,
        )
        rotation = e[:, : NUM_JOINTS * 3].reshape(len(e), NUM_JOINTS, 3)
        angles.append(np.linalg.norm(rotation, axis=-1))
        centred = e - e.mean(axis=0)
        within.append(centred)
        s, n = lagged_products(centred, lags)
        sums += s
        lag_counts += n
        counts += len(e)
    angles = np.concatenate(angles)
    within = np.concatenate(within)
    acf = sums / np.maximum(lag_counts[:, None], 1)
    acf = acf[:, : NUM_JOINTS * 3] / np.maximum(acf[:1, : NUM_JOINTS * 3], 1e-18)
    spread = np.sqrt(np.mean(within[:, : NUM_JOINTS * 3].reshape(-1, NUM_JOINTS, 3) ** 2, axis=(0, 2)))
    return {
        "clips": len(pairs),
        "frames": counts,
        "mean_deg": np.degrees(angles.mean(axis=0)).tolist(),
        "spread_deg": np.degrees(spread).tolist(),
        "root_spread_m": within[:, NUM_JOINTS * 3 :].std(axis=0).tolist(),
        "autocorrelation": acf[1:].mean(axis=1).tolist(),
    }
