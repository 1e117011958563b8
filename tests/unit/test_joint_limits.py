import numpy as np
import pytest

from datagen.joint_limits import (
    JOINT_LIMITS,
    LIMITED_JOINTS,
    clamp_to_joint_limits,
    joint_limit_violation_degrees,
    quat_wxyz_to_swing_twist_degrees,
    swing_twist_degrees_to_quat_wxyz,
)
from datagen.kinematics import forward_kinematics
from datagen.mirror import mirror_local_quat_wxyz
from datagen.rotations import axis_angle_to_quat_wxyz, quat_wxyz_multiply
from datagen.skeleton import JOINT_INDEX, JOINT_NAMES, MIRROR_INDICES, canonical_rest_offsets
from tests.fixtures import random_quat_wxyz

J = len(JOINT_NAMES)


def pose(**axis_angles_degrees) -> np.ndarray:
    """(1, 24, 4) quat_wxyz: identity except the named joints, given as axis * angle in degrees."""
    q = np.zeros((1, J, 4))
    q[..., 0] = 1.0
    for name, aa in axis_angles_degrees.items():
        q[0, JOINT_INDEX[name]] = axis_angle_to_quat_wxyz(np.radians(np.asarray(aa, dtype=float)))
    return q


def positions(q: np.ndarray) -> np.ndarray:
    return forward_kinematics(q, canonical_rest_offsets(), np.array([[0.0, 0.0, 0.95]])).positions[0]


def violation(q: np.ndarray, joint: str) -> float:
    return float(joint_limit_violation_degrees(q)[0, JOINT_INDEX[joint]])


def bone_axis(joint: str, degrees: float) -> np.ndarray:
    return degrees * np.asarray(JOINT_LIMITS[joint].twist_axis)


STANDING = dict(
    left_shoulder=[0, 87, 0], right_shoulder=[0, -87, 0],  # arms down by the sides
    left_elbow=[0, 0, -15], right_elbow=[0, 0, 15],
    left_hip=[-10, 0, 0], right_hip=[-10, 0, 0], left_knee=[10, 0, 0], right_knee=[10, 0, 0],
)  # fmt: skip


def test_table_covers_smpl24_in_order_and_every_range_holds_the_rest_pose():
    assert tuple(JOINT_LIMITS) == JOINT_NAMES
    assert not JOINT_LIMITS["pelvis"].limited and LIMITED_JOINTS == tuple(range(1, J))
    for lim in JOINT_LIMITS.values():
        a = np.asarray(lim.twist_axis)
        u, v = (np.asarray(x) for x in lim.swing_axes)
        np.testing.assert_allclose([a @ a, u @ u, v @ v], 1.0)
        np.testing.assert_allclose([a @ u, a @ v, u @ v], 0.0, atol=1e-12)
        for lo, hi in (*lim.swing_deg, lim.twist_deg):
            assert -180 <= lo <= 0 <= hi <= 180, lim.joint
    # The knee twists about its shin: the rest direction knee -> ankle.
    shin = canonical_rest_offsets()[JOINT_INDEX["left_ankle"]]
    np.testing.assert_allclose(JOINT_LIMITS["left_knee"].twist_axis, shin / np.linalg.norm(shin))
    assert JOINT_LIMITS["left_knee"].swing_deg[0] == (-5.0, 155.0)
    assert JOINT_LIMITS["right_elbow"].swing_deg[0] == (-5.0, 155.0)  # right elbow flexes about +Z
    assert JOINT_LIMITS["left_elbow"].swing_deg[0] == (-155.0, 5.0)


def test_rest_pose_is_within_limits():
    np.testing.assert_array_equal(joint_limit_violation_degrees(pose()), np.zeros((1, J)))


def test_standing_with_arms_down_is_within_limits():
    q = pose(**STANDING)
    p = positions(q)
    for side in ("left", "right"):
        shoulder, wrist = p[JOINT_INDEX[f"{side}_shoulder"]], p[JOINT_INDEX[f"{side}_wrist"]]
        assert shoulder[2] - wrist[2] > 0.45  # the arm hangs down
        assert abs(shoulder[0] - wrist[0]) < 0.06
    np.testing.assert_array_equal(joint_limit_violation_degrees(q), 0.0)


