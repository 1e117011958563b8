"""The one definition of every motion metric the project reports (pure numpy).

Inputs are world joint positions ``(..., T, J, 3)`` in **metres** (Z up, floor at
z = 0, ``smpl24`` joints where a joint is looked up by name), local rotations
``(..., T, J, 4)`` as **quat_wxyz**, or root translations ``(..., T, 3)`` in metres.
Outputs are in **millimetres** (mm, mm/frame, mm/frame^2), **degrees**, m/s^3 or a
fraction, as each function states.

Every metric returns its mean over everything (leading batch dimensions, frames,
joints) as a Python ``float``. With ``per_frame=True`` it returns the per-frame values
instead, an array over ``(..., T)`` (or ``(..., T-1)``, ``(..., T-2)``, ``(..., T-3)``
for metrics built on differences), averaged over joints only; the docstring gives the
shape. Computation is in float64 whatever the input dtype.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.joint_limits import LIMITED_JOINTS, joint_limit_violation_degrees
from datagen.kinematics import forward_kinematics
from datagen.skeleton import JOINT_INDEX, NUM_JOINTS

MM_PER_M = 1000.0

# Foot contact rule defaults (see foot_contacts).
FOOT_CONTACT_HEIGHT = 0.05  # m, toe-base (*_foot) joint
ANKLE_CONTACT_HEIGHT = 0.12  # m, *_ankle joint
MAX_CONTACT_FOOT_SPEED = 1.0  # m/s, horizontal speed of the *_foot joint (only when fps is given)

FOOT_JOINTS = (JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"])
ANKLE_JOINTS = (JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"])

PENETRATION_DEPTH = 0.01  # m: a frame "penetrates" when its deepest joint is lower than -1 cm
JOINT_LIMIT_THRESHOLD_DEGREES = 1.0


# ---------------------------------------------------------------------------------------
# Shape checks


def _positions(x, name: str, min_frames: int = 1, num_joints: int | None = None) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim < 3 or a.shape[-1] != 3:
        raise ValueError(f"{name} must be joint positions (..., T, J, 3) in metres, got shape {a.shape}")
    if a.shape[-3] < min_frames:
        raise ValueError(f"{name} needs at least {min_frames} frames (axis -3), got shape {a.shape}")
    if num_joints is not None and a.shape[-2] != num_joints:
        raise ValueError(
            f"{name} must have the {num_joints} smpl24 joints (..., T, {num_joints}, 3), got shape {a.shape}"
        )
    return a


def _same_shape(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{name_a} has shape {a.shape} but {name_b} has shape {b.shape}; they must match")


def _quats(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim < 3 or a.shape[-1] != 4:
        raise ValueError(f"{name} must be local rotations (..., T, J, 4) quat_wxyz, got shape {a.shape}")
    return a


def _reduce(per_frame_values: np.ndarray, per_frame: bool) -> float | np.ndarray:
    return per_frame_values if per_frame else float(np.mean(per_frame_values))


# ---------------------------------------------------------------------------------------
# Position errors


def mpjpe(pred: np.ndarray, target: np.ndarray, root_index: int = 0, *, per_frame: bool = False) -> float | np.ndarray:
    """Root-aligned mean per-joint position error, mm.

    Each frame's ``root_index`` joint is subtracted from every joint of that frame, in
    ``pred`` and in ``target`` separately, then the per-joint L2 errors are averaged.

    Args:
        pred, target: (..., T, J, 3) joint positions, metres.
        root_index: the joint both skeletons are aligned on (0 = pelvis).
        per_frame: return (..., T) per-frame values instead of the mean.
    """
    pred = _positions(pred, "pred")
    target = _positions(target, "target")
    _same_shape(pred, target, "pred", "target")
    if not -pred.shape[-2] <= root_index < pred.shape[-2]:
        raise ValueError(f"root_index {root_index} is out of range for pred of shape {pred.shape}")
    pred = pred - pred[..., [root_index], :]
    target = target - target[..., [root_index], :]
    return _reduce(MM_PER_M * np.linalg.norm(pred - target, axis=-1).mean(axis=-1), per_frame)


def global_mpjpe(pred: np.ndarray, target: np.ndarray, *, per_frame: bool = False) -> float | np.ndarray:
    """Mean per-joint position error with no alignment at all, mm.

    Args:
        pred, target: (..., T, J, 3) world joint positions, metres.
        per_frame: return (..., T) per-frame values instead of the mean.
    """
    pred = _positions(pred, "pred")
    target = _positions(target, "target")
    _same_shape(pred, target, "pred", "target")
    return _reduce(MM_PER_M * np.linalg.norm(pred - target, axis=-1).mean(axis=-1), per_frame)


def procrustes_align(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Similarity-align each frame of ``pred`` onto ``target`` (Umeyama 1991).

    Per frame, finds the rotation R (a proper rotation: det = +1, never a reflection),
    uniform scale s and translation t minimising ``sum_j |s R pred_j + t - target_j|^2``,
    vectorised over all frames with one batched SVD.

    Args:
        pred, target: (..., T, J, 3) joint positions, metres.

    Returns:
        (..., T, J, 3) aligned ``pred``, metres.
    """
    pred = _positions(pred, "pred")
    target = _positions(target, "target")
    _same_shape(pred, target, "pred", "target")
    mu_p = pred.mean(axis=-2, keepdims=True)
    mu_t = target.mean(axis=-2, keepdims=True)
    a = pred - mu_p  # (..., T, J, 3)
    b = target - mu_t
    cov = np.einsum("...ji,...jk->...ik", b, a)  # (..., T, 3, 3) = sum_j b_j a_j^T
    u, sigma, vt = np.linalg.svd(cov)
    # Flip the weakest direction when U V^T is a reflection, so R is a rotation.
    d = np.ones_like(sigma)
    d[..., 2] = np.sign(np.linalg.det(u @ vt))
    d[..., 2] = np.where(d[..., 2] == 0, 1.0, d[..., 2])
    rotation = u @ (d[..., :, None] * vt)  # (..., T, 3, 3)
    var_p = np.sum(a * a, axis=(-2, -1))  # (..., T)
    # A degenerate pred (all joints at one point) cannot be scaled onto anything: scale 0.
    scale = np.divide(np.sum(sigma * d, axis=-1), var_p, out=np.zeros_like(var_p), where=var_p > 1e-18)
    return scale[..., None, None] * np.einsum("...ik,...jk->...ji", rotation, a) + mu_t


