"""Band-limited random wobble: sums of a few sinusoids with random frequencies and phases.

Used to layer life onto the upper body (sway, breathing irregularity, gaze drift) without
frame-to-frame jitter: every component is below a few hertz.
"""

from __future__ import annotations

import numpy as np


def smooth_noise(
    rng: np.random.Generator,
    t: np.ndarray,
    amplitude: float | np.ndarray,
    min_hz: float = 0.1,
    max_hz: float = 0.6,
    components: int = 3,
    channels: int | None = None,
) -> np.ndarray:
    """Smooth zero-mean noise sampled at ``t``.

    Args:
        rng: the clip's generator (draws ``3 * components * channels`` numbers).
        t: (T,) seconds.
        amplitude: peak amplitude (the sum is scaled so its bound is ``amplitude``), scalar or (C,).
        min_hz, max_hz: frequency band of the components.
        components: sinusoids per channel.
        channels: None for a (T,) track, C for a (T, C) array.

    Returns:
        (T,) or (T, C).
    """
    c = 1 if channels is None else channels
    freq = rng.uniform(min_hz, max_hz, size=(components, c))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(components, c))
    weight = rng.uniform(0.5, 1.0, size=(components, c))
    weight = weight / weight.sum(axis=0, keepdims=True)
    t = np.asarray(t, dtype=np.float64)
    wave = np.sin(2.0 * np.pi * freq[None] * t[:, None, None] + phase[None])  # (T, K, C)
    out = np.sum(weight[None] * wave, axis=1) * np.asarray(amplitude, dtype=np.float64)
    return out[:, 0] if channels is None else out
