"""The floors in real Blender (bpy in a subprocess, ``tests.integration.floor_scene``):
a shadow catcher on a photographic map shows the photo with the object's shadow on it;
each material floor renders in its own colours; engines without a shadow catcher fall back."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from datagen.scene.camera import PinholeCamera, project_points
from datagen.scene.floor import FLOOR_KINDS, FloorMaterial
from datagen.scene.hdri import find_photographic_maps, read_hdri
from datagen.scene.hdri.equirect import luminance, pixel_directions
from tests.fixtures import REPO_ROOT

pytestmark = pytest.mark.slow  # each test starts Blender and renders

BOX = (0.4, 0.4, 1.2)  # metres, standing on the floor at the origin
SIZE = 96  # pixels


def blender(tmp_path, request: dict) -> dict:
    request = {**request, "out": str(tmp_path / "out")}
    (tmp_path / "request.json").write_text(json.dumps(request))
    result = subprocess.run(
        [sys.executable, "-m", "tests.integration.floor_scene", str(tmp_path / "request.json")],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO_ROOT,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((tmp_path / "out" / "result.json").read_text())


def pixels_of(camera: PinholeCamera, points: np.ndarray) -> np.ndarray:
    """(N, 3) world points -> (M, 2) distinct in-image (row, col) pixels."""
    uv = np.floor(project_points(camera, points)).astype(int)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < camera.image_width) & (uv[:, 1] >= 0) & (uv[:, 1] < camera.image_height)
    return np.unique(uv[inside][:, ::-1], axis=0)


def mask_of(shape: tuple[int, int], rows_cols: np.ndarray, grow: int = 0) -> np.ndarray:
    mask = np.zeros(shape, bool)
    for dr in range(-grow, grow + 1):
        for dc in range(-grow, grow + 1):
            r = np.clip(rows_cols[:, 0] + dr, 0, shape[0] - 1)
            c = np.clip(rows_cols[:, 1] + dc, 0, shape[1] - 1)
            mask[r, c] = True
    return mask


def in_box_shadow(points: np.ndarray, sun: np.ndarray) -> np.ndarray:
    """(N,) whether floor points (N, 3) see the box when looking towards ``sun`` (slab test)."""
    lo, hi = np.array([-BOX[0] / 2, -BOX[1] / 2, 0.0]), np.array([BOX[0] / 2, BOX[1] / 2, BOX[2]])
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - points) / sun, (hi - points) / sun
    near = np.nanmax(np.minimum(t0, t1), axis=1)
    far = np.nanmin(np.maximum(t0, t1), axis=1)
    return (far >= np.maximum(near, 0.0)) & (far > 0)


def test_a_shadow_catcher_floor_shows_the_photo_with_the_shadow_on_it(tmp_path):
    city = next(m for m in find_photographic_maps() if m.name == "city")
    image = read_hdri(city.origin)
    lum = luminance(image)
    row, col = np.unravel_index(np.argmax(lum), lum.shape)
    sun = pixel_directions(*lum.shape)[row, col]  # the map's sun, unturned (rotation 0)
    assert sun[2] > 0.3
    away = -sun[:2] / np.linalg.norm(sun[:2])  # where the shadow falls
    position = [*(4.0 * away).tolist(), 1.6]  # looking back at the box, its shadow in front of it
    camera = PinholeCamera.look_at(position, [0.0, 0.0, 0.4], 35.0, SIZE, SIZE)
    result = blender(
        tmp_path,
        {
            "task": "shadow", "hdri": str(city.origin), "resolution": [SIZE, SIZE], "samples": 16,
            "camera": [position, [0.0, 0.0, 0.4], 35.0], "box": list(BOX),
        },
    )  # fmt: skip
    assert result["is_shadow_catcher"]
    background, floor, box = (read_hdri(tmp_path / "out" / f"{n}.exr") for n in ("background", "floor", "box"))

    # Floor points on a grid, split into the box's shadow and the far, unshadowed floor.
    g = np.linspace(-6.0, 6.0, 481)
    points = np.stack([*np.meshgrid(g, g), np.zeros((g.size, g.size))], axis=-1).reshape(-1, 3)
    footprint = np.max(np.abs(points[:, :2]) - np.array(BOX[:2]) / 2, axis=1)
    shadowed = in_box_shadow(points, sun) & (footprint > 0.05)
    far = ~in_box_shadow(points, sun) & (footprint > 1.5)
    # The box's own pixels (its volume projected, grown by a pixel) are neither.
    u = np.linspace(-0.5, 0.5, 40)
    volume = np.stack(np.meshgrid(u * BOX[0], u * BOX[1], (u + 0.5) * BOX[2]), axis=-1).reshape(-1, 3)
    on_box = mask_of(floor.shape[:2], pixels_of(camera, volume), grow=1)
    shadow_px = mask_of(floor.shape[:2], pixels_of(camera, points[shadowed])) & ~on_box
    far_px = mask_of(floor.shape[:2], pixels_of(camera, points[far])) & ~on_box
    far_px &= ~mask_of(floor.shape[:2], pixels_of(camera, points[~far]), grow=1)
    assert shadow_px.sum() > 40 and far_px.sum() > 400

    # The catcher itself is invisible: with nothing on it the photo shows unchanged ...
    assert np.abs(floor - background).mean() < 0.01 * background.mean()
    # ... the box darkens the floor where its shadow falls ...
    y_floor, y_box = luminance(floor), luminance(box)
    assert y_box[shadow_px].mean() < 0.8 * y_floor[shadow_px].mean()  # the sky still lights a shadow
    # ... and not the floor far from it.
    assert y_box[far_px].mean() == pytest.approx(y_floor[far_px].mean(), rel=0.05)


def test_every_floor_kind_renders_in_its_colours_and_other_engines_fall_back(tmp_path):
    studio = next(m for m in find_photographic_maps() if m.name == "studio")
    # Drawn floors, recoloured with six distinct hues so each render's colour says whose it is.
    hues = [(0.6, 0.1, 0.1), (0.1, 0.5, 0.1), (0.1, 0.15, 0.6), (0.55, 0.5, 0.05), (0.05, 0.45, 0.5), (0.5, 0.1, 0.5)]
    floors = [
        dataclasses.replace(
            FloorMaterial.sample(np.random.default_rng(i), kind), base_rgb=hue, accent_rgb=tuple(0.7 * c for c in hue)
        )
        for i, (kind, hue) in enumerate(zip(FLOOR_KINDS, hues, strict=True))
    ]
    result = blender(
        tmp_path,
        {
            "task": "floors", "hdri": str(studio.origin), "resolution": [64, 64], "samples": 4,
            "camera": [[0.0, -2.5, 1.8], [0.0, 0.0, 0.0], 35.0],
            "floors": [dataclasses.asdict(f) for f in floors],
        },
    )  # fmt: skip
    assert result["floors"] == list(FLOOR_KINDS)
    # Each render's colour is nearest to its own floor's (chromaticity of the mean): every
    # kind's node graph carries its colours to the surface.
    rendered = np.array([read_hdri(tmp_path / "out" / f"floor_{i}.exr").mean(axis=(0, 1)) for i in range(6)])
    drawn = np.array([np.add(f.base_rgb, f.accent_rgb) / 2 for f in floors])
    chroma = lambda rgb: rgb / rgb.sum(axis=-1, keepdims=True)  # noqa: E731
    distance = np.linalg.norm(chroma(rendered)[:, None] - chroma(drawn)[None], axis=-1)
    assert list(np.argmin(distance, axis=1)) == list(range(6)), distance
    fallback = result["shadow_catcher_look"]
    assert fallback["CYCLES"]["is_shadow_catcher"] and fallback["CYCLES"]["material"] == "ground_shadow_catcher"
    for engine in ("BLENDER_EEVEE", "BLENDER_WORKBENCH"):
        assert not fallback[engine]["is_shadow_catcher"]
        assert fallback[engine]["material"] == f"ground_{floors[0].kind}"
        np.testing.assert_allclose(fallback[engine]["diffuse_color"], floors[0].base_rgb, atol=1e-6)