def pa_mpjpe(pred: np.ndarray, target: np.ndarray, *, per_frame: bool = False) -> float | np.ndarray:
    """Procrustes-aligned MPJPE, mm: :func:`procrustes_align` per frame, then the mean error.

    Args:
        pred, target: (..., T, J, 3) joint positions, metres.
        per_frame: return (..., T) per-frame values instead of the mean.
    """
    aligned = procrustes_align(pred, target)
    target = np.asarray(target, dtype=np.float64)
    return _reduce(MM_PER_M * np.linalg.norm(aligned - target, axis=-1).mean(axis=-1), per_frame)


# ---------------------------------------------------------------------------------------
# Smoothness


def _second_difference(x: np.ndarray) -> np.ndarray:
    """(..., T, J, 3) -> (..., T-2, J, 3): x[t+1] - 2 x[t] + x[t-1]."""
    return x[..., 2:, :, :] - 2.0 * x[..., 1:-1, :, :] + x[..., :-2, :, :]


def acceleration_error(pred: np.ndarray, target: np.ndarray, *, per_frame: bool = False) -> float | np.ndarray:
    """Acceleration error as SmoothNet defines it, mm/frame^2.

    The per-joint L2 norm of ``accel(pred) - accel(target)`` with
    ``accel(p)[t] = p[t+1] - 2 p[t] + p[t-1]`` (no division by the frame time),
    averaged over joints and frames.

    Args:
        pred, target: (..., T, J, 3) joint positions, metres, T >= 3.
        per_frame: return (..., T-2) values, entry i for frame t = i + 1.
    """
    pred = _positions(pred, "pred", min_frames=3)
    target = _positions(target, "target", min_frames=3)
    _same_shape(pred, target, "pred", "target")
    diff = _second_difference(pred) - _second_difference(target)
    return _reduce(MM_PER_M * np.linalg.norm(diff, axis=-1).mean(axis=-1), per_frame)


