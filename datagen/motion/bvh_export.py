"""Writing smpl24 motion as BVH for animation tools (Blender, Maya, MotionBuilder).

The file is Y up (the BVH convention; Blender's importer turns it back to Z up with its
default axes), joints carry smpl24 names, the root has position + rotation channels and
every other joint rotation channels, intrinsic Z-Y-X. Units are metres by default or
centimetres (``units="cm"``) for tools that expect them. This project's importer reads
the result back (scheme ``smpl24``) to the same joint positions.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from datagen.atomic_file import write_text_atomic
from datagen.motion.bvh import format_bvh
from datagen.motion.retarget import Y_UP_TO_Z_UP
from datagen.rotations import quat_wxyz_to_matrix
from datagen.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS

UNIT_SCALES = {"m": 1.0, "cm": 100.0}
# End Sites give leaf bones a length, so tools draw them: head top, toe tips, finger tips.
_END_SITES_Z_UP = {
    "head": (0.0, 0.0, 0.12),
    "left_foot": (0.0, -0.06, 0.0),
    "right_foot": (0.0, -0.06, 0.0),
    "left_hand": (0.08, 0.0, 0.0),
    "right_hand": (-0.08, 0.0, 0.0),
}


def smpl24_bvh_text(
    rotations_quat_wxyz: np.ndarray,
    root_translation: np.ndarray,
    offsets: np.ndarray,
    fps: float,
    units: str = "m",
) -> str:
    """BVH text for a clip: rotations (T, J, 4) quat_wxyz, root (T, 3) m, offsets (J, 3) m."""
    if units not in UNIT_SCALES:
        raise ValueError(f"units {units!r}, allowed: {', '.join(UNIT_SCALES)}")
    k = UNIT_SCALES[units]
    to_file = Y_UP_TO_Z_UP.T  # Z up -> Y up
    local = to_file @ quat_wxyz_to_matrix(np.asarray(rotations_quat_wxyz, dtype=np.float64)) @ to_file.T
    end_sites = {JOINT_INDEX[n]: k * (to_file @ np.asarray(v)) for n, v in _END_SITES_Z_UP.items()}
    return format_bvh(
        JOINT_NAMES,
        PARENTS,
        k * (np.asarray(offsets, dtype=np.float64) @ to_file.T),
        end_sites,
        local,
        k * (np.asarray(root_translation, dtype=np.float64) @ to_file.T),
        1.0 / fps,
    )


def write_smpl24_bvh(
    path: str | os.PathLike, rotations_quat_wxyz, root_translation, offsets, fps: float, units: str = "m"
) -> Path:
    """Write the clip to ``path`` atomically (temporary name, then rename)."""
    path = Path(path)
    text = smpl24_bvh_text(rotations_quat_wxyz, root_translation, offsets, fps, units)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text_atomic(path, text)
