"""Key poses on and near the floor, built for one body from where its feet stand.

Each function returns a KeyPose (time 0; the caller sets it) in the canonical frame and,
where the pose needs the feet elsewhere, the toe positions it assumes. Kneeling and
lying poses are built bottom-up (``floor_contact``) so knees, hips and hands rest on the
floor at their clearance heights.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.floor_contact import (
    TUCKED_TOE_PITCH,
    forward_2d,
    hand_on_floor,
    hip_from_knee,
    kneeling_knee,
    root_from_hips,
    shoulder_height,
)  # fmt: skip
from datagen.motion.procedural.keyframes import KeyPose
from datagen.motion.procedural.standing import LATERAL, Stance, pelvis_over
from datagen.motion.procedural.upper_body import UpperBody

D2R = np.pi / 180.0
LATERAL_2D = {"left": np.array([1.0, 0.0]), "right": np.array([-1.0, 0.0])}


def standing(body: BodyDimensions, stance: Stance) -> KeyPose:
    """Upright, arms hanging, over ``stance``."""
    return KeyPose(
        0.0, np.r_[pelvis_over(stance, body), body.standing_pelvis_height - 0.01 * body.scale], pitch=2 * D2R
    )


def squat(body: BodyDimensions, stance: Stance, depth: float) -> KeyPose:
    """Squat of ``depth`` in [0, 1] (1: pelvis about 0.35 m lower), hips back, arms forward for balance."""
    base = pelvis_over(stance, body)
    root = np.r_[
        base + np.array([0.0, 0.16 * depth * body.scale]), body.standing_pelvis_height - 0.36 * depth * body.scale
    ]
    arm = (80 * D2R, 75 * depth * D2R, 0.0, (15 + 25 * depth) * D2R)
    return KeyPose(0.0, root, pitch=38 * depth * D2R, trunk=(12 * depth * D2R, 0.0, 0.0), head=(0.0, -25 * depth * D2R),
                   arms={s: arm for s in SIDES}, foot_pitch={s: 8 * depth * D2R for s in SIDES})  # fmt: skip


def kneeling_toes(body: BodyDimensions, knees_xy: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Toe positions (2,) of tucked feet behind knees resting at ``knees_xy`` (facing -Y)."""
    toes = {}
    for s, k in knees_xy.items():
        probe = kneeling_knee(body, s, np.zeros(2), 0.0)
        toes[s] = np.asarray(k) - probe[:2]
    return toes


def half_kneel(body: BodyDimensions, stance: Stance, back: str) -> tuple[KeyPose, dict[str, np.ndarray]]:
    """One knee down (``back`` leg, toes tucked), the other foot flat in front. Returns the pose and toes."""
    front = "right" if back == "left" else "left"
    f = forward_2d(0.0)
    pitch = 12 * D2R  # leaning in keeps the back hip from over-extending
    hip_front_xy = stance.toe_xy[front] - f * 0.42 * body.scale
    hip_back_xy = hip_front_xy + (LATERAL_2D[back] - LATERAL_2D[front]) * abs(body.legs[back].hip[0])
    knee_back = np.r_[hip_back_xy, 0.0]
    toes = kneeling_toes(body, {back: knee_back[:2]})
    knee_back = kneeling_knee(body, back, toes[back], 0.0)
    hips = {back: hip_from_knee(body, back, knee_back, 0.0, 0.0)}
    hips[front] = hips[back] + np.r_[(LATERAL_2D[front] - LATERAL_2D[back]) * abs(body.legs[front].hip[0]), 0.0]
    root = root_from_hips(body, hips, 0.0, pitch)
    toes[front] = stance.toe_xy[front].copy()
    key = KeyPose(0.0, root, pitch=pitch, trunk=(-6 * D2R, 0.0, 0.0), head=(0.0, 5 * D2R),
                  foot_pitch={back: TUCKED_TOE_PITCH, front: 0.0})  # fmt: skip
    return key, toes


