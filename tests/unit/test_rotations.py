import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from datagen.rotations import (
    axis_angle_to_matrix,
    axis_angle_to_quat_wxyz,
    canonicalize_quat_sign,
    make_quat_continuous,
    matrix_about_z,
    matrix_to_axis_angle,
    matrix_to_quat_wxyz,
    matrix_to_rot6d,
    quat_wxyz_about_z,
    quat_wxyz_conjugate,
    quat_wxyz_multiply,
    quat_wxyz_to_axis_angle,
    quat_wxyz_to_matrix,
    quat_wxyz_to_rot6d,
    rot6d_to_matrix,
    rot6d_to_quat_wxyz,
    slerp_quat_wxyz,
)
from tests.fixtures import random_quat_wxyz

TOL = {np.float32: 2e-6, np.float64: 1e-12}
DTYPES = [np.float32, np.float64]


def same_rotation(a, b, tol):
    """q and -q are the same rotation."""
    return np.all(np.minimum(np.abs(a - b).max(-1), np.abs(a + b).max(-1)) < tol)


def test_hand_worked_quarter_turn_about_z():
    q = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])  # wxyz: 90 degrees about +Z
    R = quat_wxyz_to_matrix(q)
    np.testing.assert_allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)  # +X turns to +Y
    np.testing.assert_allclose(quat_wxyz_to_axis_angle(q), [0, 0, np.pi / 2], atol=1e-15)
    np.testing.assert_allclose(quat_wxyz_to_rot6d(q), [0, 1, 0, -1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(quat_wxyz_about_z(np.pi / 2), q)
    np.testing.assert_allclose(matrix_about_z(np.pi / 2), R, atol=1e-15)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("flip", [False, True], ids=["q", "-q"])
def test_round_trips_keep_dtype_and_batch_shape(rng, dtype, flip):
    q = random_quat_wxyz(rng, (3, 5, 7), dtype)
    if flip:
        q = -q
    tol = TOL[dtype]
    R = quat_wxyz_to_matrix(q)
    assert R.shape == (3, 5, 7, 3, 3) and R.dtype == dtype
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=10 * tol)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=10 * tol)

    for back in (
        matrix_to_quat_wxyz(R),
        rot6d_to_quat_wxyz(quat_wxyz_to_rot6d(q)),
        axis_angle_to_quat_wxyz(quat_wxyz_to_axis_angle(q)),
    ):
        assert back.shape == q.shape and back.dtype == dtype
        assert np.all(back[..., 0] >= 0)
        np.testing.assert_allclose(back, canonicalize_quat_sign(q), atol=20 * tol)
    np.testing.assert_allclose(rot6d_to_matrix(matrix_to_rot6d(R)), R, atol=20 * tol)
    np.testing.assert_allclose(axis_angle_to_matrix(matrix_to_axis_angle(R)), R, atol=50 * tol)
    assert quat_wxyz_to_rot6d(q).dtype == dtype and quat_wxyz_to_axis_angle(q).dtype == dtype


def test_q_and_minus_q_give_the_same_matrix_6d_and_axis_angle(rng):
    q = random_quat_wxyz(rng, (50,))
    np.testing.assert_allclose(quat_wxyz_to_matrix(q), quat_wxyz_to_matrix(-q), atol=1e-14)
    np.testing.assert_allclose(quat_wxyz_to_rot6d(q), quat_wxyz_to_rot6d(-q), atol=1e-14)
    np.testing.assert_allclose(quat_wxyz_to_axis_angle(q), quat_wxyz_to_axis_angle(-q), atol=1e-12)


def test_rot6d_of_a_perturbed_vector_is_still_a_rotation(rng):
    six = quat_wxyz_to_rot6d(random_quat_wxyz(rng, (100,))) + rng.normal(0, 0.2, (100, 6))
    R = rot6d_to_matrix(six)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_allclose(R[..., :, 0], six[:, :3] / np.linalg.norm(six[:, :3], axis=-1, keepdims=True))


def test_multiply_matches_scipy_composition_and_conjugate_inverts(rng):
    a, b = random_quat_wxyz(rng, (20,)), random_quat_wxyz(rng, (20,))
    ab = quat_wxyz_multiply(a, b)
    ref = (Rotation.from_quat(a[:, [1, 2, 3, 0]]) * Rotation.from_quat(b[:, [1, 2, 3, 0]])).as_quat()[:, [3, 0, 1, 2]]
    assert same_rotation(ab, ref, 1e-12)
    np.testing.assert_allclose(quat_wxyz_to_matrix(ab), quat_wxyz_to_matrix(a) @ quat_wxyz_to_matrix(b), atol=1e-12)
    identity = quat_wxyz_multiply(a, quat_wxyz_conjugate(a))
    np.testing.assert_allclose(identity, np.tile([1.0, 0, 0, 0], (20, 1)), atol=1e-12)


def test_sign_canonicalisation_breaks_ties_on_the_first_nonzero_component():
    q = np.array([[-0.5, 0.5, 0.5, 0.5], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -0.6, 0.8], [1.0, 0, 0, 0]])
    out = canonicalize_quat_sign(q)
    np.testing.assert_array_equal(out, [[0.5, -0.5, -0.5, -0.5], [0, 1, 0, 0], [0, 0, 0.6, -0.8], [1, 0, 0, 0]])
    np.testing.assert_array_equal(canonicalize_quat_sign(-out), out)


