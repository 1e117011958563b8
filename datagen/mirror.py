"""Left/right mirroring: reflection through the world YZ plane (x -> -x).

One function, used by training augmentation and by tests. With M = diag(-1, 1, 1):

- a local rotation R becomes M R M, i.e. quat_wxyz (w, x, y, z) -> (w, x, -y, -z)
  and 6D (first column, second column) -> (c0x, -c0y, -c0z, -c1x, c1y, c1z), and is
  moved to the joint's left/right counterpart;
- a translation (x, y, z) becomes (-x, y, z);
- rest offsets become offsets'[j] = M offsets[mirror(j)].

Because the offsets are mirrored too, FK of the mirrored motion is exactly the mirror
of FK: positions'[j] = M positions[mirror(j)], whether or not the skeleton is symmetric.
"""

from __future__ import annotations

import numpy as np

from datagen.skeleton import MIRROR_INDICES

_QUAT_WXYZ_SIGNS = np.array([1.0, 1.0, -1.0, -1.0])
# M R M negates the first column's y, z and the second column's x.
_ROT6D_SIGNS = np.array([1.0, -1.0, -1.0, -1.0, 1.0, 1.0])
_VECTOR_SIGNS = np.array([-1.0, 1.0, 1.0])


def mirror_local_quat_wxyz(local_quat_wxyz: np.ndarray, mirror_indices=MIRROR_INDICES) -> np.ndarray:
    """(..., J, 4) local quat_wxyz -> (..., J, 4) mirrored, joints swapped."""
    q = np.asarray(local_quat_wxyz)
    return q[..., list(mirror_indices), :] * _QUAT_WXYZ_SIGNS.astype(q.dtype)


def mirror_local_rot6d(local_rot6d: np.ndarray, mirror_indices=MIRROR_INDICES) -> np.ndarray:
    """(..., J, 6) local 6D rotations -> (..., J, 6) mirrored, joints swapped (as :func:`mirror_local_quat_wxyz`)."""
    r = np.asarray(local_rot6d)
    return r[..., list(mirror_indices), :] * _ROT6D_SIGNS.astype(r.dtype)


def mirror_vectors(vectors: np.ndarray) -> np.ndarray:
    """(..., 3) translations or positions -> (..., 3) with x negated."""
    v = np.asarray(vectors)
    return v * _VECTOR_SIGNS.astype(v.dtype)


def mirror_joint_vectors(joint_vectors: np.ndarray, mirror_indices=MIRROR_INDICES) -> np.ndarray:
    """(..., J, 3) per-joint vectors (rest offsets, positions) -> (..., J, 3) mirrored, joints swapped."""
    return mirror_vectors(np.asarray(joint_vectors)[..., list(mirror_indices), :])


def mirror_joint_values(per_joint: np.ndarray, mirror_indices=MIRROR_INDICES) -> np.ndarray:
    """(..., J) per-joint scalars (confidence) -> (..., J) with left and right swapped."""
    return np.asarray(per_joint)[..., list(mirror_indices)]


def mirror_motion(
    local_quat_wxyz: np.ndarray,
    root_translation: np.ndarray,
    offsets: np.ndarray,
    mirror_indices=MIRROR_INDICES,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mirror a clip.

    Args:
        local_quat_wxyz: (..., T, J, 4) local rotations.
        root_translation: (..., T, 3) root positions.
        offsets: (..., J, 3) rest offsets.

    Returns:
        The mirrored (local_quat_wxyz, root_translation, offsets), same shapes.
        Applying it twice gives back the input exactly.
    """
    return (
        mirror_local_quat_wxyz(local_quat_wxyz, mirror_indices),
        mirror_vectors(root_translation),
        mirror_joint_vectors(offsets, mirror_indices),
    )
