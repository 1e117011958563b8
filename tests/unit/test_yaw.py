import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.rotations import (
    axis_angle_to_quat_wxyz,
    matrix_about_z,
    matrix_to_quat_wxyz,
    quat_wxyz_about_z,
    quat_wxyz_multiply,
    quat_wxyz_to_matrix,
)
from datagen.skeleton import canonical_rest_offsets
from datagen.yaw import remove_yaw, rotate_about_z, yaw_from_root_quat_wxyz, yaw_removing_matrix
from tests.fixtures import random_quat_wxyz


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def test_pure_yaw_is_read_back_over_the_full_circle():
    psi = np.linspace(-np.pi + 1e-6, np.pi, 73)
    np.testing.assert_allclose(yaw_from_root_quat_wxyz(quat_wxyz_about_z(psi)), psi, atol=1e-12)
    assert yaw_from_root_quat_wxyz(np.array([1.0, 0, 0, 0])) == 0.0


def test_yaw_ignores_pitch_and_roll(rng):
    psi = rng.uniform(-np.pi, np.pi, 200)
    pitch = rng.uniform(-1.5, 1.5, 200)  # about X, the left-right axis: bending forward or back
    roll = rng.uniform(-1.2, 1.2, 200)  # about Y, the front-back axis: leaning sideways
    tilt = quat_wxyz_multiply(
        axis_angle_to_quat_wxyz(np.stack([0 * roll, roll, 0 * roll], -1)),
        axis_angle_to_quat_wxyz(np.stack([pitch, 0 * pitch, 0 * pitch], -1)),
    )
    q = quat_wxyz_multiply(quat_wxyz_about_z(psi), tilt)
    np.testing.assert_allclose(wrap(yaw_from_root_quat_wxyz(q) - psi), 0, atol=1e-9)


@pytest.mark.parametrize(
    "lying",
    [[np.pi / 2, 0, 0], [-np.pi / 2, 0, 0], [0, np.pi / 2, 0], [0, -np.pi / 2, 0]],
    ids=["on_back", "on_front", "on_left_side", "on_right_side"],
)
def test_yaw_stays_defined_lying_down(lying):
    for psi in (-2.5, 0.0, 1.0, 3.0):
        q = quat_wxyz_multiply(quat_wxyz_about_z(psi), axis_angle_to_quat_wxyz(np.array(lying)))
        assert abs(wrap(yaw_from_root_quat_wxyz(q) - psi)) < 1e-9


def test_remove_yaw_zeroes_frame_0_and_keeps_pitch_roll(rng):
    q = random_quat_wxyz(rng, (3, 50, 24), np.float32)
    t = rng.normal(size=(3, 50, 3)).astype(np.float32)
    q2, t2, removed = remove_yaw(q, t)
    assert q2.dtype == np.float32 and t2.dtype == np.float32 and removed.shape == (3,)
    np.testing.assert_allclose(yaw_from_root_quat_wxyz(q2[:, 0, 0].astype(np.float64)), 0, atol=1e-5)
    # Pitch and roll = where gravity points in the pelvis frame: R^T e_z, unchanged by a turn about Z.
    up_before = quat_wxyz_to_matrix(q[:, :, 0].astype(np.float64))[..., 2, :]
    up_after = quat_wxyz_to_matrix(q2[:, :, 0].astype(np.float64))[..., 2, :]
    np.testing.assert_allclose(up_after, up_before, atol=1e-5)
    np.testing.assert_array_equal(q2[:, :, 1:], q[:, :, 1:])  # only the root rotation changes
    np.testing.assert_array_equal(t2[..., 2], t[..., 2])
    np.testing.assert_allclose(np.hypot(t2[..., 0], t2[..., 1]), np.hypot(t[..., 0], t[..., 1]), atol=1e-5)


def test_removal_is_a_rigid_turn_and_can_be_undone(rng):
    q = random_quat_wxyz(rng, (20, 24))
    t = rng.normal(size=(20, 3))
    q2, t2, removed = remove_yaw(q, t, reference_frame=5)
    assert abs(yaw_from_root_quat_wxyz(q2[5, 0])) < 1e-12
    offsets = canonical_rest_offsets()
    before = forward_kinematics(q, offsets, t).positions
    after = forward_kinematics(q2, offsets, t2).positions
    np.testing.assert_allclose(after, before @ matrix_about_z(-removed).T, atol=1e-12)
    q3, t3 = rotate_about_z(q2, t2, removed)
    np.testing.assert_allclose(quat_wxyz_to_matrix(q3), quat_wxyz_to_matrix(q), atol=1e-12)
    np.testing.assert_allclose(t3, t, atol=1e-12)


def test_a_pair_is_turned_by_the_clean_clips_yaw(rng):
    clean = random_quat_wxyz(rng, (10, 24))
    noisy = quat_wxyz_multiply(quat_wxyz_about_z(0.3), clean)  # noisy yaw off by 0.3 rad
    t = np.zeros((10, 3))
    clean2, _, yaw = remove_yaw(clean, t)
    noisy2, _, _ = remove_yaw(noisy, t, yaw=yaw)
    assert abs(yaw_from_root_quat_wxyz(clean2[0, 0])) < 1e-12
    assert abs(wrap(yaw_from_root_quat_wxyz(noisy2[0, 0]) - 0.3)) < 1e-12


def test_the_yaw_removing_matrix_turns_a_root_rotation_to_zero_yaw(rng):
    q = random_quat_wxyz(rng, (50,))
    turn = yaw_removing_matrix(q)
    assert turn.shape == (50, 3, 3) and turn.dtype == np.float64
    np.testing.assert_allclose(turn[:, 2], np.tile([0.0, 0.0, 1.0], (50, 1)), atol=1e-15)  # about +Z only
    turned = matrix_to_quat_wxyz(turn @ quat_wxyz_to_matrix(q))
    np.testing.assert_allclose(yaw_from_root_quat_wxyz(turned), 0.0, atol=1e-9)
    # The same turn remove_yaw applies to the root joint.
    removed, _, _ = remove_yaw(q[:, None, None, :], np.zeros((50, 1, 3)))
    np.testing.assert_allclose(quat_wxyz_to_matrix(removed[:, 0, 0]), turn @ quat_wxyz_to_matrix(q), atol=1e-12)
