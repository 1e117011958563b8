import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from datagen.kinematics import forward_kinematics, rest_positions
from datagen.metrics import (
    CLIP_METRICS,
    JointLimitViolations,
    acceleration_error,
    clip_metrics,
    floor_penetration,
    floor_penetration_fraction,
    foot_contacts,
    foot_skating,
    global_mpjpe,
    jitter,
    joint_limit_violations,
    motion_quality,
    mpjpe,
    pa_mpjpe,
    procrustes_align,
    root_translation_error,
    rotation_geodesic_error,
)
from datagen.rotations import axis_angle_to_quat_wxyz
from datagen.skeleton import JOINT_INDEX, canonical_rest_offsets
from tests.fixtures import random_quat_wxyz

J = 24
L_FOOT, R_FOOT = JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]
L_ANKLE, R_ANKLE = JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"]


def standing(num_frames: int) -> np.ndarray:
    """(T, 24, 3) canonical rest pose, pelvis at 0.95 m: toes at z = 0.025, ankles at 0.08."""
    rest = rest_positions(canonical_rest_offsets()) + [0.0, 0.0, 0.95]
    return np.repeat(rest[None], num_frames, axis=0)


def lift_foot(positions: np.ndarray, side: str, height: float) -> None:
    for joint in (f"{side}_ankle", f"{side}_foot"):
        positions[:, JOINT_INDEX[joint], 2] += height


def identity_quats(num_frames: int) -> np.ndarray:
    q = np.zeros((num_frames, J, 4))
    q[..., 0] = 1.0
    return q


# --- position errors ---------------------------------------------------------------


# 3 frames, 2 joints, target at the origin; worked by hand.
TARGET = np.zeros((3, 2, 3))
PRED = np.array(
    [
        [[0.0, 0.0, 0.0], [0.003, 0.004, 0.0]],  # joint 1 off by 5 mm
        [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],  # everything shifted 1 m: root-aligned error 0
        [[0.0, 0.0, 0.0], [0.0, 0.0, 0.01]],  # joint 1 off by 10 mm
    ]
)


def test_mpjpe_hand_worked():
    np.testing.assert_allclose(mpjpe(PRED, TARGET, per_frame=True), [2.5, 0.0, 5.0])
    assert mpjpe(PRED, TARGET) == pytest.approx(2.5)
    assert isinstance(mpjpe(PRED, TARGET), float)
    # Aligned on joint 1 instead: the same distances seen from the other end.
    np.testing.assert_allclose(mpjpe(PRED, TARGET, root_index=1, per_frame=True), [2.5, 0.0, 5.0])


def test_global_mpjpe_hand_worked():
    np.testing.assert_allclose(global_mpjpe(PRED, TARGET, per_frame=True), [2.5, 1000.0, 5.0])
    assert global_mpjpe(PRED, TARGET) == pytest.approx(1007.5 / 3)


def test_pa_mpjpe_is_zero_for_a_rotated_scaled_shifted_copy(rng):
    target = rng.normal(size=(4, J, 3)) * 0.3
    rotations = Rotation.random(4, random_state=7).as_matrix()  # a different rotation per frame
    pred = 1.3 * np.einsum("tab,tjb->tja", rotations, target) + rng.normal(size=(4, 1, 3))
    assert pa_mpjpe(pred, target) == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(procrustes_align(pred, target), target, atol=1e-9)
    assert mpjpe(pred, target) > 100.0


def test_pa_mpjpe_two_joint_hand_case():
    # A 1 m bone along +X against a 2 m bone along +Y: a quarter turn and a half scale.
    target = np.array([[[0.0, 0, 0], [1.0, 0, 0]]])
    pred = np.array([[[5.0, 5, 5], [5.0, 7, 5]]])
    np.testing.assert_allclose(procrustes_align(pred, target), target, atol=1e-12)
    assert global_mpjpe(pred, target) > 1000


def test_pa_mpjpe_never_aligns_by_a_reflection(rng):
    target = np.array([[[0.0, 0, 0], [1.0, 0, 0], [0.0, 2, 0], [0.0, 0, 3]]])  # chiral tetrahedron
    mirrored = target * [-1.0, 1.0, 1.0]
    # A reflection would match exactly; the best proper rotation cannot.
    assert pa_mpjpe(mirrored, target) > 100.0


