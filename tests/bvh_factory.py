"""BVH files built for tests: a smpl24 clip written under other skeletons' joint names,
with joints removed, or damaged on purpose."""

from __future__ import annotations

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.motion.bvh import format_bvh
from datagen.motion.retarget import Y_UP_TO_Z_UP
from datagen.shards.example import example_motion
from datagen.skeleton import JOINT_NAMES, PARENTS, canonical_rest_offsets

MIXAMO_NAMES = {
    "pelvis": "mixamorig:Hips", "spine1": "mixamorig:Spine", "spine2": "mixamorig:Spine1",
    "spine3": "mixamorig:Spine2", "neck": "mixamorig:Neck", "head": "mixamorig:Head",
    "left_hip": "mixamorig:LeftUpLeg", "left_knee": "mixamorig:LeftLeg", "left_ankle": "mixamorig:LeftFoot",
    "left_foot": "mixamorig:LeftToeBase", "left_collar": "mixamorig:LeftShoulder",
    "left_shoulder": "mixamorig:LeftArm", "left_elbow": "mixamorig:LeftForeArm",
    "left_wrist": "mixamorig:LeftHand", "left_hand": "mixamorig:LeftHandMiddle1",
}  # fmt: skip
MIXAMO_NAMES.update(
    {"right_" + k[5:]: v.replace("Left", "Right") for k, v in list(MIXAMO_NAMES.items()) if k.startswith("left_")}
)
DAZ_NAMES = {
    "pelvis": "hip", "spine1": "abdomen", "spine2": "abdomen2", "spine3": "chest", "neck": "neck",
    "head": "head", "left_hip": "lThigh", "left_knee": "lShin", "left_ankle": "lFoot", "left_foot": "lToe",
    "left_collar": "lCollar", "left_shoulder": "lShldr", "left_elbow": "lForeArm", "left_wrist": "lHand",
    "left_hand": "lMid1",
}  # fmt: skip
DAZ_NAMES.update({"right_" + k[5:]: "r" + v[1:] for k, v in list(DAZ_NAMES.items()) if k.startswith("left_")})


def walk_clip(num_frames: int = 60, fps: float = 30.0, seed: int = 3):
    """(rotations (T, J, 4), root (T, 3), offsets (J, 3)) of an analytic walk on the canonical body."""
    motion = example_motion(num_frames, fps, np.random.default_rng(seed))
    return motion.rotations_quat_wxyz, motion.root_translation, canonical_rest_offsets()


def bvh_text_for_skeleton(
    rotations, root, offsets, fps, names: dict[str, str], keep: tuple[str, ...] | None = None, unit_scale: float = 1.0
) -> tuple[str, np.ndarray]:
    """Write a smpl24 clip as BVH with renamed joints, optionally keeping only ``keep``.

    A removed joint's children hang from its nearest kept ancestor. Removed joints are
    first frozen at their rest orientation, so the file's kept joints are exactly where
    ``forward_kinematics`` of the returned rotations puts them.

    Returns (bvh_text, the rotations actually written (T, J, 4)).
    """
    keep = keep or JOINT_NAMES
    kept = [j for j, n in enumerate(JOINT_NAMES) if n in keep]
    rotations = np.array(rotations, copy=True)
    rotations[:, [j for j in range(24) if j not in kept]] = [1.0, 0.0, 0.0, 0.0]
    fk = forward_kinematics(rotations, offsets, root)
    rest = forward_kinematics(np.tile([1.0, 0, 0, 0], (1, 24, 1)), offsets, np.zeros((1, 3))).positions[0]

    def kept_parent(j):
        p = PARENTS[j]
        while p >= 0 and JOINT_NAMES[p] not in keep:
            p = PARENTS[p]
        return p

    new_parents = tuple(kept.index(kept_parent(j)) if kept_parent(j) >= 0 else -1 for j in kept)
    to_file = Y_UP_TO_Z_UP.T
    G = to_file @ fk.rotations[:, kept] @ to_file.T  # (T, K, 3, 3) global, file axes
    local = np.empty_like(G)
    for k, p in enumerate(new_parents):
        local[:, k] = G[:, k] if p < 0 else np.swapaxes(G[:, p], -1, -2) @ G[:, k]
    new_offsets = np.array([rest[j] - (rest[kept[p]] if p >= 0 else rest[j]) for j, p in zip(kept, new_parents)])
    new_offsets = unit_scale * new_offsets @ to_file.T
    end_sites = {k: np.array([0.0, 0.05 * unit_scale, 0.0]) for k in range(len(kept)) if k not in new_parents}
    text = format_bvh(
        tuple(names.get(JOINT_NAMES[j], JOINT_NAMES[j]) for j in kept),
        new_parents,
        new_offsets,
        end_sites,
        local,
        unit_scale * root @ to_file.T,
        1.0 / fps,
    )
    return text, rotations
