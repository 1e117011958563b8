"""smpl24 on Anny's 104-bone rig: which Anny bones each smpl24 joint moves, and the T-pose.

Every Anny bone is owned by one smpl24 joint (``OWNER``) and turns rigidly with that
joint's global rotation; bones between two smpl24 joints (twist bones, the five spine
bones, the three neck bones) share their owner's rotation, so the chain bends only where
smpl24 does. Each smpl24 joint sits at a point that is rigid with a bone of its parent
joint (``JOINT_POINTS``: a bone head, or the mean of several: the toe base is the mean of
the five toe heads, the hand joint the mean of the four knuckles), which makes the posed
smpl24 joints exactly the points of the posed Anny body, with no fitting.

smpl24's rest pose is a T-pose; Anny's an A-pose. ``TPose`` holds, per Anny bone, the
rotation ``C_b`` (world axes) that turns the A-pose into the T-pose: arms straight out
along +-X with the palms down, legs straight down, feet flat, the rest unchanged. A pose
with smpl24 global rotations ``G_j`` turns Anny bone ``b`` by ``G_own(b) @ F_b @ C_b``, with
``F_b`` the finger curl of :mod:`datagen.scene.body.hands` (identity off the fingers), and
bone heads follow their parents (Anny's ``world-orient`` kinematics).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from datagen.rotations import axis_angle_to_matrix, swing_matrix
from datagen.scene.body.anny_model import AnnyRest
from datagen.skeleton import JOINT_INDEX, JOINT_NAMES, rest_positions_to_offsets

SIDES = (("left", "L", 1.0), ("right", "R", -1.0))  # smpl24 side, Anny suffix, sign of x
FINGERS = ("finger1", "finger2", "finger3", "finger4", "finger5")  # thumb .. little finger
TOES = ("toe1", "toe2", "toe3", "toe4", "toe5")


def _owners() -> dict[str, str]:
    """Anny bone -> the smpl24 joint that turns it."""
    owner = {"root": "pelvis", "spine05": "pelvis", "spine04": "pelvis", "spine03": "spine1", "spine02": "spine2"}
    owner |= {"spine01": "spine3", "neck01": "neck", "neck02": "neck", "neck03": "neck"}
    owner |= {"head": "head", "eye.L": "head", "eye.R": "head"}
    for side, s, _ in SIDES:
        owner |= {f"pelvis.{s}": "pelvis", f"upperleg01.{s}": f"{side}_hip", f"upperleg02.{s}": f"{side}_hip"}
        owner |= {f"lowerleg01.{s}": f"{side}_knee", f"lowerleg02.{s}": f"{side}_knee", f"foot.{s}": f"{side}_ankle"}
        owner |= {f"{toe}-{k}.{s}": f"{side}_foot" for toe in TOES for k in (1, 2, 3)}
        owner |= {f"clavicle.{s}": f"{side}_collar", f"shoulder01.{s}": f"{side}_collar"}
        owner |= {f"upperarm01.{s}": f"{side}_shoulder", f"upperarm02.{s}": f"{side}_shoulder"}
        owner |= {f"lowerarm01.{s}": f"{side}_elbow", f"lowerarm02.{s}": f"{side}_elbow", f"wrist.{s}": f"{side}_wrist"}
        owner |= {f"metacarpal{k}.{s}": f"{side}_wrist" for k in (1, 2, 3, 4)}
        owner |= {f"{finger}-{k}.{s}": f"{side}_hand" for finger in FINGERS for k in (1, 2, 3)}
    return owner


def _joint_points() -> dict[str, tuple[str, ...]]:
    """smpl24 joint -> the Anny bone heads whose mean is its position."""
    points = {"pelvis": ("root",), "spine1": ("spine03",), "spine2": ("spine02",), "spine3": ("spine01",)}
    points |= {"neck": ("neck01",), "head": ("head",)}
    for side, s, _ in SIDES:
        points |= {f"{side}_hip": (f"upperleg01.{s}",), f"{side}_knee": (f"lowerleg01.{s}",)}
        points |= {f"{side}_ankle": (f"foot.{s}",), f"{side}_foot": tuple(f"{t}-1.{s}" for t in TOES)}
        points |= {f"{side}_collar": (f"clavicle.{s}",), f"{side}_shoulder": (f"upperarm01.{s}",)}
        points |= {f"{side}_elbow": (f"lowerarm01.{s}",), f"{side}_wrist": (f"wrist.{s}",)}
        points |= {f"{side}_hand": tuple(f"{f}-1.{s}" for f in FINGERS[1:])}
    return points


OWNER = _owners()
JOINT_POINTS = _joint_points()


def posed_bone_heads(rest: AnnyRest, bone_rotations: np.ndarray, root_head: np.ndarray) -> np.ndarray:
    """(..., B, 3) posed bone heads: each head follows its parent's rotation about the parent's head.

    Args:
        bone_rotations: (..., B, 3, 3) each bone's rotation from its rest frame, world axes.
        root_head: (..., 3) the root bone's head.
    """
    heads = np.empty(bone_rotations.shape[:-2] + (3,))
    heads[..., 0, :] = root_head  # every parent precedes its children (checked by anny_rest)
    for b in range(1, rest.num_bones):
        p = rest.bone_parents[b]
        heads[..., b, :] = heads[..., p, :] + bone_rotations[..., p, :, :] @ (rest.bone_heads[b] - rest.bone_heads[p])
    return heads


@dataclass(frozen=True, eq=False)
class AnnyRig:
    """One subject's smpl24 <-> Anny mapping, B Anny bones.

    Attributes:
        rest: the subject's Anny rest body (A-pose).
        owner: (B,) smpl24 joint index that turns each Anny bone.
        tpose: (B, 3, 3) ``C_b``, the rotation of each bone from the A-pose to the T-pose.
        tpose_heads: (B, 3) bone heads in the T-pose (soles on z = 0).
        joint_positions: (24, 3) smpl24 joints in the T-pose.
        offsets: (24, 3) the subject's smpl24 rest offsets (``offsets[0] == 0``).
        stature_m: the T-pose's standing height, sole (z = 0) to the top of the scalp.

    Every array is read-only: a rig is built once per subject and shared by its tasks.
    """

    rest: AnnyRest
    owner: np.ndarray
    tpose: np.ndarray
    tpose_heads: np.ndarray
    joint_positions: np.ndarray
    offsets: np.ndarray
    stature_m: float

    def bone_rotations(self, joint_globals: np.ndarray, finger_curls: np.ndarray | None = None) -> np.ndarray:
        """(..., B, 3, 3) Anny bone rotations from (..., 24, 3, 3) smpl24 global rotations.

        ``finger_curls``: (..., B, 3, 3) extra rotation of each bone in the T-pose's axes
        (identity for every bone but the fingers'), from :mod:`datagen.scene.body.hands`.
        """
        owned = joint_globals[..., self.owner, :, :]
        if finger_curls is not None:
            owned = owned @ finger_curls
        return owned @ self.tpose

    def root_head(self, root_translation: np.ndarray) -> np.ndarray:
        """(..., 3) Anny's root head for smpl24 pelvis positions: the same point."""
        return np.asarray(root_translation, dtype=np.float64)

    def joints_from_heads(self, heads: np.ndarray) -> np.ndarray:
        """(..., 24, 3) smpl24 joint positions from posed Anny bone heads (..., B, 3)."""
        names = self.rest.bone_names
        return np.stack(
            [heads[..., [names.index(b) for b in JOINT_POINTS[j]], :].mean(axis=-2) for j in JOINT_NAMES], -2
        )


def tpose_rotations(rest: AnnyRest) -> np.ndarray:
    """(B, 3, 3) ``C_b`` for every Anny bone (see the module docstring)."""
    head = {n: rest.bone_heads[i] for i, n in enumerate(rest.bone_names)}
    C = np.tile(np.eye(3), (rest.num_bones, 1, 1))

    def set_owned(joint: str, rotation: np.ndarray) -> None:
        for i, n in enumerate(rest.bone_names):
            if OWNER[n] == joint:
                C[i] = rotation

    down = np.array([0.0, 0.0, -1.0])
    for side, s, sx in SIDES:
        out = np.array([sx, 0.0, 0.0])
        # Legs straight down; the foot keeps its A-pose orientation (flat on the floor).
        thigh = swing_matrix(head[f"lowerleg01.{s}"] - head[f"upperleg01.{s}"], down)
        shin = swing_matrix(thigh @ (head[f"foot.{s}"] - head[f"lowerleg01.{s}"]), down) @ thigh
        set_owned(f"{side}_hip", thigh)
        set_owned(f"{side}_knee", shin)
        # Arms straight out along +-X, the hand in line with the forearm, palm down.
        upper = swing_matrix(head[f"lowerarm01.{s}"] - head[f"upperarm01.{s}"], out)
        fore = swing_matrix(upper @ (head[f"wrist.{s}"] - head[f"lowerarm01.{s}"]), out) @ upper
        knuckles = np.mean([head[f"{f}-1.{s}"] for f in FINGERS[1:]], axis=0)
        hand = swing_matrix(fore @ (knuckles - head[f"wrist.{s}"]), out) @ fore
        # Back of the hand: index knuckle x little knuckle (times the side's sign) points up when palm down.
        back = sx * np.cross(
            hand @ (head[f"finger2-1.{s}"] - head[f"wrist.{s}"]), hand @ (head[f"finger5-1.{s}"] - head[f"wrist.{s}"])
        )
        twist = axis_angle_to_matrix(np.array([np.arctan2(back[1], back[2]), 0.0, 0.0]))  # back's (y, z) onto +Z
        set_owned(f"{side}_shoulder", upper)
        set_owned(f"{side}_elbow", twist @ fore)
        set_owned(f"{side}_wrist", twist @ hand)
        set_owned(f"{side}_hand", twist @ hand)
    return C


def skinned_vertices(rest: AnnyRest, bone_rotations: np.ndarray, root_head: np.ndarray) -> np.ndarray:
    """(..., V, 3) linear blend skinning of the rest vertices: each bone turns its vertices about its head.

    Args:
        bone_rotations: (..., B, 3, 3) bone rotations from the rest frames, world axes.
        root_head: (..., 3) the posed root head.
    """
    heads = posed_bone_heads(rest, bone_rotations, root_head)
    out = np.zeros(bone_rotations.shape[:-3] + rest.vertices.shape)
    for k in range(rest.weight_bones.shape[1]):
        b, w = rest.weight_bones[:, k], rest.weights[:, k]
        moved = np.einsum("...vij,vj->...vi", bone_rotations[..., b, :, :], rest.vertices - rest.bone_heads[b])
        out += w[:, None] * (moved + heads[..., b, :])
    return out


def build_anny_rig(rest: AnnyRest) -> AnnyRig:
    """The smpl24 mapping of one Anny rest body, moved so its T-pose stands on the floor (soles at z = 0)."""
    missing = sorted(set(rest.bone_names) - set(OWNER))
    if missing:
        raise ValueError(f"Anny bones without a smpl24 owner: {missing}")
    owner = np.array([JOINT_INDEX[OWNER[n]] for n in rest.bone_names])
    C = tpose_rotations(rest)
    # Straightening the legs lowers the feet a few millimetres: lift the whole body back onto the floor.
    tpose_z = skinned_vertices(rest, C, rest.bone_heads[0])[:, 2]
    lift = np.array([0.0, 0.0, -tpose_z.min()])
    rest = replace(rest, vertices=rest.vertices + lift, bone_heads=rest.bone_heads + lift, offset=rest.offset + lift)
    heads = posed_bone_heads(rest, C, rest.bone_heads[0])
    rig = AnnyRig(rest, owner, C, heads, np.zeros((24, 3)), np.zeros((24, 3)), float(np.ptp(tpose_z)))
    joints = rig.joints_from_heads(heads)
    rig = replace(rig, joint_positions=joints, offsets=rest_positions_to_offsets(joints))
    for array in (rest.vertices, rest.bone_heads, rest.offset, owner, C, heads, rig.joint_positions, rig.offsets):
        array.setflags(write=False)
    return rig
