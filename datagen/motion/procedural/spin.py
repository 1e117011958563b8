"""Pivot turns: one or two full turns on the ball of one foot, the other foot drawn up
to the standing knee, arms rounded in front.

The pivot foot's toe-base joint stays fixed while the foot turns with the body (a pivot
about that joint does not slide it); the pelvis balances over the ball of the foot.
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.axis_rotations import rot_z, yaw_pitch_roll
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.easing import bump, ramp, smootherstep
from datagen.motion.procedural.footsteps import FootPlant, SwingStyle, foot_track
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import PoseTracks
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.standing import LATERAL, balanced_root_xy, random_stance, relaxed_upper_body
from datagen.motion.procedural.support import support_pelvis

D2R = np.pi / 180.0


def spin(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """A pirouette-like pivot turn (1 or 2 turns), prepared and finished on both feet."""
    n = t.shape[0]
    stance = random_stance(rng, body, width=(0.0, 0.04), stagger=(-0.04, 0.04))
    pivot = str(rng.choice(SIDES))
    free = "right" if pivot == "left" else "left"
    turns = 1 if rng.random() < 0.6 else 2
    direction = float(rng.choice([-1.0, 1.0]))
    angle = direction * 2 * np.pi * turns
    t_prep = t[0] + rng.uniform(0.5, 1.2)
    t_rise = t_prep + rng.uniform(0.35, 0.55)  # weight over the pivot foot, heel rising
    spin_s = turns * rng.uniform(0.7, 1.0)
    t_end_spin = t_rise + spin_s
    t_land = t_end_spin + rng.uniform(0.15, 0.3)
    ball = rng.uniform(30, 42) * D2R
    # Body heading: eased turn; the pivot toe is the centre of the turn.
    turn = angle * smootherstep((t - t_rise) / spin_s)
    pivot_toe = stance.toe_xy[pivot]
    # Pivot foot: planted all along, turning with the body, on its ball during the spin.
    pivot_track = foot_track(
        [FootPlant(tuple(pivot_toe), stance.yaw[pivot], t[0] - 1, t[-1] + 1)], t, body.toe_height, SwingStyle()
    )
    pivot_track.yaw = stance.yaw[pivot] + turn
    on_ball = ramp(t, t_prep + 0.15, t_rise) * (1.0 - ramp(t, t_end_spin, t_land + 0.25))
    pivot_track.pitch = ball * on_ball
    # Free foot: lifts before the turn, lands where the turned stance puts it.
    r = rot_z(np.array(angle))[:2, :2]
    land_xy = pivot_toe + r @ (stance.toe_xy[free] - pivot_toe)
    free_plants = [
        FootPlant(tuple(stance.toe_xy[free]), stance.yaw[free], t[0] - 1, t_rise - 0.05),
        FootPlant(tuple(land_xy), stance.yaw[free] + angle, t_land, t[-1] + 1),
    ]
    free_track = foot_track(free_plants, t, body.toe_height, SwingStyle(height=0.1 * body.scale, rise=0.3, fall=0.3))
    # In the air the free foot turns with the body (its plants differ by a full turn).
    airborne = (t > t_rise - 0.05) & (t < t_land)
    free_track.yaw[airborne] = stance.yaw[free] + turn[airborne]
    tracks = {pivot: pivot_track, free: free_track}
    # Pelvis: over both feet, then over the ball of the pivot foot, turning about it.
    weight_to_pivot = ramp(t, t_prep, t_rise - 0.05) * (1.0 - ramp(t, t_land - 0.05, t_land + 0.4))
    weight = LATERAL[pivot] * weight_to_pivot
    xy_both, _ = balanced_root_xy(body, tracks, np.zeros(n))
    yaw = 0.5 * (stance.yaw["left"] + stance.yaw["right"]) + turn
    # Where the pivot toe sits in the pelvis's ground frame when balanced over it.
    over_ball = np.array(
        [body.rest_toe(pivot)[0] - LATERAL[pivot] * 0.05 * body.scale, body.rest_toe(pivot)[1] + 0.02 * body.scale]
    )
    xy_pivot = pivot_toe - np.einsum("tab,b->ta", rot_z(yaw)[:, :2, :2], over_ball)
    root_xy = xy_both + (xy_pivot - xy_both) * weight_to_pivot[:, None]
    pitch = rng.uniform(0, 4) * D2R + smooth_noise(rng, t, 1 * D2R, 0.05, 0.3)
    roll = -4 * D2R * weight
    root_rotation = yaw_pitch_roll(yaw, pitch, roll)
    plie = 0.05 * body.scale * bump(t, t_prep - 0.2, t_rise + 0.05, rise=0.45) + 0.05 * body.scale * bump(
        t, t_end_spin, t_land + 0.5, rise=0.45
    )
    desired_z = body.standing_pelvis_height + 0.06 * body.scale * on_ball - plie
    root, legs, held = support_pelvis(
        body, tracks, root_xy, root_rotation, desired_z, fps, smooth_s=0.06, raise_heels=False
    )
    # Passe: the free foot is drawn up beside the standing knee while turning.
    m = (t > t_rise - 0.05) & (t < t_land)
    # It travels only once lifted by its own swing, and is back above its landing spot before it lowers.
    passe = bump(t[m], t_rise + 0.12, t_land - 0.12, rise=0.3)
    knee_rel = body.legs[pivot].hip + np.array([0.0, -0.05, -0.45]) * body.scale
    knee_rel[0] = body.legs[pivot].hip[0] + LATERAL[free] * 0.02 * body.scale
    target = root[m] + np.einsum("tab,b->ta", root_rotation[m], knee_rel)
    legs[free].ankle[m] = legs[free].ankle[m] + (target - legs[free].ankle[m]) * passe[:, None]
    legs[free].knee_axis[m] = np.einsum("tab,b->ta", root_rotation[m], np.array([1.0, 0.0, 0.0]))
    upper = relaxed_upper_body(rng, t, liveliness=0.3)
    rounded = bump(t, t_prep, t_land + 0.3, rise=0.3)
    for s in SIDES:
        arm = upper.arms[s]
        arm.down = arm.down + (70 * D2R - arm.down) * rounded
        arm.forward = arm.forward + (55 * D2R - arm.forward) * rounded
        arm.twist = arm.twist + (40 * D2R - arm.twist) * rounded
        arm.elbow = arm.elbow + (60 * D2R - arm.elbow) * rounded
    description = f"{turns} pivot turn{'s' if turns > 1 else ''} {'left' if direction > 0 else 'right'} on the {pivot} foot in {spin_s:.2f} s"
    return MotionPlan("spin", PoseTracks(root, root_rotation, upper.local_rotations(), legs), description)
