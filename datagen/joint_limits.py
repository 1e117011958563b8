"""Human joint limits for ``smpl24`` as swing-twist boxes, and a checker/clamper.

Parametrisation (the same for every joint, so it is easy to check and to sample):

A local rotation ``q`` (quat_wxyz, parent-relative, identity = T-pose) is split as
``q = swing * twist`` (Hamilton product: twist first, then swing), where

- ``twist`` is a rotation by ``twist`` degrees about the joint's **twist axis**
  ``a`` (right-hand rule). ``a`` is the rest direction of the joint's child bone
  (from :func:`datagen.skeleton.canonical_rest_offsets`); for the spine, neck and
  head it is world +Z, for the leaf joints (``*_foot``, ``*_hand``) the joint's own
  bone (parent -> joint). The twist spins the bone about itself.
- ``swing`` is the shortest rotation taking ``a`` to where the bone points now; its
  rotation vector ``s`` (degrees) is perpendicular to ``a`` and is written in two
  swing axes ``u``, ``v`` (unit, perpendicular to ``a`` and to each other):
  ``s = swing_1 * u + swing_2 * v``. Each swing axis is a world axis (the "hint":
  +X, +Y or +Z) with its component along ``a`` (and along ``u``) removed, so
  ``swing_1`` is essentially "degrees about world +X" etc. at rest.

Every axis is in the parent's frame, which at rest coincides with the world axes
(T-pose facing -Y, left on +X, Z up). A joint is within limits when
``swing_lo <= (swing_1, swing_2) <= swing_hi`` component-wise and the twist lies in
``twist_deg`` (angles wrap at +-180). Its **violation** is the Euclidean distance, in
degrees, from ``(swing_1, swing_2, twist)`` to that box; **clamping** is the nearest
point of the box, converted back to a quaternion.

Signs that matter (checked with FK): the knee flexes (shin backward, +Y) with a
positive swing about +X; the hip flexes (thigh forward) with a negative one; the left
elbow flexes (forearm forward, -Y) with a negative swing about +Z, the right elbow with
a positive one; the left shoulder brings the arm down by the side with about +87
degrees about +Y and overhead with about -90. The right side's table is the mirror of
the left's (docs/conventions.md: quat_wxyz (w, x, y, z) -> (w, x, -y, -z)): swing ranges about
+X are unchanged, those about +Y / +Z and the twist range are negated and swapped, so a
mirrored pose has exactly the mirrored violations.

The shoulder's twist is not limited: in a T-pose-relative swing-twist the natural
twist of the upper arm depends on where the arm points (arms overhead with palms
facing each other reads +-180 degrees, arms down by the sides reads 0), so no fixed
range is both loose enough and meaningful. The pelvis (root) has no limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from datagen.rotations import (
    axis_angle_to_quat_wxyz,
    quat_wxyz_conjugate,
    quat_wxyz_multiply,
    quat_wxyz_to_axis_angle,
)
from datagen.skeleton import JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS, canonical_rest_offsets

Range = tuple[float, float]
Vector3 = tuple[float, float, float]

_WORLD_AXES: dict[str, np.ndarray] = {"+x": np.eye(3)[0], "+y": np.eye(3)[1], "+z": np.eye(3)[2]}


@dataclass(frozen=True)
class JointLimit:
    """Limits of one joint's local rotation, as a swing-twist box (see the module docstring).

    Attributes:
        joint: joint name in ``smpl24``.
        twist_axis: unit (3,) axis ``a`` in the parent frame (world axes at rest).
        swing_axes: two unit (3,) axes ``u``, ``v``, perpendicular to ``a`` and each other.
        swing_axis_hints: the world axis each swing axis was made from, e.g. ("+x", "+y").
        swing_deg: ((lo, hi), (lo, hi)) degrees for ``swing_1`` (about ``u``) and ``swing_2``.
        twist_deg: (lo, hi) degrees about ``twist_axis``, within [-180, 180].
        limited: False for the root, whose rotation is unconstrained.
        description: what each angle means anatomically, with its sign.
    """

    joint: str
    twist_axis: Vector3
    swing_axes: tuple[Vector3, Vector3]
    swing_axis_hints: tuple[str, str]
    swing_deg: tuple[Range, Range]
    twist_deg: Range
    limited: bool = True
    description: str = ""


def _child_bone_axis(joint: str, offsets: np.ndarray) -> np.ndarray:
    """Unit rest direction of the joint's (single) child bone, or of its own bone for a leaf."""
    j = JOINT_INDEX[joint]
    children = [c for c, p in enumerate(PARENTS) if p == j]
    if len(children) > 1:
        raise ValueError(f"{joint} has several children; give its twist axis explicitly")
    bone = offsets[children[0]] if children else offsets[j]
    return bone / np.linalg.norm(bone)