def test_arms_overhead_and_forward_are_within_limits():
    # Overhead: the upper arm points up.
    q = pose(left_shoulder=[0, -90, 0], right_shoulder=[0, 90, 0])
    p = positions(q)
    assert p[JOINT_INDEX["left_elbow"], 2] - p[JOINT_INDEX["left_shoulder"], 2] > 0.25
    np.testing.assert_array_equal(joint_limit_violation_degrees(q), 0.0)
    # Arm down, then raised overhead through the front (flexion 180 about +X): the
    # swing-twist twist reads ~180, which is why the shoulder's twist is not limited.
    shoulder = JOINT_INDEX["left_shoulder"]
    q = pose(left_shoulder=[0, 90, 0])
    q[0, shoulder] = quat_wxyz_multiply(axis_angle_to_quat_wxyz(np.radians([-180.0, 0, 0])), q[0, shoulder])
    p = positions(q)
    assert p[JOINT_INDEX["left_elbow"], 2] > p[shoulder, 2] + 0.25
    assert abs(quat_wxyz_to_swing_twist_degrees(q)[0, shoulder, 2]) > 170
    assert violation(q, "left_shoulder") == 0.0


def test_knee_and_elbow_flexed_90_are_within_limits_and_bend_the_right_way():
    q = pose(left_knee=[90, 0, 0], right_knee=[90, 0, 0], left_elbow=[0, 0, -90], right_elbow=[0, 0, 90])
    p = positions(q)
    for side in ("left", "right"):
        assert p[JOINT_INDEX[f"{side}_ankle"], 1] - p[JOINT_INDEX[f"{side}_knee"], 1] > 0.4  # shin backward (+Y)
        assert p[JOINT_INDEX[f"{side}_wrist"], 1] - p[JOINT_INDEX[f"{side}_elbow"], 1] < -0.24  # forearm forward
    np.testing.assert_array_equal(joint_limit_violation_degrees(q), 0.0)


def test_knee_hyperextended_40_violates_by_35():
    # The limit allows 5 degrees of hyperextension.
    q = pose(left_knee=[-40, 0, 0], right_knee=[-40, 0, 0])
    assert violation(q, "left_knee") == pytest.approx(35.0, abs=0.5)
    assert violation(q, "right_knee") == pytest.approx(35.0, abs=0.5)
    others = np.delete(joint_limit_violation_degrees(q)[0], [JOINT_INDEX["left_knee"], JOINT_INDEX["right_knee"]])
    np.testing.assert_array_equal(others, 0.0)


def test_knee_twisted_90_violates_by_65():
    for sign in (1, -1):
        q = pose(left_knee=bone_axis("left_knee", sign * 90))
        assert violation(q, "left_knee") == pytest.approx(65.0, abs=1e-6)  # twist limit +-25
    # About world -Z (5 degrees off the shin) it is nearly the same.
    assert violation(pose(left_knee=[0, 0, -90]), "left_knee") == pytest.approx(65.0, abs=1.0)


def test_elbow_bent_the_wrong_way_by_40_violates_by_35():
    q = pose(left_elbow=[0, 0, 40], right_elbow=[0, 0, -40])
    assert violation(q, "left_elbow") == pytest.approx(35.0, abs=0.5)
    assert violation(q, "right_elbow") == pytest.approx(35.0, abs=0.5)


def test_head_turned_150_violates_by_70():
    assert violation(pose(head=[0, 0, 150]), "head") == pytest.approx(70.0, abs=1e-6)
    assert violation(pose(head=[0, 0, -150]), "head") == pytest.approx(70.0, abs=1e-6)
    assert violation(pose(head=[0, 0, 80]), "head") == 0.0


def test_violation_is_the_distance_to_the_box_in_swing_twist_degrees():
    # Knee hyperextended by 25 (20 past the limit) and twisted 40 (15 past): sqrt(20^2 + 15^2) = 25.
    angles = np.zeros((1, J, 3))
    angles[0, JOINT_INDEX["left_knee"]] = [-25.0, 0.0, 40.0]
    q = swing_twist_degrees_to_quat_wxyz(angles)
    assert violation(q, "left_knee") == pytest.approx(25.0, abs=1e-9)


def test_pelvis_is_never_limited(rng):
    q = random_quat_wxyz(rng, (50, J))
    np.testing.assert_array_equal(joint_limit_violation_degrees(q)[:, 0], 0.0)


