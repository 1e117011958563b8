"""Going down to the floor and back up: kneeling, lying down (face down or on the back),
getting up, crouching. Choreographed from key poses (``floor_poses``) with the feet
stepping only while unloaded; knees and hands rest on the floor at their clearances.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.choreography import choreographed_plan
from datagen.motion.procedural.floor_contact import TUCKED_TOE_PITCH, kneeling_knee
from datagen.motion.procedural.floor_poses import (
    all_fours,
    at,
    half_kneel,
    kneel,
    prone,
    sit_on_floor,
    squat,
    standing,
    supine,
)
from datagen.motion.procedural.footsteps import SwingStyle
from datagen.motion.procedural.keyframes import KeyPose, play
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.standing import Stance, Step, random_stance, stepping_tracks

D2R = np.pi / 180.0
OTHER = {"left": "right", "right": "left"}


@dataclass(frozen=True)
class KeyedStep:
    """A foot move between two keys: it lifts at key ``start`` (plus a delay) and lands before key ``end``."""

    side: str
    start: int
    end: int
    xy: np.ndarray
    pitch: float = 0.0
    lift_delay: float = 0.0
    land_early: float = 0.0


def run_sequence(
    rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float, kind: str, description: str,
    stance, keys: list[KeyPose], steps: list[KeyedStep], liveliness: float = 0.5,
) -> MotionPlan:  # fmt: skip
    """Scale the keys into the clip if they run past its end, then build the plan."""
    end = float(t[-1])
    if keys[-1].time > end - 0.05:
        scale = (end - 0.05) / keys[-1].time
        keys = [replace(k, time=k.time * scale) for k in keys]
    else:
        keys = keys + [replace(keys[-1], time=end + 0.5)]
    foot_steps = []
    for st in steps:
        a, b = keys[st.start].time, keys[st.end].time
        lift = a + st.lift_delay * (b - a)
        land = b - st.land_early * (b - a)
        foot_steps.append(Step(st.side, lift, max(land, lift + 0.2), np.asarray(st.xy), 0.0, pitch=st.pitch))
    swing = SwingStyle(height=0.08 * body.scale, rise=0.3, fall=0.3, lift_delay=0.5, land_delay=0.5)
    tracks = stepping_tracks(stance, foot_steps, t, body, swing)
    return choreographed_plan(rng, body, t, fps, kind, description, play(keys, t), tracks, liveliness)


def _times(rng: np.random.Generator, start: float, spans: list[tuple[float, float]]) -> list[float]:
    out, cur = [], start
    for lo, hi in spans:
        cur += rng.uniform(lo, hi)
        out.append(cur)
    return out


def kneel_down(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Kneeling: a step back onto one knee, sometimes both knees and sitting back; sometimes up again."""
    stance = random_stance(rng, body, width=(0.0, 0.03), stagger=(0.0, 0.0))
    back = str(rng.choice(SIDES))
    front = OTHER[back]
    stand = standing(body, stance)
    half, toes = half_kneel(body, stance, back)
    both = rng.random() < 0.55
    t0 = rng.uniform(0.4, 1.0)
    t1, t2, t3 = _times(rng, t0, [(0.9, 1.4), (0.8, 2.0), (0.2, 0.4)])
    keys = [at(stand, 0.0), at(stand, t0), at(half, t1), at(half, t2)]
    steps = [KeyedStep(back, 1, 2, toes[back], pitch=TUCKED_TOE_PITCH, lift_delay=0.1, land_early=0.35)]
    words = f"kneeling on the {back} knee"
    if both:
        knee_back_xy = _knee_xy(body, back, toes[back])
        centre = knee_back_xy - np.array([1.0 if back == "left" else -1.0, 0.0]) * abs(body.legs[back].hip[0])
        tall, toes2 = kneel(body, centre)
        t4, t5 = _times(rng, t2, [(0.9, 1.3), (0.8, 2.0)])
        keys += [at(tall, t4), at(tall, t5)]
        steps.append(KeyedStep(front, 3, 4, toes2[front], pitch=TUCKED_TOE_PITCH, lift_delay=0.1, land_early=0.1))
        words = "kneeling on both knees"
        if rng.random() < 0.5:
            heels, _ = kneel(body, centre, lean_back_deg=rng.uniform(50, 62))
            t6, t7 = _times(rng, t5, [(0.8, 1.2), (0.8, 2.0)])
            keys += [at(heels, t6), at(heels, t7)]
            words += " and sitting back on the heels"
    elif rng.random() < 0.5:
        t4, t5 = _times(rng, t2, [(0.9, 1.3), (0.3, 0.8)])
        keys += [at(stand, t4), at(stand, t5)]
        steps.append(KeyedStep(back, 3, 4, stance.toe_xy[back], pitch=0.0, lift_delay=0.2, land_early=0.1))
        words += ", then standing up again"
    return run_sequence(rng, body, t, fps, "kneel", words, stance, keys, steps, liveliness=0.4)