SWAP_LIMB_JOINTS = ("elbow", "wrist", "knee", "ankle")
SWAP_MARGIN_M = 0.05  # the crossed assignment must fit better by this much: symmetric poses are not swaps


def left_right_swap_rate(
    pred: np.ndarray, target: np.ndarray, margin_m: float = SWAP_MARGIN_M, *, per_frame: bool = False
) -> float | np.ndarray:
    """Fraction of (frame, limb) where the prediction has the left and right limb swapped.

    For each of the elbows, wrists, knees and ankles (pelvis-relative positions), a frame
    counts a swap when pairing predicted left with true right and predicted right with
    true left is closer, in summed distance, than the straight pairing by more than
    ``margin_m``: the failure where the estimator takes a person's back for their front.

    Args:
        pred, target: (..., T, 24, 3) smpl24 joint positions, metres.
        per_frame: return (..., T) fractions of the four limbs swapped per frame.
    """
    pred = _positions(pred, "pred", num_joints=NUM_JOINTS)
    target = _positions(target, "target", num_joints=NUM_JOINTS)
    _same_shape(pred, target, "pred", "target")
    root = JOINT_INDEX["pelvis"]
    pred, target = pred - pred[..., root : root + 1, :], target - target[..., root : root + 1, :]
    left = [JOINT_INDEX[f"left_{j}"] for j in SWAP_LIMB_JOINTS]
    right = [JOINT_INDEX[f"right_{j}"] for j in SWAP_LIMB_JOINTS]
    distance = lambda a, b: np.linalg.norm(a - b, axis=-1)  # noqa: E731
    straight = distance(pred[..., left, :], target[..., left, :]) + distance(pred[..., right, :], target[..., right, :])
    crossed = distance(pred[..., left, :], target[..., right, :]) + distance(pred[..., right, :], target[..., left, :])
    return _reduce((crossed + margin_m < straight).mean(axis=-1), per_frame)


def jitter(pred: np.ndarray, fps: float, *, per_frame: bool = False) -> float | np.ndarray:
    """Mean jerk magnitude of the joints, **m/s^3**.

    The third difference ``p[t+2] - 3 p[t+1] + 3 p[t] - p[t-1]`` times ``fps^3``,
    L2 norm per joint, averaged over joints and frames. It depends on fps (noise of a
    fixed size per frame scales with fps^3), so compare clips at the same rate.

    Args:
        pred: (..., T, J, 3) joint positions, metres, T >= 4.
        fps: frames per second of ``pred``.
        per_frame: return (..., T-3) values.
    """
    pred = _positions(pred, "pred", min_frames=4)
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    jerk = np.diff(pred, n=3, axis=-3) * float(fps) ** 3
    return _reduce(np.linalg.norm(jerk, axis=-1).mean(axis=-1), per_frame)


# ---------------------------------------------------------------------------------------
# Feet and floor


