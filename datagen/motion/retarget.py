"""Retargeting a BVH performance onto smpl24 by global bone directions.

Copying local Euler angles between skeletons goes wrong whenever their rest poses
differ (CMU's rest pose is not a T-pose; its joints' local frames are not smpl24's).
Instead, for every smpl24 joint j with a *primary* bone (j -> its main child):

    G_j(t) = S(Δ_j(t) · Y · a_j  ->  b_j(t)) · Δ_j(t) · Y

- ``b_j(t)``: the direction of the corresponding source bone at frame t (from the
  source's joint positions), so retargeted bones point exactly where the source's do;
- ``Δ_j(t) = R_src(t) · R_src(ref)^-1``: how the driving source joint has turned, in
  the world, since the *reference pose* (a pose that matches the smpl24 T-pose: the
  file's rest pose, or CMU's added T-pose frame 0). It carries the twist about the bone;
- ``a_j``: the smpl24 rest direction of the bone; ``Y`` the reference pose's heading;
- ``S(u -> v)``: the smallest rotation taking u onto v (swing).

The pelvis's primary "bone" is the hip line (right hip -> left hip). Leaves (head,
feet, hands) take ``Δ · Y`` alone. Local rotations are then G_parent^T · G_j.

Fallbacks when the source lacks a joint: a missing spine or neck joint gets a position
interpolated along the chain between its mapped neighbours (at the canonical body's
proportions) and its neighbours' turning; a missing toe, hand or collar keeps its rest
orientation relative to its parent. Missing core joints (``CORE_JOINTS``) are an error.

Rest offsets of the result: primary bones keep the canonical T-pose direction at the
source's bone length (so the rotations transfer to any smpl24 body); other bones
(pelvis -> hips, spine3 -> collars, ...) take the source's own geometry in the parent's
frame. A bone of (almost) zero length in the source (two joints at one place) takes the
canonical bone scaled to the performer's legs instead.

A file that is smpl24 itself (smpl24's joint names and tree, as ``datagen.motion.bvh_export``
writes it) skips all of this: its local rotations are smpl24's, so they are read as they are,
twist included, on the file's own offsets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.kinematics import forward_kinematics, global_to_local_rotations
from datagen.motion.bvh import BvhMotion
from datagen.motion.bvh_mapping import CORE_JOINTS, BvhMapping
from datagen.motion.resample import resample_motion
from datagen.rotations import (
    axis_angle_to_matrix,
    matrix_about_z,
    matrix_to_quat_wxyz,
    swing_matrix,
)
from datagen.skeleton import (
    JOINT_INDEX,
    JOINT_NAMES,
    NUM_JOINTS,
    PARENTS,
    body_scale,
    canonical_rest_offsets,
    rest_positions_to_offsets,
)

# Each smpl24 joint's main child: its bone's direction is matched exactly.
PRIMARY_CHILD = {
    "spine1": "spine2", "spine2": "spine3", "spine3": "neck", "neck": "head",
    "left_hip": "left_knee", "left_knee": "left_ankle", "left_ankle": "left_foot",
    "right_hip": "right_knee", "right_knee": "right_ankle", "right_ankle": "right_foot",
    "left_collar": "left_shoulder", "left_shoulder": "left_elbow", "left_elbow": "left_wrist",
    "left_wrist": "left_hand",
    "right_collar": "right_shoulder", "right_shoulder": "right_elbow", "right_elbow": "right_wrist",
    "right_wrist": "right_hand",
}  # fmt: skip
# Joints whose source may be missing and are interpolated along this chain.
CHAIN = ("pelvis", "spine1", "spine2", "spine3", "neck", "head")

# Shorter source bones have no usable direction (CMU places several joints at one spot).
MIN_BONE_LENGTH = 0.01

# Y up (x, y, z) -> Z up (x, -z, y): +90 degrees about X; a Y-up performer facing +Z faces -Y.
Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


class RetargetError(ValueError):
    """The source skeleton cannot be mapped onto smpl24; the message says what is missing."""


@dataclass(frozen=True)
class RetargetResult:
    """smpl24 motion: rotations (T, J, 4) quat_wxyz, root translation (T, 3) m, offsets (J, 3) m."""

    rotations_quat_wxyz: np.ndarray
    root_translation: np.ndarray
    offsets: np.ndarray
    fps: float
    source_fps: float
    scale: float
    bone_direction_error_deg: float  # mean over mapped bones and source frames
    fallbacks: dict[str, str]  # smpl24 joint -> how it was filled in


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _infer_scale(reference_positions: np.ndarray, resolved: dict[str, int | None]) -> float:
    """Metres per file unit from the head-to-ankle height of the reference pose."""
    head = reference_positions[resolved["head"]]
    ankles = reference_positions[[resolved["left_ankle"], resolved["right_ankle"]]].mean(0)
    height_units = np.linalg.norm(head - ankles)
    canonical = 1.56 - 0.08  # head joint above the ankles on the 1.75 m canonical body
    candidates = (1.0, 0.01, 0.001, 0.0254, 0.056444)
    return min(candidates, key=lambda s: abs(np.log(height_units * s / canonical)))


def retarget_bvh(
    bvh: BvhMotion,
    mapping: BvhMapping,
    target_fps: float = 30.0,
    source_fps: float | None = None,
    scale: float | None = None,
    up: str | None = None,
    ground: bool = True,
) -> RetargetResult:
    """Retarget a parsed BVH onto smpl24 (see the module docstring).

    Args:
        source_fps: the capture rate when the header's Frame Time is wrong (CMU's 60 fps
            subjects say 120); default 1 / Frame Time.
        scale, up: override the mapping's metres per unit and up axis.
        ground: shift the clip so its lowest foot touches the floor (off: keep the file's heights).
    """
    resolved = mapping.resolve(bvh.joint_names)
    missing_core = [j for j in CORE_JOINTS if resolved[j] is None]
    if missing_core:
        raise RetargetError(
            f"{bvh.path}: cannot map core smpl24 joints {', '.join(missing_core)} with the "
            f"{mapping.name!r} mapping; the file's joints are: {', '.join(bvh.joint_names)}"
        )
    up = up or mapping.up
    axes = Y_UP_TO_Z_UP if up == "y" else np.eye(3)
    source_fps = float(source_fps or 1.0 / bvh.frame_time)
    if _is_smpl24_tree(bvh):
        return _smpl24_as_written(bvh, axes, scale or mapping.scale, source_fps, target_fps, ground)

    # -- source joints in Z-up world, file units (scale applied below) ---------------------
    glob_r, glob_p = bvh.global_transforms()  # (F, S, 3, 3), (F, S, 3)
    if mapping.reference == "first-frame":
        ref_r, ref_p = glob_r[0], glob_p[0]
    else:  # the rest pose: every rotation channel zero, root at the origin
        rest = BvhMotion(bvh.path, bvh.joints, bvh.frame_time, np.zeros((1, bvh.channel_values.shape[1])))
        ref_r, ref_p = (x[0] for x in rest.global_transforms())
    first = 1 if mapping.drop_first_frame else 0
    # Leading frames with every channel exactly zero are calibration frames, not motion
    # (some CMU files have one after the T-pose, with the root at the origin).
    while first < bvh.num_frames - 1 and not bvh.channel_values[first].any():
        first += 1
    glob_r, glob_p = glob_r[first:], glob_p[first:]
    if glob_r.shape[0] < 1:
        raise RetargetError(f"{bvh.path}: no frames left after dropping the calibration frame")
    # The reference pose is processed as one extra frame at the end.
    glob_r = np.concatenate([glob_r, ref_r[None]])
    glob_p = np.concatenate([glob_p, ref_p[None]])
    glob_r = axes @ glob_r @ axes.T
    glob_p = glob_p @ axes.T
    scale = scale or mapping.scale or _infer_scale(glob_p[-1], resolved)
    glob_p = glob_p * scale
    F = glob_r.shape[0]  # frames + reference

    # -- smpl24 joint positions and turning (Δ) from the source ---------------------------
    src_parents = bvh.parents
    positions = np.full((F, NUM_JOINTS, 3), np.nan)
    delta = np.empty((F, NUM_JOINTS, 3, 3))
    twist_source: dict[int, int] = {}
    fallbacks: dict[str, str] = {}
    for j, name in enumerate(JOINT_NAMES):
        s = resolved[name]
        if s is None:
            continue
        positions[:, j] = glob_p[:, s]
        child = PRIMARY_CHILD.get(name)
        tw = s
        if child is not None and resolved[child] is not None:
            # The joint that turns this bone: the source parent of the child's joint.
            tw = src_parents[resolved[child]] if src_parents[resolved[child]] >= 0 else s
        twist_source[j] = tw
    for j, s in twist_source.items():
        delta[:, j] = glob_r[:, s] @ glob_r[-1, s].T

    _fill_chain(positions, delta, twist_source, resolved, fallbacks)

    # -- global rotations, parents first -------------------------------------------------
    canonical = canonical_rest_offsets()
    heading = _reference_heading(positions[-1])
    Y = matrix_about_z(heading)
    G = np.empty((F, NUM_JOINTS, 3, 3))
    roll = {}  # limb root -> (F, 3, 3) twist of the whole limb in the reference pose
    for j, name in enumerate(JOINT_NAMES):
        p = PARENTS[j]
        if not _has(positions, j) or j not in twist_source:
            G[:, j] = G[:, p]  # keeps its rest orientation relative to its parent
            fallbacks.setdefault(name, "rest orientation relative to its parent")
            continue
        base = delta[:, j] @ Y
        limb = LIMB_OF.get(name)
        if limb is not None:
            if limb not in roll:
                roll[limb] = _limb_roll(limb, delta, Y, positions, canonical)
            base = base @ roll[limb]
        if name == "pelvis":
            a = canonical[JOINT_INDEX["left_hip"]] - canonical[JOINT_INDEX["right_hip"]]
            b = positions[:, JOINT_INDEX["left_hip"]] - positions[:, JOINT_INDEX["right_hip"]]
        elif name in PRIMARY_CHILD and _has(positions, JOINT_INDEX[PRIMARY_CHILD[name]]):
            c = JOINT_INDEX[PRIMARY_CHILD[name]]
            a = canonical[c]
            b = positions[:, c] - positions[:, j]
        else:  # a leaf, or its child is missing: the source joint's own turning
            G[:, j] = base
            continue
        G[:, j] = swing_matrix(base @ a, b) @ base

    # -- offsets from the reference pose ---------------------------------------------------
    offsets = _offsets(positions[-1], G[-1], canonical)

    local, positions = global_to_local_rotations(G[:-1]), positions[:-1]  # the reference frame dropped
    rotations = matrix_to_quat_wxyz(local)
    root = positions[:, 0].copy()

    error = _bone_direction_error(rotations, offsets, root, positions, resolved)
    rotations, root = resample_motion(rotations, root, source_fps, target_fps)
    if ground:
        root = ground_root(rotations, offsets, root)
    return RetargetResult(rotations, root, offsets, float(target_fps), source_fps, float(scale), error, fallbacks)


def _is_smpl24_tree(bvh: BvhMotion) -> bool:
    """Whether the file's joints are smpl24's, each under smpl24's parent (in any order in the file)."""
    names = bvh.joint_names
    if sorted(names) != sorted(JOINT_NAMES):
        return False
    parent_of = {name: (names[p] if p >= 0 else None) for name, p in zip(names, bvh.parents)}
    return all(parent_of[name] == (JOINT_NAMES[p] if p >= 0 else None) for name, p in zip(JOINT_NAMES, PARENTS))


def _smpl24_as_written(bvh: BvhMotion, axes, scale, source_fps: float, target_fps: float, ground: bool):
    """A file that is smpl24 itself (its joints and tree, as ``datagen.motion.bvh_export`` writes it): its
    local rotations are smpl24's in the file's axes, so they are taken as they are, twist and all (the
    bone-direction path would rebuild each bone's twist from its source joint's turning, which is
    approximate), and the offsets are the file's own."""
    order = [bvh.joint_names.index(name) for name in JOINT_NAMES]  # file joint of each smpl24 joint
    local, translations = bvh.local_transforms()  # (F, S, 3, 3), (F, S, 3) file axes and units
    rest = BvhMotion(bvh.path, bvh.joints, bvh.frame_time, np.zeros((1, bvh.channel_values.shape[1])))
    rest_positions = rest.global_transforms()[1][0][order] @ axes.T
    scale = scale or _infer_scale(rest_positions, {name: j for j, name in enumerate(JOINT_NAMES)})
    rotations = matrix_to_quat_wxyz(axes @ local[:, order] @ axes.T)
    offsets = np.array([bvh.joints[s].offset for s in order]) @ axes.T * scale
    offsets[0] = 0.0  # the root's place is its position channels
    root = translations[:, order[0]] @ axes.T * scale
    rotations, root = resample_motion(rotations, root, source_fps, target_fps)
    if ground:
        root = ground_root(rotations, offsets, root)
    return RetargetResult(rotations, root, offsets, float(target_fps), source_fps, float(scale), 0.0, {})


# Limbs whose hinge (elbow, knee) fixes how the whole limb was rolled in the reference pose.
LIMBS = {
    "left_arm": ("left_shoulder", "left_elbow", "left_wrist", "left_hand"),
    "right_arm": ("right_shoulder", "right_elbow", "right_wrist", "right_hand"),
    "left_leg": ("left_hip", "left_knee", "left_ankle", "left_foot"),
    "right_leg": ("right_hip", "right_knee", "right_ankle", "right_foot"),
}
LIMB_OF = {joint: limb for limb, joints in LIMBS.items() for joint in joints}
# The direction a bent hinge moves its distal bone, at rest: forearms forward, shins back.
HINGE_BEND = {
    "left_arm": (0.0, -1.0, 0.0),
    "right_arm": (0.0, -1.0, 0.0),
    "left_leg": (0.0, 1.0, 0.0),
    "right_leg": (0.0, 1.0, 0.0),
}


def _limb_roll(limb: str, delta, Y, positions, canonical) -> np.ndarray:
    """A constant roll of a limb about its rest axis, fixing the reference pose's roll.

    A reference pose fixes bone directions but not how each limb is rolled about its own
    axis (a T-pose with palms down or forward looks alike). The hinge tells: wherever the
    elbow or knee is clearly bent, the distal bone must swing the way the hinge allows
    (forearm forward, shin back, in the limb root's rest frame). The roll angle that
    achieves this is averaged over the bent frames (weighted by the bend) and applied to
    the whole limb. No clearly bent frame: no roll. Returns (3, 3), broadcast over frames.
    """
    root, hinge, distal = (JOINT_INDEX[n] for n in LIMBS[limb][:3])
    if not (_has(positions, root) and _has(positions, hinge) and _has(positions, distal)):
        return np.eye(3)
    axis = _normalize(canonical[hinge])  # the limb's rest direction
    base = delta[:, root] @ Y
    frame = swing_matrix(base @ axis, positions[:, hinge] - positions[:, root]) @ base  # (F, 3, 3)
    distal_local = np.einsum("fba,fb->fa", frame, _normalize(positions[:, distal] - positions[:, hinge]))
    perpendicular = distal_local - np.outer(distal_local @ axis, axis)  # (F, 3)
    bend = np.linalg.norm(perpendicular, axis=-1)  # sin of the hinge angle
    weight = np.clip((bend - np.sin(np.radians(20))) / (np.sin(np.radians(45)) - np.sin(np.radians(20))), 0, 1)
    if weight.sum() < 1.0:
        return np.eye(3)
    expected = np.asarray(HINGE_BEND[limb])
    expected = _normalize(expected - (expected @ axis) * axis)
    # Signed angle from the expected bend direction to the observed one, about the axis.
    angle = np.arctan2(np.cross(expected, perpendicular) @ axis, perpendicular @ expected)
    mean = np.arctan2(np.sum(weight * np.sin(angle)), np.sum(weight * np.cos(angle)))
    return axis_angle_to_matrix(axis * mean)


def _has(positions: np.ndarray, j: int) -> bool:
    return bool(np.isfinite(positions[0, j, 0]))


def _fill_chain(positions, delta, twist_source, resolved, fallbacks) -> None:
    """Interpolate missing spine/neck joints between their mapped chain neighbours."""
    canonical_height = np.cumsum([0.0] + [np.linalg.norm(canonical_rest_offsets()[JOINT_INDEX[n]]) for n in CHAIN[1:]])
    chain = [JOINT_INDEX[n] for n in CHAIN]
    for k, j in enumerate(chain):
        if resolved[JOINT_NAMES[j]] is not None:
            continue
        lo = max(i for i in range(k) if resolved[CHAIN[i]] is not None)
        hi = min(i for i in range(k + 1, len(chain)) if resolved[CHAIN[i]] is not None)
        f = (canonical_height[k] - canonical_height[lo]) / (canonical_height[hi] - canonical_height[lo])
        positions[:, j] = (1 - f) * positions[:, chain[lo]] + f * positions[:, chain[hi]]
        # Turning: the nearer neighbour's (a share of the spine's bend goes to each joint).
        near = chain[lo] if f < 0.5 else chain[hi]
        delta[:, j] = delta[:, near]
        twist_source[j] = twist_source[near]
        fallbacks[JOINT_NAMES[j]] = f"interpolated between {CHAIN[lo]} and {CHAIN[hi]} (f={f:.2f})"


def _reference_heading(ref_positions: np.ndarray) -> float:
    """Yaw of the reference pose's hip line (0 when the performer faces -Y)."""
    hips = ref_positions[JOINT_INDEX["left_hip"]] - ref_positions[JOINT_INDEX["right_hip"]]
    return float(np.arctan2(hips[1], hips[0]))


def _offsets(ref_positions: np.ndarray, ref_global: np.ndarray, canonical: np.ndarray) -> np.ndarray:
    """(J, 3) rest offsets: canonical directions for primary bones, source geometry otherwise."""
    scale = body_scale(rest_positions_to_offsets(ref_positions))
    primary_children = {JOINT_INDEX[c] for c in PRIMARY_CHILD.values()}
    offsets = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        p = PARENTS[j]
        fallback = canonical[j] * scale
        if not (np.isfinite(ref_positions[j, 0]) and np.isfinite(ref_positions[p, 0])):
            offsets[j] = fallback
            continue
        vector = ref_positions[j] - ref_positions[p]
        length = np.linalg.norm(vector)
        if length < MIN_BONE_LENGTH:
            offsets[j] = fallback
        elif j in primary_children:
            offsets[j] = _normalize(canonical[j]) * length
        else:
            offsets[j] = ref_global[p].T @ vector
    return offsets


def _bone_direction_error(rotations, offsets, root, source_positions, resolved) -> float:
    """Mean angle (degrees) between retargeted and source bones, over bones mapped at both ends."""
    fk = forward_kinematics(rotations, offsets, root).positions
    angles = []
    for j in range(1, NUM_JOINTS):
        p = PARENTS[j]
        if resolved[JOINT_NAMES[j]] is None or resolved[JOINT_NAMES[p]] is None:
            continue
        src = source_positions[:, j] - source_positions[:, p]
        if np.linalg.norm(src, axis=-1).min() < 1e-6:
            continue  # a zero-length source bone has no direction
        dst = fk[:, j] - fk[:, p]
        cos = np.sum(_normalize(src) * _normalize(dst), axis=-1)
        angles.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return float(np.mean(angles)) if angles else 0.0


def ground_root(rotations, offsets, root) -> np.ndarray:
    """Shift the clip vertically so its lowest foot touches the floor (z = 0).

    Toe bases are taken to touch the floor at 2.5 cm above it (the canonical body's rest
    height, scaled to the performer's legs). Ankles, whose height above the sole varies
    more between skeletons, are only kept at least 3 cm (scaled) above the floor.
    """
    fk = forward_kinematics(rotations, offsets, root).positions
    scale = body_scale(offsets)
    toes = fk[:, [JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]], 2]
    ankles = fk[:, [JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"]], 2]
    lowest = min(float(toes.min()) - 0.025 * scale, float(ankles.min()) - 0.03 * scale)
    grounded = root.copy()
    grounded[:, 2] -= lowest
    return grounded
