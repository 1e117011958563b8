"""Articulated hands: relaxed, open, fist and pointing, varying smoothly over a clip.

smpl24 ends at the hand joint, so the fingers are free: each hand holds a pose for one
to three seconds and blends into the next over a third to half a second. A pose is a
flexion angle per finger (thumb .. little) and joint (1: knuckle, 2, 3), relative to
Anny's rest hand (a gently curled hand): 0 keeps it, positive curls towards the palm,
negative straightens. Each finger joint turns about its own flexion axis: across the
finger, in the palm's plane, in the T-pose (palm down).
"""

from __future__ import annotations

import numpy as np

from datagen.rotations import axis_angle_to_matrix
from datagen.scene.body.anny_rig import FINGERS, SIDES, AnnyRig

# Flexion in degrees, (5 fingers, 3 joints), relative to Anny's rest hand.
HAND_POSES: dict[str, np.ndarray] = {
    "relaxed": np.array([[0, 5, 5], [5, 10, 5], [5, 12, 8], [8, 14, 8], [10, 15, 10]], dtype=float),
    "open": np.array([[-10, -10, -5], [-15, -12, -8], [-15, -12, -8], [-15, -12, -8], [-15, -12, -8]], dtype=float),
    "fist": np.array([[25, 35, 40], [80, 95, 60], [85, 95, 60], [85, 95, 60], [85, 95, 60]], dtype=float),
    "pointing": np.array([[25, 35, 30], [-12, -10, -5], [85, 95, 60], [85, 95, 60], [85, 95, 60]], dtype=float),
}
POSE_WEIGHTS = {"relaxed": 0.5, "open": 0.15, "fist": 0.2, "pointing": 0.15}
HOLD_S = (1.0, 3.0)  # how long a pose is held
BLEND_S = (0.3, 0.5)  # how long the change to the next takes
JITTER_DEG = 8.0  # per-joint variation of each held pose


def sample_hand_flexion(rng: np.random.Generator, num_frames: int, fps: float) -> np.ndarray:
    """(T, 2, 5, 3) flexion degrees of both hands (left, right) over a clip of ``num_frames``."""
    if num_frames < 1:
        raise ValueError(f"a clip has at least one frame, got {num_frames}")
    if not 0 < fps <= 1000:
        raise ValueError(f"fps {fps}: allowed above 0, up to 1000")
    names = list(HAND_POSES)
    p = np.array([POSE_WEIGHTS[n] for n in names])
    t = np.arange(num_frames) / fps
    out = np.empty((num_frames, 2, 5, 3))
    for hand in range(2):
        # Keyframes: (start time, pose) until the clip is covered; each change blends in.
        start, poses, starts, blends = -rng.uniform(0, HOLD_S[1]), [], [], []
        while True:
            poses.append(HAND_POSES[names[int(rng.choice(len(names), p=p))]] + rng.normal(0, JITTER_DEG, (5, 3)))
            starts.append(start)
            blends.append(rng.uniform(*BLEND_S))
            start += rng.uniform(*HOLD_S)
            if start > t[-1]:
                break
        flexion = np.broadcast_to(poses[0], (num_frames, 5, 3)).copy()
        for k in range(1, len(poses)):
            s = np.clip((t - starts[k]) / blends[k], 0.0, 1.0)
            s = s * s * (3 - 2 * s)  # smoothstep: no jump in speed at either end
            flexion = flexion + s[:, None, None] * (poses[k] - flexion)
        out[:, hand] = flexion
    return out


def finger_curls(rig: AnnyRig, flexion: np.ndarray) -> np.ndarray:
    """(T, B, 3, 3) each Anny bone's finger curl (identity off the fingers) for (T, 2, 5, 3) flexion degrees.

    A joint's flexion turns its bone and, through the chain, every bone after it, so a
    finger's k-th bone turns by the sum of its first k flexions (all about one axis).
    """
    names, heads = rig.rest.bone_names, rig.tpose_heads
    curls = np.tile(np.eye(3), (len(flexion), rig.rest.num_bones, 1, 1))
    palm_down = np.array([0.0, 0.0, -1.0])
    for hand, (_, s, _) in enumerate(SIDES):
        for f, finger in enumerate(FINGERS):
            along = heads[names.index(f"{finger}-3.{s}")] - heads[names.index(f"{finger}-1.{s}")]
            axis = np.cross(along, palm_down)
            axis /= np.linalg.norm(axis)
            total = np.radians(np.cumsum(flexion[:, hand, f], axis=-1))  # (T, 3)
            for k in range(3):
                curls[:, names.index(f"{finger}-{k + 1}.{s}")] = axis_angle_to_matrix(axis * total[:, k, None])
    return curls
