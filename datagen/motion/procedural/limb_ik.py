"""Analytic two-bone inverse kinematics (hip-knee-ankle, shoulder-elbow-wrist), batched over frames.

The middle joint is a hinge about a fixed axis of its local frame (knee: +X, flexion
positive; left elbow: -Z; right elbow: +Z). The solver bends the hinge so the end joint
lands at the target distance, then turns the first joint so the limb points at the target
with the hinge axis as close as possible to a requested world axis (that choice decides
which way the knee or elbow points). Works for any rest offsets, including rest poses
whose limbs are not straight.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.motion.procedural.axis_rotations import frame_from_axes, normalize, rot_axis


@dataclass(frozen=True)
class TwoBoneSolution:
    """Local rotations (T, 3, 3) of the first and middle joints, their globals, and the hinge angle (T,) rad."""

    upper_local: np.ndarray
    middle_local: np.ndarray
    upper_global: np.ndarray
    middle_global: np.ndarray
    hinge_angle: np.ndarray
    reached: np.ndarray  # (T,) bool: the target was within the allowed hinge range


def hinge_angle_for_distance(
    upper: np.ndarray, lower: np.ndarray, hinge_axis: np.ndarray, distance: np.ndarray,
    min_angle: float = 0.0, max_angle: float = np.deg2rad(150.0),
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Hinge angle (T,) that puts the end joint ``distance`` (T,) from the first joint.

    Args:
        upper: (3,) first -> middle joint offset (first joint's frame).
        lower: (3,) middle -> end joint offset (middle joint's frame).
        hinge_axis: (3,) unit hinge axis in the middle joint's frame; positive angles flex.
        distance: (T,) wanted first -> end distance, metres.
        min_angle, max_angle: allowed hinge range, radians (0 = rest pose).

    Returns:
        (angle (T,), reached (T,) bool).
    """
    k = normalize(hinge_axis)
    lower_par = np.dot(lower, k) * k
    lower_perp = lower - lower_par
    p = float(np.dot(upper, lower_perp))
    q = float(np.dot(upper, np.cross(k, lower)))
    r = np.hypot(p, q)
    phi = np.arctan2(q, p)  # d^2(theta) = const + 2 r cos(theta - phi), longest at theta = phi
    const = float(np.dot(upper, upper) + np.dot(lower, lower) + 2.0 * np.dot(upper, lower_par))
    c = (np.asarray(distance, dtype=np.float64) ** 2 - const) / (2.0 * r)
    angle = phi + np.arccos(np.clip(c, -1.0, 1.0))
    clipped = np.clip(angle, min_angle, max_angle)
    reached = (np.abs(c) <= 1.0) & (np.abs(clipped - angle) < 1e-9)
    return clipped, reached


def solve_two_bone(
    first_position: np.ndarray,
    parent_global: np.ndarray,
    upper: np.ndarray,
    lower: np.ndarray,
    hinge_axis_local: np.ndarray,
    target: np.ndarray,
    hinge_axis_world: np.ndarray,
    min_angle: float = 0.0,
    max_angle: float = np.deg2rad(150.0),
    soft_from: float | None = None,
) -> TwoBoneSolution:
    """Two-bone IK.

    Args:
        first_position: (T, 3) world position of the first joint (hip, shoulder).
        parent_global: (T, 3, 3) global rotation of the first joint's parent.
        upper: (3,) first -> middle offset; lower: (3,) middle -> end offset.
        hinge_axis_local: (3,) hinge axis in the middle joint's frame.
        target: (T, 3) world position wanted for the end joint (ankle, wrist).
        hinge_axis_world: (T, 3) world direction the hinge axis should take (need not be
            orthogonal to the limb; it must not be parallel to it).
        min_angle, max_angle: hinge range, radians.
        soft_from: None reaches every reachable target exactly; a fraction (e.g. 0.94)
            of the limb's full length from which target distances are compressed
            smoothly, so the limb never snaps straight when a target drifts out of
            reach (it then stops a few millimetres short of targets near full reach).

    Returns:
        The local and global rotations; a target out of reach leaves the limb pointing
        at it as far as the hinge range allows.
    """
    upper = np.asarray(upper, dtype=np.float64)
    lower = np.asarray(lower, dtype=np.float64)
    k = normalize(np.asarray(hinge_axis_local, dtype=np.float64))
    to_target = np.asarray(target, dtype=np.float64) - first_position
    distance = np.linalg.norm(to_target, axis=-1)
    if soft_from is not None:
        full = float(np.linalg.norm(upper + rot_axis(k, np.array(min_angle)) @ lower))
        knee = soft_from * full
        span = full - knee
        distance = np.where(distance > knee, knee + span * np.tanh((distance - knee) / span), distance)
    angle, reached = hinge_angle_for_distance(upper, lower, k, distance, min_angle, max_angle)
    middle_local = rot_axis(k, angle)  # (T, 3, 3)
    limb_local = upper + np.einsum("tab,b->ta", middle_local, lower)  # first -> end, first's frame
    local_frame = frame_from_axes(limb_local, np.broadcast_to(k, limb_local.shape))
    world_frame = frame_from_axes(to_target, hinge_axis_world)
    upper_global = world_frame @ np.swapaxes(local_frame, -1, -2)
    upper_local = np.swapaxes(parent_global, -1, -2) @ upper_global
    middle_global = upper_global @ middle_local
    return TwoBoneSolution(upper_local, middle_local, upper_global, middle_global, angle, reached)