def _knee_xy(body: BodyDimensions, side: str, toe_xy: np.ndarray) -> np.ndarray:
    """(2,) ground point of the knee kneeling in front of a tucked foot at ``toe_xy``."""
    return kneeling_knee(body, side, toe_xy, 0.0)[:2]


def _prone_route(rng, body, stance, start: float):
    """Keys and steps from standing to lying face down (stand, one knee, both, all fours, prone)."""
    back = str(rng.choice(SIDES))
    front = OTHER[back]
    stand = standing(body, stance)
    half, toes = half_kneel(body, stance, back)
    knee_back_xy = _knee_xy(body, back, toes[back])
    centre = knee_back_xy - np.array([1.0 if back == "left" else -1.0, 0.0]) * abs(body.legs[back].hip[0])
    tall, toes2 = kneel(body, centre)
    fours, _ = all_fours(body, centre)
    down, _ = prone(body, centre)
    down = replace(down, hands=fours.hands)
    ts = _times(rng, start, [(0.9, 1.3), (0.1, 0.4), (0.8, 1.2), (0.1, 0.3), (0.8, 1.3), (0.1, 0.4), (0.9, 1.5)])
    keys = [at(stand, start), at(half, ts[0]), at(half, ts[1]), at(tall, ts[2]), at(tall, ts[3]),
            replace(at(fours, ts[4])), at(fours, ts[5]), at(down, ts[6])]  # fmt: skip
    # Hands reach the floor over the last part of the lean forward.
    keys[4] = replace(keys[4], hands={s: (fours.hands[s][0], 0.0) for s in SIDES})
    steps = [
        KeyedStep(back, 0, 1, toes[back], pitch=TUCKED_TOE_PITCH, lift_delay=0.1, land_early=0.35),
        KeyedStep(front, 2, 3, toes2[front], pitch=TUCKED_TOE_PITCH, lift_delay=0.1, land_early=0.1),
    ]
    return keys, steps


def _supine_route(rng, body, stance, start: float, arms_out: bool):
    """Keys from standing to lying on the back (squat, sit on the floor, lie back)."""
    stand = standing(body, stance)
    low = squat(body, stance, rng.uniform(0.7, 0.9))
    sit = sit_on_floor(body, stance)
    lie = supine(body, stance, arms_out)
    ts = _times(rng, start, [(0.8, 1.2), (0.1, 0.3), (0.8, 1.2), (0.2, 0.6), (0.8, 1.3)])
    keys = [at(stand, start), at(low, ts[0]), at(low, ts[1]), at(sit, ts[2]), at(sit, ts[3]), at(lie, ts[4])]
    # The hands reach back to the floor and leave it with the fingers already pointing back.
    keys[2] = replace(keys[2], hands={s: (sit.hands[s][0], 0.0) for s in SIDES}, hand_turn=sit.hand_turn)
    keys[5] = replace(keys[5], hands={s: (sit.hands[s][0], 0.0) for s in SIDES}, hand_turn=sit.hand_turn)
    return keys, []


