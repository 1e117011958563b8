"""The procedural environments of the bank: eight kinds, each from (bank seed, index).

Scene units. One unit of radiance is about 4000 cd/m^2 of daylight, so a clear sky's
zenith is ~0.5-2, its horizon 1-5, and the sun's irradiance normal to it 18-28 units
(the sun's disk is drawn a little larger than the real 0.53 deg so it covers a few
pixels, and its radiance, ~10^4 at 512 x 256, is set so that its *irradiance* is right
at any resolution). Across kinds the huge real-world range (noon is ~10^5 times a
moonless night) is compressed to a few stops, as a photographer's exposure would:
dusk and night are ~10-100 times darker than noon, interiors a few times darker.
The manifest's ``suggested_exposure_ev`` brings each one to a common brightness.

Within an environment intensities are physical: the ground and room surfaces are
Lambertian, ``L = albedo * E / pi`` with ``E`` computed from the sky, the sun and the
lamps of that same environment, so the bounce light is consistent with the sources.

A generated environment's mean luminance (Rec.709 Y, solid-angle weighted over the
sphere) lies within the stated range of its kind; the random parameters are chosen to
land inside it, and a draw that strays is rescaled to the nearest bound (recorded in
``params['rescaled']``) so the manifest's claim always holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from datagen.scene.hdri.color import hue_to_rgb, kelvin_to_rgb
from datagen.scene.hdri.equirect import (
    direction_to_pixel,
    luminance,
    mean_luminance,
    pixel_directions,
    pixel_solid_angles,
    upper_irradiance,
)
from datagen.scene.hdri.noise import fractal_noise
from datagen.scene.hdri.outdoor import (
    air_mass,
    cloud_layer,
    direction_from_angles,
    disk_weights,
    lit_ground,
    preetham_sky,
    skyline_mask,
)
from datagen.scene.hdri.room import FACES, Emitter, Room, emitter_frame, render_room

GENERATOR_VERSION = 1

# Kinds in the order the bank cycles through them (index i gets KINDS[i % 8]).
KINDS: tuple[str, ...] = (
    "clear_sky", "overcast", "indoor", "sunset", "coloured", "high_contrast", "low_contrast", "dusk_night",
)  # fmt: skip

# Stated range of each kind's mean luminance (scene units, solid-angle weighted).
KIND_LUMINANCE_RANGES: dict[str, tuple[float, float]] = {
    "clear_sky": (1.0, 6.0),
    "overcast": (0.15, 1.5),
    "indoor": (0.05, 4.0),
    "sunset": (0.2, 1.5),
    "coloured": (0.02, 2.0),
    "high_contrast": (0.3, 6.0),
    "low_contrast": (0.3, 2.5),
    "dusk_night": (0.004, 0.2),
}

KIND_DESCRIPTIONS: dict[str, str] = {
    "clear_sky": "blue sky (Preetham) with the sun at 12-75 deg, 4500-6500 K, optional clouds and skyline",
    "overcast": "CIE overcast sky with cloud texture, no visible sun, 6000-8000 K",
    "indoor": "a box room: painted walls, patterned floor, windows onto daylight, ceiling panels",
    "sunset": "sun 1.5-8 deg above the horizon, 1800-3000 K, warm glow near the sun",
    "coloured": "a dim room lit by 2-4 strongly tinted area lights (stage gels, LEDs)",
    "high_contrast": "one hard source on a dark world: harsh sun under a dark sky, or a spot in a black studio",
    "low_contrast": "nearly uniform light: fog, or a white cyclorama studio",
    "dusk_night": "sun below the horizon or night sky: weak sky, horizon glow, street lamps",
}

# Linear RGB albedos.
_GROUND_ALBEDOS = {
    "grass": (0.09, 0.14, 0.05), "asphalt": (0.08, 0.08, 0.085), "concrete": (0.30, 0.29, 0.27),
    "sand": (0.36, 0.29, 0.19), "dirt": (0.20, 0.14, 0.09), "gravel": (0.22, 0.21, 0.20),
}  # fmt: skip
_WALL_ALBEDOS = [
    (0.75, 0.74, 0.70), (0.70, 0.62, 0.50), (0.55, 0.60, 0.62), (0.45, 0.55, 0.45), (0.62, 0.50, 0.45),
    (0.80, 0.80, 0.80), (0.35, 0.38, 0.45), (0.60, 0.58, 0.52),
]  # fmt: skip
_FLOOR_ALBEDOS = {
    "planks": (0.35, 0.22, 0.12),
    "tiles": (0.55, 0.53, 0.50),
    "carpet": (0.20, 0.20, 0.24),
    "plain": (0.30, 0.30, 0.30),
}


@dataclass(frozen=True)
class ProceduralEnvironment:
    """One generated map: ``image`` (H, W, 3) float32 scene-linear RGB, its kind and parameters."""

    index: int
    kind: str
    image: np.ndarray
    params: dict[str, Any]


def kind_for_index(index: int) -> str:
    """The kind of the bank's environment ``index`` (the kinds cycle)."""
    return KINDS[index % len(KINDS)]


