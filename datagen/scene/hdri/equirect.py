"""Equirectangular (latitude-longitude) maps in Blender's world convention.

An environment is an (H, W, 3) float32 array, scene-linear Rec.709 RGB, H = W / 2, rows
top-down (row 0 is the zenith, the last row the nadir). It is laid out exactly as
Blender's Environment Texture node reads it with no mapping, in world axes (Z up):

- column centre ``u = (c + 0.5) / W`` looks at azimuth ``phi = pi - 2 pi u`` about +Z
  from +X: the middle of the image looks along +X, the left quarter along +Y, the
  right quarter along -Y (where the subject faces at rest), both edges along -X.
  (Cycles: ``u = 0.5 - atan2(y, x) / 2 pi``.)
- row centre ``(r + 0.5) / H`` is the polar angle ``theta / pi`` from +Z
  (Cycles: ``v = 1 - acos(z) / pi`` with v up from the bottom row).
"""

from __future__ import annotations

import numpy as np

# Rec.709 / sRGB primaries, D65 white: the luminance weights of linear RGB.
REC709_LUMA = np.array([0.2126, 0.7152, 0.0722])


def pixel_angles(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Polar angle theta (H, 1) from +Z and azimuth phi (1, W) about +Z from +X, radians."""
    theta = np.pi * (np.arange(height) + 0.5) / height
    phi = np.pi - 2.0 * np.pi * (np.arange(width) + 0.5) / width
    return theta[:, None], phi[None, :]


def pixel_directions(height: int, width: int) -> np.ndarray:
    """(H, W, 3) unit world direction of each pixel centre."""
    theta, phi = pixel_angles(height, width)
    sin_t = np.sin(theta)
    return np.stack(np.broadcast_arrays(sin_t * np.cos(phi), sin_t * np.sin(phi), np.cos(theta)), axis=-1)


def pixel_solid_angles(height: int, width: int) -> np.ndarray:
    """(H, 1) exact solid angle of each pixel of a row, steradians; the sphere sums to 4 pi."""
    edges = np.pi * np.arange(height + 1) / height
    return ((2.0 * np.pi / width) * (np.cos(edges[:-1]) - np.cos(edges[1:])))[:, None]


def direction_to_pixel(directions: np.ndarray, height: int, width: int) -> np.ndarray:
    """(..., 3) directions -> (..., 2) continuous (column, row) coordinates, centres at +0.5."""
    d = np.asarray(directions, float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    phi = np.arctan2(d[..., 1], d[..., 0])
    col = ((np.pi - phi) / (2.0 * np.pi) * width) % width
    row = np.arccos(np.clip(d[..., 2], -1.0, 1.0)) / np.pi * height
    return np.stack([col, row], axis=-1)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) linear Rec.709 RGB -> (...,) luminance Y."""
    return np.asarray(rgb, np.float64) @ REC709_LUMA


def mean_luminance(image: np.ndarray) -> float:
    """Solid-angle weighted mean Rec.709 luminance of an (H, W, 3) map over the sphere."""
    h, w = image.shape[:2]
    return float(np.sum(luminance(image) * pixel_solid_angles(h, w)) / (4.0 * np.pi))


def upper_irradiance(image: np.ndarray) -> np.ndarray:
    """(3,) RGB irradiance on an upward-facing horizontal surface from the upper hemisphere.

    ``E = sum L cos(theta) d_omega`` over the rows above the horizon. A Lambertian
    ground of albedo a under this sky has radiance ``a E / pi``.
    """
    h, w = image.shape[:2]
    theta, _ = pixel_angles(h, w)
    weight = np.where(theta < np.pi / 2, np.cos(theta), 0.0) * pixel_solid_angles(h, w)  # (H, 1)
    return np.einsum("hwc,hw->c", np.asarray(image, np.float64), np.broadcast_to(weight, (h, w)))


def rotate_about_z(image: np.ndarray, angle_rad: float) -> np.ndarray:
    """(H, W, C) map rotated about +Z by ``angle_rad`` (right-handed, counter-clockwise from above).

    What was seen in world direction d is seen in direction ``R_z(angle) d`` afterwards.
    Columns are resampled linearly with wrap-around. (Blender: a Mapping node of type
    POINT on the texture vector with rotation z = ``-angle_rad`` gives the same.)
    """
    h, w = image.shape[:2]
    # Output column c looks at phi_c; its content came from phi_c - angle, i.e. from the
    # column shifted by +angle * W / (2 pi) (phi decreases with the column).
    src = np.arange(w) + angle_rad * w / (2.0 * np.pi)
    lo = np.floor(src).astype(int)
    frac = (src - lo)[None, :, None]
    return ((1.0 - frac) * image[:, lo % w] + frac * image[:, (lo + 1) % w]).astype(image.dtype)
