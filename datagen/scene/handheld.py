"""A slow handheld drift: small, smooth rotations of a camera about its own centre.

A camera held by hand (or on a loose tripod head) wanders slowly around where it was
aimed. The drift is a rotation per frame in the camera's own axes (OpenCV: x right, y
down, z forward), applied after the aimed pose: ``R_t = drift[t] @ R_aimed``. The camera
centre stays put, so the drift turns the view (pan, tilt, a little roll) without moving
the viewpoint.

Each axis's angle is band-limited noise (``datagen.motion.procedural.smooth_noise``:
a few sinusoids between ``min_hz`` and ``max_hz``), shifted so that frame 0 is the aimed
pose exactly, and scaled so that no angle ever exceeds its amplitude: tilt and pan up to
``amplitude_rad``, roll up to half of it (a hand rolls a camera less than it turns it).
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.rotations import axis_angle_to_matrix

# Per-axis share of the amplitude: tilt (camera x), pan (camera y), roll (camera z).
AXIS_SCALE = np.array([1.0, 1.0, 0.5])
# Slow: a hand's drift over a few seconds, not its tremor.
DRIFT_HZ = (0.05, 0.4)


def drift_angles(
    rng: np.random.Generator, num_frames: int, fps: float, amplitude_rad: float, hz: tuple[float, float] = DRIFT_HZ
) -> np.ndarray:
    """(T, 3) axis-angle drift per frame in camera axes, radians; row 0 is zero.

    Draws a fixed count of numbers from ``rng`` whatever the amplitude (so a zero
    amplitude changes nothing downstream of the draw but the drift itself).
    ``|angles[:, k]| <= amplitude_rad * AXIS_SCALE[k]`` on every frame.
    """
    t = np.arange(int(num_frames)) / float(fps)
    # smooth_noise is bounded by its amplitude; half of it, minus its value at t = 0,
    # is bounded by the full amplitude and starts at zero.
    noise = smooth_noise(rng, t, 0.5 * amplitude_rad * AXIS_SCALE, hz[0], hz[1], components=3, channels=3)
    return noise - noise[:1]


def drift_rotations(angles: np.ndarray) -> np.ndarray:
    """(T, 3) axis-angle drift, radians -> (T, 3, 3) rotations in camera axes."""
    return axis_angle_to_matrix(np.asarray(angles, dtype=np.float64))
