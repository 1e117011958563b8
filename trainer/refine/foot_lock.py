"""Foot lock: planted feet pinned where they stand, by the root first and two-bone IK after,
blended in and out.

A refined stream still lets a planted foot creep a few millimetres a frame. Given which
foot is down on which frame (the refiner's contact head, or any (T, 2) contact mask), each
run of contact frames pins that foot's toe-base joint (``*_foot``, the joint foot skating
is measured on) at the run's mean floor position (xy; height is left as refined). Most of
a planted foot's creep is the root's: the estimator's root translation wanders (depth most
of all) while the legs are about right. So the root moves first, on each frame by the mean
correction of the feet being pinned there (xy), low-passed over time (Gaussian, sigma
``ROOT_SHIFT_SIGMA`` frames: a root that followed every frame's toe jitter would shake the
whole body): a slowly wandering root is pinned with the pose untouched, and the
pelvis-relative pose (what MPJPE scores) keeps the refiner's. What is left (the fast part,
and two planted feet that disagree) is solved on the legs: the correction moves
the whole foot, its orientation kept, and the hip and knee rotations are solved
analytically so the ankle lands where the moved foot needs it (the knee stays in the
leg's plane). Around each run the correction fades to nothing over ``blend`` frames, so
neither the body nor the leg snaps; the legs of frames farther than that from any contact,
and the root of frames farther than that plus the low-pass's reach (4 sigma), are returned
unchanged, bit for bit.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from datagen.kinematics import forward_kinematics, global_to_local_rotations
from datagen.rotations import matrix_to_quat_wxyz
from datagen.skeleton import JOINT_INDEX, PARENTS

# (hip, knee, ankle, toe-base) per foot, in the order of a (T, 2) contact mask: left, right.
LEGS = tuple(
    tuple(JOINT_INDEX[f"{side}_{part}"] for part in ("hip", "knee", "ankle", "foot")) for side in ("left", "right")
)
DEFAULT_BLEND_FRAMES = 4
REACH = 0.9999  # of the leg's length: a fully straight knee has no plane to bend in
# Frames; on the held-out set (docs/model-selection.md, fifth round) 2 took the acceleration
# error with foot lock from 7.89 (unsmoothed) to 7.19 mm/frame^2, skating and MPJPE unchanged.
ROOT_SHIFT_SIGMA = 2.0


def contact_runs(contact: np.ndarray) -> list[tuple[int, int]]:
    """(T,) bool -> [(start, stop)] half-open runs of True frames."""
    edges = np.diff(np.concatenate([[0], np.asarray(contact, dtype=np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def pin_offsets(toe_xy: np.ndarray, contact: np.ndarray, blend: int = DEFAULT_BLEND_FRAMES) -> np.ndarray:
    """(T, 2) toe xy, (T,) bool contact -> (T, 2) xy corrections that pin each contact run.

    Inside a run the correction moves the toe to the run's mean xy; frames more than
    ``blend`` frames from any contact get exactly zero; frames between are interpolated
    linearly (from a run's edge to zero, or from one run's edge to the next's)."""
    T = len(toe_xy)
    offsets = np.zeros((T, 2))
    known = np.zeros(T, dtype=bool)
    for start, stop in contact_runs(contact):
        offsets[start:stop] = toe_xy[start:stop].mean(axis=0) - toe_xy[start:stop]
        known[start:stop] = True
    if not known.any():
        return offsets
    near = np.convolve(known.astype(float), np.ones(2 * blend + 1), mode="same") > 0 if blend > 0 else known
    anchors = known | ~near  # contact frames carry their correction, far frames carry zero
    frames = np.arange(T)
    for axis in range(2):
        offsets[:, axis] = np.interp(frames, frames[anchors], offsets[anchors, axis])
    return offsets


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(norm, 1e-12), norm[..., 0]


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(np.sum(_unit(u)[0] * _unit(v)[0], axis=-1), -1.0, 1.0))


