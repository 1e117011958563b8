"""SMPL parameter layouts <-> this project's smpl24 motion (local quat_wxyz, pelvis position, Z up).

SMPL poses its body in a model frame with Y up, facing +Z, left = +X; this project's
rest pose is the same T-pose with Z up, facing -Y, left = +X. ``MODEL_TO_OURS`` maps
one onto the other, so a joint's local rotation R becomes ``C R C^T`` and the root's
global orientation ``A R C^T``, where A maps the estimator's world (or camera) axes
onto ours:

- ``z``: Z up (AMASS).
- ``y``: Y up, -Z forward seen from a viewer (WHAM and TRAM world outputs).
- ``-y``: a camera frame with Y down and Z forward (OpenCV: VIBE, HMR 2.0, WHAM and
  TRAM camera outputs); the camera is taken as level and looks along our +Y.

SMPL's ``trans`` is where the model's origin goes, not the pelvis: the pelvis is at
``trans + J_pelvis`` where J_pelvis is the pelvis joint of the rest body in the model
frame, unrotated (SMPL's global transform rotates about the pelvis). The mean-shape
neutral body's J_pelvis is the default; a fitted body's own can be given.
"""

from __future__ import annotations

import numpy as np

from datagen.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_quat_wxyz,
    quat_wxyz_to_matrix,
)

# SMPL model frame (Y up, facing +Z) -> ours (Z up, facing -Y): x -> x, y -> z, z -> -y.
MODEL_TO_OURS = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
UP_AXES: dict[str, np.ndarray] = {
    "z": np.eye(3),
    "y": MODEL_TO_OURS,
    # OpenCV camera (x right, y down, z forward) -> level ground frame looking along +Y.
    "-y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
}
# Pelvis joint of the SMPL neutral body at mean shape, model frame, metres.
SMPL_NEUTRAL_PELVIS = np.array([-0.0018, -0.2233, 0.0282])
NUM_SMPL_JOINTS = 24


def _check_up(up: str) -> np.ndarray:
    if up not in UP_AXES:
        raise ValueError(f"--up {up!r}: allowed {', '.join(UP_AXES)}")
    return UP_AXES[up]


def smpl_to_smpl24(
    joint_matrices: np.ndarray,
    trans: np.ndarray,
    up: str = "z",
    trans_is_pelvis: bool = False,
    pelvis_offset: np.ndarray = SMPL_NEUTRAL_PELVIS,
) -> tuple[np.ndarray, np.ndarray]:
    """(T, K, 3, 3) SMPL rotations (K = 22..24, root first, missing hands identity) and (T, 3)
    ``trans`` in the ``up`` frame -> (T, 24, 4) local quat_wxyz and (T, 3) pelvis position, ours."""
    A = _check_up(up)
    T, K = joint_matrices.shape[:2]
    full = np.tile(np.eye(3), (T, NUM_SMPL_JOINTS, 1, 1))
    full[:, :K] = joint_matrices
    C = MODEL_TO_OURS
    local = C @ full @ C.T
    local[:, 0] = A @ full[:, 0] @ C.T
    pelvis = trans if trans_is_pelvis else trans + np.asarray(pelvis_offset)
    return matrix_to_quat_wxyz(local), pelvis @ A.T


def smpl24_to_smpl(
    rotations_quat_wxyz: np.ndarray, pelvis: np.ndarray, up: str = "z", pelvis_offset: np.ndarray = SMPL_NEUTRAL_PELVIS
) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`smpl_to_smpl24`: -> (T, 72) axis-angle poses and (T, 3) ``trans``."""
    A = _check_up(up)
    C = MODEL_TO_OURS
    local = quat_wxyz_to_matrix(rotations_quat_wxyz)
    full = C.T @ local @ C
    full[:, 0] = A.T @ local[:, 0] @ C
    trans = pelvis @ A - np.asarray(pelvis_offset)
    return matrix_to_axis_angle(full).reshape(len(full), -1), trans


def axis_angle_poses_to_matrices(poses: np.ndarray) -> np.ndarray:
    """(T, 3K) axis-angle -> (T, K, 3, 3)."""
    return axis_angle_to_matrix(poses.reshape(len(poses), -1, 3))
