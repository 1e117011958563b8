"""Forward kinematics in numpy for any tree skeleton (``smpl24`` by default).

Local rotations are parent-relative unit quaternions in (w, x, y, z) order. A joint's
global rotation is its parent's global rotation times its local rotation, and its
position is the parent's position plus the parent's global rotation applied to the
joint's rest offset. The root's position is the root translation. Frames, rest offsets
and the root translation: docs/conventions.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from datagen.skeleton import PARENTS


@dataclass(frozen=True)
class ForwardKinematicsResult:
    """Global joint state. ``positions`` (..., T, J, 3); ``rotations`` (..., T, J, 3, 3)."""

    positions: np.ndarray
    rotations: np.ndarray

    @property
    def rotations_quat_wxyz(self) -> np.ndarray:
        """(..., T, J, 4) global rotations as quat_wxyz (w >= 0)."""
        return matrix_to_quat_wxyz(self.rotations)


def forward_kinematics(
    local_quat_wxyz: np.ndarray,
    offsets: np.ndarray,
    root_translation: np.ndarray,
    parents: tuple[int, ...] | np.ndarray = PARENTS,
) -> ForwardKinematicsResult:
    """Global joint positions and rotations.

    Args:
        local_quat_wxyz: (..., T, J, 4) local joint rotations, quat_wxyz.
        offsets: (J, 3) rest offsets shared by every clip, or (..., J, 3) one per clip
            (its leading dims match those of ``local_quat_wxyz`` before T).
        root_translation: (..., T, 3) world position of the root joint.
        parents: (J,) parent index of each joint, -1 for the root; parents precede
            their children.

    Returns:
        positions (..., T, J, 3) and rotation matrices (..., T, J, 3, 3), in the
        dtype of ``local_quat_wxyz``.
    """
    local_quat_wxyz = np.asarray(local_quat_wxyz)
    if local_quat_wxyz.ndim < 3:
        raise ValueError(f"local_quat_wxyz must be (..., T, J, 4), got shape {local_quat_wxyz.shape}")
    return forward_kinematics_matrices(quat_wxyz_to_matrix(local_quat_wxyz), offsets, root_translation, parents)


def forward_kinematics_matrices(
    local_rotations: np.ndarray,
    offsets: np.ndarray,
    root_translation: np.ndarray,
    parents: tuple[int, ...] | np.ndarray = PARENTS,
) -> ForwardKinematicsResult:
    """``forward_kinematics`` for local rotations given as (..., T, J, 3, 3) matrices.

    ``parents`` may be a prefix of a skeleton's (``PARENTS[:k]`` with the first k joints'
    rotations and offsets): parents precede children, so the first k joints need no others.
    """
    local = np.asarray(local_rotations)
    if local.ndim < 4 or local.shape[-2:] != (3, 3):
        raise ValueError(f"local_rotations must be (..., T, J, 3, 3), got shape {local.shape}")
    num_frames, num_joints = local.shape[-4:-2]
    parents = tuple(int(p) for p in parents)
    if len(parents) != num_joints:
        raise ValueError(f"{num_joints} joints in the rotations but {len(parents)} parents")
    dtype = local.dtype if np.issubdtype(local.dtype, np.floating) else np.float64
    offsets = np.asarray(offsets, dtype=dtype)
    root_translation = np.asarray(root_translation, dtype=dtype)
    if offsets.shape[-2:] != (num_joints, 3):
        raise ValueError(f"offsets must be (..., {num_joints}, 3), got shape {offsets.shape}")
    if root_translation.shape[-2:] != (num_frames, 3):
        raise ValueError(
            f"root_translation must be (..., {num_frames}, 3) to match the rotations, got {root_translation.shape}"
        )
    offsets = offsets[..., None, :, :]  # (..., 1, J, 3): shared by every frame

    out_shape = np.broadcast_shapes(local.shape[:-3], offsets.shape[:-2], root_translation.shape[:-1])
    rotations = np.empty((*out_shape, num_joints, 3, 3), dtype=dtype)
    positions = np.empty((*out_shape, num_joints, 3), dtype=dtype)
    for j, p in enumerate(parents):
        if p < 0:
            rotations[..., j, :, :] = local[..., j, :, :]
            positions[..., j, :] = root_translation
        else:
            if p >= j:
                raise ValueError(f"parent {p} of joint {j} does not precede it")
            rotations[..., j, :, :] = rotations[..., p, :, :] @ local[..., j, :, :]
            positions[..., j, :] = positions[..., p, :] + np.einsum(
                "...ab,...b->...a", rotations[..., p, :, :], offsets[..., j, :]
            )
    return ForwardKinematicsResult(positions=positions, rotations=rotations)


def global_to_local_rotations(
    global_rotations: np.ndarray, parents: tuple[int, ...] | np.ndarray = PARENTS
) -> np.ndarray:
    """(..., J, 3, 3) global rotations -> (..., J, 3, 3) local ones, ``R_parent^T R_j``; a root keeps its global.

    The inverse of the rotations of ``forward_kinematics_matrices``.
    """
    global_rotations = np.asarray(global_rotations)
    parents = np.asarray(parents, dtype=int)
    local = np.swapaxes(global_rotations[..., np.maximum(parents, 0), :, :], -1, -2) @ global_rotations
    roots = parents < 0
    local[..., roots, :, :] = global_rotations[..., roots, :, :]
    return local


def rest_positions(offsets: np.ndarray, parents: tuple[int, ...] | np.ndarray = PARENTS) -> np.ndarray:
    """(..., J, 3) rest offsets -> (..., J, 3) rest-pose joint positions with the root at the origin."""
    offsets = np.asarray(offsets)
    positions = np.zeros_like(offsets)
    for j, p in enumerate(parents):
        if p >= 0:
            positions[..., j, :] = positions[..., p, :] + offsets[..., j, :]
    return positions