def knees_under_hips(body: BodyDimensions, centre_xy: np.ndarray) -> dict[str, np.ndarray]:
    """Knee ground points (2,) under the hips of a pelvis centred at ``centre_xy``."""
    return {s: centre_xy + LATERAL_2D[s] * abs(body.legs[s].hip[0]) for s in SIDES}


def kneel(
    body: BodyDimensions, centre_xy: np.ndarray, lean_back_deg: float = 0.0
) -> tuple[KeyPose, dict[str, np.ndarray]]:
    """Both knees down, toes tucked; thighs ``lean_back_deg`` behind vertical (0 kneels tall, ~60 sits on the heels)."""
    knees_xy = knees_under_hips(body, centre_xy)
    toes = kneeling_toes(body, knees_xy)
    knees = {s: kneeling_knee(body, s, toes[s], 0.0) for s in SIDES}
    hips = {s: hip_from_knee(body, s, knees[s], 0.0, lean_back_deg * D2R) for s in SIDES}
    pitch = (4 + 0.3 * lean_back_deg) * D2R
    root = root_from_hips(body, hips, 0.0, pitch)
    trunk = (-0.2 * lean_back_deg * D2R, 0.0, 0.0)
    arm = (80 * D2R, 20 * D2R, 0.0, 30 * D2R)
    key = KeyPose(
        0.0,
        root,
        pitch=pitch,
        trunk=trunk,
        arms={s: arm for s in SIDES},
        foot_pitch={s: TUCKED_TOE_PITCH for s in SIDES},
    )
    return key, toes


def _pitch_for_shoulders(
    body: BodyDimensions, hips: dict[str, np.ndarray], trunk_flex: float, target_z: float
) -> float:
    """Pelvis pitch (rad, forward lean) that puts the shoulders at ``target_z`` with the hips held at ``hips``."""
    pitches = np.deg2rad(np.linspace(20.0, 100.0, 81))
    upper = UpperBody.neutral(pitches.shape[0])
    upper.trunk_flex = np.full(pitches.shape[0], trunk_flex)
    roots = np.stack([root_from_hips(body, hips, 0.0, p) for p in pitches])
    z = shoulder_height(body, roots, 0.0, pitches, upper)
    return float(pitches[int(np.argmin(np.abs(z - target_z)))])


def all_fours(body: BodyDimensions, centre_xy: np.ndarray) -> tuple[KeyPose, dict[str, np.ndarray]]:
    """Hands and knees: thighs vertical, trunk near horizontal, hands a little ahead of the shoulders."""
    key, toes = kneel(body, centre_xy, lean_back_deg=-4.0)
    trunk_flex = 8 * D2R
    wrist_z = hand_on_floor(body, "left", np.zeros(2))[2]
    target = wrist_z + 0.9 * min(body.arms[s].reach for s in SIDES)
    # The hips stay over the knees; the pelvis pitches until the shoulders are high enough.
    knees = {s: kneeling_knee(body, s, toes[s], 0.0) for s in SIDES}
    hip_pts = {s: hip_from_knee(body, s, knees[s], 0.0, -4 * D2R) for s in SIDES}
    pitch = _pitch_for_shoulders(body, hip_pts, trunk_flex, target)
    root = root_from_hips(body, hip_pts, 0.0, pitch)
    torso = body.rest_positions[[16, 17]].mean(axis=0)  # shoulders above the pelvis at rest
    reach_forward = torso[2] * np.sin(pitch) + 0.26 * body.scale  # hands ahead of the shoulders: less wrist extension
    hands = {}
    for s in SIDES:
        xy = np.array(
            [
                root[0] + LATERAL[s] * (abs(body.rest_positions[16 if s == "left" else 17][0]) - 0.02),
                root[1] - reach_forward,
            ]
        )
        hands[s] = (hand_on_floor(body, s, xy), 1.0)
    key = replace(key, root=root, pitch=pitch, trunk=(trunk_flex, 0.0, 0.0), head=(0.0, -50 * D2R), hands=hands,
                  arms={s: (80 * D2R, 80 * D2R, 0.0, 10 * D2R) for s in SIDES})  # fmt: skip
    return key, toes


