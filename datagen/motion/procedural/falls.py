"""Falls: pitching forward onto the knees and hands and down onto the front, or sitting
down hard backwards and rolling onto the back.

The drops are eased like free falls (constant acceleration, then a short impact) so the
pelvis gains speed the way a body does when the legs give way; the feet stay planted
(rolling onto the toes when falling forward), knees and hands land on the floor.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.floor_contact import TUCKED_TOE_PITCH, kneeling_knee
from datagen.motion.procedural.floor_moves import KeyedStep, replace_stance, run_sequence
from datagen.motion.procedural.floor_poses import all_fours, at, kneel, prone, sit_on_floor, squat, standing, supine
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.standing import LATERAL, random_stance

D2R = np.pi / 180.0


def fall_forward(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Losing balance forward: knees hit the floor, hands catch, the body ends lying face down."""
    stance = random_stance(rng, body, width=(0.0, 0.03), stagger=(0.0, 0.0))
    stand = standing(body, stance)
    # Knees land a shin length ahead of the planted toes; the hips come forward over them.
    knees_at = [
        kneeling_knee(body, s, stance.toe_xy[s], 0.0)[:2] - LATERAL[s] * np.array([abs(body.legs[s].hip[0]), 0.0])
        for s in SIDES
    ]
    centre = 0.5 * (knees_at[0] + knees_at[1])
    knees, _ = kneel(body, centre)
    fours, _ = all_fours(body, centre)
    down, _ = prone(body, centre)
    down = replace(down, hands=fours.hands, head=(rng.uniform(-0.8, 0.8), -40 * D2R))
    t0 = rng.uniform(0.5, 1.5)
    tip = t0 + rng.uniform(0.25, 0.4)  # the topple starts: leaning, arms coming up
    hit_knees = tip + rng.uniform(0.4, 0.55)
    hit_hands = hit_knees + rng.uniform(0.22, 0.32)
    flat = hit_hands + rng.uniform(0.5, 0.8)
    arms_up = {s: (80 * D2R, 70 * D2R, 0.0, 20 * D2R) for s in SIDES}
    lean = replace(stand, pitch=12 * D2R, arms=arms_up, foot_pitch={s: 10 * D2R for s in SIDES})
    lean.root = stand.root + np.array([0.0, -0.04 * body.scale, -0.02 * body.scale])
    keys = [
        at(stand, 0.0), at(stand, t0), at(lean, tip),
        at(knees, hit_knees, ease="fall", arms={s: (80 * D2R, 85 * D2R, 0.0, 15 * D2R) for s in SIDES}, trunk=(25 * D2R, 0.0, 0.0)),
        at(fours, hit_hands, ease="fall"),
        at(down, flat, ease="fall"),
        at(down, flat + rng.uniform(0.8, 2.0)),
    ]  # fmt: skip
    keys[3] = replace(keys[3], hands={s: (fours.hands[s][0], 0.0) for s in SIDES})
    # Feet roll onto tucked toes as the knees go down; they never slide.
    for k in keys[3:]:
        k.foot_pitch = {s: TUCKED_TOE_PITCH for s in SIDES}
    return run_sequence(
        rng,
        body,
        t,
        fps,
        "fall_forward",
        "falling forward onto the knees and hands, ending face down",
        stance,
        keys,
        [],
        liveliness=0.3,
    )


def fall_backward(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Losing balance backward: a step back, the legs give way, a hard sit, rolling onto the back."""
    stance = random_stance(rng, body, width=(0.0, 0.04), stagger=(0.0, 0.0))
    stand = standing(body, stance)
    step_side = str(rng.choice(SIDES))
    step_back = rng.uniform(0.12, 0.25) * body.scale
    stepped = {s: stance.toe_xy[s].copy() for s in SIDES}
    stepped[step_side] = stepped[step_side] + np.array([0.0, step_back])
    after = replace_stance(stance, stepped)
    stagger = replace(
        standing(body, after), pitch=-6 * D2R, arms={s: (60 * D2R, 40 * D2R, 0.0, 30 * D2R) for s in SIDES}
    )
    buckle = squat(body, after, rng.uniform(0.35, 0.55))
    buckle = replace(buckle, pitch=-5 * D2R, arms={s: (50 * D2R, 60 * D2R, 0.0, 30 * D2R) for s in SIDES})
    sit = sit_on_floor(body, after)
    catch = rng.random() < 0.5
    if not catch:
        sit = replace(sit, hands={}, arms={s: (45 * D2R, 50 * D2R, 0.0, 40 * D2R) for s in SIDES})
    lie = supine(body, after, arms_out=True)
    lie = replace(lie, head=(rng.uniform(-0.6, 0.6), 20 * D2R))
    t0 = rng.uniform(0.5, 1.5)
    t_step = t0 + rng.uniform(0.35, 0.5)
    t_buckle = t_step + rng.uniform(0.2, 0.35)
    t_sit = t_buckle + rng.uniform(0.35, 0.5)
    t_lie = t_sit + rng.uniform(0.45, 0.8)
    keys = [at(stand, 0.0), at(stand, t0), at(stagger, t_step), at(buckle, t_buckle), at(sit, t_sit, ease="fall"),
            at(lie, t_lie, ease="fall"), at(lie, t_lie + rng.uniform(0.8, 2.0))]  # fmt: skip
    if catch:
        keys[3] = replace(keys[3], hands={s: (sit.hands[s][0], 0.0) for s in SIDES}, hand_turn=sit.hand_turn)
        keys[5] = replace(keys[5], hands={s: (sit.hands[s][0], 0.0) for s in SIDES}, hand_turn=sit.hand_turn)
    steps = [KeyedStep(step_side, 1, 2, stepped[step_side], lift_delay=0.05, land_early=0.2)]
    words = (
        "falling backward after a step back, sitting down hard"
        + (" onto the hands" if catch else "")
        + " and rolling onto the back"
    )
    return run_sequence(rng, body, t, fps, "fall_backward", words, stance, keys, steps, liveliness=0.3)
