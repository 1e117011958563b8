import numpy as np
import pytest
from tests.fixtures import random_quat_wxyz

from datagen.kinematics import forward_kinematics, rest_positions
from datagen.rotations import axis_angle_to_quat_wxyz, quat_wxyz_multiply, quat_wxyz_to_matrix
from datagen.skeleton import JOINT_INDEX, PARENTS, canonical_rest_offsets

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
QUARTER_Z = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])  # 90 degrees about +Z

# A three-joint arm along +X: root, elbow 1 m out, hand 1 m further.
CHAIN_PARENTS = (-1, 0, 1)
CHAIN_OFFSETS = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])


def chain_fk(q0, q1, q2, root=(0.0, 0.0, 0.0)):
    q = np.stack([q0, q1, q2])[None]  # (T=1, J=3, 4)
    return forward_kinematics(q, CHAIN_OFFSETS, np.asarray(root)[None], parents=CHAIN_PARENTS)


def test_hand_worked_chain_at_rest_and_with_root_translation():
    fk = chain_fk(IDENTITY, IDENTITY, IDENTITY, root=(0.5, -1.0, 2.0))
    np.testing.assert_allclose(fk.positions[0], [[0.5, -1, 2], [1.5, -1, 2], [2.5, -1, 2]])
    np.testing.assert_allclose(fk.rotations[0], np.broadcast_to(np.eye(3), (3, 3, 3)))


def test_hand_worked_chain_root_turn_carries_every_child():
    fk = chain_fk(QUARTER_Z, IDENTITY, IDENTITY)
    np.testing.assert_allclose(fk.positions[0], [[0, 0, 0], [0, 1, 0], [0, 2, 0]], atol=1e-15)


def test_hand_worked_chain_elbow_turn_moves_only_the_hand():
    fk = chain_fk(IDENTITY, QUARTER_Z, IDENTITY)
    np.testing.assert_allclose(fk.positions[0], [[0, 0, 0], [1, 0, 0], [1, 1, 0]], atol=1e-15)
    # Both turns compose: the hand ends up behind the root along -X.
    fk = chain_fk(QUARTER_Z, QUARTER_Z, IDENTITY)
    np.testing.assert_allclose(fk.positions[0], [[0, 0, 0], [0, 1, 0], [-1, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(fk.rotations[0, 2], [[-1, 0, 0], [0, -1, 0], [0, 0, 1]], atol=1e-15)


def test_hand_worked_smpl24_left_elbow_bend():
    offsets = canonical_rest_offsets()
    q = np.tile(IDENTITY, (1, 24, 1))
    q[0, JOINT_INDEX["left_elbow"]] = axis_angle_to_quat_wxyz(np.array([0, 0, -np.pi / 2]))
    fk = forward_kinematics(q, offsets, np.array([[0.0, 0.0, 0.95]]))
    rest = rest_positions(offsets) + [0, 0, 0.95]
    p = fk.positions[0]
    elbow, wrist, hand = (JOINT_INDEX[n] for n in ("left_elbow", "left_wrist", "left_hand"))
    np.testing.assert_allclose(p[elbow], rest[elbow])
    # Rz(-90) maps the forearm offset (x, y, z) to (y, -x, z): the forearm points forward (-Y).
    ox, oy, oz = offsets[wrist]
    np.testing.assert_allclose(p[wrist], rest[elbow] + [oy, -ox, oz], atol=1e-15)
    moved = {wrist, hand}
    untouched = [j for j in range(24) if j not in moved]
    np.testing.assert_allclose(p[untouched], rest[untouched])


def test_matches_the_golden_file(golden_fk):
    offsets = np.asarray(golden_fk["offsets"])
    np.testing.assert_allclose(offsets, canonical_rest_offsets(), atol=1e-12)
    assert len(golden_fk["poses"]) >= 5
    for name, pose in golden_fk["poses"].items():
        q = np.asarray(pose["local_quat_wxyz"])[None]
        fk = forward_kinematics(q, offsets, np.asarray(pose["root_translation"])[None])
        np.testing.assert_allclose(fk.positions[0], pose["positions"], atol=1e-9, err_msg=name)


def test_global_rotation_is_the_product_along_the_chain(rng):
    q = random_quat_wxyz(rng, (4, 24))
    fk = forward_kinematics(q, canonical_rest_offsets(), rng.normal(size=(4, 3)))
    wrist = JOINT_INDEX["right_wrist"]
    chain, j = [], wrist
    while j >= 0:
        chain.append(j)
        j = PARENTS[j]
    expected = q[:, chain[-1]]
    for j in reversed(chain[:-1]):
        expected = quat_wxyz_multiply(expected, q[:, j])
    np.testing.assert_allclose(fk.rotations[:, wrist], quat_wxyz_to_matrix(expected), atol=1e-12)
    np.testing.assert_allclose(quat_wxyz_to_matrix(fk.rotations_quat_wxyz), fk.rotations, atol=1e-12)


def test_bone_lengths_are_preserved_by_any_pose(rng):
    offsets = canonical_rest_offsets()
    fk = forward_kinematics(random_quat_wxyz(rng, (10, 24)), offsets, rng.normal(size=(10, 3)))
    for j, p in enumerate(PARENTS):
        if p >= 0:
            lengths = np.linalg.norm(fk.positions[:, j] - fk.positions[:, p], axis=-1)
            np.testing.assert_allclose(lengths, np.linalg.norm(offsets[j]), atol=1e-12)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_leading_batch_dims_and_per_clip_offsets(rng, dtype):
    q = random_quat_wxyz(rng, (2, 3, 6, 24), dtype)  # (B1, B2, T, J, 4)
    trans = rng.normal(size=(2, 3, 6, 3)).astype(dtype)
    offsets = (canonical_rest_offsets() * rng.uniform(0.8, 1.2, (2, 3, 1, 1))).astype(dtype)
    fk = forward_kinematics(q, offsets, trans)
    assert fk.positions.shape == (2, 3, 6, 24, 3) and fk.positions.dtype == dtype
    assert fk.rotations.shape == (2, 3, 6, 24, 3, 3)
    tol = 1e-5 if dtype == np.float32 else 1e-12
    for a in range(2):
        for b in range(3):
            single = forward_kinematics(q[a, b], offsets[a, b], trans[a, b])
            np.testing.assert_allclose(fk.positions[a, b], single.positions, atol=tol)
    shared = forward_kinematics(q, canonical_rest_offsets(), trans)  # (J, 3) offsets broadcast
    assert shared.positions.shape == (2, 3, 6, 24, 3)


def test_shape_errors_name_the_argument():
    q = np.tile(IDENTITY, (5, 24, 1))
    with pytest.raises(ValueError, match="offsets must be"):
        forward_kinematics(q, np.zeros((23, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="root_translation must be"):
        forward_kinematics(q, canonical_rest_offsets(), np.zeros((4, 3)))
    with pytest.raises(ValueError, match="24 joints in the rotations but 3 parents"):
        forward_kinematics(q, canonical_rest_offsets(), np.zeros((5, 3)), parents=CHAIN_PARENTS)