def _swing_axes(axis: np.ndarray, hints: tuple[str, str]) -> tuple[np.ndarray, np.ndarray]:
    """Gram-Schmidt the two hint axes against the twist axis (and the first against the second)."""
    u = _WORLD_AXES[hints[0]] - np.dot(_WORLD_AXES[hints[0]], axis) * axis
    u /= np.linalg.norm(u)
    v = _WORLD_AXES[hints[1]] - np.dot(_WORLD_AXES[hints[1]], axis) * axis - np.dot(_WORLD_AXES[hints[1]], u) * u
    v /= np.linalg.norm(v)
    return u, v


def _make(
    joint: str,
    hints: tuple[str, str],
    swing_1: Range,
    swing_2: Range,
    twist: Range,
    description: str,
    twist_axis: Vector3 | None = None,
) -> JointLimit:
    offsets = canonical_rest_offsets()
    axis = np.asarray(twist_axis, float) if twist_axis is not None else _child_bone_axis(joint, offsets)
    u, v = _swing_axes(axis, hints)
    for lo, hi in (swing_1, swing_2, twist):
        # The rest pose must be valid, and clipping toward it never leaves the |s| <= 180 ball.
        if not (-180.0 <= lo <= 0.0 <= hi <= 180.0):
            raise ValueError(f"{joint}: range ({lo}, {hi}) must contain 0 and lie in [-180, 180]")
    return JointLimit(
        joint=joint,
        twist_axis=tuple(float(x) for x in axis),
        swing_axes=(tuple(float(x) for x in u), tuple(float(x) for x in v)),
        swing_axis_hints=hints,
        swing_deg=((float(swing_1[0]), float(swing_1[1])), (float(swing_2[0]), float(swing_2[1]))),
        twist_deg=(float(twist[0]), float(twist[1])),
        description=description,
    )


def _mirror(limit: JointLimit) -> JointLimit:
    """The right-side limit from the left one (reflection x -> -x, quat (w,x,y,z) -> (w,x,-y,-z))."""
    right = "right_" + limit.joint[len("left_") :]
    axis = np.asarray(limit.twist_axis) * [-1.0, 1.0, 1.0]
    u, v = _swing_axes(axis, limit.swing_axis_hints)

    def mirrored(rng: Range, hint: str) -> Range:
        # A rotation vector r mirrors to (rx, -ry, -rz): components about +X keep their sign.
        return rng if hint == "+x" else (-rng[1], -rng[0])

    return JointLimit(
        joint=right,
        twist_axis=tuple(float(x) for x in axis),
        swing_axes=(tuple(float(x) for x in u), tuple(float(x) for x in v)),
        swing_axis_hints=limit.swing_axis_hints,
        swing_deg=(
            mirrored(limit.swing_deg[0], limit.swing_axis_hints[0]),
            mirrored(limit.swing_deg[1], limit.swing_axis_hints[1]),
        ),
        twist_deg=(-limit.twist_deg[1], -limit.twist_deg[0]),  # the twist axis is mirrored too
        description=limit.description + " (mirrored from the left: signs about +Y/+Z and of the twist flip)",
    )


_UP = (0.0, 0.0, 1.0)
_XY = ("+x", "+y")

