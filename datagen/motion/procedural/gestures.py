"""Small arm gestures layered over a standing upper body: wave, point, shrug, check a watch,
hands on hips, scratch the head.

Angle gestures blend the arm's angle tracks toward a key pose; reaching gestures give a
hand IK goal near the body (hips, head) whose weight fades in and out. Angles follow
``upper_body`` conventions (described as the left arm, mirrored for the right).
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.easing import bump
from datagen.motion.procedural.pose import HandGoal
from datagen.motion.procedural.upper_body import ArmAngles, UpperBody

D2R = np.pi / 180.0

# Key poses of one arm (left-arm terms, degrees): down, forward, twist, elbow, shrug.
ARM_KEY_POSES: dict[str, tuple[float, float, float, float, float]] = {
    "wave": (-35.0, 15.0, -90.0, 75.0, 5.0),
    "point": (85.0, 80.0, 0.0, 5.0, 3.0),
    "shrug": (78.0, 20.0, 0.0, 95.0, 20.0),
    "check_watch": (70.0, 40.0, 75.0, 110.0, 0.0),
}
ANGLE_GESTURES = tuple(ARM_KEY_POSES)
REACH_GESTURES = ("hands_on_hips", "scratch_head")
GESTURES = ANGLE_GESTURES + REACH_GESTURES


def _blend(arm: ArmAngles, t: np.ndarray, t0: float, t1: float, key, rng: np.random.Generator) -> None:
    down, forward, twist, elbow, shrug = (np.deg2rad(v) + rng.normal(0, 0.06) for v in key)
    w = bump(t, t0, t1, rise=min(0.35, 0.6 / max(t1 - t0, 1e-3)))
    arm.down = arm.down + (down - arm.down) * w
    arm.forward = arm.forward + (forward - arm.forward) * w
    arm.twist = arm.twist + (twist - arm.twist) * w
    arm.elbow = arm.elbow + (elbow - arm.elbow) * w
    arm.shrug = arm.shrug + (abs(shrug) - arm.shrug) * w
    return w


def add_gesture(
    rng: np.random.Generator, upper: UpperBody, hands: dict[str, HandGoal], name: str, side: str,
    t: np.ndarray, t0: float, t1: float, root: np.ndarray, root_rotation: np.ndarray,
) -> None:  # fmt: skip
    """Layer one gesture of arm ``side`` over [t0, t1] seconds (modifies ``upper`` / ``hands``).

    ``root`` (T, 3) and ``root_rotation`` (T, 3, 3) place reaching gestures on the body.
    """
    arm = upper.arms[side]
    sign = 1.0 if side == "left" else -1.0
    if name in ARM_KEY_POSES:
        w = _blend(arm, t, t0, t1, ARM_KEY_POSES[name], rng)
        if name == "wave":  # the forearm swings side to side about the upper arm
            arm.twist = arm.twist + w * 0.45 * np.sin(2 * np.pi * rng.uniform(1.5, 2.5) * t)
        if name == "shrug":
            other = upper.arms["right" if side == "left" else "left"]
            _blend(other, t, t0, t1, ARM_KEY_POSES["shrug"], rng)
        if name == "check_watch":
            upper.head_pitch = upper.head_pitch + w * 0.45
            upper.head_yaw = upper.head_yaw + w * sign * 0.25
        if name == "point":
            upper.head_yaw = upper.head_yaw + w * sign * 0.1
        return
    n = t.shape[0]
    w = bump(t, t0, t1, rise=min(0.35, 0.7 / max(t1 - t0, 1e-3)))
    if name == "hands_on_hips":
        for s, sg in (("left", 1.0), ("right", -1.0)):
            local = np.array([sg * 0.2, 0.03, 0.05])
            wrist = root + np.einsum("tab,b->ta", root_rotation, local)
            # Elbows out to the sides: the hinge axis points forward-ish.
            axis = np.einsum("tab,b->ta", root_rotation, np.array([0.0, 1.0, 0.3]) * np.array([1.0, sg, 1.0]))
            hands[s] = HandGoal(wrist=wrist, hand_rotation=None, elbow_axis=axis, weight=w)
        return
    if name == "scratch_head":
        local = np.tile(np.array([sign * 0.13, 0.02, 0.36]), (n, 1))  # beside the head, chest frame
        axis = np.tile(np.array([0.0, -1.0, 0.0]) * sign, (n, 1))
        local = local + np.stack([np.zeros(n), 0.015 * np.sin(2 * np.pi * 3.0 * t), np.zeros(n)], -1)
        hands[side] = HandGoal(wrist=local, hand_rotation=None, elbow_axis=axis, weight=w, in_chest_frame=True)
        upper.head_roll = upper.head_roll - sign * 0.12 * w
        return
    raise ValueError(f"unknown gesture {name!r}; known: {', '.join(GESTURES)}")
