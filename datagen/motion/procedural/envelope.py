"""Smooth one-sided envelopes of a track: smoothing that never crosses a bound.

A dilation (running max) of radius 2r followed by two box averages of radius r stays
at or above the original everywhere: every output sample is a weighted mean of dilated
samples within 2r frames, and each of those is a maximum over a window containing the
centre frame. This lets a constraint ("lower the pelvis at least this much") be
smoothed without ever being violated.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d


def smooth_upper_envelope(x: np.ndarray, radius: int) -> np.ndarray:
    """(T,) -> (T,) smooth track >= ``x`` at every frame (radius in frames)."""
    x = np.asarray(x, dtype=np.float64)
    if radius <= 0 or x.size == 0:
        return x.copy()
    dilated = maximum_filter1d(x, size=4 * radius + 1, mode="nearest")
    box = 2 * radius + 1
    out = uniform_filter1d(uniform_filter1d(dilated, size=box, mode="nearest"), size=box, mode="nearest")
    return np.maximum(out, x)  # guards float round-off only
