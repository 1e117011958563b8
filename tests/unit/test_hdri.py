import json
import shutil
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from datagen.scene.hdri import (
    KIND_LUMINANCE_RANGES,
    KINDS,
    HdriReadError,
    build_bank,
    generate_environment,
    load_bank,
    read_hdri,
    sample_lighting,
    write_contact_sheet,
)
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

SMALL = 128  # map width of the small test banks


@pytest.fixture(scope="module")
def small_bank(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("bank")
    build_bank(folder, count=8, seed=0, width=SMALL)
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
    manifest = build_bank(tmp_path, count=30, seed=0, width=64)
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
    manifest = build_bank(bank_copy, count=8, seed=0, width=SMALL)
    assert {p.name: p.stat().st_mtime_ns for p in files} == before
    assert manifest == manifest_before
    # An interrupted build lost one map: only that one is made again, identically.
    gone = files[3]
    gone.unlink()
    build_bank(bank_copy, count=8, seed=0, width=SMALL)
    after = {p.name: p.stat().st_mtime_ns for p in sorted(bank_copy.glob("*.exr"))}
    assert {k: v for k, v in after.items() if k != gone.name} == {k: v for k, v in before.items() if k != gone.name}
    assert gone.is_file()
    # A different seed regenerates everything.
    build_bank(bank_copy, count=8, seed=1, width=SMALL)
    assert all(p.stat().st_mtime_ns != before[p.name] for p in files if p != gone)
    assert not list(bank_copy.glob(".*tmp"))


def test_smaller_rebuild_ignores_leftover_maps(bank_copy):
    build_bank(bank_copy, count=5, seed=0, width=SMALL)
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
