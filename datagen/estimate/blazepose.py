"""BlazePose's 33 landmarks: names and indices (MediaPipe Pose order).

"left" is the person's left, as MediaPipe reports it.
"""

from __future__ import annotations

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.skeleton import JOINT_INDEX, body_scale, canonical_rest_offsets

LANDMARK_NAMES: tuple[str, ...] = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
    "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
    "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index",
    "left_thumb", "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_heel", "right_heel", "left_foot_index", "right_foot_index",
)  # fmt: skip
NUM_LANDMARKS = len(LANDMARK_NAMES)
LANDMARK_INDEX: dict[str, int] = {name: i for i, name in enumerate(LANDMARK_NAMES)}

# Where each landmark sits on the body: the smpl24 joint it moves with and its offset from
# that joint in the canonical rest pose (metres, world axes: left +X, forward -Y, up +Z).
# Right-side points mirror the left (x -> -x). BlazePose's hips sit a little above and
# outside SMPL's hip joints (4 cm, 1.5 cm) and its shoulders a little low (4.5 cm), as
# measured on our renders; they move with the pelvis and the shoulder girdle.
_LEFT_ATTACHMENTS: dict[str, tuple[str, tuple[float, float, float]]] = {
    "left_eye_inner": ("head", (0.015, -0.085, 0.055)),
    "left_eye": ("head", (0.032, -0.080, 0.055)),
    "left_eye_outer": ("head", (0.048, -0.072, 0.055)),
    "left_ear": ("head", (0.075, -0.005, 0.035)),
    "mouth_left": ("head", (0.025, -0.085, -0.015)),
    "left_shoulder": ("left_collar", (0.1, 0.005, -0.025)),  # on the shoulder, not the upper arm
    "left_elbow": ("left_elbow", (0.0, 0.0, 0.0)),
    "left_wrist": ("left_wrist", (0.0, 0.0, 0.0)),
    "left_pinky": ("left_hand", (0.01, 0.025, -0.01)),
    "left_index": ("left_hand", (0.02, -0.025, -0.01)),
    "left_thumb": ("left_wrist", (0.05, -0.045, -0.01)),
    "left_hip": ("pelvis", (0.1, 0.005, -0.05)),  # on the pelvis, not the thigh
    "left_knee": ("left_knee", (0.0, 0.0, 0.0)),
    "left_ankle": ("left_ankle", (0.0, 0.0, 0.0)),
    "left_heel": ("left_ankle", (0.0, 0.045, -0.06)),
    "left_foot_index": ("left_foot", (0.0, -0.05, -0.005)),
}
_NOSE = ("head", (0.0, -0.105, 0.025))


def _mirrored(name: str) -> str:
    return name.replace("left", "right") if "left" in name else name.replace("right", "left")


def _attachments() -> tuple[tuple[str, tuple[float, float, float]], ...]:
    out = []
    for name in LANDMARK_NAMES:
        if name == "nose":
            out.append(_NOSE)
        elif name in _LEFT_ATTACHMENTS:
            out.append(_LEFT_ATTACHMENTS[name])
        else:  # a right-side point: the left one mirrored
            joint, (x, y, z) = _LEFT_ATTACHMENTS[_mirrored(name)]
            out.append((_mirrored(joint), (-x, y, z)))
    return tuple(out)


LANDMARK_ATTACHMENTS: tuple[tuple[str, tuple[float, float, float]], ...] = _attachments()


def landmarks_from_pose(
    rotations_quat_wxyz: np.ndarray, offsets: np.ndarray, root_translation: np.ndarray
) -> np.ndarray:
    """(T, 33, 3) landmark positions of a posed smpl24 body (rigidly attached, no noise).

    rotations_quat_wxyz (T, 24, 4) local, offsets (24, 3), root_translation (T, 3).
    Attachment offsets scale with the body (``body_scale``).
    """
    fk = forward_kinematics(rotations_quat_wxyz, offsets, root_translation)
    scale = body_scale(offsets) / body_scale(canonical_rest_offsets())
    joints = [JOINT_INDEX[j] for j, _ in LANDMARK_ATTACHMENTS]
    attach = np.array([o for _, o in LANDMARK_ATTACHMENTS]) * scale  # (33, 3)
    return fk.positions[:, joints] + np.einsum("tlij,lj->tli", fk.rotations[:, joints], attach)


def landmark_rest_positions(offsets: np.ndarray) -> np.ndarray:
    """(33, 3) landmark positions of the rest pose of the body with ``offsets``, pelvis at the origin."""
    identity = np.zeros((1, len(offsets), 4))
    identity[..., 0] = 1.0
    return landmarks_from_pose(identity, offsets, np.zeros((1, 3)))[0]
