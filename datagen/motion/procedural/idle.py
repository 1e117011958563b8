"""Idle standing: breathing, weight shifts, looking around, small gestures, fidget steps.

Feet stay planted except in ``idle_step``, whose small repositioning steps shift the
weight onto the standing foot first. The pelvis balances over the feet (weight shift),
drops on the unloaded side and is lowered only as far as the legs need.
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.axis_rotations import rot_z, yaw_pitch_roll
from datagen.motion.procedural.body import BodyDimensions
from datagen.motion.procedural.easing import eased_keys
from datagen.motion.procedural.footsteps import SwingStyle
from datagen.motion.procedural.gestures import GESTURES, add_gesture
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import HandGoal, PoseTracks
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.standing import (
    Step,
    balanced_root_xy,
    planted_tracks,
    random_stance,
    relaxed_upper_body,
    stepping_tracks,
    weight_shift_for_steps,
)
from datagen.motion.procedural.support import support_pelvis
from datagen.motion.procedural.upper_body import UpperBody

D2R = np.pi / 180.0


def _alternating_keys(
    rng: np.random.Generator, t: np.ndarray, gap: tuple[float, float], amplitude: tuple[float, float]
):
    """Key times and values alternating in sign (weight from one foot to the other)."""
    times, values = [t[0]], [rng.uniform(-0.3, 0.3)]
    sign = rng.choice([-1.0, 1.0])
    while times[-1] < t[-1]:
        times.append(times[-1] + rng.uniform(*gap))
        values.append(sign * rng.uniform(*amplitude))
        sign = -sign
    return np.array(times), np.array(values)


def _finish(
    rng, body, t, fps, kind, description, tracks, weight, upper: UpperBody,
    hands: dict[str, HandGoal] | None = None, extra_yaw: np.ndarray | None = None, gesture_plan=None,
) -> MotionPlan:  # fmt: skip
    """Balance the pelvis over ``tracks`` with ``weight`` (T,) and assemble the plan."""
    root_xy, yaw = balanced_root_xy(body, tracks, weight)
    root_xy = root_xy + smooth_noise(rng, t, 0.008 * body.scale, 0.05, 0.3, channels=2)
    if extra_yaw is not None:
        yaw = yaw + extra_yaw
    yaw = yaw + smooth_noise(rng, t, 2.5 * D2R, 0.05, 0.3)
    hip_drop = rng.uniform(3.0, 6.0) * D2R
    roll = -hip_drop * weight + smooth_noise(rng, t, 0.8 * D2R, 0.05, 0.3)
    pitch = rng.uniform(0.0, 4.0) * D2R + smooth_noise(rng, t, 1.0 * D2R, 0.05, 0.3)
    root_rotation = yaw_pitch_roll(yaw, pitch, roll)
    desired_z = body.standing_pelvis_height - rng.uniform(0.003, 0.02) * body.scale - 0.01 * body.scale * np.abs(weight)
    root, legs, _ = support_pelvis(body, tracks, root_xy, root_rotation, desired_z, fps, smooth_s=0.15)
    # Keep the head level over the hip drop.
    upper.trunk_lateral = upper.trunk_lateral + 0.7 * hip_drop * weight
    hands = dict(hands or {})
    if gesture_plan is not None:
        for name, side, t0, t1 in gesture_plan:
            add_gesture(rng, upper, hands, name, side, t, t0, t1, root, root_rotation)
    tracks_out = PoseTracks(root, root_rotation, upper.local_rotations(), legs, hands)
    return MotionPlan(kind=kind, tracks=tracks_out, description=description)


def idle_breathe(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Standing still, breathing, with a little postural sway."""
    stance = random_stance(rng, body)
    tracks = planted_tracks(stance, t, body)
    weight = smooth_noise(rng, t, rng.uniform(0.1, 0.35), 0.03, 0.15)
    upper = relaxed_upper_body(rng, t, liveliness=rng.uniform(0.5, 1.0))
    return _finish(
        rng, body, t, fps, "idle_breathe", "standing still and breathing with slight sway", tracks, weight, upper
    )