def foot_contacts(
    positions: np.ndarray,
    fps: float | None = None,
    *,
    foot_height: float = FOOT_CONTACT_HEIGHT,
    ankle_height: float = ANKLE_CONTACT_HEIGHT,
    max_foot_speed: float = MAX_CONTACT_FOOT_SPEED,
) -> np.ndarray:
    """Which foot touches the floor on each frame: (..., T, 2) bool, [left, right].

    The rule: foot k is in contact on frame t when

    1. its ``*_foot`` (toe-base) joint has ``z <= foot_height`` (5 cm), and
    2. its ``*_ankle`` joint has ``z <= ankle_height`` (12 cm), and
    3. only when ``fps`` is given: the ``*_foot`` joint's horizontal (xy) speed is at
       most ``max_foot_speed`` (1 m/s), from the central difference
       ``|xy[t+1] - xy[t-1]| / 2 * fps`` (one-sided on the first and last frame).

    The speed test keeps a low swinging foot (mid-swing, toe a few cm above the floor
    at 3-5 m/s) from counting as a contact. It is generous on purpose: sliding of up
    to ~3 cm/frame at 30 fps still counts as contact, so skating stays measurable.

    Args:
        positions: (..., T, 24, 3) smpl24 joint positions, metres.
        fps: frames per second; None skips the speed test (height only).
    """
    positions = _positions(positions, "positions", num_joints=NUM_JOINTS)
    toe = positions[..., list(FOOT_JOINTS), :]  # (..., T, 2, 3)
    ankle = positions[..., list(ANKLE_JOINTS), :]
    contact = (toe[..., 2] <= foot_height) & (ankle[..., 2] <= ankle_height)
    if fps is not None:
        if not fps > 0:
            raise ValueError(f"fps must be positive, got {fps}")
        contact &= _horizontal_speed(toe[..., :2], fps) <= max_foot_speed
    return contact


def _horizontal_speed(xy: np.ndarray, fps: float) -> np.ndarray:
    """(..., T, K, 2) metres -> (..., T, K) m/s, central differences, one-sided at the ends."""
    if xy.shape[-3] < 2:
        return np.zeros(xy.shape[:-1])
    velocity = np.gradient(xy, axis=-3) * fps
    return np.linalg.norm(velocity, axis=-1)


def foot_skating(
    pred: np.ndarray,
    reference: np.ndarray | None = None,
    *,
    fps: float | None = None,
    per_frame: bool = False,
    foot_height: float = FOOT_CONTACT_HEIGHT,
    ankle_height: float = ANKLE_CONTACT_HEIGHT,
    max_foot_speed: float = MAX_CONTACT_FOOT_SPEED,
) -> float | np.ndarray:
    """Horizontal sliding of planted feet, mm/frame.

    For each foot and each pair of consecutive frames (t, t+1) on which the
    *reference*'s foot is in contact on both frames (:func:`foot_contacts` on
    ``reference``, or on ``pred`` itself when ``reference`` is None), the xy distance
    ``pred``'s ``*_foot`` joint travels from t to t+1. The mean over all such
    (frame pair, foot) entries; **0.0 when there is no contact pair at all**.

    Args:
        pred: (..., T, 24, 3) smpl24 joint positions, metres.
        reference: (..., T, 24, 3) positions that decide the contacts (e.g. the clean
            motion), or None to use ``pred``.
        fps: frames per second, passed to :func:`foot_contacts` for its speed test;
            give it (None means height-only contacts, which count low swinging feet).
        per_frame: return (..., T-1) values, entry t for the pair (t, t+1), averaged
            over the feet in contact on that pair; NaN where neither foot is (use
            ``np.nanmean``). Their mean weighs pairs with two feet like one.
    """
    pred = _positions(pred, "pred", num_joints=NUM_JOINTS)
    ref = pred if reference is None else _positions(reference, "reference", num_joints=NUM_JOINTS)
    _same_shape(pred, ref, "pred", "reference")
    contact = foot_contacts(
        ref, fps, foot_height=foot_height, ankle_height=ankle_height, max_foot_speed=max_foot_speed
    )  # (..., T, 2)
    pairs = contact[..., 1:, :] & contact[..., :-1, :]  # (..., T-1, 2)
    toe_xy = pred[..., list(FOOT_JOINTS), :2]
    travel = MM_PER_M * np.linalg.norm(np.diff(toe_xy, axis=-3), axis=-1)  # (..., T-1, 2)
    if per_frame:
        count = pairs.sum(axis=-1)
        total = np.where(pairs, travel, 0.0).sum(axis=-1)
        return np.divide(total, count, out=np.full(count.shape, np.nan), where=count > 0)
    return float(travel[pairs].mean()) if pairs.any() else 0.0


