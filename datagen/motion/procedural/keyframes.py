"""Whole-body key poses and their interpolation, for choreographed moves (falls, kneeling, lying down).

A key pose fixes the pelvis (position and yaw/pitch/roll), the trunk and head angles,
the arm angles, optional hand contacts and the feet's heel pitch at one instant. The
segment leading into a key is eased either smoothly (minimum jerk, at rest at both
keys) or as a fall (gravity-like acceleration, then a short impact). Feet positions come
from a separate step schedule; only their pitch is keyed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from datagen.motion.procedural.body import SIDES
from datagen.motion.procedural.easing import accelerating_fall, smootherstep

D2R = np.pi / 180.0
HANGING_ARM = (78 * D2R, 4 * D2R, 0.0, 12 * D2R)  # down, forward, twist, elbow


@dataclass
class KeyPose:
    """A key of the whole body. Angles in radians; positions in metres (canonical frame)."""

    time: float
    root: np.ndarray
    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    trunk: tuple[float, float, float] = (0.0, 0.0, 0.0)  # flex, lateral, twist
    head: tuple[float, float] = (0.0, 0.0)  # yaw, pitch
    arms: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)
    hands: dict[str, tuple[np.ndarray, float]] = field(default_factory=dict)  # side -> (wrist target, weight)
    foot_pitch: dict[str, float] = field(default_factory=dict)
    hand_turn: float = 0.0  # fingers of hands on the floor point this far (rad) from the facing direction
    ease: str = "smooth"  # easing of the segment that ends at this key: smooth | fall


@dataclass
class PlayedKeys:
    """Key poses sampled at the frame times: arrays over T."""

    root: np.ndarray  # (T, 3)
    yaw: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    trunk: np.ndarray  # (T, 3)
    head: np.ndarray  # (T, 2)
    arms: dict[str, np.ndarray]  # side -> (T, 4)
    wrist: dict[str, np.ndarray]  # side -> (T, 3)
    hand_weight: dict[str, np.ndarray]  # side -> (T,)
    foot_pitch: dict[str, np.ndarray]  # side -> (T,)
    hand_turn: np.ndarray  # (T,)


def _segment_weights(t: np.ndarray, keys: list[KeyPose]) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: index i of the segment [key i, key i+1] and its eased progress (T,)."""
    times = np.array([k.time for k in keys])
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(keys) - 2)
    u = np.clip((t - times[i]) / np.maximum(times[i + 1] - times[i], 1e-9), 0.0, 1.0)
    w = np.empty_like(u)
    for seg in np.unique(i):
        m = i == seg
        w[m] = accelerating_fall(u[m]) if keys[seg + 1].ease == "fall" else smootherstep(u[m])
    return i, w


def play(keys: list[KeyPose], t: np.ndarray) -> PlayedKeys:
    """Interpolate key poses (sorted by time, at least two) at times ``t`` (T,)."""
    keys = sorted(keys, key=lambda k: k.time)
    i, w = _segment_weights(t, keys)

    def track(values: np.ndarray) -> np.ndarray:
        v = np.asarray(values, dtype=np.float64)
        a, b = v[i], v[i + 1]
        ww = w.reshape(w.shape + (1,) * (v.ndim - 1))
        return a + (b - a) * ww

    root = track(np.array([k.root for k in keys]))
    scalars = {
        name: track(np.array([getattr(k, name) for k in keys])) for name in ("yaw", "pitch", "roll", "hand_turn")
    }
    trunk = track(np.array([k.trunk for k in keys]))
    head = track(np.array([k.head for k in keys]))
    arms, wrist, weight, feet = {}, {}, {}, {}
    for s in SIDES:
        arms[s] = track(np.array([k.arms.get(s, HANGING_ARM) for k in keys]))
        feet[s] = track(np.array([k.foot_pitch.get(s, 0.0) for k in keys]))
        weights = np.array([k.hands[s][1] if s in k.hands else 0.0 for k in keys])
        weight[s] = track(weights)
        # A wrist target only matters where its weight is positive: hold the nearest keyed one.
        targets = [k.hands[s][0] if s in k.hands else None for k in keys]
        filled = _fill_missing(targets)
        wrist[s] = track(np.array(filled)) if filled is not None else np.zeros((t.shape[0], 3))
    return PlayedKeys(
        root,
        scalars["yaw"],
        scalars["pitch"],
        scalars["roll"],
        trunk,
        head,
        arms,
        wrist,
        weight,
        feet,
        scalars["hand_turn"],
    )


def _fill_missing(targets: list) -> list | None:
    """Replace missing targets by the nearest present one (None when none is present)."""
    present = [j for j, x in enumerate(targets) if x is not None]
    if not present:
        return None
    return [np.asarray(targets[min(present, key=lambda p: abs(p - j))], dtype=np.float64) for j in range(len(targets))]
