import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.mirror import (
    mirror_joint_values,
    mirror_joint_vectors,
    mirror_local_quat_wxyz,
    mirror_local_rot6d,
    mirror_motion,
    mirror_vectors,
)
from datagen.rotations import quat_wxyz_to_matrix, quat_wxyz_to_rot6d
from datagen.skeleton import JOINT_INDEX, MIRROR_INDICES, canonical_rest_offsets
from tests.fixtures import random_quat_wxyz

M = np.diag([-1.0, 1.0, 1.0])


def asymmetric_offsets(rng):
    """A body whose left and right differ (CMU's skeletons do), so the test cannot pass by symmetry."""
    return canonical_rest_offsets() * rng.uniform(0.8, 1.2, (24, 3)) + rng.normal(0, 0.01, (24, 3)) * [0, 1, 1]


def test_mirror_twice_is_identity_exactly(rng):
    q = random_quat_wxyz(rng, (2, 30, 24))
    t = rng.normal(size=(2, 30, 3))
    o = asymmetric_offsets(rng)
    q2, t2, o2 = mirror_motion(*mirror_motion(q, t, o))
    np.testing.assert_array_equal(q2, q)
    np.testing.assert_array_equal(t2, t)
    np.testing.assert_array_equal(o2, o)
    conf = rng.uniform(size=(30, 24))
    np.testing.assert_array_equal(mirror_joint_values(mirror_joint_values(conf)), conf)


def test_fk_of_the_mirror_is_the_mirror_of_fk(rng):
    q = random_quat_wxyz(rng, (40, 24))
    t = rng.normal(size=(40, 3))
    o = asymmetric_offsets(rng)
    fk = forward_kinematics(q, o, t)
    q_m, t_m, o_m = mirror_motion(q, t, o)
    fk_m = forward_kinematics(q_m, o_m, t_m)
    np.testing.assert_allclose(fk_m.positions, mirror_joint_vectors(fk.positions), atol=1e-12)
    # Global rotations mirror as M R M, joints swapped.
    expected = M @ fk.rotations[:, list(MIRROR_INDICES)] @ M
    np.testing.assert_allclose(fk_m.rotations, expected, atol=1e-12)


def test_local_rotation_maps_to_m_r_m_on_the_counterpart_joint(rng):
    q = random_quat_wxyz(rng, (5, 24))
    q_m, _, _ = mirror_motion(q, np.zeros((5, 3)), canonical_rest_offsets())
    left, right = JOINT_INDEX["left_elbow"], JOINT_INDEX["right_elbow"]
    np.testing.assert_allclose(quat_wxyz_to_matrix(q_m[:, right]), M @ quat_wxyz_to_matrix(q[:, left]) @ M, atol=1e-12)
    np.testing.assert_array_equal(q_m[:, right], q[:, left] * [1, 1, -1, -1])


def test_translation_and_offsets_reflect_x():
    np.testing.assert_array_equal(mirror_vectors(np.array([1.0, 2.0, 3.0])), [-1.0, 2.0, 3.0])
    o = canonical_rest_offsets()
    np.testing.assert_array_equal(mirror_joint_vectors(o), o)  # the canonical body is symmetric
    lopsided = o.copy()
    lopsided[JOINT_INDEX["left_elbow"], 0] = 0.5
    mirrored = mirror_joint_vectors(lopsided)
    assert mirrored[JOINT_INDEX["right_elbow"], 0] == -0.5
    np.testing.assert_array_equal(mirrored[JOINT_INDEX["left_elbow"]], o[JOINT_INDEX["left_elbow"]])


def test_a_walk_to_the_left_becomes_a_walk_to_the_right(rng):
    q = np.tile([1.0, 0, 0, 0], (10, 24, 1))
    t = np.stack([np.linspace(0, 1, 10), np.zeros(10), np.full(10, 0.95)], -1)
    _, t_m, _ = mirror_motion(q, t, canonical_rest_offsets())
    assert t_m[-1, 0] == -1.0 and np.all(t_m[:, 1:] == t[:, 1:])


def test_the_6d_mirror_is_the_quaternion_mirror_in_6d(rng):
    q = random_quat_wxyz(rng, (5, 24))
    expected = quat_wxyz_to_rot6d(mirror_local_quat_wxyz(q))
    np.testing.assert_allclose(mirror_local_rot6d(quat_wxyz_to_rot6d(q)), expected, atol=1e-12)
    r6 = quat_wxyz_to_rot6d(q).astype(np.float32)
    assert mirror_local_rot6d(r6).dtype == np.float32
    np.testing.assert_array_equal(mirror_local_rot6d(mirror_local_rot6d(r6)), r6)
