"""BlazePose landmarks -> smpl24 local rotations and root translation, on one body.

Every joint's global rotation comes from two directions measured between landmarks
(a primary one it aligns exactly and a secondary one that fixes the twist), matched to
the same two directions on the rest pose of the body the fit uses (the landmark model of
``datagen.estimate.blazepose``)::

    pelvis      hip line (left)            + torso up (hips -> shoulders)
    spine3      shoulder line (left)       + torso up; spine1, spine2 slerp pelvis -> spine3
    hips, knees thigh / shin direction     + knee hinge (bend plane; the foot when straight)
    ankles      heel -> toe                + knee hinge
    shoulders,  upper arm / forearm        + elbow hinge (bend plane; the chest's forward
    elbows                                   when straight)
    wrists      wrist -> hand centre       + index - pinky
    neck        neck -> head joint         + shoulder line
    head        ear line (left)            + nose (forward)

Collars, feet and hands keep their rest rotation (the landmarks do not determine
them). A joint's confidence is the lowest visibility of the landmarks its rotation uses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from datagen.estimate.blazepose import LANDMARK_INDEX as L
from datagen.estimate.blazepose import landmark_rest_positions
from datagen.kinematics import rest_positions
from datagen.rotations import matrix_to_quat_wxyz
from datagen.skeleton import JOINT_INDEX as J
from datagen.skeleton import NUM_JOINTS, PARENTS

# Below this bend (between the two bones of a limb) the bend plane is blended into the
# fallback direction, which is fully used for a straight limb.
HINGE_BEND_FULL = np.sin(np.radians(20.0))


@dataclass(frozen=True)
class FittedPose:
    """rotations_quat_wxyz (T, 24, 4) local, root_translation (T, 3) pelvis position, confidence (T, 24)."""

    rotations_quat_wxyz: np.ndarray
    root_translation: np.ndarray
    confidence: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _basis(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """(..., 3, 3) orthonormal columns: primary, secondary made perpendicular to it, their cross."""
    e1 = _unit(primary)
    e2 = _unit(secondary - np.sum(secondary * e1, -1, keepdims=True) * e1)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-1)


def _two_vector_rotation(obs_primary, obs_secondary, rest_primary, rest_secondary) -> np.ndarray:
    """(..., 3, 3) R with R @ rest_primary along obs_primary and the secondaries in one plane."""
    return _basis(obs_primary, obs_secondary) @ np.swapaxes(_basis(rest_primary, rest_secondary), -1, -2)


def _hinge(
    upper: np.ndarray,
    lower: np.ndarray,
    fallback: np.ndarray,
    rest_upper: np.ndarray,
    rest_lower: np.ndarray,
    rest_hinge: np.ndarray,
) -> np.ndarray:
    """(..., 3) unit hinge axis of a two-bone limb (upper, lower: (..., 3) bone vectors).

    A hinge rotation keeps each bone's component along its axis, so the axis ``h`` has
    ``h . upper = rest_upper . rest_hinge`` and ``h . lower = rest_lower . rest_hinge``
    (unit vectors), on the side of the bend normal: exact for a bent limb. Towards a
    straight limb that is undetermined, and ``fallback`` takes over.
    """
    t, s = _unit(upper), _unit(lower)
    along_upper, along_lower = _unit(rest_upper) @ rest_hinge, _unit(rest_lower) @ rest_hinge
    c = np.sum(t * s, -1, keepdims=True)
    normal = np.cross(t, s)
    sin = np.linalg.norm(normal, axis=-1, keepdims=True)
    det = np.maximum(1.0 - c**2, 1e-12)
    in_plane = ((along_upper - c * along_lower) / det) * t + ((along_lower - c * along_upper) / det) * s
    out_of_plane = np.sqrt(np.clip(1.0 - np.sum(in_plane**2, -1, keepdims=True), 0.0, None))
    exact = _unit(in_plane + out_of_plane * _unit(normal))
    weight = np.clip(sin / HINGE_BEND_FULL, 0.0, 1.0)
    return _unit(weight * exact + (1.0 - weight) * _unit(fallback))


def fit_landmarks(points: np.ndarray, visibility: np.ndarray, offsets: np.ndarray) -> FittedPose:
    """Fit smpl24 rotations on the body with ``offsets`` to landmark positions.

    points: (T, 33, 3) landmark positions, metres, in a Z-up frame; visibility (T, 33) in [0, 1];
    offsets: (24, 3) rest offsets of the body the fit uses (its landmark model sets the rest directions).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3 or points.shape[1:] != (33, 3):
        raise ValueError(f"points must be (T, 33, 3), got {points.shape}")
    T = len(points)
    rest = landmark_rest_positions(offsets)
    p = lambda name: points[:, L[name]]  # noqa: E731
    r = lambda name: rest[L[name]]  # noqa: E731
    mid = lambda a, b, src: (src(a) + src(b)) / 2  # noqa: E731
    g = np.zeros((T, NUM_JOINTS, 3, 3))
    g[:] = np.eye(3)

    hips_up = mid("left_shoulder", "right_shoulder", p) - mid("left_hip", "right_hip", p)
    rest_up = mid("left_shoulder", "right_shoulder", r) - mid("left_hip", "right_hip", r)
    g[:, J["pelvis"]] = _two_vector_rotation(
        p("left_hip") - p("right_hip"), hips_up, r("left_hip") - r("right_hip"), rest_up
    )
    chest = _two_vector_rotation(
        p("left_shoulder") - p("right_shoulder"), hips_up, r("left_shoulder") - r("right_shoulder"), rest_up
    )
    pelvis_r, chest_r = Rotation.from_matrix(g[:, J["pelvis"]]), Rotation.from_matrix(chest)
    twist = (pelvis_r.inv() * chest_r).as_rotvec()
    for name, share in (("spine1", 1 / 3), ("spine2", 2 / 3), ("spine3", 1.0)):
        g[:, J[name]] = (pelvis_r * Rotation.from_rotvec(twist * share)).as_matrix()
    for side in ("left", "right"):
        g[:, J[f"{side}_collar"]] = g[:, J["spine3"]]

    joints_rest = rest_positions(offsets)

    def joint_from(landmark: str, joint: str, body: str) -> np.ndarray:
        """(T, 3) where ``joint`` is, from a landmark on ``body`` and that body's fitted rotation."""
        return p(landmark) + np.einsum("tij,j->ti", g[:, J[body]], joints_rest[J[joint]] - r(landmark))

    # Legs: the knee bends about the body's left axis at rest.
    for side in ("left", "right"):
        hip, knee, ankle = joint_from(f"{side}_hip", f"{side}_hip", "pelvis"), p(f"{side}_knee"), p(f"{side}_ankle")
        foot = p(f"{side}_foot_index") - p(f"{side}_heel")
        rest_foot = r(f"{side}_foot_index") - r(f"{side}_heel")
        rest_hinge = np.array([1.0, 0.0, 0.0])
        rest_thigh, rest_shin = offsets[J[f"{side}_knee"]], r(f"{side}_ankle") - r(f"{side}_knee")
        hinge = _hinge(knee - hip, ankle - knee, np.cross(foot, knee - hip), rest_thigh, rest_shin, rest_hinge)
        g[:, J[f"{side}_hip"]] = _two_vector_rotation(knee - hip, hinge, rest_thigh, rest_hinge)
        g[:, J[f"{side}_knee"]] = _two_vector_rotation(ankle - knee, hinge, rest_shin, rest_hinge)
        g[:, J[f"{side}_ankle"]] = _two_vector_rotation(foot, hinge, rest_foot, rest_hinge)

    # Arms: the elbow brings the forearm forward (-Y) from the T-pose.
    forward = g[:, J["spine3"]] @ np.array([0.0, -1.0, 0.0])
    for side in ("left", "right"):
        shoulder = joint_from(f"{side}_shoulder", f"{side}_shoulder", f"{side}_collar")
        elbow, wrist = p(f"{side}_elbow"), p(f"{side}_wrist")
        rest_upper, rest_fore = offsets[J[f"{side}_elbow"]], r(f"{side}_wrist") - r(f"{side}_elbow")
        rest_hinge = np.array([0.0, 0.0, -1.0 if side == "left" else 1.0])  # bends the forearm forward
        hinge = _hinge(
            elbow - shoulder, wrist - elbow, np.cross(elbow - shoulder, forward), rest_upper, rest_fore, rest_hinge
        )
        g[:, J[f"{side}_shoulder"]] = _two_vector_rotation(elbow - shoulder, hinge, rest_upper, rest_hinge)
        g[:, J[f"{side}_elbow"]] = _two_vector_rotation(wrist - elbow, hinge, rest_fore, rest_hinge)
        hand = mid(f"{side}_index", f"{side}_pinky", p) - wrist
        rest_hand = mid(f"{side}_index", f"{side}_pinky", r) - r(f"{side}_wrist")
        g[:, J[f"{side}_wrist"]] = _two_vector_rotation(
            hand, p(f"{side}_index") - p(f"{side}_pinky"), rest_hand, r(f"{side}_index") - r(f"{side}_pinky")
        )
        g[:, J[f"{side}_hand"]] = g[:, J[f"{side}_wrist"]]

    # Head from ears and nose; the neck from where that puts the head joint.
    ears, rest_ears = mid("left_ear", "right_ear", p), mid("left_ear", "right_ear", r)
    g[:, J["head"]] = _two_vector_rotation(
        p("left_ear") - p("right_ear"), p("nose") - ears, r("left_ear") - r("right_ear"), r("nose") - rest_ears
    )
    shoulders, rest_shoulders = mid("left_shoulder", "right_shoulder", p), mid("left_shoulder", "right_shoulder", r)
    head_joint = ears + np.einsum("tij,j->ti", g[:, J["head"]], joints_rest[J["head"]] - rest_ears)
    neck_joint = shoulders + np.einsum("tij,j->ti", g[:, J["spine3"]], joints_rest[J["neck"]] - rest_shoulders)
    g[:, J["neck"]] = _two_vector_rotation(
        head_joint - neck_joint,
        p("left_shoulder") - p("right_shoulder"),
        offsets[J["head"]],
        r("left_shoulder") - r("right_shoulder"),
    )
    for side in ("left", "right"):
        g[:, J[f"{side}_foot"]] = g[:, J[f"{side}_ankle"]]

    local = np.empty_like(g)
    for j, parent in enumerate(PARENTS):
        local[:, j] = g[:, j] if parent < 0 else np.swapaxes(g[:, parent], -1, -2) @ g[:, j]
    pelvis_offset = mid("left_hip", "right_hip", r) - joints_rest[J["pelvis"]]
    root = mid("left_hip", "right_hip", p) - np.einsum("tij,j->ti", g[:, J["pelvis"]], pelvis_offset)
    return FittedPose(matrix_to_quat_wxyz(local), root, joint_confidence(np.asarray(visibility, dtype=np.float64)))


