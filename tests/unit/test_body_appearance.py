"""Appearance sampling, material regions and the painted texture of the Anny body."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from datagen.scene.body.appearance import (
    SKIN_TYPES,
    Appearance,
    lab_to_linear_rgb,
    linear_rgb_to_lab,
    luminance,
    sample_appearance,
    skin_lab,
)
from datagen.scene.body.phenotype import Phenotype
from datagen.scene.body.regions import (
    GROUP_INDEX,
    PART_INDEX,
    REGION_INDEX,
    REGION_MATERIALS,
    REGION_NAMES,
    body_landmarks,
    face_labels,
    face_regions,
    point_regions,
)
from datagen.scene.body.texture import paint_texture, rasterize, uv_layout, value_noise, write_texture
from datagen.srgb import linear_to_srgb

TEXTURE_SIZE = 512  # enough texels per triangle for the checks, a quarter of the work of 1024


def _phenotype(female: bool, stage: str = "adult") -> Phenotype:
    return dataclasses.replace(Phenotype.default(), female=female, life_stage=stage)


@pytest.fixture(scope="module")
def rest():
    """Anny's default rest body (the model build, about 5 s, is paid once per module)."""
    from datagen.scene.body.anny_model import anny_rest

    return anny_rest(Phenotype.default().anny_kwargs())


@pytest.fixture(scope="module")
def labels(rest):
    return face_labels(rest)


def _look(**changes) -> Appearance:
    return dataclasses.replace(Appearance.default(), **changes)


# -- appearance ---------------------------------------------------------------------------


def test_appearance_is_deterministic_per_id_and_varies_across_ids():
    p = _phenotype(True)
    assert sample_appearance(7, p) == sample_appearance(7, p)
    looks = [sample_appearance(i, p) for i in range(40)]
    assert len({a.skin_rgb for a in looks}) == 40
    assert len({a.shirt_rgb for a in looks}) > 30
    assert len({(a.shirt, a.shirt_pattern, a.legwear, a.hair_style) for a in looks}) > 10
    assert all(a.subject_id == i for i, a in enumerate(looks))


def test_appearance_to_dict_is_json_and_default_is_valid():
    a = sample_appearance(3, _phenotype(False))
    d = json.loads(json.dumps(a.to_dict()))
    assert d["skin_type"] == a.skin_type and d["shirt"] == a.shirt and len(d["skin_rgb"]) == 3
    Appearance.default()  # validates itself
    with pytest.raises(ValueError, match="skin_type"):
        _look(skin_type=7)
    with pytest.raises(ValueError, match="shirt"):
        _look(shirt="poncho")
    with pytest.raises(ValueError, match="shirt_rgb"):
        _look(shirt_rgb=(1.2, 0.0, 0.0))


def test_skin_types_are_balanced_and_ordered_by_luminance():
    looks = [sample_appearance(i, _phenotype(i % 2 == 0)) for i in range(600)]
    counts = np.bincount([a.skin_type for a in looks], minlength=7)[1:]
    assert counts.min() > 70 and counts.max() < 130  # uniform over six: 100 each
    rng = np.random.default_rng(0)
    means = []
    for skin_type in SKIN_TYPES:
        lum = [luminance(lab_to_linear_rgb(skin_lab(rng, skin_type))) for _ in range(200)]
        assert np.std(lum) > 0.005  # varied within a type
        means.append(np.mean(lum))
    assert np.all(np.diff(means) < 0), means
    # Measured skin reflectances: about 0.4 (type I) down to a few percent (type VI).
    assert 0.3 < means[0] < 0.55 and 0.03 < means[-1] < 0.15


def test_lab_round_trip():
    lab = np.array([[62.0, 10.0, 17.5], [35.0, 9.0, 13.0], [90.0, 0.0, 0.0]])
    np.testing.assert_allclose(linear_rgb_to_lab(lab_to_linear_rgb(lab)), lab, atol=0.05)