def prone(body: BodyDimensions, centre_xy: np.ndarray) -> tuple[KeyPose, dict[str, np.ndarray]]:
    """Lying face down on the tucked toes' knees line: thighs along the floor, hands by the shoulders, head up."""
    knees_xy = knees_under_hips(body, centre_xy)
    toes = kneeling_toes(body, knees_xy)
    knees = {s: kneeling_knee(body, s, toes[s], 0.0) for s in SIDES}
    hip_z = body.floor_clearance[1] + 0.01 * body.scale
    lean = -np.arccos(np.clip((hip_z - knees["left"][2]) / body.legs["left"].thigh_length, -1.0, 1.0))
    hips = {s: hip_from_knee(body, s, knees[s], 0.0, lean) for s in SIDES}
    pitch = 86 * D2R
    root = root_from_hips(body, hips, 0.0, pitch)
    torso_len = body.rest_positions[[16, 17]].mean(axis=0)[2]
    hands = {}
    for s in SIDES:
        xy = np.array([root[0] + LATERAL[s] * 0.3 * body.scale, root[1] - 0.8 * torso_len])
        hands[s] = (hand_on_floor(body, s, xy), 1.0)
    key = KeyPose(0.0, root, pitch=pitch, trunk=(-6 * D2R, 0.0, 0.0), head=(0.0, -55 * D2R), hands=hands,
                  arms={s: (60 * D2R, 60 * D2R, 0.0, 100 * D2R) for s in SIDES}, foot_pitch={s: TUCKED_TOE_PITCH for s in SIDES})  # fmt: skip
    return key, toes


def sit_on_floor(body: BodyDimensions, stance: Stance) -> KeyPose:
    """Sitting behind the feet (knees up, feet flat), leaning back on the hands."""
    centre = 0.5 * (stance.toe_xy["left"] + stance.toe_xy["right"])
    root = np.r_[centre + np.array([0.0, 0.55 * body.scale]), 0.15 * body.scale]
    hands = {
        s: (hand_on_floor(body, s, root[:2] + np.array([LATERAL[s] * 0.22, 0.22]) * body.scale), 1.0) for s in SIDES
    }
    # Fingers point back: a hand behind the body needs less wrist extension that way.
    return KeyPose(0.0, root, pitch=-33 * D2R, trunk=(27 * D2R, 0.0, 0.0), head=(0.0, 10 * D2R), hands=hands,
                   arms={s: (80 * D2R, -30 * D2R, 0.0, 10 * D2R) for s in SIDES}, hand_turn=np.pi)  # fmt: skip


def supine(body: BodyDimensions, stance: Stance, arms_out: bool) -> KeyPose:
    """Lying on the back, knees up with the feet flat where they stood, arms by the sides or out."""
    centre = 0.5 * (stance.toe_xy["left"] + stance.toe_xy["right"])
    root = np.r_[centre + np.array([0.0, 0.6 * body.scale]), body.floor_clearance[0] + 0.01]
    arm = (35 * D2R, 5 * D2R, 0.0, 20 * D2R) if arms_out else (80 * D2R, 8 * D2R, 0.0, 15 * D2R)
    return KeyPose(
        0.0, root, pitch=-86 * D2R, trunk=(4 * D2R, 0.0, 0.0), head=(0.0, 12 * D2R), arms={s: arm for s in SIDES}
    )


def at(key: KeyPose, time: float, ease: str = "smooth", **changes) -> KeyPose:
    """A copy of ``key`` at ``time`` with the segment into it eased as ``ease``."""
    return replace(key, time=float(time), ease=ease, **changes)
