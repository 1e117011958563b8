"""Geometry of body parts resting on the floor: knees, hands, the pelvis when sitting or lying.

Poses that touch the floor are built bottom-up from what is planted: a kneeling leg from
its toe (heel up, toes tucked) to its ankle, a shin sloping down to the knee on the
floor, a thigh up to the hip; the pelvis is then placed so both hips sit where the legs
put them. Canonical frame: the body faces -Y at yaw 0; lengths come from the body.
"""

from __future__ import annotations

import numpy as np

from datagen.kinematics import forward_kinematics_matrices
from datagen.motion.procedural.axis_rotations import rot_y, rot_z, yaw_pitch_roll
from datagen.motion.procedural.body import BodyDimensions
from datagen.motion.procedural.foot_ik import foot_rotation
from datagen.motion.procedural.upper_body import UpperBody
from datagen.skeleton import JOINT_INDEX as J
from datagen.skeleton import NUM_JOINTS, PARENTS

TUCKED_TOE_PITCH = np.deg2rad(98.0)  # heel-up pitch of a foot kneeling on tucked toes (ankle near neutral)


def forward_2d(yaw: float) -> np.ndarray:
    """(2,) facing direction on the ground at ``yaw``."""
    return np.array([np.sin(yaw), -np.cos(yaw)])


def ankle_from_toe(body: BodyDimensions, side: str, toe: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    """(3,) ankle position for a toe-base joint at ``toe`` (3,) with the foot at ``yaw``, ``pitch``."""
    r = foot_rotation(np.array([yaw]), np.array([pitch]))[0]
    return np.asarray(toe) - r @ body.legs[side].foot


def kneeling_knee(
    body: BodyDimensions, side: str, toe_xy: np.ndarray, yaw: float, pitch: float = TUCKED_TOE_PITCH
) -> np.ndarray:
    """(3,) knee on the floor in front of a tucked foot: the shin slopes down from the ankle."""
    toe = np.r_[toe_xy, body.toe_height]
    ankle = ankle_from_toe(body, side, toe, yaw, pitch)
    shin = body.legs[side].shin_length
    knee_z = body.floor_clearance[J[f"{side}_knee"]] + 0.003
    drop = ankle[2] - knee_z
    ahead = np.sqrt(max(shin * shin - drop * drop, 1e-6))
    return np.r_[ankle[:2] + ahead * forward_2d(yaw), knee_z]


def hip_from_knee(body: BodyDimensions, side: str, knee: np.ndarray, yaw: float, lean_back: float) -> np.ndarray:
    """(3,) hip above a knee, the thigh ``lean_back`` rad behind vertical (negative: ahead)."""
    thigh = body.legs[side].thigh_length
    back = -forward_2d(yaw)
    return np.r_[knee[:2] + thigh * np.sin(lean_back) * back, knee[2] + thigh * np.cos(lean_back)]


def root_from_hips(
    body: BodyDimensions, hips: dict[str, np.ndarray], yaw: float, pitch: float, roll: float = 0.0
) -> np.ndarray:
    """(3,) pelvis position that puts the hips' midpoint at the mean of ``hips`` for that pelvis rotation."""
    r = yaw_pitch_roll(np.array(yaw), np.array(pitch), np.array(roll))
    offset = 0.5 * (body.legs["left"].hip + body.legs["right"].hip)
    return 0.5 * (hips["left"] + hips["right"]) - r @ offset


def shoulder_height(
    body: BodyDimensions, root: np.ndarray, yaw: float, pitches: np.ndarray, upper: UpperBody
) -> np.ndarray:
    """(K,) mean shoulder height for each pelvis pitch in ``pitches`` (K,), with the trunk of ``upper`` (K frames).

    ``root`` is the pelvis position, (3,) for all pitches or (K, 3) one per pitch.
    """
    k = pitches.shape[0]
    local = np.tile(np.eye(3), (k, NUM_JOINTS, 1, 1))
    local[:, 0] = yaw_pitch_roll(np.full(k, yaw), pitches, np.zeros(k))
    for j, m in upper.local_rotations().items():
        local[:, j] = m
    n = max(J["left_shoulder"], J["right_shoulder"]) + 1  # the joints up to both shoulders
    pos = forward_kinematics_matrices(
        local[:, :n], body.offsets[:n], np.broadcast_to(root, (k, 3)), PARENTS[:n]
    ).positions
    return 0.5 * (pos[:, J["left_shoulder"], 2] + pos[:, J["right_shoulder"], 2])


def palm_down_rotation(side: str, yaw: np.ndarray, finger_tilt: float = np.deg2rad(20.0)) -> np.ndarray:
    """(T, 3, 3) world rotation of a wrist whose hand lies flat, fingers pointing along ``yaw`` (T,)."""
    # The hand bone points along +X (left) / -X (right) at rest; turn it to point forward.
    sign = 1.0 if side == "left" else -1.0
    turn = rot_z(np.asarray(yaw) - sign * np.pi / 2)
    return turn @ rot_y(np.full(np.shape(yaw), sign * finger_tilt))


def hand_on_floor(body: BodyDimensions, side: str, xy: np.ndarray) -> np.ndarray:
    """(3,) wrist target for a palm resting on the floor at ground point ``xy`` (2,)."""
    return np.r_[xy, body.floor_clearance[J[f"{side}_wrist"]] + 0.012]
