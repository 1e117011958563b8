"""Yaw (heading about +Z) of a body, and its removal.

The yaw is the heading of the pelvis's left-right axis (+X at rest) projected onto the
ground plane, so it stays defined when the body lies on its back or front. When that
axis is near vertical (lying on a side) the pelvis's forward axis (-Y at rest), turned
by +90 degrees, gives the heading instead. At rest the yaw is 0; a rotation by psi about
+Z gives yaw psi.
"""

from __future__ import annotations

import numpy as np

from datagen.rotations import matrix_about_z, quat_wxyz_about_z, quat_wxyz_multiply, quat_wxyz_to_matrix

# Below this horizontal length the left-right axis is within ~14.5 degrees of vertical
# and its heading is unreliable; the forward axis is then at least ~97% horizontal.
LEFT_AXIS_MIN_HORIZONTAL = 0.25


def yaw_from_root_quat_wxyz(root_quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) root (pelvis) global rotation quat_wxyz -> (...,) yaw in radians, (-pi, pi]."""
    matrix = quat_wxyz_to_matrix(np.asarray(root_quat_wxyz, dtype=np.float64))
    left = matrix[..., :, 0]  # image of +X
    forward = -matrix[..., :, 1]  # image of -Y
    left_horizontal = np.hypot(left[..., 0], left[..., 1])
    yaw_left = np.arctan2(left[..., 1], left[..., 0])
    # forward = (sin psi, -cos psi) for a pure yaw psi, so psi = atan2(fx, -fy).
    yaw_forward = np.arctan2(forward[..., 0], -forward[..., 1])
    yaw = np.where(left_horizontal >= LEFT_AXIS_MIN_HORIZONTAL, yaw_left, yaw_forward)
    return yaw.astype(_result_dtype(root_quat_wxyz))


def yaw_removing_matrix(root_quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) root (pelvis) global rotation quat_wxyz -> (..., 3, 3) float64 turn about +Z that
    gives it zero yaw (``turn @ R_root``); the matrix form of what :func:`remove_yaw` applies."""
    yaw = yaw_from_root_quat_wxyz(root_quat_wxyz)
    return matrix_about_z(-np.asarray(yaw, dtype=np.float64))


def _result_dtype(x) -> np.dtype:
    x = np.asarray(x)
    return x.dtype if np.issubdtype(x.dtype, np.floating) else np.dtype(np.float64)


def rotate_about_z(
    local_quat_wxyz: np.ndarray, root_translation: np.ndarray, angle: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Turn a whole clip about the world +Z axis through the origin.

    Args:
        local_quat_wxyz: (..., T, J, 4); only the root joint (index 0) changes.
        root_translation: (..., T, 3).
        angle: (...,) radians, one per clip (broadcast over frames).

    Returns:
        (local_quat_wxyz, root_translation) turned by ``angle``.
    """
    q = np.array(local_quat_wxyz, copy=True)
    t = np.asarray(root_translation)
    angle = np.asarray(angle, dtype=np.float64)
    turn = quat_wxyz_about_z(angle)[..., None, :]  # (..., 1, 4): same for every frame
    q[..., :, 0, :] = quat_wxyz_multiply(turn, q[..., :, 0, :].astype(np.float64)).astype(q.dtype)
    c, s = np.cos(angle)[..., None], np.sin(angle)[..., None]
    x, y = t[..., 0], t[..., 1]
    turned = np.stack([c * x - s * y, s * x + c * y, t[..., 2]], axis=-1).astype(t.dtype)
    return q, turned


def remove_yaw(
    local_quat_wxyz: np.ndarray,
    root_translation: np.ndarray,
    reference_frame: int = 0,
    yaw: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Turn a clip about +Z so the reference frame has zero yaw; pitch and roll are kept.

    Args:
        local_quat_wxyz: (..., T, J, 4).
        root_translation: (..., T, 3); turned about the world origin with the body.
        reference_frame: frame whose yaw is removed.
        yaw: (...,) the yaw to remove instead of the reference frame's own (to turn a
            noisy clip and its clean pair by the same angle, or to re-apply a removal).

    Returns:
        (local_quat_wxyz, root_translation, removed_yaw); ``rotate_about_z`` with
        ``removed_yaw`` undoes it.
    """
    local_quat_wxyz = np.asarray(local_quat_wxyz)
    if yaw is None:
        yaw = yaw_from_root_quat_wxyz(local_quat_wxyz[..., reference_frame, 0, :])
    yaw = np.asarray(yaw, dtype=np.float64)
    q, t = rotate_about_z(local_quat_wxyz, root_translation, -yaw)
    return q, t, yaw


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Radians onto [-pi, pi)."""
    return (np.asarray(angle, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


def camera_forward_on_floor(extrinsics_world_to_camera: np.ndarray) -> np.ndarray:
    """(T, 4, 4) world-to-camera extrinsics (OpenCV axes) -> (T, 2) the optical axis's direction on the
    floor (x, y), unit length: where the camera looks, as a heading (a level camera of the ground frame
    looks along +Y)."""
    axis = np.asarray(extrinsics_world_to_camera, dtype=np.float64)[..., 2, :2]  # optical axis (+Z) in world
    return axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-9)


def heading_relative_to_camera(root_quat_wxyz: np.ndarray, camera_forward: np.ndarray) -> np.ndarray:
    """(T, 4) pelvis rotations and (T, 2) the camera's forward direction on the floor -> (T,) where the
    body faces relative to the camera, radians in [-pi, pi): 0 facing it, +-pi its back to it, +pi/2
    its right side towards it."""
    facing = yaw_from_root_quat_wxyz(root_quat_wxyz).astype(np.float64) - np.pi / 2  # the body's forward (-Y)
    view = np.arctan2(camera_forward[..., 1], camera_forward[..., 0])
    return wrap_angle(facing - (view + np.pi))  # facing back along the view: facing the camera