def test_hair_and_clothes_follow_sex_and_age():
    women = [sample_appearance(i, _phenotype(True)) for i in range(300)]
    men = [sample_appearance(i, _phenotype(False, "elderly")) for i in range(300)]
    teens = [sample_appearance(i, _phenotype(False, "teenager")) for i in range(300)]
    assert sum(a.hair_style == "long" for a in women) > 140
    assert sum(a.hair_style in ("bald", "balding") for a in men) > 90
    assert not any(a.hair_style in ("bald", "balding") for a in teens)
    grey = sum(luminance(a.hair_rgb) > 0.2 and abs(a.hair_rgb[0] - a.hair_rgb[2]) < 0.1 for a in men)
    assert grey > 150  # most elderly hair is grey or white
    for a in women:
        if a.shirt_pattern != "solid":  # a pattern is visible: its colours differ in lightness
            l0, l1 = linear_rgb_to_lab(a.shirt_rgb)[0], linear_rgb_to_lab(a.shirt_pattern_rgb)[0]
            assert abs(l0 - l1) >= 15.0


# -- regions ------------------------------------------------------------------------------


def _regions(rest, **changes) -> np.ndarray:
    r = face_regions(rest, _look(**changes))
    assert r.shape == (len(rest.faces),) and r.dtype == np.uint8 and r.max() < len(REGION_NAMES)
    return r


def test_region_materials_cover_every_region():
    assert set(REGION_MATERIALS) == set(REGION_NAMES)
    for m in REGION_MATERIALS.values():
        assert 0.0 <= m.roughness <= 1.0 and 0.0 <= m.sheen <= 1.0 and 0.0 <= m.subsurface <= 1.0


def test_shoes_are_the_feet(rest, labels):
    r = _regions(rest)
    shoes = r == REGION_INDEX["shoes"]
    assert np.array_equal(shoes, labels.part == PART_INDEX["foot"])
    ankle = body_landmarks(rest).ankle
    assert labels.centroid[shoes, 2].max() < ankle[2] + 0.05
    assert np.all(np.abs(labels.centroid[shoes, 0]) > 0.05)


def test_shirt_covers_the_chest(rest, labels):
    lm = body_landmarks(rest)
    c = labels.centroid
    chest = (
        (labels.part == PART_INDEX["body"])
        & (np.abs(c[:, 0]) < 0.08)
        & (c[:, 2] > lm.root[2] + 0.35 * lm.trunk_height)
        & (c[:, 2] < lm.neck_front[2] - 0.05)
    )
    assert chest.sum() > 100
    for shirt in ("tshirt", "long_sleeve", "tank_top"):
        for neckline in ("crew", "v", "scoop"):
            r = _regions(rest, shirt=shirt, neckline=neckline)
            low_chest = chest & (c[:, 2] < lm.neck_front[2] - 0.13)  # below the deepest neckline
            assert np.all(r[low_chest] == REGION_INDEX["shirt"]), (shirt, neckline)
    crew = _regions(rest, neckline="crew")
    v = _regions(rest, neckline="v")
    assert np.mean(crew[chest] == REGION_INDEX["shirt"]) > np.mean(v[chest] == REGION_INDEX["shirt"]) > 0.8


def test_sleeves(rest, labels):
    lm = body_landmarks(rest)
    c = labels.centroid
    arm = labels.part == PART_INDEX["body"]
    folded = np.column_stack([np.abs(c[:, 0]), c[:, 1:]])
    near_wrist = arm & (np.linalg.norm(folded - lm.wrist, axis=1) < 0.04)
    forearm = arm & (labels.group == GROUP_INDEX["forearm"])
    upper_arm = arm & (labels.group == GROUP_INDEX["upper_arm"])
    assert near_wrist.sum() > 10
    long = _regions(rest, shirt="long_sleeve")
    assert np.mean(long[near_wrist] == REGION_INDEX["shirt"]) > 0.9
    assert np.all(long[forearm | upper_arm] == REGION_INDEX["shirt"])
    tee = _regions(rest, shirt="tshirt", sleeve_length=0.5)
    assert np.all(tee[forearm] == REGION_INDEX["skin"])
    upper = tee[upper_arm]
    assert 0.2 < np.mean(upper == REGION_INDEX["shirt"]) < 0.8
    tank = _regions(rest, shirt="tank_top")
    assert np.all(tank[upper_arm | forearm] == REGION_INDEX["skin"])
    assert np.all(_regions(rest)[labels.part == PART_INDEX["hand"]] == REGION_INDEX["skin"])


