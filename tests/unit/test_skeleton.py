import numpy as np
import pytest

from datagen.kinematics import rest_positions
from datagen.skeleton import (
    JOINT_NAMES,
    MIRROR_INDICES,
    NUM_JOINTS,
    PARENTS,
    SMPL24,
    canonical_pelvis_height,
    canonical_rest_offsets,
    get_skeleton,
)

# the smpl24 parents table of docs/conventions.md
DOCUMENTED_PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]


def test_joint_order_and_parents_follow_smpl():
    assert NUM_JOINTS == 24
    assert JOINT_NAMES[0] == "pelvis" and JOINT_NAMES[15] == "head" and JOINT_NAMES[23] == "right_hand"
    assert list(PARENTS) == DOCUMENTED_PARENTS
    assert all(p < j for j, p in enumerate(PARENTS) if p >= 0)


def test_mirror_table_swaps_left_and_right():
    for j, m in enumerate(MIRROR_INDICES):
        assert MIRROR_INDICES[m] == j
        name, other = JOINT_NAMES[j], JOINT_NAMES[m]
        if name.startswith("left_"):
            assert other == "right_" + name[5:]
        elif name.startswith("right_"):
            assert other == "left_" + name[6:]
        else:
            assert m == j
        # A mirrored joint's parent is the mirror of its parent.
        if PARENTS[j] >= 0:
            assert PARENTS[m] == MIRROR_INDICES[PARENTS[j]]


def test_canonical_body_is_symmetric_upright_and_adult_sized():
    offsets = canonical_rest_offsets()
    assert offsets.shape == (24, 3) and np.all(offsets[0] == 0)
    np.testing.assert_array_equal(offsets[list(MIRROR_INDICES)] * [-1, 1, 1], offsets)
    pos = rest_positions(offsets)
    pos[:, 2] += canonical_pelvis_height()
    z = dict(zip(JOINT_NAMES, pos[:, 2]))
    assert 0 <= z["left_foot"] < 0.05 and 0.04 < z["left_ankle"] < 0.12  # feet on the floor
    assert z["left_knee"] < z["left_hip"] < z["pelvis"] < z["spine3"] < z["neck"] < z["head"]
    assert 1.45 < z["head"] < 1.7
    # T-pose: the body's left on +X, arms out along X at shoulder height.
    assert pos[JOINT_NAMES.index("left_wrist"), 0] > 0.6 > -0.6 > pos[JOINT_NAMES.index("right_wrist"), 0]
    assert abs(z["left_wrist"] - z["left_shoulder"]) < 0.03
    # Facing -Y: the toes are in front of (more negative y than) the ankles.
    assert pos[JOINT_NAMES.index("left_foot"), 1] < pos[JOINT_NAMES.index("left_ankle"), 1]


def test_canonical_offsets_are_a_fresh_copy():
    a = canonical_rest_offsets()
    a[1] = 99.0
    assert canonical_rest_offsets()[1, 0] != 99.0


def test_skeleton_lookup_errors_name_the_allowed_values():
    assert get_skeleton("smpl24") is SMPL24
    with pytest.raises(KeyError, match="known skeletons: smpl24"):
        get_skeleton("mixamo65")
    with pytest.raises(KeyError, match="left_elbow"):
        SMPL24.index("left_elbw")


def test_leg_length_and_body_scale():
    from datagen.skeleton import body_scale, leg_length

    offsets = canonical_rest_offsets()
    assert abs(leg_length(offsets) - (0.37 + 0.41)) < 0.01
    assert body_scale(offsets) == 1.0
    assert abs(body_scale(offsets * 1.15) - 1.15) < 1e-12
