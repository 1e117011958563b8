"""Ground paths for locomotion, parametrised by arc length, and speed profiles along them.

A path starts at the origin heading along -Y (yaw 0) and is defined by its curvature
(1/m, > 0 turns left) as a function of arc length; it extends as a straight line
beyond its defined range, so footstep planning may look a little before and after the clip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.motion.procedural.axis_rotations import yaw_to_heading

_DS = 0.01  # metres between path samples


@dataclass(frozen=True)
class GroundPath:
    """Samples of a path: arc length s (N,), position (N, 2) metres, travel yaw (N,) radians."""

    s: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    label: str

    @classmethod
    def from_curvature(cls, curvature, length: float, label: str, margin: float = 8.0) -> GroundPath:
        """Integrate a curvature function ``curvature(s) -> (N,)`` over [0, length] (straight outside)."""
        s = np.arange(-margin, length + margin + _DS, _DS)
        inside = (s >= 0) & (s <= length)
        k = np.where(inside, curvature(np.clip(s, 0.0, length)), 0.0)
        zero = int(np.argmin(np.abs(s)))
        yaw = np.cumsum(k) * _DS
        yaw -= yaw[zero]
        step = yaw_to_heading(yaw) * _DS
        pos = np.cumsum(step, axis=0)
        pos -= pos[zero]
        return cls(s=s, position=pos, yaw=yaw, label=label)

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length (...,) -> (position (..., 2), travel yaw (...,)); linear beyond the samples."""
        s = np.asarray(s, dtype=np.float64)
        x = np.interp(s, self.s, self.position[:, 0])
        y = np.interp(s, self.s, self.position[:, 1])
        yaw = np.interp(s, self.s, self.yaw)
        for end, sign in ((0, -1), (-1, 1)):
            beyond = (s - self.s[end]) * sign > 0
            if np.any(beyond):
                d = yaw_to_heading(self.yaw[end]) * (s[beyond] - self.s[end])[:, None]
                x[beyond] = self.position[end, 0] + d[:, 0]
                y[beyond] = self.position[end, 1] + d[:, 1]
        return np.stack([x, y], axis=-1), yaw


def random_path(rng: np.random.Generator, length: float, max_curvature: float) -> GroundPath:
    """A random path: straight, arc, turn, S-curve or wander; curvature bounded by ``max_curvature`` (1/m)."""
    shape = ["straight", "arc", "turn", "s-curve", "wander"][int(rng.integers(5))]
    side = 1.0 if rng.random() < 0.5 else -1.0
    if shape == "straight":
        return GroundPath.from_curvature(lambda s: np.zeros_like(s), length, "a straight line")
    if shape == "arc":
        k = side * rng.uniform(0.3, 1.0) * max_curvature
        word = "left" if k > 0 else "right"
        return GroundPath.from_curvature(
            lambda s: np.full_like(s, k), length, f"a curve to the {word} of radius {1 / abs(k):.1f} m"
        )
    if shape == "turn":
        angle = rng.uniform(np.deg2rad(45), np.deg2rad(120))
        turn_len = max(2.0 * angle / max_curvature, 0.3 * length)  # the bump's peak is twice its mean
        start = rng.uniform(0.15, 0.45) * length
        k_peak = 2.0 * angle / turn_len  # mean of a raised-cosine bump is half its peak

        def bump(s):
            u = np.clip((s - start) / turn_len, 0.0, 1.0)
            return side * k_peak * np.sin(np.pi * u) ** 2

        word = "left" if side > 0 else "right"
        return GroundPath.from_curvature(bump, length, f"a {np.rad2deg(angle):.0f} degree turn to the {word}")
    if shape == "s-curve":
        wavelength = rng.uniform(0.6, 1.2) * length
        amp = rng.uniform(0.4, 1.0) * max_curvature
        phase = rng.uniform(0, 2 * np.pi)
        return GroundPath.from_curvature(
            lambda s: amp * np.sin(2 * np.pi * s / wavelength + phase), length, "an S-shaped path"
        )
    freqs = rng.uniform(0.05, 0.3, 3)
    phases = rng.uniform(0, 2 * np.pi, 3)
    amp = rng.uniform(0.3, 0.7) * max_curvature
    return GroundPath.from_curvature(
        lambda s: amp * np.mean(np.sin(2 * np.pi * freqs[:, None] * s[None] + phases[:, None]), axis=0),
        length, "a wandering path",
    )  # fmt: skip


def arc_length_over_time(t: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Integrate speed (T,) m/s over increasing times (T,) s -> arc length (T,), zero at t = 0."""
    ds = 0.5 * (speed[1:] + speed[:-1]) * np.diff(t)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    return s - np.interp(0.0, t, s)


def speed_profile(rng: np.random.Generator, t: np.ndarray, mean_speed: float, variation: float) -> np.ndarray:
    """(T,) smoothly varying speed around ``mean_speed``, relative variation up to ``variation``."""
    f = rng.uniform(0.05, 0.2)
    phase = rng.uniform(0, 2 * np.pi)
    return mean_speed * (1.0 + variation * np.sin(2 * np.pi * f * t + phase))