def two_bone_ik(
    hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, toe: np.ndarray, target: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World rotations that take a leg's ankle to ``target``: (N, 3) joint positions -> (N, 3, 3) each.

    Returns (hip_turn, knee_turn): the new global hip rotation is ``hip_turn @ G_hip`` and
    the new global knee rotation ``hip_turn @ knee_turn @ G_knee``. A target out of reach
    straightens the leg towards it."""
    thigh, shin, reach = knee - hip, ankle - knee, ankle - hip
    l_thigh, l_shin = np.linalg.norm(thigh, axis=-1), np.linalg.norm(shin, axis=-1)
    l_target = np.clip(np.linalg.norm(target - hip, axis=-1), 1e-6, REACH * (l_thigh + l_shin))
    hip_angle_now, knee_angle_now = _angle(reach, thigh), _angle(-thigh, shin)
    hip_angle = np.arccos(np.clip((l_shin**2 - l_thigh**2 - l_target**2) / (-2 * l_thigh * l_target), -1, 1))
    knee_angle = np.arccos(np.clip((l_target**2 - l_thigh**2 - l_shin**2) / (-2 * l_thigh * l_shin), -1, 1))
    # The leg's plane; a straight leg has none, so it bends towards the toes as a knee does.
    bend_axis, size = _unit(np.cross(reach, thigh))
    fallback = _unit(np.cross(reach, toe - ankle))[0]
    bend_axis = np.where((size < 1e-6)[:, None], fallback, bend_axis)
    swing_axis, size = _unit(np.cross(reach, target - hip))
    swing_axis = np.where((size < 1e-9)[:, None], bend_axis, swing_axis)
    turn = lambda axis, angle: Rotation.from_rotvec(axis * angle[:, None]).as_matrix()  # noqa: E731
    knee_turn = turn(bend_axis, knee_angle - knee_angle_now)
    hip_turn = turn(swing_axis, _angle(reach, target - hip)) @ turn(bend_axis, hip_angle - hip_angle_now)
    return hip_turn, knee_turn


def root_shift(toe_xy: np.ndarray, contacts: np.ndarray, blend: int = DEFAULT_BLEND_FRAMES) -> np.ndarray:
    """(T, 2, 2) toe xy [left, right], (T, 2) bool contacts -> (T, 2) xy the root moves by: on each
    frame the mean of the pin corrections (:func:`pin_offsets`) of the feet being pinned there,
    low-passed (``ROOT_SHIFT_SIGMA``); exactly zero beyond the low-pass's reach of them."""
    shifts = np.stack([pin_offsets(toe_xy[:, side], contacts[:, side], blend) for side in range(2)])  # (2, T, 2)
    pinned = np.any(shifts != 0.0, axis=-1)  # (2, T)
    shift = shifts.sum(axis=0) / np.maximum(pinned.sum(axis=0), 1)[:, None]
    radius = int(4.0 * ROOT_SHIFT_SIGMA + 0.5)
    reached = np.convolve(pinned.any(axis=0).astype(float), np.ones(2 * radius + 1), mode="same") > 0
    return np.where(reached[:, None], gaussian_filter1d(shift, ROOT_SHIFT_SIGMA, axis=0, mode="nearest"), 0.0)


def foot_lock(
    local_quat_wxyz: np.ndarray,
    root_translation: np.ndarray,
    offsets: np.ndarray,
    contacts: np.ndarray,
    blend: int = DEFAULT_BLEND_FRAMES,
) -> tuple[np.ndarray, np.ndarray]:
    """Pin planted feet: (T, 24, 4) local quat_wxyz, (T, 3) root, (24, 3) rest offsets, (T, 2) bool
    contacts [left, right] -> (T, 24, 4) local rotations with the hips, knees and ankles of the
    locked frames re-solved (every other joint and unlocked frames unchanged) and the (T, 3) root
    translation moved in xy near contacts (:func:`root_shift`; its height and far frames unchanged)."""
    q = np.asarray(local_quat_wxyz, dtype=np.float64)
    contacts = np.asarray(contacts, dtype=bool)
    if contacts.shape != (len(q), 2):
        raise ValueError(f"contacts must be (T, 2) = ({len(q)}, 2) [left, right], got {contacts.shape}")
    fk = forward_kinematics(q, offsets, root_translation)
    positions, rotations = fk.positions, fk.rotations.copy()
    # Moving the root moves every joint by the same xy and turns none: no second FK pass.
    root_xy = root_shift(positions[:, [leg[3] for leg in LEGS], :2], contacts, blend)
    root_translation = np.array(root_translation, dtype=np.float64, copy=True)
    root_translation[:, :2] += root_xy
    positions[..., :2] += root_xy[:, None]
    resolved = np.zeros(q.shape[:2], dtype=bool)  # (T, J): the joints whose rotations the lock re-solved
    for side, (hip, knee, ankle, toe) in enumerate(LEGS):
        shift = pin_offsets(positions[:, toe, :2], contacts[:, side], blend)
        moved = np.flatnonzero(np.any(shift != 0.0, axis=1))
        if not len(moved):
            continue
        target = positions[moved, ankle].copy()
        target[:, :2] += shift[moved]  # the foot moves rigidly: its ankle by the toe's correction
        p = positions[moved]
        hip_turn, knee_turn = two_bone_ik(p[:, hip], p[:, knee], p[:, ankle], p[:, toe], target)
        rotations[moved, hip] = hip_turn @ rotations[moved, hip]
        rotations[moved, knee] = hip_turn @ knee_turn @ rotations[moved, knee]
        # The ankle is re-solved too, keeping its global rotation: the foot turns as refined.
        resolved[np.ix_(moved, [hip, knee, ankle])] = True
    out = q.copy()  # everything else keeps its input quaternion exactly (no round trip)
    frames = np.flatnonzero(resolved.any(axis=1))
    if len(frames):
        local = matrix_to_quat_wxyz(global_to_local_rotations(rotations[frames], PARENTS))
        local = np.where((np.sum(local * q[frames], axis=-1) < 0)[..., None], -local, local)  # same hemisphere
        out[frames] = np.where(resolved[frames][..., None], local, q[frames])
    return out, root_translation