class _Grid:
    """Direction grid of one resolution, shared by the pieces of an environment."""

    def __init__(self, width: int) -> None:
        if width < 16 or width % 2:
            raise ValueError(f"environment width must be an even number >= 16, got {width}")
        self.width, self.height = width, width // 2
        self.dirs = pixel_directions(self.height, width)  # (H, W, 3)
        self.omega = pixel_solid_angles(self.height, width)  # (H, 1)
        self.pixel_rad = np.pi / self.height
        self.up = self.dirs[..., 2] >= 0.0  # (H, W)
        self.elevation = np.arcsin(np.clip(self.dirs[..., 2], -1, 1))

    def horizon_colour(self, image: np.ndarray) -> np.ndarray:
        """(3,) typical sky colour just above the horizon: the median of the rows within 3 deg
        (a median, so a sun or lamp on the horizon does not count)."""
        rows = np.flatnonzero((self.elevation[:, 0] > 0) & (self.elevation[:, 0] < np.radians(3.0)))
        if rows.size == 0:
            rows = np.array([self.height // 2 - 1])
        return np.median(image[rows].reshape(-1, 3), axis=0)

    def sun_radius(self, real_radius_deg: float = 0.27) -> float:
        """A source's drawn angular radius: its real size, but at least 1.5 pixels."""
        return max(np.radians(real_radius_deg), 1.5 * self.pixel_rad)

    def add_disk(
        self,
        image: np.ndarray,
        direction: np.ndarray,
        irradiance_rgb: np.ndarray,
        radius_rad: float,
        mask: np.ndarray | None = None,
    ) -> None:
        """Add a small source carrying ``irradiance_rgb`` (3,), on the ``mask`` pixels only."""
        # Only the open sky (above the horizon, not behind a skyline), renormalised there:
        # a low sun's drawn disk is bigger at coarse resolutions and would lose more light.
        w = disk_weights(
            self.dirs, self.omega, direction, radius_rad, self.pixel_rad, mask=self.up if mask is None else mask
        )
        image += w[..., None] * irradiance_rgb


def _ground(
    rng: np.random.Generator,
    grid: _Grid,
    sky: np.ndarray,
    name: str | None = None,
    lamps: list | None = None,
    haze_scale: float = 0.8,
) -> tuple[np.ndarray, str]:
    """Replace the lower hemisphere of ``sky`` with Lambertian ground lit by the upper one."""
    name = name or str(rng.choice(list(_GROUND_ALBEDOS)))
    albedo = np.array(_GROUND_ALBEDOS[name]) * rng.uniform(0.8, 1.2)
    haze = haze_scale * grid.horizon_colour(sky)
    ground = lit_ground(
        rng,
        grid.dirs,
        albedo,
        upper_irradiance(np.where(grid.up[..., None], sky, 0.0)),
        haze,
        texture=rng.uniform(0.2, 0.45),
        texture_scale_m=rng.uniform(0.5, 4.0),
        lamps=lamps,
    )
    return np.where(grid.up[..., None], sky, ground), name


def _skyline(
    rng: np.random.Generator,
    grid: _Grid,
    image: np.ndarray,
    params: dict,
    sun_irradiance: np.ndarray | None = None,
    below_rad: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Maybe hide the bottom of the sky behind distant trees, hills or buildings.

    ``sun_irradiance`` (3,): horizontal irradiance of a sun not yet drawn (it lights the
    silhouettes); ``below_rad`` caps their height (keeps a low sun above them). Returns
    the image and the (H, W) mask of open sky, where a sun disk may be drawn.
    """
    if rng.uniform() < 0.4:
        params["skyline"] = "none"
        return image, grid.up
    style = str(rng.choice(["trees", "hills", "city"]))
    params["skyline"] = style
    max_elevation = np.radians(rng.uniform(2.0, 9.0))
    if below_rad is not None:
        max_elevation = min(max_elevation, max(below_rad, 0.0))
    mask = skyline_mask(rng, grid.dirs, style, max_elevation) > 0
    e_up = upper_irradiance(np.where(grid.up[..., None], image, 0.0))
    if sun_irradiance is not None:
        e_up = e_up + sun_irradiance
    horizon = grid.horizon_colour(image)
    silhouette = 0.5 * rng.uniform(0.06, 0.2) * e_up / np.pi  # shaded, low-albedo distant stuff
    silhouette = 0.7 * silhouette + 0.3 * horizon * 0.5  # aerial perspective
    return np.where(mask[..., None], silhouette, image), grid.up & ~mask


# --- the kinds -----------------------------------------------------------------------


def _clear_sky(rng: np.random.Generator, grid: _Grid, params: dict) -> np.ndarray:
    elevation = np.radians(rng.uniform(12.0, 75.0))
    azimuth = rng.uniform(0.0, 2 * np.pi)
    turbidity = rng.uniform(2.0, 5.0)
    sun = direction_from_angles(azimuth, elevation)
    zenith = rng.uniform(0.7, 2.0)
    sky = zenith * preetham_sky(grid.dirs, sun, turbidity)
    if rng.uniform() < 0.5:
        coverage = rng.uniform(0.05, 0.45)
        opacity = cloud_layer(rng, grid.dirs, coverage, scale=rng.uniform(0.6, 2.0))
        horizon_lum = float(luminance(grid.horizon_colour(sky)))
        shade = 0.75 + 0.25 * fractal_noise(rng, grid.dirs * 4.0, frequency=1.0, octaves=3)
        # Sunlit cumulus are brighter than the sky behind them; shade darkens their bases.
        cloud = horizon_lum * rng.uniform(2.0, 4.0) * shade[..., None] * kelvin_to_rgb(6000.0)
        sky = (1 - opacity[..., None]) * sky + opacity[..., None] * cloud
        params["cloud_coverage"] = round(float(coverage), 3)
    kelvin = rng.uniform(4500.0, 6500.0) if elevation > np.radians(30) else rng.uniform(4500.0, 5800.0)
    # ~80-110 klux direct normal at 4000 cd/m^2 per unit, dimmed by the air mass.
    e_sun = rng.uniform(18.0, 28.0) * np.exp(-0.05 * turbidity * (air_mass(elevation) - 1.0))
    sun_rgb = e_sun * kelvin_to_rgb(kelvin)
    return _finish_sunlit(rng, grid, sky, params, sun, sun_rgb, elevation, azimuth, kelvin, e_sun, turbidity, zenith)


def _overcast(rng: np.random.Generator, grid: _Grid, params: dict) -> np.ndarray:
    zenith = rng.uniform(0.5, 2.2)
    kelvin = rng.uniform(6000.0, 8000.0)
    hidden_sun = direction_from_angles(rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(15, 70)))
    sin_e = np.clip(grid.dirs[..., 2], 0.0, 1.0)
    # CIE standard overcast sky: L(e) = Lz (1 + 2 sin e) / 3, plus a faint bright patch
    # where the sun is behind the clouds and a lumpy cloud base.
    gradient = (1.0 + 2.0 * sin_e) / 3.0
    glow = 1.0 + rng.uniform(0.1, 0.5) * np.exp(-np.arccos(np.clip(grid.dirs @ hidden_sun, -1, 1)) / 0.5)
    lumps = 1.0 + rng.uniform(0.08, 0.2) * fractal_noise(rng, grid.dirs * rng.uniform(2, 5), 1.0, octaves=5)
    sky = (zenith * gradient * glow * lumps)[..., None] * kelvin_to_rgb(kelvin)
    sky, _ = _skyline(rng, grid, sky, params)
    image, ground = _ground(rng, grid, sky, haze_scale=0.9)
    params.update(
        zenith_luminance=float(zenith),
        sky_kelvin=float(kelvin),
        ground=ground,
        hidden_sun_direction=hidden_sun.tolist(),
    )
    return image


def _sunset(rng: np.random.Generator, grid: _Grid, params: dict) -> np.ndarray:
    elevation = np.radians(rng.uniform(1.5, 8.0))
    azimuth = rng.uniform(0.0, 2 * np.pi)
    turbidity = rng.uniform(3.0, 6.0)
    sun = direction_from_angles(azimuth, elevation)
    zenith = rng.uniform(0.08, 0.3)
    sky = zenith * preetham_sky(grid.dirs, sun, turbidity)
    # Long paths through the atmosphere redden the low sky, most strongly near the sun;
    # the high sky opposite turns violet-blue.
    glow_kelvin = rng.uniform(1700.0, 2300.0)
    to_sun = np.arccos(np.clip(grid.dirs @ sun, -1, 1))
    low = np.exp(-np.clip(grid.elevation, 0, None) / rng.uniform(0.15, 0.35))
    glow = low * (0.4 + np.exp(-to_sun / rng.uniform(0.4, 0.9)))
    warm = kelvin_to_rgb(glow_kelvin)
    sky = sky * (1 - glow[..., None]) + glow[..., None] * warm * float(luminance(grid.horizon_colour(sky))) * 1.5
    high = np.clip(grid.elevation / (np.pi / 2), 0, 1)[..., None]
    sky *= (1 - high) + high * np.array([0.9, 0.8, 1.15])  # violet-blue high sky
    if rng.uniform() < 0.5:
        coverage = rng.uniform(0.1, 0.4)
        opacity = cloud_layer(rng, grid.dirs, coverage, scale=rng.uniform(0.6, 2.0))
        # Sunset clouds are lit from below by the red sun: pink-orange undersides.
        cloud = kelvin_to_rgb(rng.uniform(1800.0, 2600.0)) * zenith * rng.uniform(2.0, 5.0)
        cloud = cloud * (0.6 + 0.4 * np.exp(-to_sun / 1.2))[..., None]
        sky = (1 - opacity[..., None]) * sky + opacity[..., None] * cloud
        params["cloud_coverage"] = round(float(coverage), 3)
    kelvin = rng.uniform(1800.0, 3000.0)
    e_sun = rng.uniform(3.0, 10.0)
    sun_rgb = e_sun * kelvin_to_rgb(kelvin)
    return _finish_sunlit(rng, grid, sky, params, sun, sun_rgb, elevation, azimuth, kelvin, e_sun, turbidity, zenith)


def _street_lamps(
    rng: np.random.Generator, grid: _Grid, image: np.ndarray, count: int, eye_height: float = 1.6
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Add ``count`` lamp heads to the sky part of ``image``; return them as ground lights."""
    lamps = []
    for _ in range(count):
        distance = rng.uniform(4.0, 25.0)
        height = rng.uniform(3.5, 7.0)
        azimuth = rng.uniform(0, 2 * np.pi)
        position = np.array([distance * np.cos(azimuth), distance * np.sin(azimuth), height])
        to_lamp = position - np.array([0.0, 0.0, eye_height])
        r = float(np.linalg.norm(to_lamp))
        colour = kelvin_to_rgb(rng.choice([rng.uniform(1900.0, 2200.0), rng.uniform(3000.0, 4500.0)]))
        intensity = rng.uniform(3.0, 15.0) * colour  # irradiance at 1 m
        head_radius = max(0.25 / r, 1.5 * grid.pixel_rad)
        grid.add_disk(image, to_lamp / r, intensity / r**2, head_radius)
        lamps.append((position, intensity))
    return lamps


def _dusk_night(rng: np.random.Generator, grid: _Grid, params: dict) -> np.ndarray:
    night = rng.uniform() < 0.5
    e = np.clip(grid.elevation, 0.0, None)
    moon = moon_light = None
    if night:
        zenith = rng.uniform(0.002, 0.008)
        sky_colour = kelvin_to_rgb(rng.uniform(9000.0, 14000.0))
        base = zenith * (1.0 + 1.5 * np.exp(-e / 0.3))
        # Light pollution: a sodium-orange glow low on the sky, patchy in azimuth.
        patch = np.clip(0.6 + 0.8 * fractal_noise(rng, grid.dirs * np.array([2.0, 2.0, 0.0]), 1.0, 3), 0.0, None)
        city = rng.uniform(0.01, 0.05) * np.exp(-e / 0.12) * patch
        sky = base[..., None] * sky_colour + city[..., None] * kelvin_to_rgb(2100.0)
        # Stars: a fixed number of draws (not per pixel), so every resolution agrees.
        star_dirs = rng.normal(size=(150, 3))
        star_dirs[:, 2] = np.abs(star_dirs[:, 2]) + 0.2
        star_dirs /= np.linalg.norm(star_dirs, axis=1, keepdims=True)
        cols, rows = direction_to_pixel(star_dirs, grid.height, grid.width).T.astype(int)
        np.add.at(
            sky,
            (np.minimum(rows, grid.height - 1), cols % grid.width),
            rng.uniform(1e-5, 8e-5, (150, 1)) / grid.omega[np.minimum(rows, grid.height - 1)],
        )
        if rng.uniform() < 0.5:
            moon = direction_from_angles(rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(15, 60)))
            moon_light = rng.uniform(0.003, 0.01) * kelvin_to_rgb(4500.0)
            params["moon_direction"] = moon.tolist()
        num_lamps = int(rng.integers(2, 7))
    else:
        zenith = rng.uniform(0.01, 0.04)
        sun_azimuth = rng.uniform(0, 2 * np.pi)
        sun_below = direction_from_angles(sun_azimuth, np.radians(-rng.uniform(2.0, 8.0)))
        sky_colour = kelvin_to_rgb(rng.uniform(12000.0, 20000.0))
        base = zenith * (1.0 + 2.0 * np.exp(-e / 0.4))
        to_sun = np.arccos(np.clip(grid.dirs @ sun_below, -1, 1))
        glow = rng.uniform(0.05, 0.25) * np.exp(-e / 0.12) * np.exp(-to_sun / rng.uniform(0.5, 1.0))
        sky = base[..., None] * sky_colour + glow[..., None] * kelvin_to_rgb(rng.uniform(1800.0, 2600.0))
        params["sun_direction"] = sun_below.tolist()
        num_lamps = int(rng.integers(0, 4))
    sky, open_sky = _skyline(rng, grid, sky, params)
    if moon is not None:
        grid.add_disk(sky, moon, moon_light, grid.sun_radius(), mask=open_sky)
    lamps = _street_lamps(rng, grid, sky, num_lamps)  # near: in front of any skyline
    # Little haze: at night the distant ground is dark, not lit fog.
    image, ground = _ground(
        rng, grid, sky, name=str(rng.choice(["asphalt", "concrete", "grass", "gravel"])), lamps=lamps, haze_scale=0.3
    )
    params.update(
        variant="night" if night else "dusk", zenith_luminance=float(zenith), street_lamps=len(lamps), ground=ground
    )
    return image


def _room_shell(rng: np.random.Generator, dim: float = 1.0) -> dict:
    """Random room geometry and materials (the keyword arguments of ``Room``)."""
    pattern = str(rng.choice(list(_FLOOR_ALBEDOS)))
    half_x, half_y = rng.uniform(2.0, 5.5), rng.uniform(2.0, 5.5)
    wall = np.array(_WALL_ALBEDOS[int(rng.integers(len(_WALL_ALBEDOS)))]) * dim
    accent = None
    if rng.uniform() < 0.4:
        accent = np.array(_WALL_ALBEDOS[int(rng.integers(len(_WALL_ALBEDOS)))]) * rng.uniform(0.4, 1.0) * dim
    return dict(
        half_x=half_x,
        half_y=half_y,
        height=rng.uniform(2.6, 4.0),
        eye=np.array([rng.uniform(-0.3, 0.3) * half_x, rng.uniform(-0.3, 0.3) * half_y, rng.uniform(1.0, 1.5)]),
        wall_albedo=wall,
        floor_albedo=np.array(_FLOOR_ALBEDOS[pattern]) * rng.uniform(0.7, 1.3) * dim,
        ceiling_albedo=np.array([0.8, 0.8, 0.78]) * dim,
        floor_pattern=pattern,
        accent_wall=str(rng.choice(["+x", "-x", "+y", "-y"])) if accent is not None else None,
        accent_albedo=accent,
    )


def _wall_span(shell: dict, face: str) -> float:
    return shell["half_y"] if FACES[face][0] == 0 else shell["half_x"]


def _ceiling_panels(rng: np.random.Generator, shell: dict, count: int, radiance: np.ndarray) -> list[Emitter]:
    hx, hy = shell["half_x"], shell["half_y"]
    size = rng.uniform(0.3, 1.2, 2)
    nx = max(1, int(np.ceil(np.sqrt(count * hx / hy))))
    ny = max(1, int(np.ceil(count / nx)))
    return [
        Emitter(
            "ceiling",
            (float((i + 0.5) / nx * 2 * hx - hx), float((j + 0.5) / ny * 2 * hy - hy)),
            (float(size[0]), float(size[1])),
            radiance,
        )
        for i in range(nx)
        for j in range(ny)
    ][:count]


def _indoor(rng: np.random.Generator, grid: _Grid, params: dict) -> np.ndarray:
    shell = _room_shell(rng)
    emitters: list[Emitter] = []
    walls = list(rng.permutation(["+x", "-x", "+y", "-y"])[: int(rng.integers(0, 3))])
    sky_kelvin = rng.uniform(6000.0, 9000.0)
    window_radiance = rng.uniform(2.0, 8.0) * kelvin_to_rgb(sky_kelvin)
    for face in walls:
        span = _wall_span(shell, face)
        n = int(rng.integers(1, 4))
        width = min(rng.uniform(0.8, 2.0), 1.6 * span / n)
        height = rng.uniform(1.0, min(2.0, shell["height"] - 1.0))
        sill = rng.uniform(0.6, min(1.0, shell["height"] - height - 0.1))
        for k in range(n):
            centre = ((k + 0.5) / n * 2 * span - span, sill + height / 2)
            emitters.append(
                Emitter(
                    face,
                    (float(centre[0]), float(centre[1])),
                    (float(width), float(height)),
                    window_radiance,
                    kind="window",
                    horizon=float(rng.uniform(0.2, 0.5)),
                    ground_radiance=window_radiance * rng.uniform(0.1, 0.3),
                    mullions=int(rng.integers(0, 3)),
                )
            )
    n_lights = int(rng.integers(1 if walls else 2, 7))
    light_kelvin = rng.uniform(2700.0, 5000.0)
    emitters += _ceiling_panels(rng, shell, n_lights, rng.uniform(8.0, 40.0) * kelvin_to_rgb(light_kelvin))
    sun = sun_e = None
    if walls and rng.uniform() < 0.5:
        sun = direction_from_angles(rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(15.0, 55.0)))
        sun_e = rng.uniform(15.0, 35.0) * kelvin_to_rgb(rng.uniform(4800.0, 6000.0))
    room = Room(**shell, emitters=emitters, sun_direction=sun, sun_irradiance=sun_e)
    params.update(
        room_m=[2 * shell["half_x"], 2 * shell["half_y"], shell["height"]],
        windows=sum(e.kind == "window" for e in emitters),
        ceiling_lights=n_lights,
        light_kelvin=float(light_kelvin),
        floor=shell["floor_pattern"],
        sunlit=sun is not None,
    )
    return render_room(rng, room, grid.dirs, grid.omega)


def _coloured(rng: np.random.Generator, grid: _Grid, params: dict) -> np.ndarray:
    shell = _room_shell(rng, dim=rng.uniform(0.3, 0.6))
    shell["wall_albedo"] = np.full(3, rng.uniform(0.15, 0.45))  # neutral walls show the light's colour
    hues = (rng.uniform() + np.arange(int(rng.integers(2, 5))) / 4.0 + rng.uniform(-0.05, 0.05, 1)) % 1.0
    emitters = []
    for hue in hues:
        colour = hue_to_rgb(float(hue), rng.uniform(0.7, 1.0)) * rng.uniform(5.0, 30.0)
        face = str(rng.choice(["+x", "-x", "+y", "-y", "ceiling"]))
        size = (float(rng.uniform(0.3, 1.5)), float(rng.uniform(0.3, 1.5)))
        if face == "ceiling":
            centre = (float(rng.uniform(-0.7, 0.7) * shell["half_x"]), float(rng.uniform(-0.7, 0.7) * shell["half_y"]))
        else:
            span = _wall_span(shell, face)
            centre = (float(rng.uniform(-0.7, 0.7) * span), float(rng.uniform(1.0, shell["height"] - 0.5)))
        emitters.append(Emitter(face, centre, size, colour))
    room = Room(**shell, emitters=emitters)
    params.update(
        room_m=[2 * shell["half_x"], 2 * shell["half_y"], shell["height"]],
        light_hues=[round(float(h), 3) for h in hues],
    )
    return render_room(rng, room, grid.dirs, grid.omega)


def _high_contrast(rng: np.random.Generator, grid: _Grid, params: dict) -> np.ndarray:
    if rng.uniform() < 0.5:
        # Harsh sun under a dark, deep-blue sky over dark rock (high altitude, clear air).
        elevation = np.radians(rng.uniform(25.0, 70.0))
        azimuth = rng.uniform(0, 2 * np.pi)
        sun = direction_from_angles(azimuth, elevation)
        zenith = rng.uniform(0.04, 0.12)
        sky = zenith * preetham_sky(grid.dirs, sun, 2.0) * np.array([0.7, 0.85, 1.3])
        kelvin = rng.uniform(5200.0, 6200.0)
        e_sun = rng.uniform(25.0, 50.0)
        grid.add_disk(sky, sun, e_sun * kelvin_to_rgb(kelvin), grid.sun_radius())
        albedo = rng.uniform(0.03, 0.07) * np.array([1.0, 0.95, 0.9])
        e_up = upper_irradiance(np.where(grid.up[..., None], sky, 0.0))
        ground = lit_ground(rng, grid.dirs, albedo, e_up, 0.5 * grid.horizon_colour(sky), texture=0.4)
        params.update(
            variant="harsh_sun",
            sun_direction=sun.tolist(),
            sun_elevation_deg=float(np.degrees(elevation)),
            sun_kelvin=float(kelvin),
            sun_irradiance=float(e_sun),
            zenith_luminance=float(zenith),
        )
        return np.where(grid.up[..., None], sky, ground)
    # One small hard spot in a black studio.
    shell = _room_shell(rng, dim=rng.uniform(0.04, 0.1))
    shell["half_x"], shell["half_y"] = rng.uniform(4.0, 8.0), rng.uniform(4.0, 8.0)
    face = str(rng.choice(["+x", "-x", "+y", "-y", "ceiling"]))
    size = float(rng.uniform(0.15, 0.4))
    if face == "ceiling":
        centre = (float(rng.uniform(-0.4, 0.4) * shell["half_x"]), float(rng.uniform(-0.4, 0.4) * shell["half_y"]))
    else:
        centre = (
            float(rng.uniform(-0.5, 0.5) * _wall_span(shell, face)),
            float(rng.uniform(1.5, shell["height"] - 0.3)),
        )
    # Radiance set from the irradiance wanted at the eye: E ~ L A / d^2.
    spot = Emitter(face, centre, (size, size), np.zeros(3))
    position, _, area = emitter_frame(Room(**shell, emitters=[spot]), spot)
    d2 = float(np.sum((position - shell["eye"]) ** 2))
    kelvin = rng.uniform(3200.0, 6000.0)
    e_eye = rng.uniform(10.0, 40.0)
    spot = Emitter(face, centre, (size, size), e_eye * d2 / area * kelvin_to_rgb(kelvin))
    room = Room(**shell, emitters=[spot])
    params.update(variant="spot_studio", light_kelvin=float(kelvin), light_irradiance_at_eye=float(e_eye))
    return render_room(rng, room, grid.dirs, grid.omega)


def _low_contrast(rng: np.random.Generator, grid: _Grid, params: dict) -> np.ndarray:
    level = rng.uniform(0.5, 1.8)
    colour = kelvin_to_rgb(rng.uniform(5000.0, 7500.0))
    sin_e = grid.dirs[..., 2]
    soft = 1.0 + 0.03 * fractal_noise(rng, grid.dirs * 3.0, 1.0, octaves=3)
    if rng.uniform() < 0.5:
        # Fog: the sky and the ground dissolve into one grey; a faint brighter zone where the sun is.
        sun = direction_from_angles(rng.uniform(0, 2 * np.pi), np.radians(rng.uniform(20, 60)))
        glow = 1.0 + 0.15 * np.exp(-np.arccos(np.clip(grid.dirs @ sun, -1, 1)) / 0.8)
        ground = rng.uniform(0.55, 0.8)
        shape = np.where(sin_e >= 0, 1.0 + 0.2 * sin_e, 1.0 - (1.0 - ground) * np.sqrt(np.clip(-sin_e, 0, 1)))
        params["variant"] = "fog"
        image = (level * shape * glow * soft)[..., None] * colour
    else:
        # White cyclorama: soft, even light from everywhere, the floor a little darker.
        floor = rng.uniform(0.6, 0.85)
        shape = np.where(sin_e >= 0, 0.9 + 0.1 * sin_e, floor + (0.9 - floor) * np.exp(sin_e / 0.15))
        params["variant"] = "cyclorama"
        image = (level * shape * soft)[..., None] * colour
    params["level"] = float(level)
    return image


_GENERATORS = {
    "clear_sky": _clear_sky, "overcast": _overcast, "indoor": _indoor, "sunset": _sunset,
    "coloured": _coloured, "high_contrast": _high_contrast, "low_contrast": _low_contrast,
    "dusk_night": _dusk_night,
}  # fmt: skip


def generate_environment(seed: int, index: int, width: int = 512) -> ProceduralEnvironment:
    """Environment ``index`` of the bank with ``seed``: an equirectangular (width/2, width, 3) map.

    Deterministic in (seed, index, width) — the same draws at every width, so a small
    preview matches the full-size map. The kind is ``kind_for_index(index)``.
    """
    kind = kind_for_index(index)
    rng = np.random.default_rng([int(seed), int(index), GENERATOR_VERSION])
    grid = _Grid(int(width))
    params: dict[str, Any] = {}
    image = np.maximum(_GENERATORS[kind](rng, grid, params), 0.0)
    lo, hi = KIND_LUMINANCE_RANGES[kind]
    mean = mean_luminance(image)
    if not lo <= mean <= hi:
        target = lo if mean < lo else hi
        image = image * (target / mean)
        params["rescaled"] = float(target / mean)
    return ProceduralEnvironment(index=int(index), kind=kind, image=image.astype(np.float32), params=params)


def _finish_sunlit(rng, grid, sky, params, sun, sun_rgb, elevation, azimuth, kelvin, e_sun, turbidity, zenith):
    """Skyline, the sun's disk where the sky is open, the ground, and the sun's parameters."""
    sky, open_sky = _skyline(rng, grid, sky, params, sun_rgb * np.sin(elevation), elevation - np.radians(0.5))
    grid.add_disk(sky, sun, sun_rgb, grid.sun_radius(), mask=open_sky)
    image, ground = _ground(rng, grid, sky)
    params.update(
        sun_elevation_deg=float(np.degrees(elevation)),
        sun_azimuth_deg=float(np.degrees(azimuth)),
        sun_direction=sun.tolist(),
        sun_kelvin=float(kelvin),
        sun_irradiance=float(e_sun),
        turbidity=float(turbidity),
        zenith_luminance=float(zenith),
        ground=ground,
    )
    return image
