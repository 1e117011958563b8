"""Where a foot should be: toe-base position, heading and pitch -> the leg's IK goal.

A foot is placed by its toe-base joint (``*_foot``), the joint the foot-skating metric
watches: a planted foot keeps that point fixed, and lifting the heel (positive pitch)
pivots the foot about it, which is how the foot rolls off the ball in late stance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.motion.procedural.axis_rotations import rot_x, rot_z
from datagen.motion.procedural.body import LegDimensions


@dataclass
class LegGoal:
    """IK goal of one leg over a clip.

    ankle: (T, 3) world ankle target, metres.
    foot_rotation: (T, 3, 3) world rotation wanted for the ankle joint's frame.
    knee_axis: (T, 3) world direction for the knee hinge (the knee's local +X, flexion
        positive): it decides which way the knee points.
    free: (T,) bool or None: frames on which the foot is in the air, where its pitch may
        be eased back into the ankle's comfortable range.
    """

    ankle: np.ndarray
    foot_rotation: np.ndarray
    knee_axis: np.ndarray
    free: np.ndarray | None = None


def foot_rotation(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """(T,) heading and heel-up pitch (radians) -> (T, 3, 3) world foot rotation Rz(yaw) Rx(pitch)."""
    return rot_z(yaw) @ rot_x(pitch)


def leg_goal_from_toe(
    leg: LegDimensions, toe: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, knee_axis: np.ndarray | None = None
) -> LegGoal:
    """IK goal that puts the toe-base joint at ``toe`` (T, 3) with the foot at ``yaw``, ``pitch`` (T,).

    Without ``knee_axis`` the knee points over the toes (hinge along the foot's lateral axis).
    """
    rotation = foot_rotation(yaw, pitch)
    ankle = toe - np.einsum("tab,b->ta", rotation, leg.foot)
    axis = rotation[..., :, 0].copy() if knee_axis is None else np.array(knee_axis, dtype=np.float64)
    return LegGoal(ankle=ankle, foot_rotation=rotation, knee_axis=axis)