def test_pa_mpjpe_matches_an_independent_solution(rng):
    target = rng.normal(size=(3, J, 3)) * 0.3
    pred = target + rng.normal(size=target.shape) * 0.05
    got = pa_mpjpe(pred, target, per_frame=True)
    for t in range(3):
        a = pred[t] - pred[t].mean(0)
        b = target[t] - target[t].mean(0)
        rot, _ = Rotation.align_vectors(b, a)  # rotation taking a onto b (the optimum does not depend on scale)
        ra = rot.apply(a)
        scale = np.sum(ra * b) / np.sum(a * a)
        expected = 1000 * np.linalg.norm(scale * ra - b, axis=-1).mean()
        assert got[t] == pytest.approx(expected, rel=1e-9)


# --- smoothness --------------------------------------------------------------------


def test_acceleration_error_hand_worked():
    target = np.zeros((4, 1, 3))
    pred = np.zeros((4, 1, 3))
    pred[:, 0, 0] = [0.0, 0.0, 0.01, 0.0]
    # Second differences: t=1: 0.01 - 0 + 0 = 0.01; t=2: 0 - 0.02 + 0 = -0.02 -> 10 mm, 20 mm.
    np.testing.assert_allclose(acceleration_error(pred, target, per_frame=True), [10.0, 20.0])
    assert acceleration_error(pred, target) == pytest.approx(15.0)


def test_acceleration_error_ignores_constant_velocity_drift():
    target = np.random.default_rng(0).normal(size=(6, 3, 3))
    drift = np.arange(6)[:, None, None] * np.array([0.02, -0.01, 0.0])
    assert acceleration_error(target + drift, target) == pytest.approx(0.0, abs=1e-9)
    assert global_mpjpe(target + drift, target) > 10.0


def test_jitter_hand_worked():
    # x = 0.001 t^3 metres: the third difference is 0.006 m; at 10 fps that is 6 m/s^3.
    t = np.arange(5.0)
    pred = np.zeros((5, 2, 3))
    pred[:, 0, 0] = 0.001 * t**3  # joint 1 stays still
    np.testing.assert_allclose(jitter(pred, fps=10, per_frame=True), [3.0, 3.0])
    assert jitter(pred, fps=10) == pytest.approx(3.0)
    assert jitter(pred, fps=20) == pytest.approx(24.0)


# --- feet and floor ------------------------------------------------------------------


def test_foot_contact_rule_thresholds():
    p = standing(4)
    p[1, L_FOOT, 2] = 0.051  # toe just too high
    p[2, L_ANKLE, 2] = 0.121  # ankle just too high
    p[3, L_FOOT, 2], p[3, L_ANKLE, 2] = 0.05, 0.12  # both exactly at the threshold: contact
    contact = foot_contacts(p)
    assert contact.shape == (4, 2) and contact.dtype == bool
    np.testing.assert_array_equal(contact[:, 0], [True, False, False, True])
    np.testing.assert_array_equal(contact[:, 1], True)
    np.testing.assert_array_equal(foot_contacts(p, foot_height=0.06, ankle_height=0.13)[:, 0], True)


def test_foot_contact_speed_test_only_with_fps():
    p = standing(5)
    p[:, L_FOOT, 0] += 0.05 * np.arange(5)  # 5 cm/frame = 1.5 m/s at 30 fps
    np.testing.assert_array_equal(foot_contacts(p)[:, 0], True)
    np.testing.assert_array_equal(foot_contacts(p, fps=30)[:, 0], False)
    np.testing.assert_array_equal(foot_contacts(p, fps=30)[:, 1], True)
    np.testing.assert_array_equal(foot_contacts(p, fps=30, max_foot_speed=2.0)[:, 0], True)


def test_foot_sliding_1cm_per_frame_in_contact_is_10mm_per_frame_and_a_foot_in_the_air_is_not_counted():
    p = standing(5)
    p[:, L_FOOT, 0] += 0.01 * np.arange(5)  # left toe slides 1 cm per frame, on the floor
    lift_foot(p, "right", 0.3)
    p[:, R_FOOT, 1] += 0.05 * np.arange(5)  # right foot swings through the air
    assert foot_skating(p, fps=30) == pytest.approx(10.0)
    assert foot_skating(p) == pytest.approx(10.0)
    np.testing.assert_allclose(foot_skating(p, fps=30, per_frame=True), [10.0] * 4)


def test_foot_skating_contacts_come_from_the_reference():
    reference = standing(4)
    pred = standing(4)
    lift_foot(pred, "left", 0.2)  # pred floats, but the reference says the foot is planted
    pred[:, L_FOOT, 1] += 0.02 * np.arange(4)
    # Both feet planted on the reference: left travels 20 mm per pair, right 0.
    assert foot_skating(pred, reference, fps=30) == pytest.approx(10.0)
    # On its own, pred's left foot is in the air: only the still right foot counts.
    assert foot_skating(pred, fps=30) == pytest.approx(0.0)


