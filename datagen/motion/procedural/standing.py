"""Standing on both feet: a stance, a pelvis balanced over it, and a relaxed upper body.

Shared by the idle kinds and by the standing phases of strikes, spins and crouches. The
canonical frame is used throughout: the body starts at the origin facing -Y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.motion.procedural.axis_rotations import rot_z
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.easing import smootherstep
from datagen.motion.procedural.footsteps import FootPlant, FootTrack, SwingStyle, foot_track
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.upper_body import ArmAngles, UpperBody

D2R = np.pi / 180.0
LATERAL = {"left": 1.0, "right": -1.0}


@dataclass(frozen=True)
class Stance:
    """Where both feet stand: toe-base xy (2,) and heading (rad) per side, canonical frame."""

    toe_xy: dict[str, np.ndarray]
    yaw: dict[str, float]

    @property
    def centre(self) -> np.ndarray:
        """(2,) midpoint of the feet's ankles, roughly where the pelvis stands over them."""
        return 0.5 * (self.toe_xy["left"] + self.toe_xy["right"])


def random_stance(
    rng: np.random.Generator, body: BodyDimensions, width: tuple[float, float] = (-0.01, 0.05),
    toe_out_deg: tuple[float, float] = (3.0, 12.0), stagger: tuple[float, float] = (-0.06, 0.06),
) -> Stance:  # fmt: skip
    """A stance under a pelvis at the origin facing -Y: ``width`` widens each foot outwards
    (metres, scaled by the body), ``stagger`` moves the left foot forward (-Y) and the right back."""
    extra = rng.uniform(*width) * body.scale
    toe_out = rng.uniform(*toe_out_deg) * D2R
    shift = rng.uniform(*stagger) * body.scale
    toe, yaw = {}, {}
    for side in SIDES:
        rest = body.rest_toe(side)
        toe[side] = np.array([rest[0] + LATERAL[side] * extra, rest[1] - LATERAL[side] * shift * 0.5])
        yaw[side] = LATERAL[side] * toe_out
    return Stance(toe, yaw)


def planted_tracks(stance: Stance, t: np.ndarray, body: BodyDimensions) -> dict[str, FootTrack]:
    """Both feet planted for the whole clip."""
    return {
        s: foot_track(
            [FootPlant(tuple(stance.toe_xy[s]), stance.yaw[s], float(t[0]), float(t[-1]))],
            t,
            body.toe_height,
            SwingStyle(),
        )
        for s in SIDES
    }


def pelvis_over(stance: Stance, body: BodyDimensions) -> np.ndarray:
    """(2,) pelvis ground position balanced over a stance: the rest toe offset removed."""
    rest_centre = 0.5 * (body.rest_toe("left") + body.rest_toe("right"))[:2]
    return stance.centre - rest_centre


def relaxed_upper_body(rng: np.random.Generator, t: np.ndarray, liveliness: float = 1.0) -> UpperBody:
    """Quiet standing upper body: breathing, postural sway, gaze drift, loose arms.

    ``liveliness`` scales every wobble (1 = an ordinary person waiting).
    """
    n = t.shape[0]
    upper = UpperBody.neutral(n)
    breath_hz = rng.uniform(0.2, 0.33)
    breath = np.sin(2 * np.pi * breath_hz * t + rng.uniform(0, 2 * np.pi))
    upper.trunk_flex = (
        rng.uniform(-2, 4) * D2R - 1.2 * D2R * breath + smooth_noise(rng, t, 1.5 * D2R * liveliness, 0.05, 0.3)
    )
    upper.trunk_lateral = smooth_noise(rng, t, 1.5 * D2R * liveliness, 0.05, 0.3)
    upper.trunk_twist = smooth_noise(rng, t, 3 * D2R * liveliness, 0.05, 0.3)
    upper.head_yaw = smooth_noise(rng, t, 12 * D2R * liveliness, 0.05, 0.35)
    upper.head_pitch = rng.uniform(-4, 10) * D2R + smooth_noise(rng, t, 5 * D2R * liveliness, 0.05, 0.35)
    upper.head_roll = smooth_noise(rng, t, 3 * D2R * liveliness, 0.05, 0.3)
    for side in SIDES:
        arm = ArmAngles.hanging(n, elbow_deg=rng.uniform(8, 25))
        arm.down = arm.down + smooth_noise(rng, t, 3 * D2R * liveliness, 0.05, 0.3)
        arm.forward = arm.forward + rng.uniform(-3, 8) * D2R + smooth_noise(rng, t, 4 * D2R * liveliness, 0.05, 0.3)
        arm.elbow = arm.elbow + np.abs(smooth_noise(rng, t, 5 * D2R * liveliness, 0.05, 0.3))
        arm.twist = arm.twist + rng.uniform(-0.15, 0.25)
        arm.shrug = 0.04 * (breath + 1.0)
        upper.arms[side] = arm
    return upper