def idle_weight_shift(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Shifting the weight from one leg to the other every couple of seconds."""
    stance = random_stance(rng, body, width=(0.0, 0.06))
    tracks = planted_tracks(stance, t, body)
    kt, kv = _alternating_keys(rng, t, (1.4, 3.2), (0.5, 1.0))
    weight = eased_keys(t, kt, kv)
    upper = relaxed_upper_body(rng, t, liveliness=rng.uniform(0.7, 1.2))
    return _finish(
        rng, body, t, fps, "idle_weight_shift",
        f"standing and shifting the weight between the legs {len(kt) - 1} times", tracks, weight, upper,
    )  # fmt: skip


def idle_look_around(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Looking around: head and trunk turn toward random targets and linger."""
    stance = random_stance(rng, body)
    tracks = planted_tracks(stance, t, body)
    weight = smooth_noise(rng, t, rng.uniform(0.2, 0.5), 0.03, 0.15)
    upper = relaxed_upper_body(rng, t, liveliness=0.6)
    kt, yaw_k, pitch_k = [t[0]], [0.0], [0.0]
    while kt[-1] < t[-1]:
        kt += [kt[-1] + rng.uniform(0.4, 0.9), kt[-1] + rng.uniform(1.2, 2.5)]
        target = rng.uniform(-75, 75) * D2R
        up = rng.uniform(-20, 15) * D2R
        yaw_k += [target, target]
        pitch_k += [up, up]
    gaze_yaw = eased_keys(t, kt, yaw_k)
    gaze_pitch = eased_keys(t, kt, pitch_k)
    upper.head_yaw = upper.head_yaw + 0.7 * gaze_yaw
    upper.head_pitch = upper.head_pitch + gaze_pitch
    upper.trunk_twist = upper.trunk_twist + 0.22 * gaze_yaw
    return _finish(
        rng, body, t, fps, "idle_look_around", f"standing and looking around at {len(kt) // 2} places",
        tracks, weight, upper, extra_yaw=0.08 * gaze_yaw,
    )  # fmt: skip


def idle_gesture(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Standing and making one to three small gestures (wave, point, shrug, ...)."""
    stance = random_stance(rng, body)
    tracks = planted_tracks(stance, t, body)
    weight = smooth_noise(rng, t, rng.uniform(0.2, 0.5), 0.03, 0.15)
    upper = relaxed_upper_body(rng, t, liveliness=0.8)
    plan, start = [], t[0] + rng.uniform(0.3, 1.0)
    while start + 1.6 < t[-1] and len(plan) < 3:
        length = min(rng.uniform(1.6, 3.0), t[-1] - start)
        plan.append((str(rng.choice(GESTURES)), str(rng.choice(["left", "right"])), start, start + length))
        start += length + rng.uniform(0.3, 1.2)
    names = ", ".join(f"{g.replace('_', ' ')} ({s})" for g, s, _, _ in plan) or "no gesture"
    return _finish(
        rng, body, t, fps, "idle_gesture", f"standing and gesturing: {names}", tracks, weight, upper, gesture_plan=plan
    )


def idle_step(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Fidgeting in place: a few small repositioning steps, sometimes turning on the spot."""
    stance = random_stance(rng, body)
    turn = rng.uniform(-60, 60) * D2R if rng.random() < 0.5 else 0.0
    steps: list[Step] = []
    toe = {s: stance.toe_xy[s].copy() for s in ("left", "right")}
    yaw = dict(stance.yaw)
    centre = stance.centre.copy()
    t_next = t[0] + rng.uniform(0.6, 1.2)
    count = 0
    first = "left" if (turn > 0 if turn != 0.0 else rng.random() < 0.5) else "right"
    while t_next + 1.2 < t[-1] and count < 4:
        side = first if count % 2 == 0 else ("right" if first == "left" else "left")
        duration = rng.uniform(0.45, 0.7)
        if turn != 0.0:
            part = turn / 2.0
            r = rot_z(np.array(part))[:2, :2]
            new_xy = centre + r @ (toe[side] - centre)
            new_yaw = yaw[side] + part
            if count >= 1:  # the second foot finishes the turn; then the turn is done
                turn = 0.0
        else:
            move = rng.uniform(0.06, 0.22) * body.scale
            direction = rng.uniform(0, 2 * np.pi)
            new_xy = toe[side] + move * np.array([np.cos(direction), np.sin(direction)])
            other = toe["right" if side == "left" else "left"]
            # Keep a comfortable stance: feet 14-40 cm apart, never crossing.
            sep = new_xy - other
            lateral = 1.0 if side == "left" else -1.0
            if (
                np.linalg.norm(sep) < 0.14 * body.scale
                or np.linalg.norm(sep) > 0.4 * body.scale
                or sep[0] * lateral < 0.08 * body.scale
            ):
                new_xy = other + np.array([lateral * 0.2 * body.scale, rng.uniform(-0.08, 0.08)])
            new_yaw = yaw[side] + rng.uniform(-8, 8) * D2R
        steps.append(Step(side, t_next, t_next + duration, new_xy.copy(), float(new_yaw)))
        toe[side], yaw[side] = new_xy, new_yaw
        t_next += duration + rng.uniform(0.5, 1.4)
        count += 1
    swing = SwingStyle(height=rng.uniform(0.06, 0.09) * body.scale, rise=0.3, fall=0.3, lift_delay=0.5, land_delay=0.5)
    tracks = stepping_tracks(stance, steps, t, body, swing)
    weight = weight_shift_for_steps(t, steps) + smooth_noise(rng, t, 0.15, 0.03, 0.15)
    upper = relaxed_upper_body(rng, t, liveliness=0.9)
    turned = any(abs(s.yaw - stance.yaw[s.side]) > 0.2 for s in steps)
    what = "turning on the spot" if turned else "shuffling the feet"
    return _finish(
        rng,
        body,
        t,
        fps,
        "idle_step",
        f"standing, {what} with {len(steps)} small steps",
        tracks,
        np.clip(weight, -1, 1),
        upper,
    )