def lie_down(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Lying down from standing, face down (via kneeling and all fours) or on the back (via sitting)."""
    stance = random_stance(rng, body, width=(0.0, 0.03), stagger=(0.0, 0.0))
    face_down = rng.random() < 0.5
    start = rng.uniform(0.3, 0.9)
    if face_down:
        keys, steps = _prone_route(rng, body, stance, start)
    else:
        keys, steps = _supine_route(rng, body, stance, start, arms_out=rng.random() < 0.5)
    keys = [at(keys[0], 0.0)] + keys
    steps = [replace(s, start=s.start + 1, end=s.end + 1) for s in steps]
    keys.append(at(keys[-1], keys[-1].time + rng.uniform(0.5, 1.5)))
    words = "lying down face down via kneeling and all fours" if face_down else "lying down on the back via sitting"
    return run_sequence(rng, body, t, fps, "lie_down", words, stance, keys, steps, liveliness=0.4)


def get_up(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Getting up from lying face down or on the back: the lying-down route played backwards."""
    stance = random_stance(rng, body, width=(0.0, 0.03), stagger=(0.0, 0.0))
    face_down = rng.random() < 0.5
    if face_down:
        keys, steps = _prone_route(rng, body, stance, 0.0)
    else:
        keys, steps = _supine_route(rng, body, stance, 0.0, arms_out=rng.random() < 0.5)
    # Reverse time: forward key j becomes key (n - 1 - j) + 1, after a leading hold key.
    n_keys = len(keys)
    total = keys[-1].time
    hold = rng.uniform(0.4, 1.0)
    rev = [replace(k, time=hold + total - k.time, ease="smooth") for k in reversed(keys)]
    rev = [replace(rev[0], time=0.0)] + rev
    # Each forward step, walked backwards, returns the foot to where it was before it.
    where = {s: (stance.toe_xy[s].copy(), 0.0) for s in SIDES}
    reversed_steps = []
    for st in steps:
        prior_xy, prior_pitch = where[st.side]
        a, b = n_keys - st.end, n_keys - st.start
        reversed_steps.append(
            KeyedStep(st.side, a, b, prior_xy, pitch=prior_pitch, lift_delay=st.land_early, land_early=st.lift_delay)
        )
        where[st.side] = (np.asarray(st.xy), st.pitch)
    start_stance = replace_stance(stance, {s: where[s][0] for s in SIDES})
    rev.append(at(rev[-1], rev[-1].time + rng.uniform(0.3, 1.0)))
    words = (
        "getting up from lying face down via all fours and kneeling"
        if face_down
        else "getting up from lying on the back via sitting"
    )
    return run_sequence(rng, body, t, fps, "get_up", words, start_stance, rev, reversed_steps, liveliness=0.4)


def replace_stance(stance, toes: dict[str, np.ndarray]):
    """The stance with some toe positions replaced."""
    return Stance({s: np.asarray(toes.get(s, stance.toe_xy[s])) for s in SIDES}, dict(stance.yaw))


def crouch(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Crouching down into a squat, holding it (looking around), and standing up; once or twice."""
    stance = random_stance(rng, body, width=(0.02, 0.08), stagger=(-0.03, 0.03))
    stand = standing(body, stance)
    keys = [at(stand, 0.0)]
    cur = rng.uniform(0.3, 1.0)
    keys.append(at(stand, cur))
    depths = []
    while len(depths) < 2:
        depth = rng.uniform(0.45, 1.0)
        down_s, hold_s, up_s = rng.uniform(0.7, 1.3), rng.uniform(0.5, 2.5), rng.uniform(0.7, 1.2)
        if cur + down_s + hold_s + up_s > t[-1] and depths:
            break
        low = squat(body, stance, depth)
        look = rng.uniform(-40, 40) * D2R
        keys += [
            at(low, cur + down_s),
            at(low, cur + down_s + hold_s, head=(look, low.head[1])),
            at(stand, cur + down_s + hold_s + up_s),
        ]
        cur += down_s + hold_s + up_s + rng.uniform(0.3, 1.0)
        keys.append(at(stand, cur))
        depths.append(depth)
    words = f"crouching down {len(depths)} time{'s' if len(depths) > 1 else ''}, pelvis down to {body.standing_pelvis_height - 0.36 * max(depths) * body.scale:.2f} m"
    return run_sequence(rng, body, t, fps, "crouch", words, stance, keys, [], liveliness=0.5)
