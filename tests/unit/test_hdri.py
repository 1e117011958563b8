import dataclasses
import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from datagen.atomic_file import file_sha256
from datagen.scene.floor import FLOOR_KINDS, FloorMaterial, GroundLook
from datagen.scene.hdri import (
    KIND_LUMINANCE_RANGES,
    KINDS,
    PHOTOGRAPHIC_NAMES,
    HdriReadError,
    PhotographicMapsNotFound,
    build_bank,
    find_photographic_maps,
    generate_environment,
    load_bank,
    photographic_count,
    read_hdri,
    sample_lighting,
    write_contact_sheet,
)
from datagen.scene.hdri import photographic as photographic_module
from datagen.scene.hdri.bank import MANIFEST_NAME
from datagen.scene.hdri.bank_contact_sheet import sheet_size
from datagen.scene.hdri.equirect import (
    direction_to_pixel,
    luminance,
    mean_luminance,
    pixel_directions,
    pixel_solid_angles,
    rotate_about_z,
)
from datagen.scene.hdri.photographic import LICENCE_BANK_FILE, LICENCE_NAME

SMALL = 128  # map width of the small test banks


@pytest.fixture(scope="module")
def small_bank(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("bank")
    build_bank(folder, count=8, seed=0, width=SMALL, photographic=0)
    return folder


@pytest.fixture(scope="module")
def mixed_bank(tmp_path_factory) -> Path:
    """The default bank's make-up (22 procedural + 8 photographic), procedural maps tiny."""
    folder = tmp_path_factory.mktemp("mixed")
    build_bank(folder, seed=0, width=32)
    return folder


@pytest.fixture
def bank_copy(small_bank, tmp_path) -> Path:
    """A private copy of the small bank that a test may change."""
    folder = tmp_path / "bank"
    shutil.copytree(small_bank, folder)
    return folder


def write_hdr(path: Path, image: np.ndarray) -> None:
    out = oiio.ImageOutput.create(str(path))
    assert out is not None, oiio.geterror()
    out.open(str(path), oiio.ImageSpec(image.shape[1], image.shape[0], 3, oiio.FLOAT))
    out.write_image(image.astype(np.float32))
    out.close()


# --- the map layout ---------------------------------------------------------------


def test_equirect_layout_matches_blender():
    h, w = 64, 128
    d = pixel_directions(h, w)
    np.testing.assert_allclose(d[h // 2, w // 2], [1, 0, 0], atol=0.05)  # middle: +X
    np.testing.assert_allclose(d[h // 2, w // 4], [0, 1, 0], atol=0.05)  # left quarter: +Y
    np.testing.assert_allclose(d[h // 2, 3 * w // 4], [0, -1, 0], atol=0.05)  # right quarter: -Y
    assert d[0, 0, 2] > 0.99 and d[-1, 0, 2] < -0.99  # top row zenith, bottom nadir
    assert pixel_solid_angles(h, w).sum() * w == pytest.approx(4 * np.pi)
    # Cycles: u = 0.5 - atan2(y, x) / 2 pi, v up from the bottom = 1 - acos(z) / pi.
    cr = direction_to_pixel(d, h, w)
    np.testing.assert_allclose(cr[..., 0], np.broadcast_to(np.arange(w) + 0.5, (h, w)), atol=1e-9)
    np.testing.assert_allclose(cr[..., 1], np.broadcast_to((np.arange(h) + 0.5)[:, None], (h, w)), atol=1e-9)


def test_mean_luminance_of_a_constant_map():
    image = np.ones((32, 64, 3), np.float32) * [2.0, 1.0, 0.5]
    assert mean_luminance(image) == pytest.approx(0.2126 * 2 + 0.7152 + 0.0722 * 0.5)


def test_rotation_about_z_moves_a_feature_counter_clockwise():
    h, w = 32, 64
    image = np.zeros((h, w, 3), np.float32)
    col, row = direction_to_pixel(np.array([1.0, 0, 0]), h, w).astype(int)  # +X
    image[row, col] = 1.0
    rotated = rotate_about_z(image, np.pi / 2)
    r, c = np.unravel_index(np.argmax(rotated[..., 0]), (h, w))
    np.testing.assert_allclose(pixel_directions(h, w)[r, c], [0, 1, 0], atol=0.1)  # now at +Y
    assert mean_luminance(rotated) == pytest.approx(mean_luminance(image))


# --- generated maps -----------------------------------------------------------------


def test_generation_is_deterministic_and_plausible():
    a = generate_environment(seed=3, index=0, width=SMALL)
    b = generate_environment(seed=3, index=0, width=SMALL)
    np.testing.assert_array_equal(a.image, b.image)
    assert a.image.dtype == np.float32 and a.image.shape == (SMALL // 2, SMALL, 3)
    assert not np.array_equal(a.image, generate_environment(seed=4, index=0, width=SMALL).image)
    # A clear sky: the sun is orders of magnitude brighter than the sky, in its stated direction.
    assert a.kind == "clear_sky"
    lum = luminance(a.image)
    h = lum.shape[0] // 2
    sky, ground = np.median(lum[:h]), np.median(lum[h:])
    assert 0.3 < sky < 5.0
    assert lum.max() > 100 * sky
    r, c = np.unravel_index(np.argmax(lum), lum.shape)
    sun = np.array(a.params["sun_direction"])
    assert pixel_directions(*lum.shape)[r, c] @ sun > np.cos(np.radians(5))
    assert ground < 5 * sky and ground < lum.max() / 100


def test_the_same_environment_at_two_sizes_agrees():
    for index in range(8):
        small = generate_environment(0, index, 128)
        large = generate_environment(0, index, 256)
        assert small.kind == large.kind
        assert mean_luminance(small.image) == pytest.approx(mean_luminance(large.image), rel=0.1)


def test_full_bank_of_30_covers_every_kind(tmp_path):
    manifest = build_bank(tmp_path, count=30, seed=0, width=64, photographic=0)
    records = manifest["environments"]
    assert len(records) == 30
    kinds = [r["kind"] for r in records]
    assert set(kinds) == set(KINDS)
    assert min(kinds.count(k) for k in KINDS) >= 3
    for rec in records:
        image = read_hdri(tmp_path / rec["file"])
        lo, hi = KIND_LUMINANCE_RANGES[rec["kind"]]
        assert lo <= mean_luminance(image) <= hi, rec["id"]
    overcast = [r for r in records if r["kind"] == "overcast"]
    dusk = [r for r in records if r["kind"] == "dusk_night"]
    clear = [r for r in records if r["kind"] == "clear_sky"]
    assert max(r["mean_luminance"] for r in dusk) < min(r["mean_luminance"] for r in overcast)
    assert max(r["mean_luminance"] for r in overcast) < min(r["mean_luminance"] for r in clear)


def test_bank_files_load_and_match_the_manifest(small_bank):
    manifest = json.loads((small_bank / MANIFEST_NAME).read_text())
    records = manifest["environments"]
    assert [r["id"] for r in records] == [f"hdri:{i:02d}" for i in range(8)]
    assert {r["file"] for r in records} == {p.name for p in small_bank.glob("*.exr")}
    assert set(manifest["kinds"]) == set(KINDS)
    for rec in records:
        path = small_bank / rec["file"]
        spec = oiio.ImageInput.open(str(path)).spec()
        assert [spec.width, spec.height] == rec["resolution"] == [SMALL, SMALL // 2]
        image = read_hdri(path)
        assert image.dtype == np.float32 and np.all(np.isfinite(image)) and image.min() >= 0
        mean = mean_luminance(image)
        assert mean == pytest.approx(rec["mean_luminance"], rel=1e-5)
        lo, hi = rec["luminance_range"]
        assert (lo, hi) == KIND_LUMINANCE_RANGES[rec["kind"]] and lo <= mean <= hi
        assert rec["suggested_exposure_ev"] == pytest.approx(-np.log2(mean))
    entries = load_bank(small_bank)
    assert [e.id for e in entries] == [r["id"] for r in records]
    assert all(e.source == "procedural" and e.luminance_range is not None for e in entries)


def test_rebuild_skips_existing_maps_and_resumes(bank_copy):
    files = sorted(bank_copy.glob("*.exr"))
    before = {p.name: p.stat().st_mtime_ns for p in files}
    manifest_before = json.loads((bank_copy / MANIFEST_NAME).read_text())
    manifest = build_bank(bank_copy, count=8, seed=0, width=SMALL, photographic=0)
    assert {p.name: p.stat().st_mtime_ns for p in files} == before
    assert manifest == manifest_before
    # An interrupted build lost one map: only that one is made again, identically.
    gone = files[3]
    gone.unlink()
    build_bank(bank_copy, count=8, seed=0, width=SMALL, photographic=0)
    after = {p.name: p.stat().st_mtime_ns for p in sorted(bank_copy.glob("*.exr"))}
    assert {k: v for k, v in after.items() if k != gone.name} == {k: v for k, v in before.items() if k != gone.name}
    assert gone.is_file()
    # A different seed regenerates everything.
    build_bank(bank_copy, count=8, seed=1, width=SMALL, photographic=0)
    assert all(p.stat().st_mtime_ns != before[p.name] for p in files if p != gone)
    assert not list(bank_copy.glob(".*tmp"))


def test_smaller_rebuild_ignores_leftover_maps(bank_copy):
    build_bank(bank_copy, count=5, seed=0, width=SMALL, photographic=0)
    assert [e.id for e in load_bank(bank_copy)] == [f"hdri:{i:02d}" for i in range(5)]


def test_user_hdr_joins_the_bank(bank_copy):
    image = np.ones((32, 64, 3), np.float32) * np.array([1.0, 0.8, 0.6], np.float32)
    image[:4] *= 50.0  # a bright top band
    write_hdr(bank_copy / "my_studio.hdr", image)
    entries = load_bank(bank_copy)
    user = [e for e in entries if e.source == "user"]
    assert len(entries) == 9 and len(user) == 1
    (entry,) = user
    assert entry.id == "user:my_studio" and entry.kind == "user" and entry.luminance_range is None
    assert (entry.width, entry.height) == (64, 32)
    # .hdr stores shared-exponent RGBE: about 1% precision.
    assert entry.mean_luminance == pytest.approx(mean_luminance(image), rel=0.02)
    np.testing.assert_allclose(read_hdri(entry.path), image, rtol=0.02)


def test_corrupt_exr_gives_an_error_naming_the_file(bank_copy):
    broken = bank_copy / "broken.exr"
    broken.write_bytes(b"\x76\x2f\x31\x01" + b"not really an exr" * 20)
    with pytest.raises(HdriReadError, match="broken.exr"):
        read_hdri(broken)
    with pytest.raises(HdriReadError, match="broken.exr"):
        load_bank(bank_copy)
    # A truncated file (valid header, pixels missing) is caught too.
    broken.unlink()
    source = next(bank_copy.glob("hdri_00_*.exr")).read_bytes()
    truncated = bank_copy / "truncated.exr"
    truncated.write_bytes(source[: len(source) // 3])
    with pytest.raises(HdriReadError, match="truncated.exr"):
        read_hdri(truncated)


def test_non_equirectangular_user_map_is_refused(bank_copy):
    write_hdr(bank_copy / "square.hdr", np.ones((32, 32, 3), np.float32))
    with pytest.raises(HdriReadError, match="square.hdr.*2:1"):
        load_bank(bank_copy)


def test_missing_file_of_the_manifest_is_reported(bank_copy):
    next(bank_copy.glob("hdri_02_*.exr")).unlink()
    with pytest.raises(FileNotFoundError, match="hdri_02_"):
        load_bank(bank_copy)


def test_sample_lighting_is_deterministic_and_in_range(small_bank):
    bank = load_bank(small_bank)
    a = [sample_lighting(np.random.default_rng([5, i]), bank) for i in range(200)]
    b = [sample_lighting(np.random.default_rng([5, i]), bank) for i in range(200)]
    assert [(s.entry.id, s.rotation_z_radians, s.intensity_multiplier) for s in a] == [
        (s.entry.id, s.rotation_z_radians, s.intensity_multiplier) for s in b
    ]
    entry, rotation, intensity = a[0]  # a plain tuple too
    assert entry in bank
    assert all(0 <= s.rotation_z_radians < 2 * np.pi for s in a)
    assert all(0.6 <= s.intensity_multiplier <= 1.6 for s in a)
    assert {s.entry.id for s in a} == {e.id for e in bank}
    with pytest.raises(ValueError):
        sample_lighting(np.random.default_rng(0), [])


def test_contact_sheet_png(small_bank, tmp_path):
    out = tmp_path / "sheet" / "bank.png"
    sheet = write_contact_sheet(small_bank, out, columns=4, thumb_width=96)
    assert out.is_file() and sheet.path == out
    spec = oiio.ImageInput.open(str(out)).spec()
    assert (spec.width, spec.height) == sheet_size(8, 4, 96) == (sheet.width, sheet.height)
    assert spec.nchannels == 3 and spec.format == oiio.UINT8
    pixels = read_hdri(out)
    assert pixels.std() > 0.05  # not blank
    assert sheet.labelled  # OpenImageIO ships a font


# --- photographic maps (Blender's bundled Poly Haven worlds) --------------------------


def test_photographic_maps_are_found_in_the_installed_wheel_without_importing_bpy():
    code = (
        "import sys; from datagen.scene.hdri import find_photographic_maps; "
        "maps = find_photographic_maps(); print(len(maps), 'bpy' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["8", "False"]
    maps = find_photographic_maps()
    package = Path(importlib.util.find_spec("bpy").submodule_search_locations[0])
    assert [m.name for m in maps] == list(PHOTOGRAPHIC_NAMES)
    assert set(PHOTOGRAPHIC_NAMES) == {
        "city",
        "courtyard",
        "forest",
        "interior",
        "night",
        "studio",
        "sunrise",
        "sunset",
    }
    for m in maps:
        assert package in m.origin.parents and m.origin.parent.name == "world"
        assert m.original_url and m.original_url.startswith("https://polyhaven.com/")
        image = read_hdri(m.origin)  # through OpenImageIO
        assert image.shape == (512, 1024, 3) and image.dtype == np.float32
        assert np.all(np.isfinite(image)) and image.min() >= 0 and mean_luminance(image) > 0.05


def test_missing_photographic_maps_name_the_folder_and_write_nothing(tmp_path, monkeypatch):
    fake = tmp_path / "site-packages" / "bpy"
    (fake / "5.0" / "datafiles").mkdir(parents=True)
    with pytest.raises(PhotographicMapsNotFound, match=r"bpy/5\.0/datafiles/studiolights/world.*photographic=0"):
        find_photographic_maps(fake)
    monkeypatch.setattr(photographic_module, "bpy_package_dir", lambda: fake)
    with pytest.raises(PhotographicMapsNotFound, match="studiolights"):
        build_bank(tmp_path / "bank", count=4, width=32)
    assert not (tmp_path / "bank").exists()  # refused before any map was made
    monkeypatch.setattr(photographic_module, "bpy_package_dir", lambda: None)
    with pytest.raises(PhotographicMapsNotFound, match="bpy package is not installed"):
        build_bank(tmp_path / "bank", count=4, width=32)
    # Asked for none, a bank builds without bpy.
    manifest = build_bank(tmp_path / "bank", count=4, width=32, photographic=0)
    assert [r["source"] for r in manifest["environments"]] == ["procedural"] * 4


def test_how_count_splits_between_sources():
    assert [photographic_count(n) for n in (30, 8, 4, 2, 1, 60)] == [8, 2, 1, 1, 0, 8]
    assert photographic_count(30, 0) == 0 and photographic_count(5, 5) == 5
    for count, asked in ((30, 9), (4, 5), (30, -1)):
        with pytest.raises(ValueError, match="photographic must be between 0 and"):
            photographic_count(count, asked)
    with pytest.raises(ValueError, match="count must be >= 1"):
        photographic_count(0)


def test_default_bank_is_22_procedural_and_8_photographic(mixed_bank):
    manifest = json.loads((mixed_bank / MANIFEST_NAME).read_text())
    records = manifest["environments"]
    assert manifest["schema_version"] == 2 and manifest["count"] == 30 and len(records) == 30
    assert [r["index"] for r in records] == list(range(30))
    assert manifest["sources"]["procedural"]["count"] == 22 and manifest["sources"]["photographic"]["count"] == 8
    photo = [r for r in records if r["source"] == "photographic"]
    procedural = [r for r in records if r["source"] == "procedural"]
    assert len(photo) == 8 and len(procedural) == 22
    assert [r["id"] for r in procedural] == [f"hdri:{i:02d}" for i in range(22)]
    assert [r["id"] for r in photo] == [f"photo:{n}" for n in PHOTOGRAPHIC_NAMES]
    assert set(r["kind"] for r in procedural) == set(KINDS)
    licence = (mixed_bank / LICENCE_BANK_FILE).read_text()
    assert LICENCE_NAME in licence and "CC0" in licence and "polyhaven.com" in licence
    origins = {m.name: m.origin for m in find_photographic_maps()}
    for rec in photo:
        path = mixed_bank / rec["file"]
        name = rec["params"]["name"]
        assert rec["file"] == f"photo_{name}.exr" and rec["kind"] == "photographic"
        assert rec["origin"] == str(origins[name]) and rec["licence"] == LICENCE_NAME
        assert rec["licence_file"] == LICENCE_BANK_FILE and rec["luminance_range"] is None
        assert path.read_bytes() == origins[name].read_bytes()  # copied unchanged
        assert rec["sha256"] == file_sha256(path)
        image = read_hdri(path)
        assert rec["resolution"] == [1024, 512] == [image.shape[1], image.shape[0]]
        assert rec["mean_luminance"] == pytest.approx(mean_luminance(image), rel=1e-6)
        assert rec["suggested_exposure_ev"] == pytest.approx(-np.log2(rec["mean_luminance"]))
    entries = load_bank(mixed_bank)
    assert [e.id for e in entries] == [r["id"] for r in records]
    assert [e.source for e in entries] == ["procedural"] * 22 + ["photographic"] * 8
    assert all(e.licence == LICENCE_NAME and e.origin and e.luminance_range is None for e in entries[22:])


def test_rebuild_skips_photographic_copies_and_repairs_a_damaged_one(mixed_bank, tmp_path):
    folder = tmp_path / "bank"
    shutil.copytree(mixed_bank, folder)
    files = sorted(p for p in folder.iterdir() if p.suffix in (".exr", ".txt"))
    before = {p.name: p.stat().st_mtime_ns for p in files}
    manifest_before = json.loads((folder / MANIFEST_NAME).read_text())
    assert build_bank(folder, seed=0, width=32) == manifest_before
    assert {p.name: p.stat().st_mtime_ns for p in files} == before  # nothing rewritten
    damaged, gone = folder / "photo_city.exr", folder / "photo_night.exr"
    damaged.write_bytes(damaged.read_bytes()[:5000])
    gone.unlink()
    assert build_bank(folder, seed=0, width=32) == manifest_before
    after = {p.name: p.stat().st_mtime_ns for p in files}
    assert {k for k in before if after[k] != before[k]} == {damaged.name, gone.name}
    assert read_hdri(damaged).shape == (512, 1024, 3) and read_hdri(gone).shape == (512, 1024, 3)
    assert not list(folder.glob(".*tmp"))


def test_smaller_rebuild_ignores_leftover_photographic_copies(mixed_bank, tmp_path):
    folder = tmp_path / "bank"
    shutil.copytree(mixed_bank, folder)
    build_bank(folder, count=8, seed=0, width=32)  # 6 procedural + courtyard and city
    entries = load_bank(folder)
    assert [e.id for e in entries] == [f"hdri:{i:02d}" for i in range(6)] + ["photo:courtyard", "photo:city"]
    assert (folder / "photo_night.exr").is_file()  # left in place, not taken for a user's map


def test_sample_lighting_draws_from_all_30(mixed_bank):
    bank = load_bank(mixed_bank)
    drawn = [sample_lighting(np.random.default_rng([9, i]), bank).entry for i in range(1500)]
    assert {e.id for e in drawn} == {e.id for e in bank} and len(bank) == 30
    share = np.mean([e.source == "photographic" for e in drawn])
    assert share == pytest.approx(8 / 30, abs=0.04)


def test_contact_sheet_shows_photographic_maps(mixed_bank, tmp_path):
    sheet = write_contact_sheet(mixed_bank, tmp_path / "sheet.png", columns=6, thumb_width=64)
    assert (sheet.width, sheet.height) == sheet_size(30, 6, 64)
    pixels = read_hdri(sheet.path)
    cell_h = 64 // 2 + 18 + 6
    last = pixels[6 + 4 * cell_h : 6 + 4 * cell_h + 32]  # the bottom row: six photographic thumbnails
    assert last.std() > 0.05


# --- floors ------------------------------------------------------------------------


@pytest.mark.parametrize("kind", FLOOR_KINDS)
def test_each_floor_kind_samples_deterministically(kind):
    a = FloorMaterial.sample(np.random.default_rng(3), kind)
    b = FloorMaterial.sample(np.random.default_rng(3), kind)
    c = FloorMaterial.sample(np.random.default_rng(4), kind)
    assert a == b and a != c and a.kind == kind
    for m in (a, c):
        assert all(0 <= v <= 1 for v in (*m.base_rgb, *m.accent_rgb, m.roughness, m.bump_strength))
        assert m.scale_m > 0 and m.detail_m > 0 and 0 <= m.stagger < 1 and 0 <= m.variation < 1
    assert dataclasses.replace(a) == a  # frozen, validated again without complaint


def test_ground_look_follows_the_map_source_with_the_same_draws():
    kinds = [GroundLook.sample(np.random.default_rng(s)).kind for s in range(300)]
    assert set(kinds) == set(FLOOR_KINDS)
    for seed in range(20):
        rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
        procedural = GroundLook.sample(rng_a, "procedural")
        photo = GroundLook.sample(rng_b, "photographic")
        assert not procedural.shadow_catcher and procedural.kind in FLOOR_KINDS
        assert photo.shadow_catcher and photo.kind == "shadow_catcher"
        assert photo.material == procedural.material  # the fallback floor, from the same draws
        assert rng_a.random() == rng_b.random()  # and the generator is left in the same state
        assert GroundLook.sample(np.random.default_rng(seed), "photographic") == photo
    assert not GroundLook.sample(np.random.default_rng(0), "user").shadow_catcher
    with pytest.raises(ValueError, match="hdri_source 'photo'.*procedural, photographic, user"):
        GroundLook.sample(np.random.default_rng(0), "photo")
    with pytest.raises(ValueError, match="kind 'marble', allowed: wood"):
        FloorMaterial.sample(np.random.default_rng(0), "marble")
    good = FloorMaterial.sample(np.random.default_rng(0), "tiles")
    with pytest.raises(ValueError, match="base_rgb"):
        dataclasses.replace(good, base_rgb=(1.5, 0.0, 0.0))
