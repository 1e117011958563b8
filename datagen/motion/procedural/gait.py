"""Locomotion: walking, jogging, running, walking backwards and side-stepping along ground paths.

Planning order: a speed profile moves the pelvis along a random path; footstep plants
alternate left/right at the gait's cadence, each placed under the hip where the pelvis
will be at mid-stance; foot tracks swing between plants; the pelvis height bobs (walk)
or bounces ballistically (jog, run) and is lowered only where a planted foot would be
out of reach; the upper body swings its arms against the legs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.motion.procedural.axis_rotations import rot_z, yaw_pitch_roll
from datagen.motion.procedural.ballistics import GRAVITY, running_bounce
from datagen.motion.procedural.body import BodyDimensions
from datagen.motion.procedural.footsteps import FootPlant, SwingStyle, foot_track
from datagen.motion.procedural.paths import arc_length_over_time, random_path, speed_profile
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import PoseTracks
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.support import CONTACT_ANKLE_Z, support_pelvis
from datagen.motion.procedural.upper_body import ArmAngles, UpperBody

D2R = np.pi / 180.0
MAX_TURN_LEAN = 15 * D2R


@dataclass(frozen=True)
class GaitStyle:
    """Parameter ranges of one gait, for the canonical body (speeds scale with sqrt(body scale)).

    Ranges are (low, high) drawn uniformly; angles in degrees; cadence in steps/s as
    ``cadence[0] + cadence[1] * speed``.
    """

    kind: str
    speed: tuple[float, float]
    cadence: tuple[float, float]
    duty: tuple[float, float]  # fraction of a stride each foot is planted
    swing_height: tuple[float, float]
    heel_off_deg: tuple[float, float]
    lean_deg: tuple[float, float]
    arm_swing_deg: tuple[float, float]
    elbow_deg: tuple[float, float]
    crouch: tuple[float, float]  # pelvis lowered from standing, metres
    bob: tuple[float, float]  # walking pelvis bob amplitude, metres (runs bounce ballistically)
    facing: str  # forward | backward | sideways
    flight: bool
    max_curvature: float  # 1/m
    swing_rise: float = 0.3
    swing_fall: float = 0.3
    lift_delay: float = 0.5
    land_delay: float = 0.5
    lift_speed: float = 0.0
    strike: bool = False
    toe_down_deg: float = 0.0
    under_hip: float = 0.5  # fraction of stance at which the ankle passes under the hip
    stance_pitch_deg: float = 0.0  # heel-up pitch while planted (runners land on the forefoot)


GAITS: dict[str, GaitStyle] = {
    "walk": GaitStyle("walk", (0.8, 1.55), (1.55, 0.3), (0.55, 0.59), (0.075, 0.11), (25, 38), (1, 4),
                      (10, 24), (10, 22), (0.005, 0.02), (0.008, 0.018), "forward", False, 0.5,
                      swing_rise=0.35, swing_fall=0.3, lift_delay=0.0, lift_speed=0.6, land_delay=0.4, under_hip=0.47),
    "jog": GaitStyle("jog", (1.9, 2.8), (2.45, 0.12), (0.36, 0.42), (0.13, 0.2), (28, 38), (6, 10),
                     (18, 32), (70, 88), (0.03, 0.05), (0.0, 0.0), "forward", True, 0.3,
                     swing_rise=0.45, swing_fall=0.55, lift_delay=0.0, lift_speed=0.6, land_delay=0.1, strike=True, toe_down_deg=5, under_hip=0.42, stance_pitch_deg=5),
    "run": GaitStyle("run", (3.0, 4.0), (2.5, 0.13), (0.28, 0.33), (0.18, 0.27), (30, 40), (8, 13),
                     (28, 42), (80, 95), (0.04, 0.07), (0.0, 0.0), "forward", True, 0.18,
                     swing_rise=0.45, swing_fall=0.55, lift_delay=0.0, lift_speed=0.6, land_delay=0.08, strike=True, toe_down_deg=0, under_hip=0.45, stance_pitch_deg=12),
    "walk_backward": GaitStyle("walk_backward", (0.45, 0.95), (1.5, 0.35), (0.6, 0.65), (0.06, 0.085), (4, 9),
                               (-2, 1), (5, 12), (15, 25), (0.015, 0.035), (0.006, 0.012), "backward", False, 0.3),
    "sidestep": GaitStyle("sidestep", (0.25, 0.42), (2.2, 0.8), (0.6, 0.66), (0.055, 0.075), (3, 8), (2, 5),
                          (0, 4), (20, 40), (0.02, 0.04), (0.006, 0.012), "sideways", False, 0.15),
}  # fmt: skip


def _u(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(*bounds))


def _turn_lean(path, s: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """(N,) lean into the turn, radians (> 0 to the left of the direction of travel):
    atan(v^2 * curvature / g), from the path's curvature at arc lengths ``s``."""
    curvature = np.interp(s, path.s, np.gradient(path.yaw, path.s))
    return np.clip(np.arctan(speed**2 * curvature / GRAVITY), -MAX_TURN_LEAN, MAX_TURN_LEAN)


