"""Elementary rotation matrices built from angles and vectors, batched over frames.

Matrices act on column vectors (``v_world = R @ v_local``) as in ``datagen.rotations``.
Angles are radians; every function takes any leading batch shape ``(...)``.
"""

from __future__ import annotations

import numpy as np

from datagen.rotations import axis_angle_to_matrix, matrix_about_z

# Reflection through the YZ plane: a left-side rotation R becomes M R M on the right.
MIRROR_X = np.diag([-1.0, 1.0, 1.0])


def rot_x(angle: np.ndarray) -> np.ndarray:
    """(...,) radians -> (..., 3, 3) rotation about +X."""
    a = np.asarray(angle, dtype=np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(angle: np.ndarray) -> np.ndarray:
    """(...,) radians -> (..., 3, 3) rotation about +Y."""
    a = np.asarray(angle, dtype=np.float64)
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(angle: np.ndarray) -> np.ndarray:
    """(...,) radians -> (..., 3, 3) rotation about +Z."""
    return matrix_about_z(np.asarray(angle, dtype=np.float64))


def rot_axis(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Unit axis (..., 3) or (3,) and angle (...,) radians -> (..., 3, 3)."""
    a = np.asarray(angle, dtype=np.float64)
    k = np.broadcast_to(np.asarray(axis, dtype=np.float64), a.shape + (3,))
    return axis_angle_to_matrix(k * a[..., None])


def yaw_pitch_roll(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Body orientation Rz(yaw) Rx(pitch) Ry(roll), (...,) each -> (..., 3, 3).

    For a body facing -Y at rest: yaw turns it to face (sin yaw, -cos yaw, 0); a positive
    pitch leans the trunk forward (head toward the facing direction); a positive roll
    tilts the head toward the body's left.
    """
    return rot_z(yaw) @ rot_x(pitch) @ rot_y(roll)


def normalize(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """(..., 3) -> (..., 3) unit vectors."""
    v = np.asarray(v, dtype=np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def frame_from_axes(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frame (..., 3, 3) whose columns are (p, s', p x s').

    ``p`` is ``primary`` normalised and ``s'`` is ``secondary`` made orthogonal to it.
    """
    p = normalize(primary)
    s = np.asarray(secondary, dtype=np.float64)
    s = normalize(s - np.sum(s * p, axis=-1, keepdims=True) * p)
    return np.stack([p, s, np.cross(p, s)], axis=-1)


def yaw_to_heading(yaw: np.ndarray) -> np.ndarray:
    """(...,) yaw -> (..., 2) facing direction (sin yaw, -cos yaw) on the ground."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return np.stack([np.sin(yaw), -np.cos(yaw)], axis=-1)


def mirror_rotation(matrix: np.ndarray) -> np.ndarray:
    """(..., 3, 3) left-side local rotation -> the right side's (M R M)."""
    return MIRROR_X @ np.asarray(matrix) @ MIRROR_X


def unwrap_angle_delta(delta: np.ndarray) -> np.ndarray:
    """Wrap angle differences into (-pi, pi]."""
    return (np.asarray(delta) + np.pi) % (2.0 * np.pi) - np.pi