# Left and centre-line joints; degrees. Anatomical ranges, widened a little for the
# tolerance of fitted motion (and, at the hip, for the swing-twist twist drift that
# flexion combined with abduction causes, up to ~45 degrees in a deep frog pose).
_LEFT_AND_CENTRE = (
    _make("left_hip", _XY, (-135, 30), (-60, 30), (-60, 60),
          "swing_1 about +X: flexion (thigh forward) negative, extension positive; "
          "swing_2 about +Y: abduction (leg out to +X) negative; twist: internal/external rotation"),
    _make("spine1", _XY, (-30, 45), (-30, 30), (-35, 35),
          "swing_1 about +X: forward bend positive; swing_2 about +Y: lateral bend to the left positive; "
          "twist about +Z: turn to the left positive", _UP),
    _make("left_knee", _XY, (-5, 155), (-10, 10), (-25, 25),
          "hinge. swing_1 about +X: flexion (shin backward, +Y) positive, 0..150 with 5 degrees of "
          "tolerance; swing_2: varus/valgus; twist: tibial rotation"),
    _make("spine2", _XY, (-30, 40), (-30, 30), (-35, 35),
          "swing_1 about +X: forward bend positive; swing_2 about +Y: lateral bend; twist about +Z", _UP),
    # Dorsiflexion to -45: mocap skeletons put the toe base higher than smpl24's canonical
    # foot, which reads as ~10 degrees of constant dorsiflexion after retargeting.
    _make("left_ankle", ("+x", "+z"), (-45, 55), (-30, 30), (-35, 35),
          "swing_1 about +X: plantarflexion (toes down) positive, dorsiflexion negative; "
          "swing_2 about +Z: toe out (to +X) positive; twist about the foot: inversion/eversion"),
    _make("spine3", _XY, (-30, 40), (-30, 30), (-35, 35),
          "swing_1 about +X: forward bend positive; swing_2 about +Y: lateral bend; twist about +Z", _UP),
    _make("left_foot", ("+x", "+z"), (-60, 40), (-15, 15), (-15, 15),
          "toes. swing_1 about +X: toes up (extension) negative, curled down positive"),
    # Extension to -75: smpl24's head joint sits forward of the neck (as SMPL's does) while
    # mocap skeletons stack the head above it, which reads as ~30-40 degrees of constant
    # extension after retargeting an upright head.
    _make("neck", _XY, (-75, 60), (-45, 45), (-60, 60),
          "swing_1 about +X: nod forward positive; swing_2 about +Y: tilt to the left; twist about +Z: turn", _UP),
    _make("left_collar", ("+y", "+z"), (-30, 15), (-25, 25), (-20, 20),
          "swing_1 about +Y: shoulder elevation negative, depression positive; "
          "swing_2 about +Z: protraction (forward, -Y) negative"),
    _make("head", _XY, (-50, 50), (-45, 45), (-80, 80),
          "swing_1 about +X: nod forward positive; swing_2 about +Y: tilt; twist about +Z: turn "
          "(+-80 on top of the neck's +-60)", _UP),
    _make("left_shoulder", ("+y", "+z"), (-120, 135), (-140, 90), (-180, 180),
          "ball. swing_1 about +Y: arm down by the side about +87, overhead about -90; "
          "swing_2 about +Z: arm forward negative (across the chest to -140), backward positive; "
          "twist unlimited (see the module docstring)"),
    _make("left_elbow", ("+z", "+y"), (-155, 5), (-15, 15), (-90, 90),
          "hinge. swing_1 about +Z: flexion (forearm forward, -Y) negative, 0..150 with 5 degrees of "
          "tolerance; swing_2 about +Y: small; twist: forearm pronation/supination (shared with the wrist)"),
    _make("left_wrist", ("+y", "+z"), (-70, 80), (-35, 35), (-60, 60),
          "swing_1 about +Y: flexion (palm-down hand bends down) positive, extension negative; "
          "swing_2 about +Z: radial/ulnar deviation; twist: the rest of forearm pronation/supination"),
    _make("left_hand", ("+y", "+z"), (-40, 90), (-25, 25), (-25, 25),
          "finger base. swing_1 about +Y: fingers curl down positive"),
)  # fmt: skip


