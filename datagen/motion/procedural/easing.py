"""Time profiles: easing curves, keyframe tracks and Hermite blends, all vectorised over frames.

Times are seconds; a "track" is an array sampled at the clip's frame times ``t`` (T,).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator


def smoothstep(x: np.ndarray) -> np.ndarray:
    """Cubic ease 0 -> 1 on [0, 1] (clamped outside), zero slope at both ends."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def smootherstep(x: np.ndarray) -> np.ndarray:
    """Quintic ease 0 -> 1 on [0, 1], zero slope and curvature at both ends (minimum-jerk shape)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """(T,) minimum-jerk ramp: 0 before ``t0``, 1 after ``t1``."""
    return smootherstep((np.asarray(t) - t0) / max(t1 - t0, 1e-9))


def bump(t: np.ndarray, t0: float, t1: float, rise: float = 0.35) -> np.ndarray:
    """(T,) smooth plateau 0 -> 1 -> 0 over [t0, t1]; ``rise`` is the fraction spent rising and falling."""
    d = max(t1 - t0, 1e-9)
    u = (np.asarray(t) - t0) / d
    return smootherstep(u / rise) * smootherstep((1.0 - u) / rise)


def accelerating_fall(u: np.ndarray, impact_fraction: float = 0.15) -> np.ndarray:
    """0 -> 1 on [0, 1] under constant acceleration, then a short constant-deceleration impact.

    Velocity is continuous; the profile is what a body dropping under gravity and
    stopped by the floor looks like (gravity-like ease-in, sharp stop).
    """
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    u1 = 1.0 - impact_fraction
    a = 2.0 / u1  # so that a*u1^2/2 + a*u1*(1-u1)/2 = 1
    v1 = a * u1
    free = 0.5 * a * u * u
    tau = u - u1
    stop = 0.5 * a * u1 * u1 + v1 * tau - 0.5 * (v1 / impact_fraction) * tau * tau
    return np.where(u <= u1, free, stop)


def eased_keys(t: np.ndarray, key_times, key_values) -> np.ndarray:
    """Piecewise minimum-jerk interpolation that comes to rest at every key.

    Args:
        t: (T,) sample times.
        key_times: (K,) increasing times.
        key_values: (K,) or (K, D) values.

    Returns:
        (T,) or (T, D); held constant before the first and after the last key.
    """
    kt = np.asarray(key_times, dtype=np.float64)
    kv = np.asarray(key_values, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    i = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kt) - 2) if len(kt) > 1 else np.zeros(t.shape, int)
    if len(kt) == 1:
        return np.broadcast_to(kv[0], t.shape + kv.shape[1:]).copy()
    u = smootherstep((t - kt[i]) / np.maximum(kt[i + 1] - kt[i], 1e-9))
    if kv.ndim > 1:
        u = u[:, None]
    return kv[i] + (kv[i + 1] - kv[i]) * u


def smooth_keys(t: np.ndarray, key_times, key_values) -> np.ndarray:
    """Shape-preserving cubic (PCHIP) through the keys: no overshoot, keeps moving through keys.

    Args:
        t: (T,) sample times.
        key_times: (K,) increasing times, K >= 2.
        key_values: (K,) or (K, D) values.

    Returns:
        (T,) or (T, D); held constant outside the key range.
    """
    kt = np.asarray(key_times, dtype=np.float64)
    kv = np.asarray(key_values, dtype=np.float64)
    tt = np.clip(np.asarray(t, dtype=np.float64), kt[0], kt[-1])
    return PchipInterpolator(kt, kv, axis=0)(tt)


def quintic_hermite(t: np.ndarray, t0: float, t1: float, start, end) -> np.ndarray:
    """Quintic from (p, v, a) at ``t0`` to (p, v, a) at ``t1``.

    Args:
        t: (T,) times, expected within [t0, t1].
        start, end: (p, v, a) triples of scalars or (D,) arrays (metres, m/s, m/s^2).

    Returns:
        (T,) or (T, D) positions.
    """
    d = t1 - t0
    p0, v0, a0 = (np.asarray(x, dtype=np.float64) for x in start)
    p1, v1, a1 = (np.asarray(x, dtype=np.float64) for x in end)
    s = (np.asarray(t, dtype=np.float64) - t0) / d
    if p0.ndim:
        s = s[:, None]
    s2, s3, s4, s5 = s * s, s**3, s**4, s**5
    h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
    h1 = s - 6 * s3 + 8 * s4 - 3 * s5
    h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
    h3 = 10 * s3 - 15 * s4 + 6 * s5
    h4 = -4 * s3 + 7 * s4 - 3 * s5
    h5 = 0.5 * (s3 - 2 * s4 + s5)
    return h0 * p0 + h1 * v0 * d + h2 * a0 * d * d + h3 * p1 + h4 * v1 * d + h5 * a1 * d * d
