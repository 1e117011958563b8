"""From a clip's pose description (root, upper-body angles, limb goals) to local rotations.

The description is what the motion kinds write: a root trajectory, upper-body angle
tracks, an IK goal for each leg, and optional IK goals for the hands blended over the
arm angles. ``solve_pose`` turns it into smpl24 local rotations; a floor guard then
lifts the root wherever a body part would sink below its resting height (lying,
kneeling), re-solving the limbs so planted feet and hands stay exactly where they were.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from datagen.kinematics import forward_kinematics_matrices
from datagen.motion.procedural.axis_rotations import rot_axis
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.envelope import smooth_upper_envelope
from datagen.motion.procedural.foot_ik import LegGoal
from datagen.motion.procedural.limb_ik import solve_two_bone
from datagen.rotations import make_quat_continuous, matrix_to_quat_wxyz, quat_wxyz_to_matrix, slerp_quat_wxyz
from datagen.skeleton import JOINT_INDEX as J
from datagen.skeleton import NUM_JOINTS, PARENTS

KNEE_MAX_FLEX = np.deg2rad(155.0)
ANKLE_PITCH_RANGE = (np.deg2rad(-38.0), np.deg2rad(48.0))  # dorsiflexion, plantarflexion of a swinging foot
ELBOW_MAX_FLEX = np.deg2rad(150.0)
# Elbow hinge axis in the elbow's frame, flexion positive (left flexes about -Z, right +Z).
ELBOW_HINGE = {"left": np.array([0.0, 0.0, -1.0]), "right": np.array([0.0, 0.0, 1.0])}
KNEE_HINGE = np.array([1.0, 0.0, 0.0])
_SPINE_CHAIN = ("spine1", "spine2", "spine3")
# Joints the floor guard ignores: IK end effectors, which are placed on purpose.
_GUARD_EXEMPT = {J[f"{s}_{p}"] for s in SIDES for p in ("ankle", "foot")}


@dataclass
class HandGoal:
    """IK goal of one hand, blended over the arm's angle pose by ``weight``.

    wrist: (T, 3) wrist target; hand_rotation: (T, 3, 3) rotation wanted for the wrist
    joint's frame, or None to keep the wrist's angle-pose bend; elbow_axis: (T, 3) direction of the elbow's flexion axis; all in world
    axes, or in the chest (spine3) frame when ``in_chest_frame``.
    weight: (T,) 0 keeps the angle pose, 1 follows the goal.
    """

    wrist: np.ndarray
    hand_rotation: np.ndarray | None
    elbow_axis: np.ndarray
    weight: np.ndarray
    in_chest_frame: bool = False


@dataclass
class PoseTracks:
    """Everything a motion kind decides, over T frames.

    root_position: (T, 3) pelvis world position, metres, Z up.
    root_rotation: (T, 3, 3) pelvis world rotation.
    upper_local: joint index -> (T, 3, 3) local rotation (spine, head, arms, ...).
    legs: side -> LegGoal.
    hands: side -> HandGoal (sides without one use the angle pose).
    floor_guard: lift the root where body parts would go below their floor clearance.
    """

    root_position: np.ndarray
    root_rotation: np.ndarray
    upper_local: dict[int, np.ndarray]
    legs: dict[str, LegGoal]
    hands: dict[str, HandGoal] = field(default_factory=dict)
    floor_guard: bool = True


def _solve_limbs(tracks: PoseTracks, body: BodyDimensions, root: np.ndarray) -> np.ndarray:
    """(T, J, 3, 3) local rotations for a given root position track."""
    T = root.shape[0]
    local = np.tile(np.eye(3), (T, NUM_JOINTS, 1, 1))
    local[:, 0] = tracks.root_rotation
    for j, m in tracks.upper_local.items():
        local[:, j] = m
    pelvis = tracks.root_rotation
    for side in SIDES:
        leg, goal = body.legs[side], tracks.legs[side]
        hip_pos = root + np.einsum("tab,b->ta", pelvis, leg.hip)
        sol = solve_two_bone(
            hip_pos, pelvis, leg.thigh, leg.shin, KNEE_HINGE, goal.ankle, goal.knee_axis, 0.0, KNEE_MAX_FLEX
        )
        local[:, J[f"{side}_hip"]] = sol.upper_local
        local[:, J[f"{side}_knee"]] = sol.middle_local
        ankle_local = np.swapaxes(sol.middle_global, -1, -2) @ goal.foot_rotation
        if goal.free is not None:
            ankle_local = _limit_ankle_pitch(ankle_local, leg.foot, goal.free)
        local[:, J[f"{side}_ankle"]] = ankle_local
    if tracks.hands:
        n = max(J["left_shoulder"], J["right_shoulder"]) + 1  # the joints up to both shoulders
        fk = forward_kinematics_matrices(local[:, :n], body.offsets[:n], root, PARENTS[:n])
        pos, rot = fk.positions, fk.rotations
        for side, goal in tracks.hands.items():
            arm = body.arms[side]
            s, c, ch = J[f"{side}_shoulder"], J[f"{side}_collar"], J["spine3"]
            wrist, hand_rot, axis = goal.wrist, goal.hand_rotation, goal.elbow_axis
            if goal.in_chest_frame:
                chest_rot, chest_pos = rot[:, ch], pos[:, ch]
                wrist = chest_pos + np.einsum("tab,tb->ta", chest_rot, wrist)
                hand_rot = None if hand_rot is None else chest_rot @ hand_rot
                axis = np.einsum("tab,tb->ta", chest_rot, axis)
            sol = solve_two_bone(
                pos[:, s],
                rot[:, c],
                arm.upper,
                arm.fore,
                ELBOW_HINGE[side],
                wrist,
                axis,
                0.0,
                ELBOW_MAX_FLEX,
                soft_from=0.94,
            )
            elbow_local = sol.middle_local
            if hand_rot is None:
                wrist_local = local[:, J[f"{side}_wrist"]]
            else:
                wrist_local = np.swapaxes(sol.middle_global, -1, -2) @ hand_rot
                elbow_local, wrist_local = _share_forearm_twist(elbow_local, wrist_local, arm.fore)
            w = np.clip(goal.weight, 0.0, 1.0)
            for joint, ik in (
                (s, sol.upper_local),
                (J[f"{side}_elbow"], elbow_local),
                (J[f"{side}_wrist"], wrist_local),
            ):
                blend = slerp_quat_wxyz(matrix_to_quat_wxyz(local[:, joint]), matrix_to_quat_wxyz(ik), w)
                local[:, joint] = quat_wxyz_to_matrix(blend)
    return local


def _limit_ankle_pitch(ankle_local: np.ndarray, foot: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Ease a swinging foot's pitch (about the ankle's +X) into [ANKLE_PITCH_RANGE] on ``free`` (T,) frames.

    The foot's planned world pitch ignores where the shin points; in the air the ankle
    keeps a natural bend instead. Planted frames are left exactly as planned.
    """
    rest = foot / np.linalg.norm(foot)
    d = np.einsum("tab,b->ta", ankle_local, rest)
    # Signed angle about +X from the rest foot direction to the current one (y-z plane).
    angle = np.arctan2(rest[1] * d[:, 2] - rest[2] * d[:, 1], rest[1] * d[:, 1] + rest[2] * d[:, 2])
    lo, hi = ANKLE_PITCH_RANGE
    excess = np.where(free, angle - np.clip(angle, lo, hi), 0.0)
    return rot_axis(np.array([1.0, 0.0, 0.0]), -excess) @ ankle_local


