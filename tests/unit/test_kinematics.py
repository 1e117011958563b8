import numpy as np
import pytest

from datagen.kinematics import (
    forward_kinematics,
    forward_kinematics_matrices,
    global_to_local_rotations,
    rest_positions,
)
from datagen.motion.procedural.axis_rotations import yaw_pitch_roll
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.floor_contact import shoulder_height
from datagen.motion.procedural.foot_ik import LegGoal
from datagen.motion.procedural.pose import HandGoal, PoseTracks, solve_pose
from datagen.motion.procedural.upper_body import UpperBody
from datagen.rotations import (
    axis_angle_to_quat_wxyz,
    matrix_about_z,
    matrix_to_quat_wxyz,
    quat_wxyz_multiply,
    quat_wxyz_to_matrix,
)
from datagen.skeleton import JOINT_INDEX, PARENTS, canonical_rest_offsets
from tests.fixtures import random_quat_wxyz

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


def test_matrix_forward_kinematics_is_the_quaternion_one(rng):
    q = random_quat_wxyz(rng, (3, 7, 24))
    offsets, root = canonical_rest_offsets(), rng.normal(size=(3, 7, 3))
    by_quat = forward_kinematics(q, offsets, root)
    by_matrix = forward_kinematics_matrices(quat_wxyz_to_matrix(q), offsets, root)
    np.testing.assert_array_equal(by_matrix.positions, by_quat.positions)
    np.testing.assert_array_equal(by_matrix.rotations, by_quat.rotations)


def test_a_prefix_of_the_tree_gives_the_same_first_joints(rng):
    # Parents precede children: FK of the first k joints alone needs none of the others.
    local = quat_wxyz_to_matrix(random_quat_wxyz(rng, (5, 24)))
    offsets, root = canonical_rest_offsets(), rng.normal(size=(5, 3))
    full = forward_kinematics_matrices(local, offsets, root)
    k = JOINT_INDEX["right_shoulder"] + 1
    prefix = forward_kinematics_matrices(local[:, :k], offsets[:k], root, PARENTS[:k])
    np.testing.assert_array_equal(prefix.positions, full.positions[:, :k])
    np.testing.assert_array_equal(prefix.rotations, full.rotations[:, :k])


def test_matrix_shape_errors_name_the_argument():
    with pytest.raises(ValueError, match="local_rotations must be"):
        forward_kinematics_matrices(np.zeros((5, 24, 4)), canonical_rest_offsets(), np.zeros((5, 3)))


@pytest.mark.parametrize("parents", [PARENTS, CHAIN_PARENTS], ids=["smpl24", "chain"])
def test_global_to_local_rotations_inverts_forward_kinematics(rng, parents):
    J = len(parents)
    local = quat_wxyz_to_matrix(random_quat_wxyz(rng, (2, 6, J)))  # (B, T, J, 3, 3)
    offsets = canonical_rest_offsets()[:J] if J == 24 else CHAIN_OFFSETS
    fk = forward_kinematics_matrices(local, offsets, rng.normal(size=(2, 6, 3)), parents)
    back = global_to_local_rotations(fk.rotations, parents)
    np.testing.assert_allclose(back, local, atol=1e-12)
    np.testing.assert_array_equal(back[..., 0, :, :], fk.rotations[..., 0, :, :])  # the root keeps its global


def _standing_tracks(body, rng, T):
    """Pose tracks of a standing body (legs straight down, neutral upper body), turned to random yaws."""
    yaw = rng.uniform(-np.pi, np.pi, T)
    pelvis = matrix_about_z(yaw)
    root = np.array([0.3, -0.2, 0.95]) + rng.normal(0, 0.02, (T, 3))
    upper = UpperBody.neutral(T)
    upper.trunk_flex = rng.uniform(-0.2, 0.5, T)
    upper.trunk_twist = rng.uniform(-0.4, 0.4, T)
    legs = {}
    for side in SIDES:
        leg = body.legs[side]
        hip = root + np.einsum("tab,b->ta", pelvis, leg.hip)
        legs[side] = LegGoal(
            ankle=hip + np.einsum("tab,b->ta", pelvis, [0.0, 0.03, -0.93 * leg.reach]),
            foot_rotation=pelvis,
            knee_axis=np.einsum("tab,b->ta", pelvis, [1.0, 0.0, 0.0]),
        )
    return PoseTracks(root, pelvis, upper.local_rotations(), legs, floor_guard=False)


