"""Putting a library clip on a task's subject: scaled root path, re-grounded, feet kept planted.

Rotations carry over unchanged (smpl24 clips share the T-pose), but a longer or shorter
body covers more or less ground per stride: the root translation is scaled by the ratio
of the subject's leg length to the source's, the clip is re-grounded, and wherever the
source had a foot in contact (``datagen.metrics.foot_contacts``) that foot is locked
where it was planted, by a small hip/knee two-bone IK correction blended in and out
over a few frames. The ankle keeps its world orientation, so the foot stays flat.
"""

from __future__ import annotations

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.metrics import foot_contacts
from datagen.motion.procedural.limb_ik import solve_two_bone
from datagen.motion.retarget import ground_root
from datagen.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from datagen.skeleton import JOINT_INDEX, PARENTS, leg_length

BLEND_FRAMES = 3  # frames over which a foot lock fades in and out


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of each run of True in a (T,) bool array."""
    padded = np.concatenate([[False], flags, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(int)))
    return list(zip(edges[::2], edges[1::2]))


def lock_weights(contact: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """(T,) weight of the foot lock (1 inside contacts, fading over BLEND_FRAMES outside) and the runs."""
    T = len(contact)
    weight = np.zeros(T)
    runs = _runs(contact)
    for a, b in runs:
        weight[a:b] = 1.0
        for k in range(1, BLEND_FRAMES + 1):
            fade = 1.0 - k / (BLEND_FRAMES + 1)
            if a - k >= 0:
                weight[a - k] = max(weight[a - k], fade)
            if b - 1 + k < T:
                weight[b - 1 + k] = max(weight[b - 1 + k], fade)
    return weight, runs


def motion_on_subject(
    rotations_quat_wxyz: np.ndarray,
    root_translation: np.ndarray,
    source_offsets: np.ndarray,
    subject_offsets: np.ndarray,
    fps: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(T, J, 4), (T, 3) of a clip on ``source_offsets`` -> the same motion on ``subject_offsets``."""
    q = np.array(rotations_quat_wxyz, dtype=np.float64)
    ratio = leg_length(subject_offsets) / leg_length(source_offsets)
    root = ground_root(q, subject_offsets, np.asarray(root_translation, dtype=np.float64) * ratio)
    source_contacts = foot_contacts(forward_kinematics(q, source_offsets, root_translation).positions, fps)  # (T, 2)

    fk = forward_kinematics(q, subject_offsets, root)
    local = quat_wxyz_to_matrix(q)
    for k, side in enumerate(("left", "right")):
        hip, knee, ankle, toe = (JOINT_INDEX[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
        weight, runs = lock_weights(source_contacts[:, k])
        if not runs:
            continue
        # Where each planted foot stays: its toe base's ground position when the contact began.
        shift = np.zeros((len(q), 3))
        anchor_of = np.full(len(q), -1)
        for a, b in runs:
            anchor_of[max(a - BLEND_FRAMES, 0) : min(b + BLEND_FRAMES, len(q))] = a
        frames = np.flatnonzero(weight > 0)
        shift[frames, :2] = fk.positions[anchor_of[frames], toe, :2] - fk.positions[frames, toe, :2]
        target = fk.positions[:, ankle] + weight[:, None] * shift
        solution = solve_two_bone(
            first_position=fk.positions[frames, hip],
            parent_global=fk.rotations[frames, PARENTS[hip]],
            upper=subject_offsets[knee],
            lower=subject_offsets[ankle],
            hinge_axis_local=np.array([1.0, 0.0, 0.0]),  # the knee flexes about its +X
            target=target[frames],
            hinge_axis_world=fk.rotations[frames, knee][..., :, 0],
            min_angle=-np.radians(5.0),
        )
        ankle_global = fk.rotations[frames, ankle]
        local[frames, hip] = solution.upper_local
        local[frames, knee] = solution.middle_local
        local[frames, ankle] = np.swapaxes(solution.middle_global, -1, -2) @ ankle_global
    return matrix_to_quat_wxyz(local), root
