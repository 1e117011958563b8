"""Outdoor environment pieces: Preetham sky, sun disk, clouds, skyline, lit ground.

Every function works on the (H, W, 3) direction grid of ``equirect.pixel_directions``
and returns scene-linear Rec.709 RGB (or weights), so the kinds in ``procedural``
compose them. Intensities are in the bank's scene units (see ``procedural``).
"""

from __future__ import annotations

import numpy as np

from datagen.scene.hdri.color import xyY_to_rgb
from datagen.scene.hdri.noise import fractal_noise

# Preetham et al. 1999, "A practical analytic model for daylight": Perez coefficients
# (rows A..E, as a * turbidity + b) for luminance Y and chromaticities x, y.
_PEREZ_Y = np.array([[0.1787, -1.4630], [-0.3554, 0.4275], [-0.0227, 5.3251], [0.1206, -2.5771], [-0.0670, 0.3703]])
_PEREZ_X = np.array([[-0.0193, -0.2592], [-0.0665, 0.0008], [-0.0004, 0.2125], [-0.0641, -0.8989], [-0.0033, 0.0452]])
_PEREZ_YC = np.array([[-0.0167, -0.2608], [-0.0950, 0.0092], [-0.0079, 0.2102], [-0.0441, -1.6537], [-0.0109, 0.0529]])
# Zenith chromaticity: [T^2, T, 1] @ M @ [theta_s^3, theta_s^2, theta_s, 1].
_ZENITH_X = np.array(
    [[0.00166, -0.00375, 0.00209, 0.0], [-0.02903, 0.06377, -0.03202, 0.00394], [0.11693, -0.21196, 0.06052, 0.25886]]
)
_ZENITH_Y = np.array(
    [[0.00275, -0.00610, 0.00317, 0.0], [-0.04214, 0.08970, -0.04153, 0.00516], [0.15346, -0.26756, 0.06670, 0.26688]]
)


def direction_from_angles(azimuth_rad: float, elevation_rad: float) -> np.ndarray:
    """(3,) unit world direction at an azimuth about +Z from +X and an elevation above the horizon."""
    ce = np.cos(elevation_rad)
    return np.array([ce * np.cos(azimuth_rad), ce * np.sin(azimuth_rad), np.sin(elevation_rad)])


def _perez(cos_theta: np.ndarray, gamma: np.ndarray, coeffs: np.ndarray, turbidity: float) -> np.ndarray:
    a, b, c, d, e = coeffs[:, 0] * turbidity + coeffs[:, 1]
    return (1.0 + a * np.exp(b / cos_theta)) * (1.0 + c * np.exp(d * gamma) + e * np.cos(gamma) ** 2)


def preetham_sky(directions: np.ndarray, sun_direction: np.ndarray, turbidity: float) -> np.ndarray:
    """(..., 3) directions -> (..., 3) sky RGB relative to a zenith luminance of 1.

    Directions below the horizon get the horizon's value (the ground covers them).
    The model holds for turbidity ~2-10 and the sun above the horizon.
    """
    cos_theta = np.clip(directions[..., 2], 0.02, 1.0)  # at the horizon 1/cos blows up
    gamma = np.arccos(np.clip(directions @ sun_direction, -1.0, 1.0))
    theta_s = float(np.arccos(np.clip(sun_direction[2], 0.0, 1.0)))
    t2 = np.array([turbidity**2, turbidity, 1.0])
    th = np.array([theta_s**3, theta_s**2, theta_s, 1.0])
    x_z, y_z = t2 @ _ZENITH_X @ th, t2 @ _ZENITH_Y @ th

    def relative(coeffs: np.ndarray) -> np.ndarray:
        return _perez(cos_theta, gamma, coeffs, turbidity) / _perez(np.array(1.0), np.array(theta_s), coeffs, turbidity)

    return xyY_to_rgb(x_z * relative(_PEREZ_X), y_z * relative(_PEREZ_YC), relative(_PEREZ_Y))