def floor_penetration(positions: np.ndarray, *, per_frame: bool = False) -> float | np.ndarray:
    """How deep the body goes below the floor (z = 0), mm.

    Per frame, the depth of the lowest joint below z = 0 (0 when every joint is at or
    above the floor); the mean over frames. See :func:`floor_penetration_fraction` for
    how often it happens.

    Args:
        positions: (..., T, J, 3) joint positions, metres.
        per_frame: return (..., T) per-frame depths instead of the mean.
    """
    positions = _positions(positions, "positions")
    depth = np.maximum(0.0, -positions[..., 2].min(axis=-1))  # (..., T)
    return _reduce(MM_PER_M * depth, per_frame)


def floor_penetration_fraction(positions: np.ndarray, depth: float = PENETRATION_DEPTH) -> float:
    """Fraction of frames (0..1) whose lowest joint is more than ``depth`` metres (1 cm) below z = 0.

    Args:
        positions: (..., T, J, 3) joint positions, metres.
    """
    positions = _positions(positions, "positions")
    return float(np.mean(positions[..., 2].min(axis=-1) < -depth))


# ---------------------------------------------------------------------------------------
# Rotations


@dataclass(frozen=True)
class JointLimitViolations:
    """Joint-limit statistics over the (frame, limited joint) entries (the pelvis excluded).

    ``fraction``: share of entries more than the threshold (1 degree) outside their
    limits; ``mean_degrees``: mean violation over all entries (0 inside limits counts);
    ``max_degrees``: the largest violation. Floats, or (..., T) arrays per frame.
    """

    fraction: float | np.ndarray
    mean_degrees: float | np.ndarray
    max_degrees: float | np.ndarray


def joint_limit_violations(
    local_quat_wxyz: np.ndarray,
    *,
    threshold_degrees: float = JOINT_LIMIT_THRESHOLD_DEGREES,
    per_frame: bool = False,
) -> JointLimitViolations:
    """How often and how far local rotations leave the human joint limits.

    Built on :func:`datagen.joint_limits.joint_limit_violation_degrees` (swing-twist
    boxes of :data:`datagen.joint_limits.JOINT_LIMITS`).

    Args:
        local_quat_wxyz: (..., T, 24, 4) smpl24 local rotations, quat_wxyz.
        threshold_degrees: violations at or below this many degrees do not count in
            ``fraction`` (fitted rotations graze the limits).
        per_frame: fields become (..., T) arrays (over the limited joints of each frame).
    """
    q = _quats(local_quat_wxyz, "local_quat_wxyz")
    if q.shape[-2] != NUM_JOINTS:
        raise ValueError(f"local_quat_wxyz must have the {NUM_JOINTS} smpl24 joints, got shape {q.shape}")
    violation = joint_limit_violation_degrees(q)[..., list(LIMITED_JOINTS)]  # (..., T, 23)
    over = violation > threshold_degrees
    if per_frame:
        return JointLimitViolations(over.mean(axis=-1), violation.mean(axis=-1), violation.max(axis=-1))
    return JointLimitViolations(float(over.mean()), float(violation.mean()), float(violation.max()))


