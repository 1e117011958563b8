"""A clean motion clip on the smpl24 skeleton: what the library stores and every stage reads."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.categories import CATEGORIES
from datagen.skeleton import NUM_JOINTS


@dataclass(frozen=True)
class MotionClip:
    """One clip.

    rotations_quat_wxyz: (T, J, 4) local joint rotations, unit quat_wxyz.
    root_translation: (T, 3) world position of the pelvis, metres, Z up.
    offsets: (J, 3) the performer's rest offsets, metres (offsets[0] is zero).
    fps: frames per second.
    category: one of idle | locomotion | dynamic | edge-case | unknown.
    source: where the motion came from (``cmu/07_01.bvh``, ``procedural:walk``).
    performer_id: namespaced performer (``cmu:07``, ``proc:7-3``), for grouped splits.
    """

    clip_id: str
    rotations_quat_wxyz: np.ndarray
    root_translation: np.ndarray
    offsets: np.ndarray
    fps: float
    category: str
    source: str
    performer_id: str
    description: str = ""

    def __post_init__(self):
        T = self.rotations_quat_wxyz.shape[0]
        if self.rotations_quat_wxyz.shape != (T, NUM_JOINTS, 4):
            raise ValueError(
                f"{self.clip_id}: rotations_quat_wxyz shape {self.rotations_quat_wxyz.shape}, expected (T, {NUM_JOINTS}, 4)"
            )
        if self.root_translation.shape != (T, 3):
            raise ValueError(f"{self.clip_id}: root_translation shape {self.root_translation.shape}, expected ({T}, 3)")
        if self.offsets.shape != (NUM_JOINTS, 3):
            raise ValueError(f"{self.clip_id}: offsets shape {self.offsets.shape}, expected ({NUM_JOINTS}, 3)")
        for name in ("rotations_quat_wxyz", "root_translation", "offsets"):
            values = np.asarray(getattr(self, name))
            if not np.isfinite(values).all():
                frame = int(np.argwhere(~np.isfinite(values))[0][0])
                where = f"first at frame {frame}" if name != "offsets" else f"first at joint {frame}"
                raise ValueError(f"{self.clip_id}: {name} has NaN or infinite values ({where})")
        if self.category not in CATEGORIES:
            raise ValueError(f"{self.clip_id}: category {self.category!r}, allowed: {', '.join(CATEGORIES)}")
        if not (self.fps > 0):
            raise ValueError(f"{self.clip_id}: fps {self.fps!r}, expected a positive number")

    @property
    def num_frames(self) -> int:
        return int(self.rotations_quat_wxyz.shape[0])

    @property
    def duration_s(self) -> float:
        return self.num_frames / self.fps