def _build_table() -> dict[str, JointLimit]:
    by_name = {lim.joint: lim for lim in _LEFT_AND_CENTRE}
    for lim in _LEFT_AND_CENTRE:
        if lim.joint.startswith("left_"):
            by_name["right_" + lim.joint[5:]] = _mirror(lim)
    by_name["pelvis"] = JointLimit(
        joint="pelvis",
        twist_axis=_UP,
        swing_axes=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
        swing_axis_hints=_XY,
        swing_deg=((-180.0, 180.0), (-180.0, 180.0)),
        twist_deg=(-180.0, 180.0),
        limited=False,
        description="root: global orientation, unconstrained",
    )
    missing = set(JOINT_NAMES) - set(by_name)
    if missing:
        raise AssertionError(f"joint limits missing for {sorted(missing)}")
    return {name: by_name[name] for name in JOINT_NAMES}


JOINT_LIMITS: MappingProxyType[str, JointLimit] = MappingProxyType(_build_table())
"""Joint name -> :class:`JointLimit`, in ``smpl24`` order (read-only)."""

# Packed arrays, one row per joint in JOINT_NAMES order, for the vectorised checks.
_TWIST_AXES = np.array([lim.twist_axis for lim in JOINT_LIMITS.values()])  # (J, 3)
_SWING_AXES = np.array([lim.swing_axes for lim in JOINT_LIMITS.values()])  # (J, 2, 3)
_SWING_LO = np.array([[r[0] for r in lim.swing_deg] for lim in JOINT_LIMITS.values()])  # (J, 2)
_SWING_HI = np.array([[r[1] for r in lim.swing_deg] for lim in JOINT_LIMITS.values()])  # (J, 2)
_TWIST_LO = np.array([lim.twist_deg[0] for lim in JOINT_LIMITS.values()])  # (J,)
_TWIST_HI = np.array([lim.twist_deg[1] for lim in JOINT_LIMITS.values()])  # (J,)
_LIMITED = np.array([lim.limited for lim in JOINT_LIMITS.values()])  # (J,)
LIMITED_JOINTS: tuple[int, ...] = tuple(int(j) for j in np.flatnonzero(_LIMITED))
"""Indices of the joints that have limits (all but the pelvis)."""

_INSIDE_TOLERANCE_DEGREES = 1e-9


def _check_quat(local_quat_wxyz: np.ndarray, name: str = "local_quat_wxyz") -> np.ndarray:
    q = np.asarray(local_quat_wxyz)
    if q.ndim < 2 or q.shape[-2:] != (NUM_JOINTS, 4):
        raise ValueError(f"{name} must be (..., T, {NUM_JOINTS}, 4) smpl24 quat_wxyz, got shape {q.shape}")
    return q


def _wrap_degrees(angle: np.ndarray) -> np.ndarray:
    """Angles in degrees -> [-180, 180)."""
    return np.remainder(angle + 180.0, 360.0) - 180.0


def quat_wxyz_to_swing_twist_degrees(local_quat_wxyz: np.ndarray) -> np.ndarray:
    """(..., T, J, 4) local quat_wxyz -> (..., T, J, 3) ``(swing_1, swing_2, twist)`` in degrees.

    The coordinates the limits are boxes in (module docstring); twist in [-180, 180),
    ``|(swing_1, swing_2)| <= 180``. Need not be normalised; q and -q give the same angles.
    """
    q = _check_quat(local_quat_wxyz).astype(np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    # Twist: the quaternion's projection onto the twist axis (zero when the swing is 180).
    along = np.sum(q[..., 1:] * _TWIST_AXES, axis=-1)  # (..., J)
    twist = _wrap_degrees(np.degrees(2.0 * np.arctan2(along, q[..., 0])))
    swing = quat_wxyz_multiply(q, quat_wxyz_conjugate(_twist_quat_wxyz(twist)))
    swing_vector = np.degrees(quat_wxyz_to_axis_angle(swing))  # (..., J, 3), perpendicular to the axis
    swing_coords = np.einsum("...jk,jik->...ji", swing_vector, _SWING_AXES)  # (..., J, 2)
    return np.concatenate([swing_coords, twist[..., None]], axis=-1)


def swing_twist_degrees_to_quat_wxyz(swing_twist_degrees: np.ndarray) -> np.ndarray:
    """(..., T, J, 3) ``(swing_1, swing_2, twist)`` degrees -> (..., T, J, 4) unit quat_wxyz (w >= 0).

    Inverse of :func:`quat_wxyz_to_swing_twist_degrees` for ``|swing| < 180``: a motion
    generator can sample each angle inside ``JOINT_LIMITS`` and convert.
    """
    angles = np.asarray(swing_twist_degrees, dtype=np.float64)
    if angles.ndim < 2 or angles.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"swing_twist_degrees must be (..., T, {NUM_JOINTS}, 3), got shape {angles.shape}")
    swing_vector = np.einsum("...ji,jik->...jk", angles[..., :2], _SWING_AXES)  # (..., J, 3) degrees
    swing = axis_angle_to_quat_wxyz(np.radians(swing_vector))
    q = quat_wxyz_multiply(swing, _twist_quat_wxyz(angles[..., 2]))
    return np.where(q[..., :1] < 0, -q, q)