def _plan_gait(
    rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float, style: GaitStyle
) -> MotionPlan:
    n = t.shape[0]
    s_body = body.scale
    speed = _u(rng, style.speed) * np.sqrt(s_body)
    cadence = (style.cadence[0] + style.cadence[1] * speed / np.sqrt(s_body)) / np.sqrt(s_body)  # steps/s
    stride = 2.0 / cadence
    duty = _u(rng, style.duty)
    stance = duty * stride
    side_sign = 1.0 if rng.random() < 0.5 else -1.0  # sideways: +1 moves to the body's left

    # Pelvis along the path, on a fine time grid that also covers the plants around the clip.
    t_fine = np.arange(t[0] - 2 * stride, t[-1] + 2 * stride, 1.0 / 240.0)
    v_fine = speed_profile(rng, t_fine, speed, 0.08 if style.kind != "sidestep" else 0.04)
    s_fine = arc_length_over_time(t_fine, v_fine)
    path = random_path(rng, float(s_fine[-1]) + 1.0, style.max_curvature / s_body)
    if style.facing == "backward":
        facing_offset = np.pi
    elif style.facing == "sideways":
        facing_offset = -side_sign * np.pi / 2
    else:
        facing_offset = 0.0

    def pelvis_at(times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = np.interp(times, t_fine, s_fine)
        pos, travel_yaw = path.at(s)
        return pos, travel_yaw + facing_offset, s

    # Footstep plants: left lands at phase0 + k * stride, right half a stride later.
    phase0 = float(rng.uniform(0, stride))
    half_width = abs(body.rest_toe("left")[0]) + rng.uniform(-0.01, 0.02) * s_body
    if style.facing == "sideways":
        half_width += rng.uniform(0.04, 0.07) * s_body
    toe_out = rng.uniform(3, 10) * D2R
    toe_fwd = 0.5 * (body.rest_toe("left")[1] + body.rest_toe("right")[1])
    heel_off = _u(rng, style.heel_off_deg) * D2R
    if style.lift_delay == 0.0:
        # A foot that starts travelling at lift-off must already be off the floor by the
        # contact rule's absolute heights (small bodies need a higher heel).
        heel_off = max(heel_off, body.heel_pitch_for_ankle_height(CONTACT_ANKLE_Z + 0.01))
    swing = SwingStyle(
        height=_u(rng, style.swing_height) * max(s_body, 1.0),  # clearance is judged in absolute heights rise=style.swing_rise, fall=style.swing_fall,
        lift_delay=style.lift_delay, land_delay=style.land_delay, lift_speed=style.lift_speed, strike=style.strike, toe_down=style.toe_down_deg * D2R,
    )  # fmt: skip
    tracks = {}
    first_touchdown = {}
    for side, lateral, offset in (("left", 1.0, 0.0), ("right", -1.0, 0.5)):
        k = np.arange(
            int(np.floor((t_fine[0] + stride - phase0) / stride)) - 1, int(np.ceil((t[-1] - phase0) / stride)) + 2
        )
        t_on = phase0 + (k + offset) * stride
        t_on = t_on[(t_on > t_fine[0] + stride) & (t_on < t_fine[-1] - stride)]
        t_mid = t_on + style.under_hip * stance
        mid_pos, mid_yaw, mid_s = pelvis_at(t_mid)
        local = np.array([lateral * half_width, toe_fwd])  # toe in the body's ground frame
        toe_xy = mid_pos + np.einsum("nab,b->na", rot_z(mid_yaw)[:, :2, :2], local)
        # Leaning into a turn, the body is inside its feet: plant them outward.
        lean = _turn_lean(path, mid_s, np.interp(t_mid, t_fine, v_fine))
        left = np.stack([np.cos(mid_yaw - facing_offset), np.sin(mid_yaw - facing_offset)], axis=-1)
        toe_xy = toe_xy - left * (body.standing_pelvis_height * np.tan(lean))[:, None]
        plants = [
            FootPlant((float(x), float(y)), float(yw + lateral * toe_out), float(a), float(a + stance),
                      pitch=style.stance_pitch_deg * D2R, heel_off=heel_off, heel_off_time=0.45 * stance)
            for (x, y), yw, a in zip(toe_xy, mid_yaw, t_on)
        ]  # fmt: skip
        tracks[side] = foot_track(plants, t, body.toe_height, swing)
        first_touchdown[side] = float(t_on[0])

    # Pelvis: ground position, heading with the gait's pelvic rotation, lean into turns.
    pos, facing, s_now = pelvis_at(t)
    phase_left = 2 * np.pi * (t - phase0) / stride  # 0 at a left touchdown
    direction = -1.0 if style.facing == "backward" else 1.0
    leg_forward_left = direction * np.cos(phase_left)  # +1 when the left foot is furthest forward
    sway_amp = (0.0 if style.facing == "sideways" else rng.uniform(0.01, 0.025)) * s_body
    mid_phase = phase_left - np.pi * duty  # 0 at left mid-stance
    lateral_dir = np.stack([np.cos(facing), np.sin(facing)], axis=-1)  # the body's left on the ground
    root_xy = pos + lateral_dir * (sway_amp * np.cos(mid_phase))[:, None]
    yaw_amp = (rng.uniform(3, 7) if style.facing != "sideways" else 1.0) * D2R
    yaw = facing - yaw_amp * leg_forward_left  # the hip of the forward leg leads
    turn_lean = _turn_lean(path, s_now, np.interp(t, t_fine, v_fine))
    roll = turn_lean - rng.uniform(1.5, 3.5) * D2R * np.cos(mid_phase)
    lean = _u(rng, style.lean_deg) * D2R
    pitch = lean + 0.01 * np.cos(2 * mid_phase) + smooth_noise(rng, t, 0.01, 0.1, 0.4)
    root_rotation = yaw_pitch_roll(yaw, pitch, roll)

    base = body.standing_pelvis_height - _u(rng, style.crouch) * s_body
    if style.flight:
        desired_z = base + running_bounce(t, first_touchdown["left"], 0.5 * stride, stance)
    else:
        desired_z = base + _u(rng, style.bob) * s_body * np.cos(2 * mid_phase)
    root, legs, _ = support_pelvis(
        body, tracks, root_xy, root_rotation, desired_z, fps, smooth_s=0.03 if style.flight else 0.05
    )

    # Upper body: counter-rotating trunk, arms swinging against the legs, steady gaze.
    upper = UpperBody.neutral(n)
    arm_amp = _u(rng, style.arm_swing_deg) * D2R
    elbow = _u(rng, style.elbow_deg) * D2R
    upper.trunk_flex = 0.3 * lean + smooth_noise(rng, t, 0.02, 0.1, 0.5)
    upper.trunk_twist = 0.8 * yaw_amp * leg_forward_left + smooth_noise(rng, t, 0.02, 0.1, 0.4)
    upper.trunk_lateral = -0.5 * roll + smooth_noise(rng, t, 0.015, 0.1, 0.4)
    look_ahead = np.interp(s_now + 0.6 * max(speed, 0.5), path.s, path.yaw) - np.interp(s_now, path.s, path.yaw)
    upper.head_yaw = -0.2 * (yaw - facing) - upper.trunk_twist + 0.5 * look_ahead + smooth_noise(rng, t, 0.1, 0.05, 0.3)
    if style.facing == "backward":
        upper.head_yaw = upper.head_yaw + rng.choice([-1, 1]) * rng.uniform(0.2, 0.6) * np.sin(np.pi * t / t[-1]) ** 2
    upper.head_pitch = (
        -0.7 * (upper.trunk_flex + pitch) + rng.uniform(3, 12) * D2R + smooth_noise(rng, t, 0.04, 0.1, 0.4)
    )
    upper.head_roll = -0.6 * (roll + upper.trunk_lateral)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        arm = ArmAngles.hanging(n, elbow_deg=np.rad2deg(elbow))
        swing_phase = -sign * leg_forward_left  # an arm swings forward with the opposite leg
        arm.forward = (rng.uniform(0, 6) * D2R + arm_amp * swing_phase) * np.ones(n)
        arm.elbow = elbow + 0.35 * arm_amp * (swing_phase + 1.0)
        arm.down = np.full(n, rng.uniform(72, 80) * D2R)
        arm.twist = np.full(n, rng.uniform(-0.1, 0.2))
        upper.arms[side] = arm
    description = (
        f"{style.kind.replace('_', ' ')} at {speed:.2f} m/s along {path.label}, {60 * cadence:.0f} steps per minute"
    )
    if style.facing == "sideways":
        description += f", stepping to the {'left' if side_sign > 0 else 'right'}"
    plan = PoseTracks(root_position=root, root_rotation=root_rotation, upper_local=upper.local_rotations(), legs=legs)
    return MotionPlan(kind=style.kind, tracks=plan, description=description)


def walk(rng, body, t, fps):
    """Walking at 0.8-1.7 m/s on a random path."""
    return _plan_gait(rng, body, t, fps, GAITS["walk"])


def jog(rng, body, t, fps):
    """Jogging at 1.9-2.8 m/s with short ballistic flights."""
    return _plan_gait(rng, body, t, fps, GAITS["jog"])


def run(rng, body, t, fps):
    """Running at 3-4.5 m/s with ballistic flight phases."""
    return _plan_gait(rng, body, t, fps, GAITS["run"])


def walk_backward(rng, body, t, fps):
    """Walking backwards at 0.45-0.95 m/s."""
    return _plan_gait(rng, body, t, fps, GAITS["walk_backward"])


def sidestep(rng, body, t, fps):
    """Side-stepping to the left or right at 0.25-0.42 m/s."""
    return _plan_gait(rng, body, t, fps, GAITS["sidestep"])
