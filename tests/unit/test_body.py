"""The parametric body: shape sampling, proportions, the skinned mesh, regions, appearance."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

from datagen.kinematics import forward_kinematics
from datagen.kinematics import rest_positions as chain_rest_positions
from datagen.rotations import axis_angle_to_quat_wxyz
from datagen.scene.body import (
    REGION_NAMES,
    Appearance,
    BodyShape,
    body_subject_key,
    build_body_mesh,
    parse_body_subject_key,
    rest_offsets,
    rest_positions,
    sample_appearance,
    sample_body_shape,
    shirt_pattern_mask,
    skin_vertices,
)
from datagen.scene.body.mesh import default_voxel_size
from datagen.scene.body.mesh_preview import save_body_preview
from datagen.scene.body.proportions import ankle_height, head_top_above_head_joint
from datagen.scene.body.topology import (
    face_normals,
    is_consistently_oriented,
    is_watertight,
    num_components,
    signed_volume,
    winding_numbers,
)
from datagen.skeleton import JOINT_INDEX, JOINT_NAMES, MIRROR_INDICES, canonical_rest_offsets, leg_length

MIRROR_X = np.array([-1.0, 1.0, 1.0])
LEFT_LEG = [JOINT_INDEX[n] for n in ("left_hip", "left_knee", "left_ankle", "left_foot")]
RIGHT_LEG = [JOINT_INDEX[n] for n in ("right_hip", "right_knee", "right_ankle", "right_foot")]
TRUNK = [JOINT_INDEX[n] for n in ("pelvis", "spine1", "spine2", "spine3", "neck", "head")]


def identity_pose(num_frames: int = 1) -> np.ndarray:
    q = np.zeros((num_frames, 24, 4))
    q[..., 0] = 1.0
    return q


# ---------------------------------------------------------------- fixtures: one build each


@pytest.fixture(scope="module")
def canonical_mesh():
    return build_body_mesh(BodyShape.canonical(), Appearance.default())


@pytest.fixture(scope="module")
def subject_mesh():
    """A sampled subject, dressed for contrast with the canonical one: shorts, long sleeves, long hair."""
    shape = sample_body_shape(138)  # the shortest of the first 500 ids, female-typical
    appearance = dataclasses.replace(sample_appearance(138), legwear="shorts", sleeves="long", hair_style="long")
    return build_body_mesh(shape, appearance)


@pytest.fixture(scope="module", params=["canonical", "subject"])
def mesh(request, canonical_mesh, subject_mesh):
    return canonical_mesh if request.param == "canonical" else subject_mesh


# ---------------------------------------------------------------- shape sampling


def test_shape_sampling_is_deterministic_per_id_and_ids_differ():
    assert sample_body_shape(42) == sample_body_shape(42)
    shapes = [sample_body_shape(i) for i in range(20)]
    assert len({s.stature_m for s in shapes}) == 20
    assert sample_body_shape(42).subject_id == 42
    assert sample_body_shape(42).subject_key == "body:0042"


def test_subject_key_round_trips_and_rejects_bad_ids():
    assert body_subject_key(42) == "body:0042"
    assert body_subject_key(12345) == "body:12345"
    assert parse_body_subject_key("body:0042") == 42
    with pytest.raises(ValueError):
        parse_body_subject_key("cmu:07")
    with pytest.raises(ValueError):
        body_subject_key(-1)
    with pytest.raises(TypeError):
        sample_body_shape(True)


def test_sampled_population_spans_adults_with_plausible_correlations():
    shapes = [sample_body_shape(i) for i in range(500)]
    stature = np.array([s.stature_m for s in shapes])
    sex = np.array([s.sex_blend for s in shapes])
    shoulder = np.array([s.shoulder_width_m for s in shapes]) / stature
    hip = np.array([s.hip_width_m for s in shapes]) / stature
    bmi = np.array([s.bmi for s in shapes])
    girth = np.array([s.torso_girth for s in shapes])
    assert stature.min() >= 1.50 and stature.max() <= 2.00
    assert stature.min() < 1.56 and stature.max() > 1.90
    assert (sex < 0.1).sum() > 50 and (sex > 0.9).sum() > 50  # both ends of the blend
    assert np.corrcoef(sex, stature)[0, 1] < -0.4  # female-typical bodies are shorter
    assert np.corrcoef(sex, shoulder)[0, 1] < -0.3  # ... have relatively narrower shoulders
    assert np.corrcoef(sex, hip)[0, 1] > 0.3  # ... and wider hips
    assert np.corrcoef(bmi, girth)[0, 1] > 0.7
    assert 17.0 <= bmi.min() and bmi.max() <= 38.0
    masses = np.array([s.body_mass_kg for s in shapes])
    assert 40 < masses.min() and masses.max() < 150


def test_body_shape_rejects_out_of_range_values():
    with pytest.raises(ValueError):
        dataclasses.replace(BodyShape.canonical(), sex_blend=1.5)
    with pytest.raises(ValueError):
        dataclasses.replace(BodyShape.canonical(), stature_m=float("nan"))


# ---------------------------------------------------------------- proportions


def test_canonical_shape_reproduces_the_canonical_skeleton():
    np.testing.assert_allclose(rest_offsets(BodyShape.canonical()), canonical_rest_offsets(), atol=1e-12)


@pytest.mark.parametrize("subject_id", [0, 138, 286, 422, 777])
def test_rest_offsets_are_symmetric_rooted_and_stand_on_the_floor(subject_id):
    shape = sample_body_shape(subject_id)
    offsets = rest_offsets(shape)
    positions = rest_positions(shape)
    assert offsets.shape == (24, 3) and positions.shape == (24, 3)
    assert np.all(offsets[0] == 0.0)
    # Exact mirror symmetry: offsets'[j] = M offsets[mirror(j)].
    np.testing.assert_array_equal(offsets[list(MIRROR_INDICES)] * MIRROR_X, offsets)
    # World positions are FK of the offsets from the pelvis height.
    np.testing.assert_allclose(chain_rest_positions(offsets) + positions[0], positions, atol=1e-12)
    # Shoulder and hip joints sit at +-width/2.
    assert positions[JOINT_INDEX["left_shoulder"], 0] == pytest.approx(shape.shoulder_width_m / 2)
    assert positions[JOINT_INDEX["left_hip"], 0] == pytest.approx(shape.hip_width_m / 2)
    # Feet on the floor: ankles at the ankle height, the toe joints just above the floor.
    for side in ("left", "right"):
        assert positions[JOINT_INDEX[f"{side}_ankle"], 2] == pytest.approx(ankle_height(shape))
        assert 0.0 < positions[JOINT_INDEX[f"{side}_foot"], 2] < 0.05
    # Standing height: the scalp top above the head joint adds up to the stature.
    top = positions[JOINT_INDEX["head"], 2] + head_top_above_head_joint(shape)
    assert top == pytest.approx(shape.stature_m, abs=1e-9)
    # Leg length follows stature and the leg ratio.
    canonical_leg = leg_length(canonical_rest_offsets())
    expected = canonical_leg * shape.stature_m / 1.75 * shape.leg_ratio
    assert leg_length(offsets) == pytest.approx(expected, rel=1e-9)


def test_taller_subjects_have_longer_bones():
    a, b = sorted([sample_body_shape(i) for i in range(40)], key=lambda s: s.stature_m)[::39]
    assert np.linalg.norm(rest_offsets(b), axis=1).sum() > 1.1 * np.linalg.norm(rest_offsets(a), axis=1).sum()


# ---------------------------------------------------------------- mesh: topology and geometry


def test_mesh_is_watertight_outward_and_connected(mesh):
    assert is_watertight(mesh.faces)
    assert is_consistently_oriented(mesh.faces)
    assert num_components(mesh.faces, mesh.num_vertices) == 1
    assert len(np.unique(mesh.faces)) == mesh.num_vertices  # no stray vertices
    volume = signed_volume(mesh.vertices, mesh.faces)
    # Positive (outward winding) and plausible: a body's density is about 1 kg/l.
    assert 0.6 * mesh.shape.body_mass_kg / 1000 < volume < 1.4 * mesh.shape.body_mass_kg / 1000


def test_mesh_size_and_extent(mesh):
    assert 20_000 <= mesh.num_vertices <= 60_000
    # A closed surface: F = 2V - 4 + 4g. The short-haired body is a sphere (g = 0); long
    # hair resting on the nape may close a small tunnel on each side.
    genus = (len(mesh.faces) - 2 * mesh.num_vertices + 4) / 4
    assert genus == int(genus) and genus <= 2
    if mesh.shape == BodyShape.canonical():
        assert genus == 0
    assert mesh.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # flat soles on the floor
    assert mesh.shape.stature_m - 0.01 < mesh.vertices[:, 2].max() < mesh.shape.stature_m + 0.03  # + hair
    arm_span = np.ptp(mesh.vertices[:, 0])
    assert 0.9 * mesh.shape.stature_m < arm_span < 1.1 * mesh.shape.stature_m


def test_normals_point_outward_and_agree_with_the_winding(mesh):
    fn = face_normals(mesh.vertices, mesh.faces)
    vn_mean = mesh.normals[mesh.faces].mean(axis=1)
    assert np.mean(np.einsum("ij,ij->i", fn, vn_mean) > 0) > 0.999
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-9)
    # Outward: a step along the normal leaves the body, a step against it enters.
    step = 0.3 * mesh.voxel_size
    outside = mesh.signed_distance(mesh.vertices + step * mesh.normals)
    inside = mesh.signed_distance(mesh.vertices - step * mesh.normals)
    assert np.mean(outside > 0) > 0.99 and np.mean(inside < 0) > 0.99


def test_mesh_is_mirror_symmetric(mesh):
    dist, _ = cKDTree(mesh.vertices).query(mesh.vertices * MIRROR_X)
    assert dist.max() < 1e-9
    np.testing.assert_allclose(mesh.vertices[mesh.mirror], mesh.vertices * MIRROR_X, atol=1e-12)
    mirrored_faces = {tuple(sorted(f)) for f in mesh.mirror[mesh.faces]}
    assert mirrored_faces == {tuple(sorted(f)) for f in mesh.faces}
    assert np.array_equal(mesh.regions[mesh.mirror], mesh.regions)


def test_every_joint_is_inside_the_mesh(mesh):
    w = winding_numbers(mesh.vertices, mesh.faces, mesh.joint_positions)
    assert np.all(w > 0.9), dict(zip(JOINT_NAMES, np.round(w, 2)))
    assert np.all(mesh.signed_distance(mesh.joint_positions) < 0)


@pytest.mark.parametrize(
    "joint,child",
    [
        ("left_elbow", "left_wrist"),
        ("left_wrist", "left_hand"),
        ("left_knee", "left_ankle"),
        ("left_shoulder", "left_elbow"),
    ],
)
def test_limb_joints_sit_near_the_centre_of_their_cross_section(mesh, joint, child):
    j, c = mesh.joint_positions[JOINT_INDEX[joint]], mesh.joint_positions[JOINT_INDEX[child]]
    axis = (c - j) / np.linalg.norm(c - j)
    rel = mesh.vertices - j
    along = rel @ axis
    radial = np.linalg.norm(rel - along[:, None] * axis, axis=1)
    ring = (np.abs(along) < 0.6 * mesh.voxel_size) & (radial < 0.09)
    assert ring.sum() > 8
    centre = mesh.vertices[ring].mean(axis=0)
    mean_radius = radial[ring].mean()
    assert np.linalg.norm(centre - j) < 0.3 * mean_radius


# ---------------------------------------------------------------- skinning


def test_weights_sum_to_one_with_few_influences_and_are_symmetric(mesh):
    w = mesh.weights
    assert w.shape == (mesh.num_vertices, 24)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(w >= 0)
    assert (w > 0).sum(axis=1).max() <= 4
    np.testing.assert_allclose(w[mesh.mirror][:, list(MIRROR_INDICES)], w, atol=1e-12)
    idx, top = mesh.top_influences()
    np.testing.assert_allclose(top.sum(axis=1), 1.0, atol=1e-12)


def test_limbs_never_follow_the_other_limb_or_the_torso(mesh):
    parts = np.array(mesh.parts)
    thigh = parts == "left_thigh"
    assert thigh.sum() > 100
    assert np.all(mesh.weights[thigh][:, RIGHT_LEG] == 0)
    hand = np.isin(parts, ["left_hand", "left_fingers", "left_thumb"])
    assert hand.sum() > 50
    assert np.all(mesh.weights[hand][:, TRUNK] == 0)
    # The hand and fingers are owned by the wrist and hand joints.
    owners = mesh.weights[hand][:, [JOINT_INDEX["left_wrist"], JOINT_INDEX["left_hand"]]].sum(axis=1)
    assert owners.mean() > 0.9
    # The face follows the head, not the neck.
    face = np.isin(parts, ["nose", "left_eye", "lips", "chin"])
    assert mesh.weights[face][:, JOINT_INDEX["head"]].mean() > 0.9


def test_identity_pose_reproduces_the_rest_mesh(canonical_mesh):
    m = canonical_mesh
    posed = skin_vertices(m, identity_pose(2), np.repeat(m.joint_positions[:1], 2, axis=0), m.offsets)
    assert posed.shape == (2, m.num_vertices, 3)
    np.testing.assert_allclose(posed, np.broadcast_to(m.vertices, posed.shape), atol=1e-12)
    # A root translation moves every vertex by it.
    moved = skin_vertices(m, identity_pose(), m.joint_positions[:1] + [[1.0, -2.0, 0.5]])
    np.testing.assert_allclose(moved[0], m.vertices + [1.0, -2.0, 0.5], atol=1e-12)


def test_bending_the_left_elbow_moves_the_left_forearm_only(canonical_mesh):
    m = canonical_mesh
    q = identity_pose()
    q[0, JOINT_INDEX["left_elbow"]] = axis_angle_to_quat_wxyz(np.array([0.0, 0.0, np.pi / 2]))
    posed = skin_vertices(m, q, m.joint_positions[:1], m.offsets)[0]
    moved = np.linalg.norm(posed - m.vertices, axis=1)
    parts = np.array(m.parts)
    elbow, wrist = m.joint_positions[JOINT_INDEX["left_elbow"]], m.joint_positions[JOINT_INDEX["left_wrist"]]
    # Fingertips swing through a quarter circle around the elbow.
    fingers = parts == "left_fingers"
    assert moved[fingers].min() > 0.2
    # Forearm vertices past the elbow's blend zone move rigidly with the forearm.
    fk = forward_kinematics(q, m.offsets, m.joint_positions[:1])
    rot, pos = fk.rotations[0, JOINT_INDEX["left_elbow"]], fk.positions[0, JOINT_INDEX["left_elbow"]]
    distal = (parts == "left_forearm") & (m.vertices[:, 0] > elbow[0] + 0.6 * (wrist[0] - elbow[0]))
    assert distal.sum() > 50
    np.testing.assert_allclose(posed[distal], (m.vertices[distal] - elbow) @ rot.T + pos, atol=1e-9)
    # The right side, the legs and the head do not move at all.
    still = (
        (m.vertices[:, 0] < 0.0)
        | (m.vertices[:, 2] < m.joint_positions[JOINT_INDEX["left_hip"], 2])
        | (m.vertices[:, 2] > m.joint_positions[JOINT_INDEX["neck"], 2])
    )
    assert np.abs(posed[still] - m.vertices[still]).max() < 1e-12
    # The upper arm near the shoulder does not move either.
    shoulder_x = m.joint_positions[JOINT_INDEX["left_shoulder"], 0]
    upper = (parts == "left_upper_arm") & (m.vertices[:, 0] < shoulder_x + 0.4 * (elbow[0] - shoulder_x))
    assert moved[upper].max() < 1e-9


def test_skin_vertices_checks_shapes(canonical_mesh):
    with pytest.raises(ValueError):
        skin_vertices(canonical_mesh, np.zeros((1, 22, 4)), np.zeros((1, 3)))


# ---------------------------------------------------------------- regions and appearance


def region_of(mesh, mask) -> set[str]:
    return {REGION_NAMES[r] for r in np.unique(mesh.regions[mask])}


def test_regions_cover_face_hands_feet_and_clothes(canonical_mesh):
    m = canonical_mesh
    parts = np.array(m.parts)
    assert set(REGION_NAMES) >= {"skin", "hair", "eyes", "lips", "shirt", "legwear", "shoes"}
    for name in REGION_NAMES:
        assert m.region_mask(name).sum() > 10, name
    assert region_of(m, parts == "nose") == {"skin"}
    assert region_of(m, np.isin(parts, ["left_hand", "left_fingers", "left_thumb"])) == {"skin"}
    assert region_of(m, np.isin(parts, ["left_eye", "left_iris"])) <= {"eyes", "eye_whites"}
    assert "eyes" in region_of(m, parts == "left_iris")
    assert region_of(m, parts == "lips") == {"lips"}
    assert region_of(m, parts == "hair") == {"hair"}
    soles = m.vertices[:, 2] < 0.02
    assert region_of(m, soles) == {"shoes"}
    assert region_of(m, parts == "left_thigh") == {"legwear"}
    chest = (parts == "chest") & (m.vertices[:, 2] < m.joint_positions[JOINT_INDEX["spine3"], 2])
    assert region_of(m, chest) == {"shirt"}
    # Short sleeves and trousers (the default appearance): bare forearms, covered shins.
    assert region_of(m, parts == "left_forearm") == {"skin"}
    assert region_of(m, parts == "left_shin") <= {"legwear", "shoes"}
    assert m.face_regions.shape == (len(m.faces),)


def test_regions_follow_the_garment_choice(subject_mesh):
    m = subject_mesh  # shorts and long sleeves
    parts = np.array(m.parts)
    shin = (parts == "left_shin") & (m.vertices[:, 2] > 0.2)
    assert region_of(m, shin) == {"skin"}
    forearm = (parts == "left_forearm") & (m.vertices[:, 0] < m.joint_positions[JOINT_INDEX["left_wrist"], 0] - 0.03)
    assert region_of(m, forearm) == {"shirt"}
    assert region_of(m, np.isin(parts, ["left_hand", "left_fingers"])) == {"skin"}


def test_appearance_is_deterministic_and_in_range():
    assert sample_appearance(7) == sample_appearance(7)
    looks = [sample_appearance(i) for i in range(300)]
    assert len({a.skin_rgb for a in looks}) == 300
    for a in looks:
        for field in dataclasses.fields(a):
            if field.name.endswith("_rgb"):
                rgb = np.asarray(getattr(a, field.name))
                assert rgb.shape == (3,) and np.all((0 <= rgb) & (rgb <= 1)), (field.name, rgb)
    assert {a.skin_type for a in looks} == {1, 2, 3, 4, 5, 6}
    assert {a.shirt_pattern for a in looks} == {"solid", "stripes", "checks"}
    assert {a.hair_style for a in looks} == {"short", "long", "none"}
    assert {a.legwear for a in looks} == {"trousers", "shorts"} and {a.sleeves for a in looks} == {"short", "long"}
    # Skin types run from light to dark.
    lum = {t: np.mean([np.mean(a.skin_rgb) for a in looks if a.skin_type == t]) for t in range(1, 7)}
    assert all(lum[t] > lum[t + 1] for t in range(1, 6))
    # A Generator works too, and the same seed gives the same appearance.
    assert sample_appearance(np.random.default_rng(3)) == sample_appearance(np.random.default_rng(3))


def test_appearance_validation_and_patterns():
    with pytest.raises(ValueError):
        dataclasses.replace(Appearance.default(), skin_rgb=(1.2, 0.5, 0.5))
    with pytest.raises(ValueError):
        dataclasses.replace(Appearance.default(), shirt_pattern="polka")
    pts = np.stack([np.zeros(200), np.zeros(200), np.linspace(1.0, 1.4, 200)], axis=1)
    stripes = dataclasses.replace(Appearance.default(), shirt_pattern="stripes", shirt_pattern_scale_m=0.05)
    mask = shirt_pattern_mask(pts, stripes)
    assert 0.3 < mask.mean() < 0.5 and np.count_nonzero(np.diff(mask.astype(int))) >= 14
    assert not shirt_pattern_mask(pts, Appearance.default()).any()  # solid


# ---------------------------------------------------------------- voxel size and preview


def test_default_voxel_size_tracks_body_size():
    small = dataclasses.replace(BodyShape.canonical(), stature_m=1.55, bmi=20.0)
    large = dataclasses.replace(BodyShape.canonical(), stature_m=1.95, bmi=30.0)
    assert default_voxel_size(small) < default_voxel_size(BodyShape.canonical()) < default_voxel_size(large)
    assert default_voxel_size(BodyShape.canonical()) == pytest.approx(0.008)


def test_preview_png_shows_the_body(tmp_path, canonical_mesh):
    import matplotlib.image

    path = save_body_preview(
        canonical_mesh, Appearance.default(), tmp_path / "body.png", views=("front", "left"), height_px=200
    )
    image = matplotlib.image.imread(path)
    assert image.shape[0] == 200 and image.shape[1] > 200
    body = np.any(np.abs(image[..., :3] - np.array([0.82, 0.84, 0.86])) > 0.05, axis=-1)
    assert 0.05 < body.mean() < 0.6
