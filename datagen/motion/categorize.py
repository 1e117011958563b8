"""Inferring a clip's category (idle, locomotion, dynamic, edge-case) from its motion.

Used when an imported clip comes without an index. The rules, in order:

1. edge-case: the pelvis is below 55% of its standing height on more than 15% of the
   frames (lying, crawling, kneeling, crouching, falls), or both feet stay well off
   the floor (toe bases above 25 cm) for over a second, longer than any jump's flight
   (climbing, hanging, sitting on something raised);
2. locomotion: the root moves over the ground faster than 0.5 m/s on 60% of the frames;
3. dynamic: both feet off the floor (toe bases above 15 cm) for 4+ consecutive frames
   at 30 fps (a flight phase), or the wrists or ankles move faster than 4.5 m/s on 5%
   of the frames (kicks, punches, spins);
4. idle: the root stays within 0.75 m of where it started;
5. otherwise unknown.
"""

from __future__ import annotations

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.skeleton import JOINT_INDEX, body_scale, canonical_pelvis_height


def infer_category(
    rotations_quat_wxyz: np.ndarray, root_translation: np.ndarray, offsets: np.ndarray, fps: float
) -> str:
    """Category of a clip: (T, J, 4) quat_wxyz, (T, 3) m, (J, 3) m, fps."""
    positions = forward_kinematics(rotations_quat_wxyz, offsets, root_translation).positions  # (T, J, 3)
    standing = canonical_pelvis_height() * body_scale(offsets)
    toes = positions[:, [JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]], 2]
    raised = _longest_run(np.all(toes > 0.25, axis=1)) / fps  # seconds
    if np.mean(positions[:, 0, 2] < 0.55 * standing) > 0.15 or raised > 1.0:
        return "edge-case"

    ground = root_translation[:, :2]
    ground_speed = np.linalg.norm(np.diff(ground, axis=0), axis=-1) * fps  # (T-1,) m/s
    if len(ground_speed) and np.mean(ground_speed > 0.5) > 0.6:
        return "locomotion"

    ends = [JOINT_INDEX[n] for n in ("left_wrist", "right_wrist", "left_ankle", "right_ankle")]
    speed = np.linalg.norm(np.diff(positions[:, ends], axis=0), axis=-1) * fps  # (T-1, 4) m/s
    flight = _longest_run(np.all(toes > 0.15, axis=1)) / fps  # seconds
    if flight >= 4 / 30 or (len(speed) and np.mean(speed.max(axis=1) > 4.5) > 0.05):
        return "dynamic"

    if np.linalg.norm(ground - ground[0], axis=-1).max() < 0.75:
        return "idle"
    return "unknown"


def _longest_run(flags: np.ndarray) -> int:
    """Length of the longest run of True in a (T,) bool array."""
    run = longest = 0
    for flag in flags:
        run = run + 1 if flag else 0
        longest = max(longest, run)
    return longest