def rotation_geodesic_error(
    pred_quat_wxyz: np.ndarray, target_quat_wxyz: np.ndarray, *, per_frame: bool = False
) -> float | np.ndarray:
    """Mean geodesic angle between corresponding local rotations, degrees in [0, 180].

    The angle of ``pred^-1 * target`` per joint; q and -q are the same rotation. The
    inputs are normalised first.

    Args:
        pred_quat_wxyz, target_quat_wxyz: (..., T, J, 4) local rotations, quat_wxyz.
        per_frame: return (..., T) per-frame means over joints instead.
    """
    p = _quats(pred_quat_wxyz, "pred_quat_wxyz")
    t = _quats(target_quat_wxyz, "target_quat_wxyz")
    _same_shape(p, t, "pred_quat_wxyz", "target_quat_wxyz")
    p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    t = t / np.linalg.norm(t, axis=-1, keepdims=True)
    # |<p, t>| = cos(angle / 2); atan2 of the sine and cosine parts is accurate near 0 too.
    cos_half = np.abs(np.sum(p * t, axis=-1))
    # Vector part of conj(p) * t: its norm is sin(angle / 2).
    vector = p[..., :1] * t[..., 1:] - t[..., :1] * p[..., 1:] - np.cross(p[..., 1:], t[..., 1:])
    sin_half = np.linalg.norm(vector, axis=-1)
    angle = np.degrees(2.0 * np.arctan2(sin_half, cos_half))  # (..., T, J)
    return _reduce(angle.mean(axis=-1), per_frame)


def root_translation_error(
    pred_root: np.ndarray, target_root: np.ndarray, *, per_frame: bool = False
) -> float | np.ndarray:
    """Mean L2 distance between root (pelvis) translations, mm.

    Args:
        pred_root, target_root: (..., T, 3) world root translations, metres.
        per_frame: return (..., T) per-frame distances instead of the mean.
    """
    p = np.asarray(pred_root, dtype=np.float64)
    t = np.asarray(target_root, dtype=np.float64)
    for a, name in ((p, "pred_root"), (t, "target_root")):
        if a.ndim < 2 or a.shape[-1] != 3:
            raise ValueError(f"{name} must be root translations (..., T, 3) in metres, got shape {a.shape}")
    _same_shape(p, t, "pred_root", "target_root")
    return _reduce(MM_PER_M * np.linalg.norm(p - t, axis=-1), per_frame)


# ---------------------------------------------------------------------------------------
# Clip summary


def motion_quality(
    local_quat_wxyz: np.ndarray, root_translation: np.ndarray, offsets: np.ndarray, fps: float
) -> dict[str, float]:
    """Quality summary of one CLEAN clip (no reference needed), as the motion library lists it.

    Args:
        local_quat_wxyz: (..., T, 24, 4) smpl24 local rotations, quat_wxyz.
        root_translation: (..., T, 3) pelvis world position, metres.
        offsets: (24, 3) or (..., 24, 3) rest offsets, metres.
        fps: frames per second (for the contact rule's speed test).

    Returns:
        ``foot_skating_mm_per_frame`` (:func:`foot_skating` on itself),
        ``floor_penetration_mm`` (:func:`floor_penetration`),
        ``penetrating_frame_fraction`` (:func:`floor_penetration_fraction`, deeper than 1 cm),
        ``joint_limit_violation_fraction`` and ``joint_limit_max_violation_degrees``
        (:func:`joint_limit_violations`, more than 1 degree). All Python floats.
    """
    q = _quats(local_quat_wxyz, "local_quat_wxyz")
    root = np.asarray(root_translation, dtype=np.float64)
    if root.shape != q.shape[:-2] + (3,):
        raise ValueError(
            f"root_translation must be {q.shape[:-2] + (3,)} to match local_quat_wxyz, got shape {root.shape}"
        )
    positions = forward_kinematics(q, offsets, root).positions
    limits = joint_limit_violations(q)
    return {
        "foot_skating_mm_per_frame": foot_skating(positions, fps=fps),
        "floor_penetration_mm": floor_penetration(positions),
        "penetrating_frame_fraction": floor_penetration_fraction(positions),
        "joint_limit_violation_fraction": limits.fraction,
        "joint_limit_max_violation_degrees": limits.max_degrees,
    }


# ---------------------------------------------------------------------------------------
# One clip against its clean motion

