"""Dance-like stepping to a beat: step-touch side to side, a forward-back rock step, or
marching in place, with a knee bounce on every beat and rhythmic arms.

Every step shifts the weight onto the standing foot first (``standing``), so feet stay
planted while loaded and move only in the air.
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.axis_rotations import yaw_pitch_roll
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.footsteps import SwingStyle
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import PoseTracks
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.standing import (
    LATERAL,
    Step,
    balanced_root_xy,
    random_stance,
    relaxed_upper_body,
    stepping_tracks,
    weight_shift_for_steps,
)
from datagen.motion.procedural.support import support_pelvis

D2R = np.pi / 180.0
PATTERNS = ("step_touch", "rock_step", "march")


def dance(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Stepping to a beat of 90-130 bpm in one of three patterns."""
    n = t.shape[0]
    pattern = str(rng.choice(PATTERNS))
    bpm = rng.uniform(90, 130)
    beat = 60.0 / bpm
    stance = random_stance(rng, body, width=(0.0, 0.04), stagger=(0.0, 0.0))
    toe = {s: stance.toe_xy[s].copy() for s in SIDES}
    home = {s: stance.toe_xy[s].copy() for s in SIDES}
    yaw = dict(stance.yaw)
    side_step = rng.uniform(0.22, 0.35) * body.scale
    rock = rng.uniform(0.2, 0.32) * body.scale
    steps: list[Step] = []
    t_beat = t[0] + rng.uniform(0.4, 0.8)
    k = 0
    lead = str(rng.choice(SIDES))
    other = {"left": "right", "right": "left"}
    swing_s = 0.55 * beat
    while t_beat + swing_s + 0.3 < t[-1]:
        if pattern == "step_touch":
            # Lead foot steps out, the other closes next to it; then back the other way.
            going = lead if (k // 2) % 2 == 0 else other[lead]
            mover = going if k % 2 == 0 else other[going]
            if k % 2 == 0:
                xy = toe[mover] + np.array([LATERAL[going] * side_step, 0.0])
            else:  # close: keep the original stance width next to the foot that moved
                xy = toe[going] - np.array([LATERAL[going] * (home["left"][0] - home["right"][0]), 0.0])
                xy[1] = home[mover][1]
        elif pattern == "rock_step":
            mover = lead if (k // 4) % 2 == 0 else other[lead]
            phase = k % 4  # forward, back home, back, home
            offset = {0: -rock, 1: 0.0, 2: rock, 3: 0.0}[phase]
            xy = home[mover] + np.array([0.0, offset])
        else:  # march: lift each foot in place
            mover = lead if k % 2 == 0 else other[lead]
            xy = toe[mover].copy()
        steps.append(Step(mover, t_beat, t_beat + swing_s, xy.copy(), yaw[mover]))
        toe[mover] = xy
        if pattern == "step_touch" and k % 2 == 1:
            # The closing step sets the new home of the pair.
            home = {s: toe[s].copy() for s in SIDES}
        t_beat += beat
        k += 1
    swing = SwingStyle(
        height=(0.14 if pattern == "march" else 0.08) * body.scale, rise=0.35, fall=0.35, lift_delay=0.5, land_delay=0.5
    )
    tracks = stepping_tracks(stance, steps, t, body, swing)
    weight = weight_shift_for_steps(t, steps, amount=0.9, lead_s=0.3 * beat)
    root_xy, root_yaw = balanced_root_xy(body, tracks, weight)
    groove = np.cos(2 * np.pi * (t - t[0]) / beat)
    roll = -5 * D2R * weight
    root_rotation = yaw_pitch_roll(
        root_yaw + smooth_noise(rng, t, 4 * D2R, 0.1, 0.4), np.full(n, rng.uniform(2, 6) * D2R), roll
    )
    desired_z = body.standing_pelvis_height - (0.035 + 0.02 * groove) * body.scale
    root, legs, _ = support_pelvis(
        body, tracks, root_xy, root_rotation, desired_z, fps, smooth_s=0.06, raise_heels=False
    )
    upper = relaxed_upper_body(rng, t, liveliness=0.6)
    half = np.sin(np.pi * (t - t[0]) / beat)  # one swing per two beats
    style = str(rng.choice(["swing", "pump", "overhead"]))
    for s in SIDES:
        arm = upper.arms[s]
        if style == "swing":
            arm.forward = 15 * D2R + LATERAL[s] * 35 * D2R * half
            arm.elbow = np.full(n, 70 * D2R)
        elif style == "pump":
            arm.forward = 40 * D2R + 20 * D2R * groove
            arm.elbow = 95 * D2R + 15 * D2R * groove
            arm.twist = np.full(n, 30 * D2R)
        else:
            arm.down = -40 * D2R + 15 * D2R * LATERAL[s] * half
            arm.elbow = np.full(n, 35 * D2R)
            arm.forward = np.full(n, 20 * D2R)
    upper.trunk_lateral = upper.trunk_lateral + 6 * D2R * weight
    upper.head_roll = upper.head_roll - 3 * D2R * weight
    upper.head_pitch = upper.head_pitch + 3 * D2R * groove
    description = f"dancing: {pattern.replace('_', ' ')} at {bpm:.0f} bpm with {style} arms, {len(steps)} steps"
    return MotionPlan("dance", PoseTracks(root, root_rotation, upper.local_rotations(), legs), description)
