"""The Anny body: phenotypes per subject, smpl24 on Anny's rig (exact joints, the T-pose), hands."""

import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.motion.procedural import generate_clip
from datagen.rotations import quat_wxyz_to_matrix
from datagen.scene.body.anny_model import anny_rest, anny_skinned_vertices
from datagen.scene.body.anny_rig import OWNER, build_anny_rig, posed_bone_heads, skinned_vertices
from datagen.scene.body.hands import HAND_POSES, finger_curls, sample_hand_flexion
from datagen.scene.body.phenotype import (
    STATURE_RANGE_M,
    body_subject_key,
    parse_body_subject_key,
    sample_phenotype,
)
from datagen.skeleton import JOINT_INDEX, MIRROR_INDICES, PARENTS
from tests.fixtures import random_quat_wxyz

SUBJECTS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def rigs():
    """subject id -> (phenotype, rig) for a few subjects (Anny's model loads once per process)."""
    out = {}
    for s in SUBJECTS:
        phenotype = sample_phenotype(s)
        out[s] = phenotype, build_anny_rig(anny_rest(phenotype.anny_kwargs()))
    return out


def test_subject_keys_round_trip():
    assert body_subject_key(42) == "body:0042"
    assert body_subject_key(12345) == "body:12345"
    assert parse_body_subject_key("body:0042") == 42
    with pytest.raises(ValueError, match="body:NNNN"):
        parse_body_subject_key("cmu:07")
    with pytest.raises(ValueError, match=">= 0"):
        body_subject_key(-1)


def test_the_same_id_gives_the_same_body_and_ids_differ(rigs):
    phenotype, rig = rigs[3]
    again = sample_phenotype(3)
    assert again == phenotype
    np.testing.assert_array_equal(build_anny_rig(anny_rest(again.anny_kwargs())).offsets, rig.offsets)
    assert len({sample_phenotype(s) for s in SUBJECTS}) == len(SUBJECTS)
    assert np.abs(rigs[0][1].offsets - rigs[1][1].offsets).max() > 5e-3


def test_phenotypes_hit_their_stature_and_stay_human(rigs):
    for phenotype, rig in rigs.values():
        vertices = skinned_vertices(rig.rest, rig.tpose, rig.rest.bone_heads[0])
        stature = vertices[:, 2].max() - vertices[:, 2].min()
        assert abs(stature - phenotype.stature_m) < 0.01
        assert STATURE_RANGE_M[0] - 0.01 <= stature <= STATURE_RANGE_M[1] + 0.01
        assert all(0.0 <= v <= 1.0 for v in phenotype.anny_kwargs().values())
    assert {p.female for p, _ in rigs.values()} == {False, True}


def test_rest_offsets_are_a_symmetric_human_smpl24_skeleton(rigs):
    for _, rig in rigs.values():
        o, p = rig.offsets, rig.joint_positions
        assert o.shape == (24, 3) and np.all(o[0] == 0)
        np.testing.assert_allclose(p[1:] - p[list(PARENTS[1:])], o[1:], atol=1e-12)
        mirrored = p[list(MIRROR_INDICES)] * np.array([-1.0, 1.0, 1.0])
        assert np.abs(mirrored - p).max() < 1e-3  # left/right symmetric within 1 mm
        length = lambda j: float(np.linalg.norm(o[JOINT_INDEX[j]]))  # noqa: E731
        assert 0.30 < length("left_knee") < 0.60  # thigh
        assert 0.30 < length("left_ankle") < 0.55  # shin
        assert 0.20 < length("left_elbow") < 0.40  # upper arm
        assert 0.18 < length("left_wrist") < 0.35  # forearm
        assert 0.05 < length("left_hand") < 0.16
        assert 0.08 < length("left_foot") < 0.22
        assert 0.02 < p[JOINT_INDEX["left_foot"], 2] < 0.05  # toe base just above the sole
        assert 0.04 < p[JOINT_INDEX["left_ankle"], 2] < 0.12


def test_the_t_pose_has_straight_arms_palms_down_and_soles_on_the_floor(rigs):
    _, rig = rigs[1]
    p = rig.joint_positions
    for side, sx in (("left", 1.0), ("right", -1.0)):
        arm = p[[JOINT_INDEX[f"{side}_{j}"] for j in ("shoulder", "elbow", "wrist", "hand")]]
        direction = np.diff(arm, axis=0)
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        assert np.all(direction @ np.array([sx, 0.0, 0.0]) > 0.999)  # straight out along +-X
        leg = p[[JOINT_INDEX[f"{side}_{j}"] for j in ("hip", "knee", "ankle")]]
        assert np.abs(np.diff(leg[:, :2], axis=0)).max() < 1e-9  # straight down
    vertices = skinned_vertices(rig.rest, rig.tpose, rig.rest.bone_heads[0])
    assert abs(vertices[:, 2].min()) < 1e-9
    # Palms down: a flat row of knuckles across the hand, the back of the hand facing up.
    names, heads = rig.rest.bone_names, rig.tpose_heads
    for s, sx in (("L", 1.0), ("R", -1.0)):
        knuckles = heads[[names.index(f"finger{k}-1.{s}") for k in (2, 3, 4, 5)]]
        assert np.ptp(knuckles[:, 2]) < 0.02 and np.ptp(knuckles[:, 1]) > 0.03
        wrist = heads[names.index(f"wrist.{s}")]
        back = sx * np.cross(knuckles[0] - wrist, knuckles[3] - wrist)  # index x little knuckle
        assert back[2] > 0.9 * np.linalg.norm(back)


