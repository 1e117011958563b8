"""The ``smpl24`` skeleton: joint names, parents, left/right mirror table, rest offsets.

Conventions (see docs/conventions.md): world is right-handed, Z up, metres. The rest pose is a
T-pose facing -Y with the body's left on +X and the feet on the floor (z = 0).
``offsets[j]`` is the rest-pose vector from ``parents[j]`` to joint ``j`` in the
parent's frame (identical to world axes at rest); ``offsets[0]`` is zero because the
root translation is the world position of the pelvis itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SKELETON_NAME = "smpl24"

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee",
    "spine2", "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot",
    "neck", "left_collar", "right_collar", "head", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hand", "right_hand",
)  # fmt: skip

PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
)  # fmt: skip

NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}


def _mirror_indices(names: tuple[str, ...]) -> tuple[int, ...]:
    """Index of each joint's left/right counterpart (itself for centre-line joints)."""
    index = {n: i for i, n in enumerate(names)}
    out = []
    for n in names:
        if n.startswith("left_"):
            out.append(index["right_" + n[5:]])
        elif n.startswith("right_"):
            out.append(index["left_" + n[6:]])
        else:
            out.append(index[n])
    return tuple(out)


MIRROR_INDICES: tuple[int, ...] = _mirror_indices(JOINT_NAMES)

# World rest positions (T-pose) of a 1.75 m canonical adult, left/right symmetric,
# in metres: x = body's left, y = backward (the body faces -Y), z = up.
_CANONICAL_REST_POSITIONS = {
    "pelvis": (0.0, 0.0, 0.95),
    "left_hip": (0.085, 0.005, 0.86),
    "spine1": (0.0, 0.02, 1.07),
    "left_knee": (0.095, 0.0, 0.49),
    "spine2": (0.0, 0.01, 1.20),
    "left_ankle": (0.09, 0.035, 0.08),
    "spine3": (0.0, 0.005, 1.255),
    "left_foot": (0.105, -0.095, 0.025),
    "neck": (0.0, 0.015, 1.47),
    "left_collar": (0.075, 0.01, 1.38),
    "head": (0.0, -0.035, 1.56),
    "left_shoulder": (0.175, 0.015, 1.40),
    "left_elbow": (0.435, 0.025, 1.385),
    "left_wrist": (0.68, 0.025, 1.385),
    "left_hand": (0.765, 0.025, 1.38),
}


def _canonical_rest_positions() -> np.ndarray:
    """(J, 3) world rest positions, mirrored from the left side for symmetry."""
    pos = np.zeros((NUM_JOINTS, 3))
    for name, xyz in _CANONICAL_REST_POSITIONS.items():
        pos[JOINT_INDEX[name]] = xyz
        if name.startswith("left_"):
            pos[JOINT_INDEX["right_" + name[5:]]] = (-xyz[0], xyz[1], xyz[2])
    return pos


def rest_positions_to_offsets(rest_positions: np.ndarray, parents=PARENTS) -> np.ndarray:
    """World rest positions (..., J, 3) -> parent-relative rest offsets (..., J, 3)."""
    rest_positions = np.asarray(rest_positions)
    offsets = np.zeros_like(rest_positions)
    for j, p in enumerate(parents):
        if p >= 0:
            offsets[..., j, :] = rest_positions[..., j, :] - rest_positions[..., p, :]
    return offsets


_CANONICAL_OFFSETS = rest_positions_to_offsets(_canonical_rest_positions())
_CANONICAL_OFFSETS.setflags(write=False)


def canonical_rest_offsets() -> np.ndarray:
    """(J, 3) float64 rest offsets of the canonical body, metres (a fresh copy)."""
    return _CANONICAL_OFFSETS.copy()


def leg_length(offsets: np.ndarray) -> float:
    """Mean hip-to-ankle length (thigh + shin) of both legs of (J, 3) rest offsets, metres.

    The measure of body size: stride, standing height and contact
    thresholds scale with it, and it is what a subject's root translation is scaled by.
    """
    offsets = np.asarray(offsets)
    sides = [
        np.linalg.norm(offsets[JOINT_INDEX[f"{s}_knee"]]) + np.linalg.norm(offsets[JOINT_INDEX[f"{s}_ankle"]])
        for s in ("left", "right")
    ]
    return float(np.mean(sides))


def body_scale(offsets: np.ndarray) -> float:
    """Leg length of (J, 3) rest offsets relative to the canonical body's (1.0 = canonical)."""
    return leg_length(offsets) / leg_length(_CANONICAL_OFFSETS)


def canonical_pelvis_height() -> float:
    """Height of the canonical pelvis above the floor at rest, metres."""
    return float(_CANONICAL_REST_POSITIONS["pelvis"][2])


@dataclass(frozen=True)
class Skeleton:
    """A named joint hierarchy; shards carry one so they are self-describing."""

    name: str
    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    mirror_indices: tuple[int, ...]

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def index(self, joint_name: str) -> int:
        try:
            return self.joint_names.index(joint_name)
        except ValueError:
            raise KeyError(
                f"unknown {self.name} joint {joint_name!r}; joints are: {', '.join(self.joint_names)}"
            ) from None


SMPL24 = Skeleton(SKELETON_NAME, JOINT_NAMES, PARENTS, MIRROR_INDICES)

SKELETONS: dict[str, Skeleton] = {SMPL24.name: SMPL24}


def get_skeleton(name: str) -> Skeleton:
    """Look up a skeleton by name, naming the known ones when it is unknown."""
    try:
        return SKELETONS[name]
    except KeyError:
        raise KeyError(f"unknown skeleton {name!r}; known skeletons: {', '.join(SKELETONS)}") from None
