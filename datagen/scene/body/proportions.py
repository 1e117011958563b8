"""Skeleton proportions of a :class:`~datagen.scene.body.shape.BodyShape`: smpl24 rest offsets.

The canonical smpl24 rest pose (``datagen.skeleton``) is the template: every bone keeps
its canonical direction and is scaled by the factor of its body segment. The segments
are the legs (hip -> ankle), the feet (ankle -> sole and toes), the trunk (hip ->
neck), the head (neck -> top of the scalp) and the arms. The legs, feet, head and arms
scale from stature and the leg ratio; the trunk takes up what is left so the body's
standing height is exactly ``shape.stature_m``. The shoulder and hip joints sit at
``+-width/2`` in x. Left and right are exact mirror images (x -> -x), and the pelvis
height puts the soles at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.kinematics import rest_positions as _chain_rest_positions
from datagen.scene.body.shape import BodyShape
from datagen.skeleton import (
    JOINT_INDEX,
    JOINT_NAMES,
    NUM_JOINTS,
    canonical_pelvis_height,
    canonical_rest_offsets,
    rest_positions_to_offsets,
)

CANONICAL_STATURE_M = 1.75
# Vertical extents of the canonical body's segments, metres (they sum to 1.75).
CANONICAL_ANKLE_HEIGHT_M = 0.08  # sole -> ankle joint
CANONICAL_LEG_DROP_M = 0.78  # ankle -> hip joint
CANONICAL_HIP_DROP_M = 0.09  # hip joint -> pelvis joint
CANONICAL_TRUNK_RISE_M = 0.52  # pelvis -> neck joint
CANONICAL_HEAD_TOP_M = 0.28  # neck joint -> top of the scalp
CANONICAL_HEAD_TOP_ABOVE_HEAD_JOINT_M = 0.19
CANONICAL_SHOULDER_HALF_M = 0.175
CANONICAL_COLLAR_HALF_M = 0.075

_LEG = ("knee", "ankle")
_FOOT = ("foot",)
_ARM = ("elbow", "wrist", "hand")
_TRUNK = ("spine1", "spine2", "spine3", "neck")


@dataclass(frozen=True)
class SegmentScales:
    """Length multipliers of each body segment relative to the canonical 1.75 m body.

    ``stature`` is stature / 1.75; the others scale the bones of their segment.
    """

    stature: float
    leg: float
    foot: float
    trunk: float
    head: float
    arm: float


def segment_scales(shape: BodyShape) -> SegmentScales:
    """The segment scale factors of ``shape`` (the trunk closes the stature exactly)."""
    s = shape.stature_m / CANONICAL_STATURE_M
    leg = s * shape.leg_ratio
    foot = s
    head = s**0.5  # heads vary less than bodies: tall people have relatively small heads
    arm = s * (1.0 + 0.6 * (shape.leg_ratio - 1.0))  # limb lengths correlate
    rest = shape.stature_m - CANONICAL_ANKLE_HEIGHT_M * foot - CANONICAL_LEG_DROP_M * leg - CANONICAL_HEAD_TOP_M * head
    trunk = rest / (CANONICAL_HIP_DROP_M + CANONICAL_TRUNK_RISE_M)
    return SegmentScales(stature=s, leg=leg, foot=foot, trunk=trunk, head=head, arm=arm)


def rest_offsets(shape: BodyShape) -> np.ndarray:
    """(24, 3) float64 smpl24 rest offsets of ``shape``, metres; ``offsets[0] == 0``.

    T-pose, facing -Y, left on +X; exactly left/right symmetric.
    """
    return rest_positions_to_offsets(rest_positions(shape))


def rest_positions(shape: BodyShape) -> np.ndarray:
    """(24, 3) float64 world rest positions of ``shape``'s joints, metres, soles at z = 0."""
    k = segment_scales(shape)
    canon = canonical_rest_offsets()
    off = np.zeros((NUM_JOINTS, 3))
    shoulder_half = 0.5 * shape.shoulder_width_m
    collar_half = CANONICAL_COLLAR_HALF_M * shoulder_half / CANONICAL_SHOULDER_HALF_M

    def c(name: str) -> np.ndarray:
        return canon[JOINT_INDEX[name]]

    for name in _TRUNK:
        off[JOINT_INDEX[name]] = k.trunk * c(name)
    off[JOINT_INDEX["head"]] = k.head * c("head")
    hip = c("left_hip")
    off[JOINT_INDEX["left_hip"]] = (0.5 * shape.hip_width_m, k.trunk * hip[1], k.trunk * hip[2])
    collar = c("left_collar")
    off[JOINT_INDEX["left_collar"]] = (collar_half, k.trunk * collar[1], k.trunk * collar[2])
    shoulder = c("left_shoulder")
    off[JOINT_INDEX["left_shoulder"]] = (shoulder_half - collar_half, k.trunk * shoulder[1], k.trunk * shoulder[2])
    for part in _LEG:
        off[JOINT_INDEX[f"left_{part}"]] = k.leg * c(f"left_{part}")
    for part in _FOOT:
        off[JOINT_INDEX[f"left_{part}"]] = k.foot * c(f"left_{part}")
    for part in _ARM:
        off[JOINT_INDEX[f"left_{part}"]] = k.arm * c(f"left_{part}")

    positions = _chain_rest_positions(off)  # pelvis at the origin; right side still zero
    for j, name in enumerate(JOINT_NAMES):
        if name.startswith("right_"):
            positions[j] = positions[JOINT_INDEX["left_" + name[6:]]] * (-1.0, 1.0, 1.0)
    ankle = positions[JOINT_INDEX["left_ankle"]]
    positions[:, 2] += CANONICAL_ANKLE_HEIGHT_M * k.foot - ankle[2]  # soles on the floor
    return positions


def ankle_height(shape: BodyShape) -> float:
    """Height of the ankle joints above the soles (= the floor at rest), metres."""
    return CANONICAL_ANKLE_HEIGHT_M * segment_scales(shape).foot


def head_top_above_head_joint(shape: BodyShape) -> float:
    """Height of the top of the scalp above the head joint at rest, metres."""
    return CANONICAL_HEAD_TOP_ABOVE_HEAD_JOINT_M * segment_scales(shape).head


def pelvis_height(shape: BodyShape) -> float:
    """Rest height of the pelvis joint above the floor, metres (the rest root translation z)."""
    return float(rest_positions(shape)[JOINT_INDEX["pelvis"], 2])


assert (
    abs(
        CANONICAL_ANKLE_HEIGHT_M
        + CANONICAL_LEG_DROP_M
        + CANONICAL_HIP_DROP_M
        + CANONICAL_TRUNK_RISE_M
        + CANONICAL_HEAD_TOP_M
        - CANONICAL_STATURE_M
    )
    < 1e-12
)
assert abs(canonical_pelvis_height() - CANONICAL_ANKLE_HEIGHT_M - CANONICAL_LEG_DROP_M - CANONICAL_HIP_DROP_M) < 1e-12
