"""Rotation conversions in numpy: quat_wxyz <-> matrix <-> 6D <-> axis-angle.

Every quaternion here is a unit quaternion in **(w, x, y, z)** order (``quat_wxyz``);
scipy uses (x, y, z, w) and the conversion happens only inside this module. All
functions take any leading batch dimensions and return the input's float dtype
(float32 stays float32). Matrices act on column vectors: ``v_world = R @ v_local``.

The 6D representation (Zhou et al. 2019) is the first two *columns* of the rotation
matrix, concatenated: ``[R00, R10, R20, R01, R11, R21]``. The conventions, written out:
docs/conventions.md (Rotations).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# Quaternions whose norm differs from 1 by more than this are not unit quaternions.
UNIT_NORM_TOLERANCE = 1e-3


def _float_dtype(x: np.ndarray) -> np.dtype:
    return x.dtype if np.issubdtype(x.dtype, np.floating) else np.dtype(np.float64)


def _to_scipy(quat_wxyz: np.ndarray) -> tuple[Rotation, tuple[int, ...]]:
    q = np.asarray(quat_wxyz, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValueError(f"expected quat_wxyz with last dimension 4, got shape {q.shape}")
    batch = q.shape[:-1]
    return Rotation.from_quat(q.reshape(-1, 4)[:, [1, 2, 3, 0]]), batch


def _check_last(x: np.ndarray, shape: tuple[int, ...], what: str) -> None:
    if x.shape[x.ndim - len(shape) :] != shape:
        raise ValueError(f"expected {what} with trailing shape {shape}, got shape {x.shape}")


def quat_wxyz_to_matrix(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) quat_wxyz -> (..., 3, 3) rotation matrices. Need not be normalised."""
    quat_wxyz = np.asarray(quat_wxyz)
    rot, batch = _to_scipy(quat_wxyz)
    return rot.as_matrix().reshape(*batch, 3, 3).astype(_float_dtype(quat_wxyz), copy=False)