def _share_forearm_twist(
    elbow_local: np.ndarray, wrist_local: np.ndarray, forearm: np.ndarray, limit: float = np.deg2rad(80.0)
):
    """Move the wrist's twist about the forearm into the elbow (pronation/supination), up to ``limit``.

    A hand turned palm-down on the floor needs the forearm to rotate, not the wrist alone.
    Both inputs (T, 3, 3); the wrist's world orientation is unchanged.
    """
    axis = forearm / np.linalg.norm(forearm)
    q = matrix_to_quat_wxyz(wrist_local)
    twist = 2.0 * np.arctan2(q[:, 1:] @ axis, q[:, 0])
    twist = (twist + np.pi) % (2 * np.pi) - np.pi
    moved = np.clip(twist, -limit, limit)
    turn = rot_axis(axis, moved)
    return elbow_local @ turn, np.swapaxes(turn, -1, -2) @ wrist_local


def solve_pose(tracks: PoseTracks, body: BodyDimensions, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Solve a pose description.

    Returns:
        (local rotations (T, J, 4) quat_wxyz, continuous in time; root translation (T, 3)).
    """
    root = np.array(tracks.root_position, dtype=np.float64)
    local = _solve_limbs(tracks, body, root)
    if tracks.floor_guard:
        clearance = body.floor_clearance.copy()
        guarded = np.array([j not in _GUARD_EXEMPT for j in range(NUM_JOINTS)])
        radius = max(1, int(round(0.08 * fps)))
        for _ in range(3):  # lifting re-bends the limbs; a couple of passes settle it
            z = forward_kinematics_matrices(local, body.offsets, root).positions[..., 2]
            deficit = np.max(np.where(guarded, clearance - z, -np.inf), axis=-1)
            if np.max(deficit) <= 1e-4:
                break
            root[:, 2] += smooth_upper_envelope(np.maximum(deficit, 0.0), radius)
            local = _solve_limbs(tracks, body, root)
    quat = make_quat_continuous(matrix_to_quat_wxyz(local), axis=0)
    return quat, root