def test_q_and_minus_q_violate_alike(rng):
    q = random_quat_wxyz(rng, (20, J))
    np.testing.assert_allclose(joint_limit_violation_degrees(-q), joint_limit_violation_degrees(q), atol=1e-9)


def test_mirrored_pose_has_the_mirrored_violations(rng):
    q = random_quat_wxyz(rng, (30, J))
    mirrored = joint_limit_violation_degrees(mirror_local_quat_wxyz(q))
    np.testing.assert_allclose(mirrored, joint_limit_violation_degrees(q)[:, list(MIRROR_INDICES)], atol=1e-9)


def test_swing_twist_round_trip(rng):
    lo = np.array([[lim.swing_deg[0][0], lim.swing_deg[1][0], lim.twist_deg[0]] for lim in JOINT_LIMITS.values()])
    hi = np.array([[lim.swing_deg[0][1], lim.swing_deg[1][1], lim.twist_deg[1]] for lim in JOINT_LIMITS.values()])
    angles = rng.uniform(lo, hi, size=(40, J, 3))
    keep = np.linalg.norm(angles[..., :2], axis=-1) < 175  # the swing log is unique below 180
    back = quat_wxyz_to_swing_twist_degrees(swing_twist_degrees_to_quat_wxyz(angles))
    diff = back - angles
    diff[..., 2] = (diff[..., 2] + 180) % 360 - 180
    np.testing.assert_allclose(diff[keep], 0.0, atol=1e-8)
    # Sampled inside the box -> within limits (what a generator relies on).
    assert joint_limit_violation_degrees(swing_twist_degrees_to_quat_wxyz(angles))[keep].max() < 1e-8


def test_clamp_brings_a_violating_pose_into_limits():
    q = pose(left_knee=[-40, 0, 0], left_elbow=[0, 0, 40], head=[0, 0, 150], **{"right_knee": [0, 0, 90]})
    clamped = clamp_to_joint_limits(q)
    np.testing.assert_allclose(joint_limit_violation_degrees(clamped), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(clamped, axis=-1), 1.0)
    knee = quat_wxyz_to_swing_twist_degrees(clamped)[0, JOINT_INDEX["left_knee"]]
    assert knee[0] == pytest.approx(-5.0, abs=1e-9)  # on the boundary, not back at rest
    head = quat_wxyz_to_swing_twist_degrees(clamped)[0, JOINT_INDEX["head"]]
    np.testing.assert_allclose(head, [0.0, 0.0, 80.0], atol=1e-9)
    # Joints that were inside are untouched.
    untouched = [j for j in range(J) if JOINT_NAMES[j] not in ("left_knee", "left_elbow", "head", "right_knee")]
    np.testing.assert_array_equal(clamped[:, untouched], q[:, untouched])


def test_clamp_leaves_a_valid_pose_unchanged_and_is_idempotent(rng):
    q = pose(**STANDING)
    q[0, 0] = random_quat_wxyz(rng, ())  # any root orientation
    np.testing.assert_array_equal(clamp_to_joint_limits(q), q)
    random_pose = random_quat_wxyz(rng, (25, J))
    once = clamp_to_joint_limits(random_pose)
    assert joint_limit_violation_degrees(once).max() < 1e-6
    np.testing.assert_array_equal(clamp_to_joint_limits(once), once)
    # The sign of each input quaternion is kept (continuous tracks).
    assert np.all(np.sum(once * random_pose, axis=-1) >= 0)


def test_clamp_keeps_float32_and_batch_shape(rng):
    q = random_quat_wxyz(rng, (2, 3, J), dtype=np.float32)
    out = clamp_to_joint_limits(q)
    assert out.dtype == np.float32 and out.shape == q.shape
    assert joint_limit_violation_degrees(q).shape == (2, 3, J)


def test_shape_errors_name_the_argument():
    with pytest.raises(ValueError, match=r"local_quat_wxyz.*\(5, 17, 4\)"):
        joint_limit_violation_degrees(np.ones((5, 17, 4)))
    with pytest.raises(ValueError, match="local_quat_wxyz"):
        clamp_to_joint_limits(np.ones((5, 24, 3)))
    with pytest.raises(ValueError, match="swing_twist_degrees"):
        swing_twist_degrees_to_quat_wxyz(np.ones((5, 24, 4)))