@dataclass(frozen=True)
class Step:
    """One foot moves: ``side`` lifts at ``t_lift`` and lands at ``t_land`` on toe ``xy`` (2,) with heading ``yaw``."""

    side: str
    t_lift: float
    t_land: float
    xy: np.ndarray
    yaw: float
    pitch: float = 0.0  # heel-up pitch of the new plant


def stepping_tracks(
    stance: Stance, steps: list[Step], t: np.ndarray, body: BodyDimensions, swing: SwingStyle
) -> dict[str, FootTrack]:
    """Foot tracks starting in ``stance`` and moving foot by foot through ``steps`` (time order)."""
    plants: dict[str, list[FootPlant]] = {s: [] for s in SIDES}
    current = {s: (tuple(stance.toe_xy[s]), stance.yaw[s], float(t[0]) - 1.0, 0.0) for s in SIDES}
    for step in sorted(steps, key=lambda x: x.t_lift):
        xy, yaw, t_on, pitch = current[step.side]
        plants[step.side].append(FootPlant(xy, yaw, t_on, step.t_lift, pitch=pitch))
        current[step.side] = (tuple(np.asarray(step.xy, dtype=float)), float(step.yaw), step.t_land, step.pitch)
    for s in SIDES:
        xy, yaw, t_on, pitch = current[s]
        plants[s].append(FootPlant(xy, yaw, t_on, float(t[-1]) + 1.0, pitch=pitch))
    return {s: foot_track(plants[s], t, body.toe_height, swing) for s in SIDES}


def weight_shift_for_steps(t: np.ndarray, steps: list[Step], amount: float = 0.85, lead_s: float = 0.35) -> np.ndarray:
    """(T,) weight toward the left foot in [-1, 1]: onto the standing foot before each step, back after."""
    w = np.zeros_like(t)
    for st in steps:
        toward = -amount if st.side == "left" else amount  # lean over the foot that stays
        rise = smootherstep((t - (st.t_lift - lead_s)) / lead_s)
        fall = 1.0 - smootherstep((t - st.t_land) / lead_s)
        w = w + toward * np.minimum(rise, fall)
    return np.clip(w, -1.0, 1.0)


def balanced_root_xy(
    body: BodyDimensions, tracks: dict[str, FootTrack], weight: np.ndarray, shift: float = 0.8
) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis ground position (T, 2) and heading (T,) over the feet.

    The pelvis sits over the midpoint of the feet (rest offset removed, turned with the
    feet) and moves toward the left foot by ``weight`` (T,) in [-1, 1] times ``shift``
    of the half-distance between the feet.
    """
    left, right = tracks["left"].toe[:, :2], tracks["right"].toe[:, :2]
    yaw = 0.5 * (tracks["left"].yaw + tracks["right"].yaw)
    rest_centre = 0.5 * (body.rest_toe("left") + body.rest_toe("right"))[:2]
    mid = 0.5 * (left + right) - np.einsum("tab,b->ta", rot_z(yaw)[:, :2, :2], rest_centre)
    return mid + 0.5 * (left - right) * (shift * weight)[:, None], yaw