# The landmarks each joint's rotation is measured from (its confidence is their lowest visibility).
_JOINT_LANDMARKS: dict[str, tuple[str, ...]] = {
    "pelvis": ("left_hip", "right_hip", "left_shoulder", "right_shoulder"),
    "spine1": ("left_hip", "right_hip", "left_shoulder", "right_shoulder"),
    "spine2": ("left_hip", "right_hip", "left_shoulder", "right_shoulder"),
    "spine3": ("left_shoulder", "right_shoulder", "left_hip", "right_hip"),
    "neck": ("left_ear", "right_ear", "nose", "left_shoulder", "right_shoulder"),
    "head": ("left_ear", "right_ear", "nose"),
    **{
        f"{s}_{j}": lm
        for s in ("left", "right")
        for j, lm in {
            "collar": (f"{s}_shoulder",),
            "hip": (f"{s}_hip", f"{s}_knee", f"{s}_ankle"),
            "knee": (f"{s}_knee", f"{s}_ankle"),
            "ankle": (f"{s}_ankle", f"{s}_heel", f"{s}_foot_index"),
            "foot": (f"{s}_heel", f"{s}_foot_index"),
            "shoulder": (f"{s}_shoulder", f"{s}_elbow", f"{s}_wrist"),
            "elbow": (f"{s}_elbow", f"{s}_wrist"),
            "wrist": (f"{s}_wrist", f"{s}_index", f"{s}_pinky"),
            "hand": (f"{s}_index", f"{s}_pinky"),
        }.items()
    },
}


def joint_confidence(visibility: np.ndarray) -> np.ndarray:
    """(T, 33) landmark visibility -> (T, 24) joint confidence in [0, 1]."""
    from datagen.skeleton import JOINT_NAMES

    out = np.stack([visibility[:, [L[n] for n in _JOINT_LANDMARKS[name]]].min(axis=1) for name in JOINT_NAMES], 1)
    return np.clip(out, 0.0, 1.0).astype(np.float32)
