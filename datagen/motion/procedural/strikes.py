"""Martial moves: front kicks and boxing punches from a fighting stance.

Kick: the weight moves over the standing foot, the kicking knee chambers, the leg
extends toward a target at 0.6-1.1 m with the toes pointed, re-chambers and the foot is
put back down. Punch: jab, cross and uppercut combinations from a staggered stance,
hands driven by IK goals in the chest frame, with trunk rotation and a light bounce.
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.axis_rotations import rot_z, yaw_pitch_roll
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.easing import bump, ramp, smooth_keys, smoothstep
from datagen.motion.procedural.foot_ik import foot_rotation
from datagen.motion.procedural.footsteps import SwingStyle
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import HandGoal, PoseTracks
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.standing import (
    LATERAL,
    Stance,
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
OTHER = {"left": "right", "right": "left"}


def _guard_arms(upper: UpperBody, n: int, rng: np.random.Generator) -> None:
    """Fists up in front of the chin (angle pose; punches override it with IK)."""
    for s in SIDES:
        arm = upper.arms[s]
        arm.down = np.full(n, rng.uniform(68, 76) * D2R)
        arm.forward = np.full(n, rng.uniform(30, 45) * D2R)
        arm.twist = np.full(n, rng.uniform(35, 55) * D2R)
        arm.elbow = np.full(n, rng.uniform(110, 125) * D2R)


def front_kick(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """One to three front kicks, with the same or alternating legs."""
    n = t.shape[0]
    stance = random_stance(rng, body, width=(0.0, 0.05), stagger=(-0.1, 0.1))
    alternate = rng.random() < 0.4
    side = str(rng.choice(SIDES))
    kicks = []  # (side, t_lift, t_chamber, t_extend, t_hold, t_rechamber, t_land, elevation, yaw offset)
    t_cur = t[0] + rng.uniform(0.7, 1.2)
    while len(kicks) < 3:
        chamber = rng.uniform(0.18, 0.28)
        extend = rng.uniform(0.12, 0.2)
        hold = rng.uniform(0.0, 0.12)
        back = rng.uniform(0.15, 0.22)
        down = rng.uniform(0.25, 0.35)
        total = chamber + extend + hold + back + down
        if t_cur + total + 0.4 > t[-1] and kicks:
            break
        a = t_cur
        kicks.append((side, a, a + chamber, a + chamber + extend, a + chamber + extend + hold,
                      a + chamber + extend + hold + back, a + total, rng.uniform(65, 100) * D2R, rng.uniform(-15, 15) * D2R))  # fmt: skip
        t_cur = a + total + rng.uniform(0.6, 1.2)
        if alternate:
            side = OTHER[side]
    steps = [Step(k[0], k[1], k[6], stance.toe_xy[k[0]].copy(), stance.yaw[k[0]]) for k in kicks]
    tracks = stepping_tracks(stance, steps, t, body, SwingStyle(height=0.1))
    weight = weight_shift_for_steps(t, steps, amount=1.0, lead_s=0.4)
    root_xy, yaw = balanced_root_xy(body, tracks, weight, shift=0.9)
    lean = np.zeros(n)
    for k in kicks:
        lean = lean - rng.uniform(8, 18) * D2R * bump(t, k[2] - 0.1, k[5] + 0.1, rise=0.4)
    roll = -4 * D2R * weight
    yaw = yaw + smooth_noise(rng, t, 2 * D2R, 0.05, 0.3)
    root_rotation = yaw_pitch_roll(yaw, rng.uniform(0, 4) * D2R + lean, roll)
    desired_z = body.standing_pelvis_height - rng.uniform(0.02, 0.04) * body.scale - 0.02 * np.abs(weight)
    root, legs, held = support_pelvis(
        body, tracks, root_xy, root_rotation, desired_z, fps, smooth_s=0.1, raise_heels=False
    )
    # The kicking ankle follows keyframes in the pelvis frame; feet on the floor stay put.
    for s, a, c, e, h, r, d, elev, kyaw in kicks:
        leg = body.legs[s]
        m = (t > a) & (t < d)
        # The last planted frame before the lift and the first one after the landing.
        i0, i1 = max(int(np.searchsorted(t, a, side="right")) - 1, 0), min(int(np.searchsorted(t, d)), n - 1)
        inv = np.swapaxes(root_rotation, -1, -2)
        start = inv[i0] @ (legs[s].ankle[i0] - root[i0])
        end = inv[i1] @ (legs[s].ankle[i1] - root[i1])
        hip = leg.hip
        reach = 0.93 * leg.reach
        direction = rot_z(np.array(kyaw)) @ np.array([0.0, -np.sin(elev), -np.cos(elev)])
        extended = hip + reach * direction
        chambered = hip + np.array([0.0, -0.3, -0.42]) * body.scale
        lift = start + np.array([0.0, 0.0, 0.06]) * body.scale
        key_t = [a, a + 0.07, c, e, h, r, d - 0.08, d]
        key_p = [
            start,
            lift,
            chambered,
            extended,
            extended,
            chambered,
            end + np.array([0.0, 0.0, 0.05]) * body.scale,
            end,
        ]
        rel = smooth_keys(t[m], key_t, np.array(key_p))
        world = root[m] + np.einsum("tab,tb->ta", root_rotation[m], rel)
        # Near the floor the foot is fixed in the world, not to the moving pelvis.
        for anchor_rel, anchor, fade in (
            (start, legs[s].ankle[i0], 1.0 - ramp(t[m], a, a + 0.12)),
            (end, legs[s].ankle[i1], ramp(t[m], d - 0.12, d)),
        ):
            drift = anchor - (root[m] + np.einsum("tab,b->ta", root_rotation[m], anchor_rel))
            world = world + drift * fade[:, None]
        legs[s].ankle[m] = world
        # Toes pointed: the foot follows the shin's elevation plus a plantarflexion.
        point = rng.uniform(30, 45) * D2R
        pitch_keys = [0.0, 0.0, 0.7, point - elev, point - elev, 0.7, 0.0, 0.0]  # flat while near the floor
        pitch = smooth_keys(t[m], key_t, pitch_keys)
        foot_yaw = tracks[s].yaw[m] + kyaw * bump(t[m], a, d, rise=0.3)
        legs[s].foot_rotation[m] = foot_rotation(foot_yaw, pitch)
        legs[s].knee_axis[m] = root_rotation[m][:, :, 0]
    upper = relaxed_upper_body(rng, t, liveliness=0.4)
    _guard_arms(upper, n, rng)
    upper.trunk_flex = upper.trunk_flex - 0.3 * lean
    upper.head_pitch = upper.head_pitch - 0.4 * lean
    legs_used = sorted({k[0] for k in kicks})
    plural = "s" if len(kicks) > 1 else ""
    description = (
        f"{len(kicks)} front kick{plural} with the {' and '.join(legs_used)} leg{'s' if len(legs_used) > 1 else ''}, "
        f"leg raised up to {max(np.rad2deg(k[7]) for k in kicks):.0f} degrees"
    )
    return MotionPlan("front_kick", PoseTracks(root, root_rotation, upper.local_rotations(), legs), description)


# Wrist goals in the chest (spine3) frame, x toward the punching side's outside, y
# forward (-Y), z up: the guard in metres for the canonical body, and each punch as a
# direction from the shoulder reached at 90% of the arm's length.
_GUARD = np.array([0.13, -0.26, 0.19])
_PUNCH_DIRECTIONS = {
    "jab": np.array([-0.2, -1.0, 0.05]), "cross": np.array([-0.45, -1.0, 0.05]), "uppercut": np.array([-0.35, -0.7, 0.6]),
}  # fmt: skip
_PUNCH_REACH = 0.9


def _shoulder_in_chest(body: BodyDimensions, side: str) -> np.ndarray:
    arm = body.arms[side]
    return arm.collar + arm.shoulder


def punches(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Boxing combinations (jab, cross, uppercut) from a staggered guard stance."""
    n = t.shape[0]
    lead = str(rng.choice(SIDES))
    rear = OTHER[lead]
    stance = random_stance(rng, body, width=(0.06, 0.12), stagger=(0.0, 0.0), toe_out_deg=(10, 25))
    forward_shift = rng.uniform(0.25, 0.4) * body.scale
    toe = {s: stance.toe_xy[s].copy() for s in SIDES}
    toe[lead][1] -= 0.5 * forward_shift
    toe[rear][1] += 0.5 * forward_shift
    # The stance turns the body sideways, lead shoulder toward the target (-Y).
    turn = -LATERAL[lead] * rng.uniform(20, 35) * D2R
    st = Stance(toe, {s: stance.yaw[s] + turn for s in SIDES})
    tracks = planted_tracks(st, t, body)
    bounce_hz = rng.uniform(1.5, 2.3)
    combo_events = []  # (side, name, t_out, t_back)
    t_cur = t[0] + rng.uniform(0.5, 1.0)
    while t_cur + 0.6 < t[-1]:
        for _ in range(int(rng.integers(1, 5))):
            name = str(rng.choice(["jab", "cross", "uppercut"], p=[0.45, 0.35, 0.2]))
            side = lead if name == "jab" else (rear if name == "cross" else str(rng.choice(SIDES)))
            out = rng.uniform(0.14, 0.2)
            back = rng.uniform(0.18, 0.25)
            if t_cur + out + back > t[-1] - 0.2:
                break
            combo_events.append((side, name, t_cur, t_cur + out, t_cur + out + back))
            t_cur += out + back + rng.uniform(0.02, 0.12)
        t_cur += rng.uniform(0.5, 1.3)
    weight = np.zeros(n)
    twist = np.zeros(n)
    hands: dict[str, HandGoal] = {}
    wrist = {s: np.tile(_GUARD * np.array([LATERAL[s], 1.0, 1.0]) * body.scale, (n, 1)) for s in SIDES}
    for s, name, a, b, c in combo_events:
        w = smoothstep(np.interp(t, [a, b, c], [0.0, 1.0, 0.0]))
        direction = _PUNCH_DIRECTIONS[name] * np.array([LATERAL[s], 1.0, 1.0])
        direction = direction / np.linalg.norm(direction)
        target = _shoulder_in_chest(body, s) + _PUNCH_REACH * body.arms[s].reach * direction
        guard = _GUARD * np.array([LATERAL[s], 1.0, 1.0]) * body.scale
        wrist[s] = wrist[s] + (target - guard) * w[:, None]
        # The punching shoulder drives forward: twist away from the punching side.
        twist = twist - LATERAL[s] * rng.uniform(12, 25) * D2R * w * (1.5 if name == "cross" else 1.0)
        weight = weight + (0.25 if s == lead else 0.1) * w * (1.0 if lead == "left" else -1.0)
    for s in SIDES:
        axis = np.tile(np.array([-1.0, 0.0, -0.15]), (n, 1))
        hands[s] = HandGoal(wrist=wrist[s], hand_rotation=None, elbow_axis=axis, weight=np.ones(n), in_chest_frame=True)
    root_xy, yaw = balanced_root_xy(body, tracks, np.clip(weight + smooth_noise(rng, t, 0.15, 0.1, 0.4), -1, 1))
    yaw = yaw + 0.5 * twist + smooth_noise(rng, t, 3 * D2R, 0.1, 0.4)
    root_rotation = yaw_pitch_roll(yaw, np.full(n, rng.uniform(4, 10) * D2R), np.zeros(n))
    bounce = 0.012 * body.scale * np.sin(2 * np.pi * bounce_hz * t)
    desired_z = body.standing_pelvis_height - rng.uniform(0.05, 0.08) * body.scale + bounce
    root, legs, _ = support_pelvis(
        body, tracks, root_xy, root_rotation, desired_z, fps, smooth_s=0.1, raise_heels=False
    )
    upper = relaxed_upper_body(rng, t, liveliness=0.3)
    _guard_arms(upper, n, rng)
    upper.trunk_twist = 0.5 * twist - 0.5 * turn * np.ones(n)
    upper.trunk_flex = upper.trunk_flex + rng.uniform(4, 10) * D2R
    upper.head_yaw = -0.9 * (yaw - yaw[0]) - turn * 0.5 - upper.trunk_twist
    upper.head_pitch = upper.head_pitch - 0.1
    names = [e[1] for e in combo_events]
    description = (
        f"boxing from {'a southpaw' if lead == 'right' else 'an orthodox'} stance: {len(names)} punches "
        f"({names.count('jab')} jabs, {names.count('cross')} crosses, {names.count('uppercut')} uppercuts)"
    )
    return MotionPlan("punches", PoseTracks(root, root_rotation, upper.local_rotations(), legs, hands), description)
