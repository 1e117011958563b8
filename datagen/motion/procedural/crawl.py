"""Crawling on hands and knees: a four-beat lateral-sequence gait (left hand, right knee,
right hand, left knee) along a gently curving path.

Knees and hands are planted like feet (``footsteps``): fixed while loaded, lifted a few
centimetres while they move. Each shin and tucked foot travel rigidly with their knee,
so a planted knee keeps its foot planted too. The pelvis rides at the height the planted
knees allow (thighs exactly as long as they are), never pushing a knee into the floor.
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.axis_rotations import rot_z, yaw_pitch_roll
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.envelope import smooth_upper_envelope
from datagen.motion.procedural.floor_contact import TUCKED_TOE_PITCH, ankle_from_toe, kneeling_knee, palm_down_rotation
from datagen.motion.procedural.floor_poses import all_fours
from datagen.motion.procedural.foot_ik import LegGoal, foot_rotation
from datagen.motion.procedural.footsteps import FootPlant, SwingStyle, foot_track
from datagen.motion.procedural.paths import arc_length_over_time, random_path, speed_profile
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import HandGoal, PoseTracks
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.upper_body import ArmAngles, UpperBody

D2R = np.pi / 180.0
# Phase of each limb's touchdown within the cycle (lateral sequence crawl).
PHASES = {("hand", "left"): 0.0, ("knee", "right"): 0.25, ("hand", "right"): 0.5, ("knee", "left"): 0.75}


def crawl(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Crawling forward at 0.2-0.4 m/s on hands and knees."""
    n = t.shape[0]
    fours, toes0 = all_fours(body, np.zeros(2))
    pitch = fours.pitch
    period = rng.uniform(1.0, 1.4) * np.sqrt(body.scale)
    duty = rng.uniform(0.68, 0.75)
    stance = duty * period
    speed = rng.uniform(0.2, 0.4) * np.sqrt(body.scale)
    t_fine = np.arange(t[0] - 2 * period, t[-1] + 2 * period, 1.0 / 120.0)
    s_fine = arc_length_over_time(t_fine, speed_profile(rng, t_fine, speed, 0.1))
    path = random_path(rng, float(s_fine[-1]) + 1.0, 0.3 / body.scale)
    pelvis0 = fours.root.copy()

    def pelvis_at(times):
        pos, yaw = path.at(np.interp(times, t_fine, s_fine))
        return pos + pelvis0[:2], yaw

    # Offsets in the body's ground frame (yaw 0) of each planted limb at mid-stance.
    knee_rel = {s: kneeling_knee(body, s, toes0[s], 0.0) for s in SIDES}
    hand_rel = {s: fours.hands[s][0] for s in SIDES}
    ankle_rel = {
        s: ankle_from_toe(body, s, np.r_[toes0[s], body.toe_height], 0.0, TUCKED_TOE_PITCH) - knee_rel[s] for s in SIDES
    }
    phase0 = rng.uniform(0, period)
    limb_tracks = {}
    for (limb, side), phase in PHASES.items():
        rel = knee_rel[side] if limb == "knee" else hand_rel[side]
        k = np.arange(-3, int((t[-1] - t[0]) / period) + 4)
        t_on = phase0 + (k + phase) * period
        mid_xy, mid_yaw = pelvis_at(t_on + (0.5 if limb == "knee" else 0.3) * stance)
        offset = rel[:2] - pelvis0[:2]
        xy = mid_xy + np.einsum("nab,b->na", rot_z(mid_yaw)[:, :2, :2], offset)
        # Hands leave the floor a little earlier than knees, before the arm straightens behind the shoulder.
        on = stance if limb == "knee" else 0.85 * stance
        plants = [
            FootPlant((float(x), float(y)), float(yw), float(a), float(a + on))
            for (x, y), yw, a in zip(xy, mid_yaw, t_on)
        ]
        lift = (0.05 if limb == "knee" else 0.07) * body.scale
        limb_tracks[limb, side] = foot_track(plants, t, float(rel[2]), SwingStyle(height=lift, rise=0.35, fall=0.35))
    root_xy, yaw = pelvis_at(t)
    yaw = yaw + smooth_noise(rng, t, 2 * D2R, 0.1, 0.4)
    roll = smooth_noise(rng, t, 2 * D2R, 0.2, 0.6)
    root_rotation = yaw_pitch_roll(yaw, np.full(n, pitch), roll)
    # Pelvis height: each planted knee holds its hip exactly one thigh length away.
    needed = np.full(n, -np.inf)
    for side in SIDES:
        leg = body.legs[side]
        knee = limb_tracks["knee", side]
        h = np.einsum("tab,b->ta", root_rotation, leg.hip)
        d2 = np.sum((root_xy + h[:, :2] - knee.toe[:, :2]) ** 2, axis=-1)
        hip_z = knee.toe[:, 2] + np.sqrt(np.maximum(leg.thigh_length**2 - d2, 0.0))
        needed = np.where(knee.contact, np.maximum(needed, hip_z - h[:, 2]), needed)
    needed = np.where(np.isfinite(needed), needed, fours.root[2])
    z = smooth_upper_envelope(needed, max(1, int(round(0.06 * fps))))
    root = np.column_stack([root_xy, z])
    legs = {}
    for side in SIDES:
        knee = limb_tracks["knee", side]
        turn = rot_z(knee.yaw)
        ankle = knee.toe + np.einsum("tab,b->ta", turn, ankle_rel[side])
        legs[side] = LegGoal(
            ankle=ankle,
            foot_rotation=foot_rotation(knee.yaw, np.full(n, TUCKED_TOE_PITCH)),
            knee_axis=root_rotation[:, :, 0].copy(),
        )
    hands = {
        side: HandGoal(
            wrist=limb_tracks["hand", side].toe,
            hand_rotation=palm_down_rotation(side, limb_tracks["hand", side].yaw),
            elbow_axis=-root_rotation[:, :, 0],
            weight=np.ones(n),
        )  # fmt: skip
        for side in SIDES
    }
    upper = UpperBody.neutral(n)
    cycle = 2 * np.pi * (t - phase0) / period
    upper.trunk_flex = np.full(n, fours.trunk[0]) + smooth_noise(rng, t, 2 * D2R, 0.1, 0.4)
    upper.trunk_lateral = 4 * D2R * np.sin(cycle) + smooth_noise(rng, t, 1 * D2R, 0.1, 0.4)
    upper.trunk_twist = 3 * D2R * np.sin(cycle + 0.5)
    upper.head_pitch = np.full(n, fours.head[1]) + smooth_noise(rng, t, 6 * D2R, 0.1, 0.4)
    upper.head_yaw = smooth_noise(rng, t, 15 * D2R, 0.05, 0.3)
    for side in SIDES:
        a = fours.arms[side]
        upper.arms[side] = ArmAngles(
            down=np.full(n, a[0]), forward=np.full(n, a[1]), twist=np.full(n, a[2]), elbow=np.full(n, a[3]),
            wrist_flex=np.zeros(n), wrist_deviation=np.zeros(n), shrug=np.zeros(n), protraction=np.zeros(n),
        )  # fmt: skip
    description = f"crawling on hands and knees at {speed:.2f} m/s along {path.label}, one cycle every {period:.2f} s"
    return MotionPlan("crawl", PoseTracks(root, root_rotation, upper.local_rotations(), legs, hands), description)