def test_procedural_pose_goals_land_where_forward_kinematics_puts_the_joints(rng):
    """solve_pose places hands with FK of the trunk and blends arms by slerp: checked with forward_kinematics."""
    body = BodyDimensions.from_offsets(canonical_rest_offsets() * rng.uniform(0.85, 1.15))
    T = 12
    tracks = _standing_tracks(body, rng, T)
    wrist_in_chest = np.tile([0.25, -0.3, 0.05], (T, 1)) * body.scale + rng.normal(0, 0.02, (T, 3))
    hand_rotation = quat_wxyz_to_matrix(random_quat_wxyz(rng, (T,)))
    tracks.hands = {
        "left": HandGoal(wrist_in_chest, hand_rotation, np.tile([0.0, 0.3, 1.0], (T, 1)), np.ones(T), True),
        "right": HandGoal(wrist_in_chest * [-1, 1, 1], None, np.tile([0.0, 0.3, -1.0], (T, 1)), np.zeros(T), True),
    }
    q, root = solve_pose(tracks, body, fps=30.0)
    fk = forward_kinematics(q, body.offsets, root)
    chest_rot, chest_pos = fk.rotations[:, JOINT_INDEX["spine3"]], fk.positions[:, JOINT_INDEX["spine3"]]
    wrist = JOINT_INDEX["left_wrist"]
    # Weight 1: the left wrist is exactly on its goal, turned as asked (both given in the chest frame).
    np.testing.assert_allclose(
        fk.positions[:, wrist], chest_pos + np.einsum("tab,tb->ta", chest_rot, wrist_in_chest), atol=1e-9
    )
    np.testing.assert_allclose(fk.rotations[:, wrist], chest_rot @ hand_rotation, atol=1e-9)
    # Weight 0: the right arm keeps its angle pose.
    for name in ("right_shoulder", "right_elbow", "right_wrist"):
        j = JOINT_INDEX[name]
        np.testing.assert_allclose(quat_wxyz_to_matrix(q[:, j]), tracks.upper_local[j], atol=1e-12, err_msg=name)
    for side in SIDES:
        ankle = fk.positions[:, JOINT_INDEX[f"{side}_ankle"]]
        np.testing.assert_allclose(ankle, tracks.legs[side].ankle, atol=1e-9, err_msg=side)


def test_procedural_shoulder_height_is_forward_kinematics_of_the_same_pose(rng):
    body = BodyDimensions.from_offsets(canonical_rest_offsets() * 1.1)
    k = 16
    pitches = rng.uniform(-0.5, 1.6, k)
    upper = UpperBody.neutral(k)
    upper.trunk_flex, upper.trunk_lateral = rng.uniform(-0.3, 0.8, k), rng.uniform(-0.3, 0.3, k)
    root = rng.normal(0, 0.3, (k, 3)) + [0, 0, 0.6]
    local = np.tile(np.eye(3), (k, 24, 1, 1))
    local[:, 0] = yaw_pitch_roll(np.full(k, 0.4), pitches, np.zeros(k))
    for j, m in upper.local_rotations().items():
        local[:, j] = m
    positions = forward_kinematics(matrix_to_quat_wxyz(local), body.offsets, root).positions
    expected = positions[:, [JOINT_INDEX["left_shoulder"], JOINT_INDEX["right_shoulder"]], 2].mean(-1)
    np.testing.assert_allclose(shoulder_height(body, root, 0.4, pitches, upper), expected, atol=1e-12)
