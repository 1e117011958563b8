"""Foot contact schedules: where each foot is planted, when, and how it swings between plants.

A foot track is built from a list of plants. While planted, the toe-base joint does not
move (what the foot-skating metric checks); near the end of a plant the heel may rise,
pivoting the foot about the toe. Between plants the foot swings: it lifts first, travels
while clear of the floor, and comes down last, so horizontal travel happens only while
the foot is off the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.motion.procedural.axis_rotations import unwrap_angle_delta
from datagen.motion.procedural.easing import smootherstep, smoothstep


@dataclass(frozen=True)
class FootPlant:
    """One stance of one foot.

    toe_xy: (2,) toe-base position on the floor, metres; yaw: foot heading, radians.
    t_on, t_off: landing and lift-off times, seconds.
    pitch: heel-up pitch while planted (radians; > 0 stands on the ball of the foot).
    heel_off: heel-up pitch reached at lift-off; heel_off_time: seconds the heel takes to rise.
    """

    toe_xy: tuple[float, float]
    yaw: float
    t_on: float
    t_off: float
    pitch: float = 0.0
    heel_off: float = 0.0
    heel_off_time: float = 0.0


@dataclass(frozen=True)
class SwingStyle:
    """Shape of the swing between plants.

    height: toe lift above its planted height at the top of the swing, metres.
    rise, fall: fractions of the swing spent lifting and lowering the foot.
    lift_delay: fraction of ``rise`` the foot lifts in place before it travels (0 suits a
        foot leaving on its toes: its raised heel already keeps it from counting as planted).
    land_delay: fraction of ``fall`` the foot lowers in place after it has travelled.
    lift_speed: travel speed at lift-off as a fraction of the swing's mean travel speed
        (a foot rolling off its toe is already moving with the leg; 0 starts from rest).
    strike: the foot leaves and meets the floor with some speed (running) instead of
        lifting and settling softly.
    toe_down: extra heel-up pitch in mid swing (radians; a running foot trails toes down).
    """

    height: float = 0.08
    rise: float = 0.3
    fall: float = 0.3
    lift_delay: float = 0.5
    land_delay: float = 0.5
    lift_speed: float = 0.0
    strike: bool = False
    toe_down: float = 0.0


@dataclass
class FootTrack:
    """A foot over a clip: toe (T, 3) world position, yaw (T,), pitch (T,) radians, contact (T,) bool."""

    toe: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    contact: np.ndarray


def foot_track(plants: list[FootPlant], t: np.ndarray, toe_height: float, swing: SwingStyle) -> FootTrack:
    """Sample a foot's plants and swings at times ``t`` (T,).

    Before the first plant and after the last one the foot is held where it was planted.
    """
    if not plants:
        raise ValueError("a foot track needs at least one plant")
    plants = sorted(plants, key=lambda p: p.t_on)
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    toe = np.zeros((n, 3))
    yaw, pitch = np.zeros(n), np.zeros(n)
    contact = np.zeros(n, dtype=bool)
    toe[:, 2] = toe_height

    def planted(mask: np.ndarray, p: FootPlant, heel: bool) -> None:
        toe[mask, 0], toe[mask, 1] = p.toe_xy
        yaw[mask] = p.yaw
        if heel and p.heel_off_time > 0:
            rise = smoothstep((t[mask] - (p.t_off - p.heel_off_time)) / p.heel_off_time)
            pitch[mask] = p.pitch + (p.heel_off - p.pitch) * rise
        else:
            pitch[mask] = p.pitch
        contact[mask] = True

    first, last = plants[0], plants[-1]
    planted(t < first.t_on, first, heel=False)
    planted(t > last.t_off, last, heel=False)
    for i, p in enumerate(plants):
        planted((t >= p.t_on) & (t <= p.t_off), p, heel=True)
        if i + 1 == len(plants):
            break
        q = plants[i + 1]
        m = (t > p.t_off) & (t < q.t_on)
        if not np.any(m):
            continue
        u = (t[m] - p.t_off) / (q.t_on - p.t_off)
        # Travel starts once the foot is partly lifted and ends before it is lowered.
        a, b = swing.lift_delay * swing.rise, swing.land_delay * swing.fall
        x = np.clip((u - a) / (1.0 - a - b), 0.0, 1.0)
        m0 = swing.lift_speed  # cubic Hermite: slope m0 at lift-off, at rest on landing
        s = (x**3 - 2 * x**2 + x) * m0 + x * x * (3.0 - 2.0 * x)
        start, end = np.asarray(p.toe_xy), np.asarray(q.toe_xy)
        toe[m, :2] = start + (end - start) * s[:, None]
        w = np.clip((1.0 - u) / swing.fall, 0.0, 1.0)
        lowering = w * (2.0 - w) if swing.strike else smootherstep(w)
        x = np.clip(u / swing.rise, 0.0, 1.0)
        # A striking (running) foot also leaves the floor with speed: ease out, not in.
        raising = 1.0 - (1.0 - x) ** 2 if swing.strike else smootherstep(x)
        lift = raising * lowering
        toe[m, 2] = toe_height + swing.height * lift
        yaw[m] = p.yaw + unwrap_angle_delta(q.yaw - p.yaw) * s
        start_pitch = p.heel_off if p.heel_off_time > 0 else p.pitch
        # The raised heel comes down early in the swing, before the shin swings forward.
        pitch[m] = start_pitch + (q.pitch - start_pitch) * smoothstep(u / 0.6) + swing.toe_down * lift
    return FootTrack(toe=toe, yaw=yaw, pitch=pitch, contact=contact)