def test_shorts_leave_the_knees_bare(rest, labels):
    lm = body_landmarks(rest)
    c = labels.centroid
    folded = np.column_stack([np.abs(c[:, 0]), c[:, 1:]])
    knee = (labels.part == PART_INDEX["body"]) & (np.linalg.norm(folded - lm.knee, axis=1) < 0.06)
    assert knee.sum() > 20
    shorts = _regions(rest, legwear="shorts", shorts_length=0.8)
    trousers = _regions(rest, legwear="trousers")
    assert np.all(shorts[knee] == REGION_INDEX["skin"])
    assert np.all(trousers[knee] == REGION_INDEX["legwear"])
    crotch = (labels.part == PART_INDEX["body"]) & (np.abs(c[:, 0]) < 0.03) & (c[:, 2] < lm.root[2] - 0.05)
    assert crotch.any() and np.all(shorts[crotch] == REGION_INDEX["legwear"])


def test_head_regions(rest, labels):
    head = labels.part == PART_INDEX["head"]
    for style in ("bald", "balding", "buzz", "short", "long"):
        r = _regions(rest, hair_style=style)
        hair = r == REGION_INDEX["hair"]
        assert np.all(head[hair])
        assert (hair.sum() == 0) == (style == "bald")
    short, long = (np.sum(_regions(rest, hair_style=s) == REGION_INDEX["hair"]) for s in ("short", "long"))
    assert long > 1.5 * short
    r = _regions(rest)
    lips = labels.centroid[r == REGION_INDEX["lips"]]
    lm = body_landmarks(rest)
    assert len(lips) > 50 and np.all(np.abs(lips[:, 2] - lm.mouth[2]) < 0.02)
    assert np.all(r[labels.part == PART_INDEX["eye_front"]] == REGION_INDEX["eyes"])
    assert np.all(r[labels.part == PART_INDEX["tongue"]] == REGION_INDEX["mouth"])


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"shirt": "long_sleeve", "neckline": "v", "legwear": "shorts", "hair_style": "long"},
        {"shirt": "tank_top", "neckline": "scoop", "hair_style": "balding", "shirt_hem": 0.07},
    ],
)
def test_regions_are_left_right_symmetric(rest, labels, changes):
    r = _regions(rest, **changes)
    c = labels.centroid
    distance, mirror = cKDTree(c).query(c * np.array([-1.0, 1.0, 1.0]))
    matched = distance < 1e-4  # the faces whose mirror image is a face of the mesh
    assert matched.mean() > 0.95
    assert np.mean(r[matched] == r[mirror[matched]]) > 0.998


# -- texture ------------------------------------------------------------------------------


def test_rasterize_covers_a_triangle_by_its_area():
    tri = np.array([[[10.0, 10.0], [90.0, 20.0], [30.0, 80.0]]])
    face, bary = rasterize(tri, 100, 100)
    area = 0.5 * abs((80.0 * 70.0) - (10.0 * 20.0))
    assert abs((face == 0).sum() - area) < 0.03 * area
    rows, cols = np.nonzero(face == 0)
    recon = np.einsum("nk,kd->nd", bary[rows, cols], tri[0])
    np.testing.assert_allclose(recon, np.column_stack([cols + 0.5, rows + 0.5]), atol=1e-3)
    assert np.all(bary[face < 0] == 0)


def test_value_noise_is_smooth_and_in_range():
    rng = np.random.default_rng(1)
    p = rng.uniform(-1, 1, (20000, 3))
    n = value_noise(p, 0.05, seed=3, octaves=2)
    assert n.min() >= 0.0 and n.max() <= 1.0 and 0.4 < n.mean() < 0.6 and n.std() > 0.05
    near = value_noise(p + 1e-4, 0.05, seed=3, octaves=2)
    assert np.abs(near - n).max() < 0.02
    assert not np.allclose(value_noise(p, 0.05, seed=4), value_noise(p, 0.05, seed=3))


def _texture(rest, look: Appearance) -> tuple[np.ndarray, np.ndarray, Appearance]:
    regions = face_regions(rest, look)
    return paint_texture(rest, regions, look, size=TEXTURE_SIZE), regions, look


def _region_texels(rest, painted: tuple[np.ndarray, np.ndarray, Appearance], region: str) -> np.ndarray:
    """(N, 3) texels of the triangles of ``region`` that no cut line crosses (their three corners agree)."""
    image, regions, look = painted
    labels = face_labels(rest)
    corners = point_regions(
        rest.vertices[rest.faces].reshape(-1, 3),
        np.repeat(labels.part, 3),
        np.repeat(labels.group, 3),
        body_landmarks(rest),
        look,
    ).reshape(-1, 3)
    whole = np.all(corners == REGION_INDEX[region], axis=1) & (regions == REGION_INDEX[region])
    layout = uv_layout(rest.face_uvs, image.shape[0])
    sel = whole[layout.face]
    return image[layout.rows[sel], layout.cols[sel]]