# The body every position metric of a clip is computed on, for the clean motion and for
# whatever is scored against it (the raw estimator stream, a filter, the refiner): the
# clip's rest offsets, the subject's own body the clean motion was made on. The estimator
# fits on a canonical body, but posing its stream there would mix the bone-length
# difference into the error of the rotations and root; shards report, ``trainer eval``
# and the training loop's validation all say this in their output.
POSED_ON = "subject's own body (rest_offsets)"

# What clip_metrics computes, in the order it returns them.
CLIP_METRICS = (
    "mpjpe_mm",
    "pa_mpjpe_mm",
    "global_mpjpe_mm",
    "acceleration_error_mm",
    "jitter",
    "foot_skating_mm_per_frame",
    "floor_penetration_mm",
    "joint_limit_violation_fraction",
    "rotation_error_deg",
    "root_error_mm",
)
_MIN_FRAMES = {"acceleration_error_mm": 3, "jitter": 4}


def clip_metrics(
    pred_quat_wxyz: np.ndarray,
    pred_root: np.ndarray,
    clean_quat_wxyz: np.ndarray,
    clean_root: np.ndarray,
    rest_offsets: np.ndarray,
    fps: float,
    names: tuple[str, ...] = CLIP_METRICS,
) -> dict[str, float]:
    """The error of one motion against the clean motion of the same clip, both posed on :data:`POSED_ON`.

    The one definition of a clip's error: ``datagen shards report`` (the raw stream),
    ``trainer eval`` (every method) and the training loop's validation (MPJPE of windows)
    all call it. Leading batch dimensions (windows of one length) are averaged over like
    frames.

    Args:
        pred_quat_wxyz, clean_quat_wxyz: (..., T, 24, 4) smpl24 local rotations, quat_wxyz.
        pred_root, clean_root: (..., T, 3) root translations, metres.
        rest_offsets: (24, 3) or (..., 24, 3) the subject's rest offsets, metres.
        fps: frames per second (jitter, and the contact rule's speed test).
        names: which of :data:`CLIP_METRICS` to compute (validation needs only MPJPE).

    Returns:
        ``{name: float}`` in the order of ``names``, units as each metric's function
        states; NaN for a metric the clip is too short for (acceleration error under 3
        frames, jitter under 4). Computed in float64 whatever the input dtype.
    """
    unknown = [n for n in names if n not in CLIP_METRICS]
    if unknown:
        raise ValueError(f"unknown clip metric {unknown[0]!r}; known: {', '.join(CLIP_METRICS)}")
    pred_q = _quats(pred_quat_wxyz, "pred_quat_wxyz")
    clean_q = _quats(clean_quat_wxyz, "clean_quat_wxyz")
    _same_shape(pred_q, clean_q, "pred_quat_wxyz", "clean_quat_wxyz")
    offsets = np.asarray(rest_offsets, dtype=np.float64)
    pred = forward_kinematics(pred_q, offsets, np.asarray(pred_root, dtype=np.float64)).positions
    clean = forward_kinematics(clean_q, offsets, np.asarray(clean_root, dtype=np.float64)).positions
    num_frames = pred_q.shape[-3]
    compute = {
        "mpjpe_mm": lambda: mpjpe(pred, clean),
        "pa_mpjpe_mm": lambda: pa_mpjpe(pred, clean),
        "global_mpjpe_mm": lambda: global_mpjpe(pred, clean),
        "acceleration_error_mm": lambda: acceleration_error(pred, clean),
        "jitter": lambda: jitter(pred, fps),
        "foot_skating_mm_per_frame": lambda: foot_skating(pred, clean, fps=fps),
        "floor_penetration_mm": lambda: floor_penetration(pred),
        "joint_limit_violation_fraction": lambda: joint_limit_violations(pred_q).fraction,
        "rotation_error_deg": lambda: rotation_geodesic_error(pred_q, clean_q),
        "root_error_mm": lambda: root_translation_error(pred_root, clean_root),
    }
    return {n: float(compute[n]()) if num_frames >= _MIN_FRAMES.get(n, 1) else float("nan") for n in names}
