"""Turn played key poses plus foot schedules into a MotionPlan (legs by IK, hands on the floor by IK)."""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.axis_rotations import yaw_pitch_roll
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.floor_contact import palm_down_rotation
from datagen.motion.procedural.footsteps import FootTrack
from datagen.motion.procedural.keyframes import PlayedKeys
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import HandGoal, PoseTracks
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.support import support_pelvis
from datagen.motion.procedural.upper_body import ArmAngles, UpperBody

D2R = np.pi / 180.0


def choreographed_plan(
    rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float, kind: str, description: str,
    played: PlayedKeys, tracks: dict[str, FootTrack], liveliness: float = 0.5,
) -> MotionPlan:  # fmt: skip
    """Assemble a choreographed clip.

    Planted feet take their heel pitch from the keys; the pelvis is lowered where a
    planted foot would be out of reach; hands follow their keyed floor contacts.
    """
    n = t.shape[0]
    for s in SIDES:  # heel pitch follows the keys, planted or stepping
        tracks[s].pitch = played.foot_pitch[s].copy()
    roll = played.roll + smooth_noise(rng, t, 0.8 * D2R * liveliness, 0.05, 0.3)
    root_rotation = yaw_pitch_roll(played.yaw, played.pitch, roll)
    knee_axes = {s: root_rotation[:, :, 0].copy() for s in SIDES}
    root, legs, _ = support_pelvis(
        body, tracks, played.root[:, :2], root_rotation, played.root[:, 2], fps, smooth_s=0.05, raise_heels=False,
        knee_axes=knee_axes,
    )  # fmt: skip
    upper = UpperBody.neutral(n)
    upper.trunk_flex = played.trunk[:, 0] + smooth_noise(rng, t, 1.5 * D2R * liveliness, 0.05, 0.3)
    upper.trunk_lateral = played.trunk[:, 1] + smooth_noise(rng, t, 1.5 * D2R * liveliness, 0.05, 0.3)
    upper.trunk_twist = played.trunk[:, 2] + smooth_noise(rng, t, 2.0 * D2R * liveliness, 0.05, 0.3)
    upper.head_yaw = played.head[:, 0] + smooth_noise(rng, t, 8 * D2R * liveliness, 0.05, 0.3)
    upper.head_pitch = played.head[:, 1] + smooth_noise(rng, t, 4 * D2R * liveliness, 0.05, 0.3)
    hands = {}
    for s in SIDES:
        a = played.arms[s]
        upper.arms[s] = ArmAngles(
            down=a[:, 0], forward=a[:, 1], twist=a[:, 2], elbow=a[:, 3], wrist_flex=np.zeros(n),
            wrist_deviation=np.zeros(n), shrug=np.zeros(n), protraction=np.zeros(n),
        )  # fmt: skip
        if np.any(played.hand_weight[s] > 0):
            hands[s] = HandGoal(
                wrist=played.wrist[s], hand_rotation=palm_down_rotation(s, played.yaw + played.hand_turn),
                elbow_axis=-root_rotation[:, :, 0], weight=played.hand_weight[s],
            )  # fmt: skip
    return MotionPlan(kind, PoseTracks(root, root_rotation, upper.local_rotations(), legs, hands), description)