def matrix_to_quat_wxyz(matrix: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quat_wxyz with w >= 0."""
    matrix = np.asarray(matrix)
    _check_last(matrix, (3, 3), "rotation matrices")
    batch = matrix.shape[:-2]
    xyzw = Rotation.from_matrix(matrix.reshape(-1, 3, 3).astype(np.float64)).as_quat()
    q = xyzw[:, [3, 0, 1, 2]].reshape(*batch, 4)
    return canonicalize_quat_sign(q).astype(_float_dtype(matrix), copy=False)


def matrix_to_rot6d(matrix: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): first column then second column."""
    matrix = np.asarray(matrix)
    _check_last(matrix, (3, 3), "rotation matrices")
    return np.concatenate([matrix[..., :, 0], matrix[..., :, 1]], axis=-1)


def rot6d_to_matrix(rot6d: np.ndarray) -> np.ndarray:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt; any non-degenerate 6D vector maps to a rotation."""
    rot6d = np.asarray(rot6d)
    _check_last(rot6d, (6,), "6D rotations")
    a1, a2 = rot6d[..., :3], rot6d[..., 3:]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = a2 / np.linalg.norm(a2, axis=-1, keepdims=True)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def quat_wxyz_to_rot6d(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) quat_wxyz -> (..., 6)."""
    return matrix_to_rot6d(quat_wxyz_to_matrix(quat_wxyz))


def rot6d_to_quat_wxyz(rot6d: np.ndarray) -> np.ndarray:
    """(..., 6) -> (..., 4) unit quat_wxyz with w >= 0."""
    return matrix_to_quat_wxyz(rot6d_to_matrix(rot6d))


def quat_wxyz_to_axis_angle(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) quat_wxyz -> (..., 3) axis * angle in radians, angle in [0, pi]."""
    quat_wxyz = np.asarray(quat_wxyz)
    rot, batch = _to_scipy(quat_wxyz)
    return rot.as_rotvec().reshape(*batch, 3).astype(_float_dtype(quat_wxyz), copy=False)


def axis_angle_to_quat_wxyz(axis_angle: np.ndarray) -> np.ndarray:
    """(..., 3) axis * angle in radians -> (..., 4) unit quat_wxyz with w >= 0."""
    axis_angle = np.asarray(axis_angle)
    _check_last(axis_angle, (3,), "axis-angle vectors")
    batch = axis_angle.shape[:-1]
    xyzw = Rotation.from_rotvec(axis_angle.reshape(-1, 3).astype(np.float64)).as_quat()
    q = xyzw[:, [3, 0, 1, 2]].reshape(*batch, 4)
    return canonicalize_quat_sign(q).astype(_float_dtype(axis_angle), copy=False)


def axis_angle_to_matrix(axis_angle: np.ndarray) -> np.ndarray:
    """(..., 3) axis * angle -> (..., 3, 3)."""
    return quat_wxyz_to_matrix(axis_angle_to_quat_wxyz(axis_angle))


def matrix_to_axis_angle(matrix: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 3) axis * angle."""
    return quat_wxyz_to_axis_angle(matrix_to_quat_wxyz(matrix))


def canonicalize_quat_sign(quat_wxyz: np.ndarray) -> np.ndarray:
    """Pick the representative of {q, -q} with w > 0 (ties: first non-zero of x, y, z > 0).

    q and -q are the same rotation; a canonical sign makes stored values comparable.
    """
    q = np.array(quat_wxyz, copy=True)
    # The first component (in w, x, y, z order) that is not ~0 decides the sign.
    nonzero = np.abs(q) > 1e-12
    first = np.argmax(nonzero, axis=-1)
    lead = np.take_along_axis(q, first[..., None], axis=-1)
    return np.where(lead < 0, -q, q)


def make_quat_continuous(quat_wxyz: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` (time) so consecutive quaternions have a positive dot.

    Needed before interpolating or differencing a quaternion track.
    """
    q = np.moveaxis(np.array(quat_wxyz, copy=True), axis, 0)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    # A flip at step t flips every later frame too: cumulative parity of the flips.
    flips = np.cumsum(dots < 0, axis=0) % 2
    sign = np.concatenate([np.ones((1,) + q.shape[1:-1], dtype=flips.dtype), 1 - 2 * flips], axis=0)  # T = 1 too
    return np.moveaxis(q * sign[..., None].astype(q.dtype), 0, axis)


def quat_wxyz_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of (..., 4) quat_wxyz (broadcasting): rotate by b, then a."""
    a, b = np.asarray(a), np.asarray(b)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_wxyz_conjugate(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) -> (..., 4) inverse of a unit quaternion."""
    q = np.asarray(quat_wxyz)
    return q * np.array([1, -1, -1, -1], dtype=_float_dtype(q))


def quat_wxyz_normalize(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) -> (..., 4) scaled to unit norm."""
    q = np.asarray(quat_wxyz)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def slerp_quat_wxyz(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical interpolation from q0 (t = 0) to q1 (t = 1) along the shorter arc.

    q0, q1: (..., 4) unit quat_wxyz; t: (...) weights, broadcasting with them. Returns
    (..., 4) unit quat_wxyz on q0's side of {q, -q}, in the inputs' common float dtype.
    Element-wise pairs with their own weights, which scipy's ``Slerp`` (one key
    sequence, shared times) does not do.
    """
    q0, q1 = np.asarray(q0), np.asarray(q1)
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    t = np.asarray(t)[..., None]
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-6  # nearly identical: linear interpolation is exact enough
    safe = np.where(near, 1.0, sin_theta)
    w0 = np.where(near, 1 - t, np.sin((1 - t) * theta) / safe)
    w1 = np.where(near, t, np.sin(t * theta) / safe)
    out = w0 * q0 + w1 * q1
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


def quat_wxyz_about_z(angle: np.ndarray) -> np.ndarray:
    """(...,) angles in radians -> (..., 4) quat_wxyz of rotations about +Z."""
    half = 0.5 * np.asarray(angle)
    zero = np.zeros_like(half)
    return np.stack([np.cos(half), zero, zero, np.sin(half)], axis=-1)


def matrix_about_z(angle: np.ndarray) -> np.ndarray:
    """(...,) angles in radians -> (..., 3, 3) rotations about +Z."""
    angle = np.asarray(angle)
    c, s = np.cos(angle), np.sin(angle)
    zero, one = np.zeros_like(c), np.ones_like(c)
    return np.stack(
        [np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1), np.stack([zero, zero, one], -1)],
        axis=-2,
    )


def swing_matrix(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) the smallest rotations taking directions u (..., 3) onto v (..., 3) (any lengths)."""
    unit = lambda x: x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)  # noqa: E731
    u, v = unit(np.asarray(u, dtype=np.float64)), unit(np.asarray(v, dtype=np.float64))
    w = 1.0 + np.sum(u * v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    # Opposite vectors: turn half way round any axis perpendicular to u.
    opposite = w[..., 0] < 1e-8
    if np.any(opposite):
        helper = np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0, 0], [0, 1.0, 0])
        perp = unit(np.cross(u, helper))
        axis = np.where(opposite[..., None], perp, axis)
        w = np.where(opposite[..., None], 0.0, w)
    return quat_wxyz_to_matrix(unit(np.concatenate([w, axis], axis=-1)))


def quat_norm_error(quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) -> (...,) absolute deviation of each quaternion's norm from 1."""
    return np.abs(np.linalg.norm(np.asarray(quat_wxyz, dtype=np.float64), axis=-1) - 1.0)