def test_posed_smpl24_joints_are_exactly_the_posed_anny_points(rigs):
    rng = np.random.default_rng(0)
    _, rig = rigs[2]
    q = random_quat_wxyz(rng, (5, 24))
    root = rng.normal(0, 1, (5, 3))
    fk = forward_kinematics(q, rig.offsets, root)
    flexion = sample_hand_flexion(rng, 5, 30.0)
    heads = posed_bone_heads(rig.rest, rig.bone_rotations(fk.rotations, finger_curls(rig, flexion)), root)
    np.testing.assert_allclose(rig.joints_from_heads(heads), fk.positions, atol=1e-9)


def test_numpy_skinning_is_annys_own(rigs):
    phenotype, rig = rigs[0]
    clip = generate_clip(None, seed=0, index=0, offsets=rig.offsets, kind="walk")
    fk = forward_kinematics(clip.rotations_quat_wxyz[::15], rig.offsets, clip.root_translation[::15])
    bones = rig.bone_rotations(fk.rotations)
    ours = skinned_vertices(rig.rest, bones, fk.positions[:, 0])
    theirs = anny_skinned_vertices(phenotype.anny_kwargs(), bones, fk.positions[:, 0], rig.rest)
    assert np.abs(ours - theirs).max() < 1e-6
    assert np.abs(ours[0] - rig.rest.vertices).max() > 0.2  # it really moved


def test_a_joint_moves_only_the_body_it_owns(rigs):
    """Bending the left elbow moves the left forearm and hand, and nothing else."""
    _, rig = rigs[0]
    assert set(rig.rest.bone_names) <= set(OWNER)
    rest_globals = np.tile(np.eye(3), (1, 24, 1, 1))
    bent = rest_globals.copy()
    elbow = JOINT_INDEX["left_elbow"]
    bent[0, [j for j in range(24) if j == elbow or _descends(j, elbow)]] = quat_wxyz_to_matrix(
        np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])  # 90 degrees about +Z
    )
    root = rig.rest.bone_heads[0]
    before = skinned_vertices(rig.rest, rig.bone_rotations(rest_globals), root)[0]
    after = skinned_vertices(rig.rest, rig.bone_rotations(bent), root)[0]
    moved = np.linalg.norm(after - before, axis=1) > 1e-6
    names = rig.rest.bone_names
    owner_of = np.array([OWNER[names[b]] for b in rig.rest.weight_bones[:, 0]])  # each vertex's main bone
    assert moved[np.isin(owner_of, ["left_wrist", "left_hand"])].all()
    assert not moved[np.isin(owner_of, ["right_wrist", "right_hand", "head", "left_knee", "pelvis"])].any()


def _descends(j: int, ancestor: int) -> bool:
    while PARENTS[j] >= 0:
        j = PARENTS[j]
        if j == ancestor:
            return True
    return False


def test_hand_poses_vary_smoothly_and_deterministically(rigs):
    a = sample_hand_flexion(np.random.default_rng(5), 300, 30.0)
    b = sample_hand_flexion(np.random.default_rng(5), 300, 30.0)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (300, 2, 5, 3)
    assert np.abs(np.diff(a, axis=0)).max() < 20.0  # degrees per frame: blends, no jumps
    assert np.ptp(a[:, 0], axis=0).max() > 30.0  # the pose changes over 10 s
    assert not np.allclose(a[:, 0], a[:, 1])  # each hand its own
    # A fist brings the fingertips closer to the wrist than an open hand.
    _, rig = rigs[0]
    names = rig.rest.bone_names
    tip = names.index("finger3-3.L")
    wrist = names.index("wrist.L")
    reach = {}
    for pose in ("open", "fist"):
        flex = np.broadcast_to(HAND_POSES[pose], (1, 2, 5, 3))
        heads = posed_bone_heads(
            rig.rest,
            rig.bone_rotations(np.tile(np.eye(3), (1, 24, 1, 1)), finger_curls(rig, flex)),
            rig.rest.bone_heads[0],
        )
        reach[pose] = np.linalg.norm(heads[0, tip] - heads[0, wrist])
    assert reach["fist"] < reach["open"] - 0.02