def test_make_quat_continuous_removes_sign_flips_along_time(rng):
    angles = np.linspace(0, 3 * np.pi, 60)  # passes through 2*pi, where w changes sign
    q = np.stack([np.cos(angles / 2), np.zeros(60), np.zeros(60), np.sin(angles / 2)], -1)
    jumpy = canonicalize_quat_sign(q)
    assert (np.sum(jumpy[1:] * jumpy[:-1], -1) < 0).any()
    smooth = make_quat_continuous(jumpy[:, None, :], axis=0)[:, 0]
    assert np.all(np.sum(smooth[1:] * smooth[:-1], -1) > 0)
    assert same_rotation(smooth, jumpy, 1e-12)


def test_make_quat_continuous_keeps_a_one_frame_track(rng):
    one = random_quat_wxyz(rng, (1, 7))
    np.testing.assert_array_equal(make_quat_continuous(one, axis=0), one)
    np.testing.assert_array_equal(make_quat_continuous(one[:, 0], axis=0), one[:, 0])


def test_bad_shapes_raise_value_errors():
    with pytest.raises(ValueError, match="last dimension 4"):
        quat_wxyz_to_matrix(np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"trailing shape \(6,\)"):
        rot6d_to_matrix(np.zeros((5, 5)))
    with pytest.raises(ValueError, match=r"trailing shape \(3, 3\)"):
        matrix_to_quat_wxyz(np.zeros((5, 3, 4)))


unit = st.floats(-1, 1, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.tuples(unit, unit, unit, unit).filter(lambda v: np.linalg.norm(v) > 1e-3))
def test_any_quaternion_round_trips_through_every_representation(v):
    q = np.asarray(v) / np.linalg.norm(v)
    for back in (
        matrix_to_quat_wxyz(quat_wxyz_to_matrix(q)),
        rot6d_to_quat_wxyz(quat_wxyz_to_rot6d(q)),
        axis_angle_to_quat_wxyz(quat_wxyz_to_axis_angle(q)),
    ):
        assert same_rotation(back, q, 1e-9)


def _angle_between(a, b):
    """(...) rotation angle in radians taking quat_wxyz a to b."""
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


def test_slerp_hand_worked_half_of_a_quarter_turn():
    quarter = np.array([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    half = slerp_quat_wxyz(np.array([1.0, 0, 0, 0]), quarter, np.array(0.5))
    np.testing.assert_allclose(half, [np.cos(np.pi / 8), 0, 0, np.sin(np.pi / 8)], atol=1e-15)


def test_slerp_endpoints_midpoint_and_constant_speed(rng):
    q0, q1 = random_quat_wxyz(rng, (64,)), random_quat_wxyz(rng, (64,))
    np.testing.assert_allclose(slerp_quat_wxyz(q0, q1, np.zeros(64)), q0, atol=1e-12)
    end = slerp_quat_wxyz(q0, q1, np.ones(64))
    assert same_rotation(end, q1, 1e-12)
    assert np.all(np.sum(end * q0, axis=-1) >= 0)  # on q0's side of {q, -q}
    total = _angle_between(q0, q1)
    assert np.all(total <= np.pi + 1e-12)  # the shorter arc
    for t in (0.25, 0.5, 0.9):
        mid = slerp_quat_wxyz(q0, q1, np.full(64, t))
        np.testing.assert_allclose(np.linalg.norm(mid, axis=-1), 1.0, atol=1e-12)
        np.testing.assert_allclose(_angle_between(q0, mid), t * total, atol=1e-9)
        np.testing.assert_allclose(_angle_between(mid, q1), (1 - t) * total, atol=1e-9)


def test_slerp_matches_scipy_and_ignores_the_sign_of_either_end(rng):
    from scipy.spatial.transform import Slerp

    q0, q1 = random_quat_wxyz(rng, (20,)), random_quat_wxyz(rng, (20,))
    t = rng.uniform(0, 1, 20)
    ours = slerp_quat_wxyz(q0, q1, t)
    for k in range(20):
        keys = Rotation.from_quat(np.stack([q0[k], q1[k]])[:, [1, 2, 3, 0]])
        theirs = Slerp([0.0, 1.0], keys)(t[k]).as_quat()[[3, 0, 1, 2]]
        assert same_rotation(ours[k], theirs, 1e-12), k
    np.testing.assert_allclose(slerp_quat_wxyz(q0, -q1, t), ours, atol=1e-15)
    np.testing.assert_allclose(slerp_quat_wxyz(-q0, q1, t), -ours, atol=1e-15)


def test_slerp_of_nearly_equal_rotations_is_finite_and_between(rng):
    q0 = random_quat_wxyz(rng, (8,))
    rotvec = rng.normal(size=(8, 3)) * 1e-9  # below the angle where the formula divides by ~0
    q1 = quat_wxyz_multiply(q0, axis_angle_to_quat_wxyz(rotvec))
    mid = slerp_quat_wxyz(q0, q1, np.full(8, 0.5))
    assert np.isfinite(mid).all()
    np.testing.assert_allclose(mid, quat_wxyz_multiply(q0, axis_angle_to_quat_wxyz(0.5 * rotvec)), atol=1e-15)
    np.testing.assert_allclose(slerp_quat_wxyz(q0, q0, np.full(8, 0.3)), q0, atol=1e-15)


@pytest.mark.parametrize("dtype", DTYPES)
def test_slerp_broadcasts_one_weight_per_frame_over_the_joints(rng, dtype):
    q0, q1 = random_quat_wxyz(rng, (5, 24), dtype), random_quat_wxyz(rng, (5, 24), dtype)
    t = rng.uniform(0, 1, 5).astype(dtype)
    out = slerp_quat_wxyz(q0, q1, t[:, None])
    assert out.shape == (5, 24, 4) and out.dtype == dtype
    np.testing.assert_array_equal(out, slerp_quat_wxyz(q0, q1, np.broadcast_to(t[:, None], (5, 24))))