def test_foot_skating_per_frame_and_no_contact():
    p = standing(4)
    lift_foot(p, "right", 0.3)
    p[2:, L_FOOT, 2] += 0.3  # left foot leaves the floor after frame 1
    p[:, L_FOOT, 0] += 0.004 * np.arange(4)
    np.testing.assert_allclose(foot_skating(p, per_frame=True), [4.0, np.nan, np.nan])
    assert foot_skating(p) == pytest.approx(4.0)
    lift_foot(p, "left", 0.3)
    assert foot_skating(p) == 0.0


def test_floor_penetration_hand_worked():
    p = np.full((3, 2, 3), 0.5)
    p[0, 1, 2] = -0.03  # 3 cm below the floor
    p[1, 0, 2] = -0.005
    np.testing.assert_allclose(floor_penetration(p, per_frame=True), [30.0, 5.0, 0.0])
    assert floor_penetration(p) == pytest.approx(35.0 / 3)
    assert floor_penetration_fraction(p) == pytest.approx(1 / 3)  # only frame 0 is deeper than 1 cm
    assert floor_penetration_fraction(p, depth=0.001) == pytest.approx(2 / 3)


# --- rotations -----------------------------------------------------------------------


def test_rotation_geodesic_error_hand_worked_and_sign_invariant(rng):
    q = random_quat_wxyz(rng, (3, 5))
    assert rotation_geodesic_error(q, -q) == pytest.approx(0.0, abs=1e-6)
    target = np.tile([1.0, 0, 0, 0], (2, 2, 1))
    pred = target.copy()
    pred[0, 0] = -axis_angle_to_quat_wxyz(np.radians([0.0, 0, 30]))  # 30 degrees, stored with w < 0
    pred[1, 1] = axis_angle_to_quat_wxyz(np.radians([170.0, 0, 0]))
    np.testing.assert_allclose(rotation_geodesic_error(pred, target, per_frame=True), [15.0, 85.0])
    assert rotation_geodesic_error(pred, target) == pytest.approx(50.0)


def test_rotation_geodesic_error_matches_scipy(rng):
    a, b = random_quat_wxyz(rng, (4, 6)), random_quat_wxyz(rng, (4, 6))
    ra = Rotation.from_quat(a.reshape(-1, 4)[:, [1, 2, 3, 0]])
    rb = Rotation.from_quat(b.reshape(-1, 4)[:, [1, 2, 3, 0]])
    expected = np.degrees((ra.inv() * rb).magnitude()).mean()
    assert rotation_geodesic_error(a, 2.0 * b) == pytest.approx(expected, rel=1e-9)  # not normalised


def test_root_translation_error_hand_worked():
    pred = np.array([[0.003, 0.004, 0.0], [1.0, 1.0, 1.0]])
    target = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    np.testing.assert_allclose(root_translation_error(pred, target, per_frame=True), [5.0, 0.0])
    assert root_translation_error(pred, target) == pytest.approx(2.5)


def test_joint_limit_violations_counts_limited_joints_only():
    q = identity_quats(2)
    q[1, JOINT_INDEX["left_knee"]] = axis_angle_to_quat_wxyz(np.radians([-40.0, 0, 0]))  # 35 past the limit
    q[1, JOINT_INDEX["pelvis"]] = axis_angle_to_quat_wxyz(np.radians([0.0, 170, 0]))  # the root is free
    stats = joint_limit_violations(q)
    assert isinstance(stats, JointLimitViolations)
    assert stats.fraction == pytest.approx(1 / 46)
    assert stats.max_degrees == pytest.approx(35.0, abs=0.5)
    assert stats.mean_degrees == pytest.approx(stats.max_degrees / 46)
    per_frame = joint_limit_violations(q, per_frame=True)
    np.testing.assert_allclose(per_frame.fraction, [0.0, 1 / 23])
    assert joint_limit_violations(q, threshold_degrees=40.0).fraction == 0.0


# --- clip summary --------------------------------------------------------------------


