"""One subject's body: its Anny phenotype, rig, clothes and skin, all from its id.

:func:`subject_body` builds it (about 5 s the first time in a process: Anny's model, the
phenotype's height solve, the rest body, the painted texture) and keeps the last few.
:func:`subject_rest_offsets` is the cheap part, for stages that only need the skeleton.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from datagen.scene.body.anny_model import anny_rest
from datagen.scene.body.anny_rig import AnnyRig, build_anny_rig
from datagen.scene.body.appearance import Appearance, sample_appearance
from datagen.scene.body.hands import finger_curls, sample_hand_flexion
from datagen.scene.body.phenotype import Phenotype, sample_phenotype
from datagen.scene.body.regions import REGION_NAMES, face_regions
from datagen.scene.body.texture import paint_texture
from datagen.skeleton import JOINT_INDEX

SUBJECT_CACHE_SIZE = 8  # bodies a worker keeps (a job cycles through its subjects)
REST_OFFSETS_CACHE_SIZE = 256  # skeletons kept (no mesh work: a few kB each)
TEXTURE_SIZE = 1024


@dataclass(frozen=True, eq=False)
class SubjectBody:
    """Everything the renderer needs of one subject.

    Attributes:
        phenotype, appearance: what was drawn for the id.
        rig: the Anny rest body (A-pose mesh, 104 bones, weights, UVs) and its smpl24 mapping.
        face_regions: (F,) uint8 index into ``region_names`` per triangle (materials).
        texture: (H, W, 3) float32 linear-RGB albedo on Anny's UV layout.
    """

    subject_id: int | None
    phenotype: Phenotype
    appearance: Appearance
    rig: AnnyRig
    face_regions: np.ndarray
    texture: np.ndarray
    region_names: tuple[str, ...] = REGION_NAMES

    @property
    def offsets(self) -> np.ndarray:
        """(24, 3) the subject's smpl24 rest offsets."""
        return self.rig.offsets

    @property
    def joint_positions(self) -> np.ndarray:
        """(24, 3) its smpl24 joints in the T-pose, soles on z = 0."""
        return self.rig.joint_positions

    @property
    def head_top_m(self) -> float:
        """Height of the top of the scalp above the head joint in the T-pose, metres."""
        return float(self.rig.stature_m - self.rig.joint_positions[JOINT_INDEX["head"], 2])

    def bone_rotations(self, joint_globals: np.ndarray, rng: np.random.Generator, fps: float) -> np.ndarray:
        """(T, B, 3, 3) Anny bone rotations for (T, 24, 3, 3) smpl24 global rotations, hands drawn from ``rng``."""
        flexion = sample_hand_flexion(rng, len(joint_globals), fps)
        return self.rig.bone_rotations(joint_globals, finger_curls(self.rig, flexion))


def build_subject_body(phenotype: Phenotype, appearance: Appearance, texture_size: int = TEXTURE_SIZE) -> SubjectBody:
    """The body of a phenotype dressed in an appearance."""
    rig = build_anny_rig(anny_rest(phenotype.anny_kwargs()))
    regions = face_regions(rig.rest, appearance)
    texture = paint_texture(rig.rest, regions, appearance, size=texture_size)
    for array in (regions, texture):
        array.setflags(write=False)  # kept per subject and shared by its tasks
    return SubjectBody(phenotype.subject_id, phenotype, appearance, rig, regions, texture)


@functools.lru_cache(maxsize=SUBJECT_CACHE_SIZE)
def subject_body(subject_id: int) -> SubjectBody:
    """The body of subject ``subject_id``: deterministic from the id, a few seconds to build, so kept."""
    phenotype = sample_phenotype(subject_id)
    return build_subject_body(phenotype, sample_appearance(subject_id, phenotype))


@functools.lru_cache(maxsize=REST_OFFSETS_CACHE_SIZE)
def subject_rest_offsets(subject_id: int) -> np.ndarray:
    """(24, 3) smpl24 rest offsets of subject ``subject_id`` (no clothes, no texture)."""
    return build_anny_rig(anny_rest(sample_phenotype(subject_id).anny_kwargs())).offsets