def _twist_quat_wxyz(twist_degrees: np.ndarray) -> np.ndarray:
    """(..., J) degrees -> (..., J, 4) rotations about each joint's twist axis."""
    half = np.radians(twist_degrees)[..., None] / 2.0
    return np.concatenate([np.cos(half), np.sin(half) * _TWIST_AXES], axis=-1)


def _project_to_box(angles: np.ndarray) -> np.ndarray:
    """(..., J, 3) swing-twist degrees -> the nearest point inside each joint's box."""
    swing = np.clip(angles[..., :2], _SWING_LO, _SWING_HI)
    t = angles[..., 2]
    # The twist wraps: try t - 360, t, t + 360 and keep the candidate closest to its clip.
    candidates = t[..., None] + np.array([-360.0, 0.0, 360.0])  # (..., J, 3)
    clipped = np.clip(candidates, _TWIST_LO[:, None], _TWIST_HI[:, None])
    best = np.argmin(np.abs(candidates - clipped), axis=-1)[..., None]
    twist = np.take_along_axis(clipped, best, axis=-1)[..., 0]
    twist = _wrap_degrees(twist)  # keep it in the same [-180, 180) as the input twist
    out = np.concatenate([swing, twist[..., None]], axis=-1)
    return np.where(_LIMITED[:, None], out, angles)


def _box_distance(angles: np.ndarray, projected: np.ndarray) -> np.ndarray:
    diff = angles - projected
    diff[..., 2] = _wrap_degrees(diff[..., 2])  # -180 and 180 are the same twist
    return np.linalg.norm(diff, axis=-1)


def joint_limit_violation_degrees(local_quat_wxyz: np.ndarray) -> np.ndarray:
    """How far each joint is outside its limits, degrees.

    Args:
        local_quat_wxyz: (..., T, J, 4) local rotations, quat_wxyz, ``smpl24`` (J = 24).

    Returns:
        (..., T, J) float64: the Euclidean distance in degrees from the joint's
        ``(swing_1, swing_2, twist)`` to its limit box; 0 inside it and always 0 for
        the pelvis.
    """
    angles = quat_wxyz_to_swing_twist_degrees(local_quat_wxyz)
    return _box_distance(angles, _project_to_box(angles))


def clamp_to_joint_limits(local_quat_wxyz: np.ndarray) -> np.ndarray:
    """Project each local rotation onto its joint's limit box.

    Args:
        local_quat_wxyz: (..., T, J, 4) local rotations, quat_wxyz, ``smpl24``.

    Returns:
        (..., T, J, 4) in the input's float dtype: rotations already within limits are
        returned unchanged (bit for bit); the others are replaced by the nearest
        swing-twist inside the box, with the sign of the input kept (dot >= 0) so
        quaternion tracks stay continuous.
    """
    q_in = _check_quat(local_quat_wxyz)
    angles = quat_wxyz_to_swing_twist_degrees(q_in)
    projected = _project_to_box(angles)
    # Round-off of the angle round trip must not count as outside (that would not be idempotent).
    outside = _box_distance(angles, projected) > _INSIDE_TOLERANCE_DEGREES  # (..., J)
    clamped = swing_twist_degrees_to_quat_wxyz(projected)
    clamped = np.where(np.sum(clamped * q_in, axis=-1, keepdims=True) < 0, -clamped, clamped)
    dtype = q_in.dtype if np.issubdtype(q_in.dtype, np.floating) else np.dtype(np.float64)
    return np.where(outside[..., None], clamped, q_in).astype(dtype, copy=False)