def test_texture_is_deterministic_finite_and_filled(rest):
    look = sample_appearance(5, _phenotype(True))
    a = _texture(rest, look)[0]
    b = _texture(rest, look)[0]
    assert a.shape == (TEXTURE_SIZE, TEXTURE_SIZE, 3) and a.dtype == np.float32
    assert np.array_equal(a, b)
    assert np.all(np.isfinite(a)) and a.min() >= 0.0 and a.max() <= 1.0
    layout = uv_layout(rest.face_uvs, TEXTURE_SIZE)
    empty = np.ones((TEXTURE_SIZE, TEXTURE_SIZE), dtype=bool)
    empty[layout.rows, layout.cols] = False
    assert 0.2 < empty.mean() < 0.6
    # Gaps take their nearest island's colours: no black background at island borders.
    assert np.all(a[empty].max(axis=1) > 0.0)
    other = sample_appearance(6, _phenotype(True))
    assert not np.allclose(_texture(rest, other)[0], a)


def test_texture_regions_have_their_colours(rest):
    look = _look(shirt_rgb=(0.6, 0.1, 0.1), legwear_rgb=(0.05, 0.1, 0.3), shoes_rgb=(0.2, 0.6, 0.2))
    painted = _texture(rest, look)
    for region, rgb, tol in (("shirt", look.shirt_rgb, 0.08), ("legwear", look.legwear_rgb, 0.12)):
        texels = _region_texels(rest, painted, region)
        median = np.median(texels, axis=0)
        np.testing.assert_allclose(median, rgb, rtol=tol, atol=0.005)
        assert np.mean(np.all(np.abs(texels - rgb) <= 0.15 * np.asarray(rgb) + 0.01, axis=1)) > 0.9
    shoes = _region_texels(rest, painted, "shoes")
    assert np.mean(np.all(np.abs(shoes - look.shoes_rgb) < 0.1, axis=1)) > 0.6  # the rest is the sole
    skin = _region_texels(rest, painted, "skin")
    np.testing.assert_allclose(np.median(skin, axis=0), look.skin_rgb, rtol=0.1)


def test_texture_patterns(rest):
    white, navy = (0.8, 0.8, 0.8), (0.02, 0.03, 0.1)
    solid = _look(shirt="long_sleeve", shirt_rgb=navy, shirt_pattern_rgb=navy)
    stripes = dataclasses.replace(
        solid, shirt_pattern="stripes", shirt_pattern_rgb=white, shirt_pattern_duty=0.4, shirt_pattern_scale_m=0.04
    )
    checks = dataclasses.replace(stripes, shirt_pattern="checks", shirt_pattern_duty=0.5)
    prints = dataclasses.replace(stripes, shirt_pattern="print", shirt_pattern_scale_m=0.06)
    texels = {}
    for name, look in (("solid", solid), ("stripes", stripes), ("checks", checks), ("print", prints)):
        texels[name] = _region_texels(rest, _texture(rest, look), "shirt")[:, 0]
    assert texels["solid"].std() < 0.005
    for name in ("stripes", "checks", "print"):
        assert texels[name].std() > 0.15, name
    light = {name: np.mean(t > 0.4) for name, t in texels.items()}
    assert abs(light["stripes"] - 0.4) < 0.08  # the duty share of the second colour
    # Gingham: a quarter full second colour, half the mix of both, a quarter the base.
    mid = np.mean((texels["checks"] > 0.3) & (texels["checks"] < 0.5))
    assert abs(light["checks"] - 0.55) < 0.15 and 0.3 < mid < 0.7
    assert 0.15 < light["print"] < 0.7


def test_write_texture_round_trips(tmp_path):
    import OpenImageIO as oiio

    rng = np.random.default_rng(2)
    image = rng.uniform(0.0, 1.0, (48, 64, 3)).astype(np.float32)
    path = write_texture(tmp_path / "body.png", image)
    assert path.exists() and not list(tmp_path.glob(".*"))
    back = oiio.ImageBuf(str(path)).get_pixels(oiio.UINT8)
    assert back.shape == (48, 64, 3)
    np.testing.assert_array_equal(back, np.round(linear_to_srgb(image) * 255).astype(np.uint8))
    with pytest.raises(ValueError, match="non-finite"):
        write_texture(tmp_path / "bad.png", np.full((4, 4, 3), np.nan, dtype=np.float32))