def disk_weights(
    directions: np.ndarray,
    solid_angles: np.ndarray,
    centre: np.ndarray,
    radius_rad: float,
    pixel_rad: float,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """(H, W) anti-aliased disk weights normalised so that ``sum(w * solid_angle) == 1``.

    Multiply by an irradiance (scene units, normal to the source) to get the radiance
    of a small source (sun, moon, lamp) whose total light is exact at any resolution.
    ``mask`` (H, W) bool limits the disk to some pixels (the sky above the horizon).
    """
    gamma = np.arccos(np.clip(directions @ centre, -1.0, 1.0))
    w = np.clip((radius_rad - gamma) / pixel_rad + 0.5, 0.0, 1.0)
    if mask is not None:
        w = w * mask
        gamma = np.where(mask, gamma, np.inf)
    total = float(np.sum(w * solid_angles))
    if total <= 0.0:  # a disk between pixel centres: light the nearest pixel
        w = (gamma == gamma.min()).astype(float)
        total = float(np.sum(w * solid_angles))
    return w / total


def air_mass(elevation_rad: float) -> float:
    """Relative optical air mass at a solar elevation (Kasten & Young 1989)."""
    e_deg = max(float(np.degrees(elevation_rad)), 0.0)
    return 1.0 / (np.sin(np.radians(e_deg)) + 0.50572 * (e_deg + 6.07995) ** -1.6364)


def cloud_layer(rng: np.random.Generator, directions: np.ndarray, coverage: float, scale: float) -> np.ndarray:
    """(H, W) cloud opacity in [0, 1] on a flat cloud deck, thinning towards the horizon."""
    dz = directions[..., 2]
    lift = np.maximum(dz, 0.05)
    plane = np.stack([directions[..., 0] / lift, directions[..., 1] / lift, np.full_like(dz, 0.37)], -1)
    n = fractal_noise(rng, plane * scale, frequency=1.0, octaves=5, persistence=0.55)
    threshold = 0.45 - 0.7 * coverage  # more coverage, lower threshold
    opacity = np.clip((n - threshold) / 0.18, 0.0, 1.0)
    return opacity * np.clip((dz - 0.02) / 0.2, 0.0, 1.0)


def skyline_mask(rng: np.random.Generator, directions: np.ndarray, style: str, max_elevation_rad: float) -> np.ndarray:
    """(H, W) 1 where a distant silhouette (trees, hills or buildings) hides the sky."""
    azimuth = np.arctan2(directions[..., 1], directions[..., 0])
    elevation = np.arcsin(np.clip(directions[..., 2], -1.0, 1.0))
    ring = np.stack([np.cos(azimuth), np.sin(azimuth), np.zeros_like(azimuth)], -1)
    if style == "city":
        # Blocky: a building every few degrees of azimuth, flat roofs, gaps between.
        blocks = np.floor((azimuth + np.pi) / np.radians(rng.uniform(2.0, 5.0)))
        heights = rng.uniform(0.0, 1.0, 200) ** 1.5  # 200 > 360 deg / 2 deg: a fixed draw count
        heights[rng.uniform(size=heights.shape) < 0.2] = 0.05
        profile = max_elevation_rad * heights[blocks.astype(int)]
    else:
        freq = 6.0 if style == "trees" else 1.5
        n = fractal_noise(rng, ring * freq, frequency=1.0, octaves=6 if style == "trees" else 3, persistence=0.6)
        profile = max_elevation_rad * np.clip(0.55 + 0.9 * n, 0.0, 1.0)
    return ((elevation >= -0.01) & (elevation < profile)).astype(float)


def lit_ground(
    rng: np.random.Generator,
    directions: np.ndarray,
    albedo: np.ndarray,
    irradiance: np.ndarray,
    haze: np.ndarray,
    eye_height_m: float = 1.6,
    texture: float = 0.3,
    texture_scale_m: float = 2.0,
    haze_distance_m: float = 400.0,
    lamps: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> np.ndarray:
    """(H, W, 3) radiance of a flat Lambertian ground seen from ``eye_height_m``.

    ``L = albedo * E / pi`` with ``E`` the horizontal irradiance (3,) from the sky and
    sun, plus point ``lamps`` (world position (3,) with the eye at (0, 0, eye height),
    RGB intensity (3,) = irradiance at 1 m) with inverse-square falloff. The texture fades with distance and the ground
    blends into ``haze`` (3,) towards the horizon, as distant ground does. Only the
    lower hemisphere is meaningful.
    """
    dz = np.minimum(directions[..., 2], -1e-4)
    dist = eye_height_m / -dz  # along the ray to the ground plane
    xy = directions[..., :2] * dist[..., None]
    plane = np.concatenate([xy / texture_scale_m, np.full(xy.shape[:-1] + (1,), 0.5)], axis=-1)
    fade = np.exp(-dist / (30.0 * texture_scale_m))  # no texture where it would alias
    tex = 1.0 + texture * fade * fractal_noise(rng, plane, frequency=1.0, octaves=4)
    e = np.broadcast_to(np.asarray(irradiance, float), xy.shape[:-1] + (3,)).copy()
    for position, intensity in lamps or []:
        ground_point = np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], axis=-1)  # eye above the origin
        rel = ground_point - np.asarray(position, float)
        r2 = np.sum(rel**2, axis=-1) + 0.25  # +0.25 m^2: a lamp is not a point at its foot
        cos_in = np.clip(-rel[..., 2] / np.sqrt(r2), 0.0, 1.0)
        e += intensity * (cos_in / r2)[..., None]
    ground = albedo * e / np.pi * tex[..., None]
    mix = (1.0 - np.exp(-dist / haze_distance_m))[..., None]
    return (1.0 - mix) * ground + mix * haze