def test_motion_quality_of_a_clean_standing_clip_and_a_sunken_one():
    num_frames = 5000
    q = identity_quats(num_frames)
    root = np.tile([0.0, 0.0, 0.95], (num_frames, 1))
    quality = motion_quality(q, root, canonical_rest_offsets(), fps=30)  # its speed: benchmarks/procedural.py
    assert quality == {
        "foot_skating_mm_per_frame": 0.0,
        "floor_penetration_mm": 0.0,
        "penetrating_frame_fraction": 0.0,
        "joint_limit_violation_fraction": 0.0,
        "joint_limit_max_violation_degrees": 0.0,
    }

    # 5 cm lower: the toes (rest z = 0.025) sink 25 mm; hyperextended knees violate by 35 degrees.
    q[:, JOINT_INDEX["left_knee"]] = axis_angle_to_quat_wxyz(np.radians([-40.0, 0, 0]))
    quality = motion_quality(q[:10], root[:10] - [0, 0, 0.05], canonical_rest_offsets(), fps=30)
    assert quality["floor_penetration_mm"] == pytest.approx(25.0, abs=1e-6)
    assert quality["penetrating_frame_fraction"] == 1.0
    assert quality["joint_limit_violation_fraction"] == pytest.approx(1 / 23)
    assert quality["joint_limit_max_violation_degrees"] == pytest.approx(35.0, abs=0.5)


def test_clip_metrics_poses_both_streams_on_the_given_body_and_matches_each_metric(rng):
    T = 12
    clean_q, pred_q = random_quat_wxyz(rng, (T, J)), random_quat_wxyz(rng, (T, J))
    clean_root, pred_root = rng.normal(size=(T, 3)), rng.normal(size=(T, 3))
    body = canonical_rest_offsets() * 1.08
    got = clip_metrics(pred_q, pred_root, clean_q, clean_root, body, fps=30.0)
    assert tuple(got) == CLIP_METRICS and all(isinstance(v, float) for v in got.values())
    pred = forward_kinematics(pred_q, body, pred_root).positions
    clean = forward_kinematics(clean_q, body, clean_root).positions
    assert got["mpjpe_mm"] == pytest.approx(mpjpe(pred, clean), abs=1e-9)
    assert got["pa_mpjpe_mm"] == pytest.approx(pa_mpjpe(pred, clean), abs=1e-9)
    assert got["foot_skating_mm_per_frame"] == pytest.approx(foot_skating(pred, clean, fps=30.0), abs=1e-9)
    assert got["rotation_error_deg"] == pytest.approx(rotation_geodesic_error(pred_q, clean_q), abs=1e-9)
    # Another body, another error: the body is the caller's (the subject's rest offsets).
    other = clip_metrics(pred_q, pred_root, clean_q, clean_root, canonical_rest_offsets(), 30.0, ("mpjpe_mm",))
    assert set(other) == {"mpjpe_mm"} and other["mpjpe_mm"] != pytest.approx(got["mpjpe_mm"])
    # float32 input is computed in float64; a clip scored against itself has no error.
    same = clip_metrics(clean_q.astype(np.float32), clean_root, clean_q, clean_root, body, 30.0, ("mpjpe_mm",))
    assert same["mpjpe_mm"] < 1e-3
    # Too short for a metric: NaN for that one only.
    short = clip_metrics(pred_q[:3], pred_root[:3], clean_q[:3], clean_root[:3], body, 30.0)
    assert np.isnan(short["jitter"]) and np.isfinite(short["acceleration_error_mm"])
    with pytest.raises(ValueError, match="unknown clip metric 'mpjpe'"):
        clip_metrics(pred_q, pred_root, clean_q, clean_root, body, 30.0, ("mpjpe",))


# --- shape checks --------------------------------------------------------------------


def test_shape_errors_name_the_argument_and_its_shape():
    with pytest.raises(ValueError, match=r"pred has shape \(3, 2, 3\) but target has shape \(3, 4, 3\)"):
        mpjpe(np.zeros((3, 2, 3)), np.zeros((3, 4, 3)))
    with pytest.raises(ValueError, match=r"target must be joint positions .*\(3, 2\)"):
        global_mpjpe(np.zeros((3, 2, 3)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"pred needs at least 3 frames.*\(2, 2, 3\)"):
        acceleration_error(np.zeros((2, 2, 3)), np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match=r"positions must have the 24 smpl24 joints.*\(3, 17, 3\)"):
        foot_contacts(np.zeros((3, 17, 3)))
    with pytest.raises(ValueError, match="reference"):
        foot_skating(np.zeros((3, 24, 3)), np.zeros((4, 24, 3)))
    with pytest.raises(ValueError, match=r"target_quat_wxyz must be .*\(3, 24, 3\)"):
        rotation_geodesic_error(np.zeros((3, 24, 4)), np.zeros((3, 24, 3)))
    with pytest.raises(ValueError, match=r"pred_root must be .*\(3,\)"):
        root_translation_error(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="root_index"):
        mpjpe(PRED, TARGET, root_index=2)
    with pytest.raises(ValueError, match="root_translation"):
        motion_quality(identity_quats(3), np.zeros((4, 3)), canonical_rest_offsets(), fps=30)
