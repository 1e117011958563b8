"""Colour of light: correlated colour temperature and chromaticity -> linear Rec.709 RGB."""

from __future__ import annotations

import colorsys

import numpy as np

# CIE XYZ -> linear Rec.709 (sRGB primaries, D65 white).
XYZ_TO_REC709 = np.array([
    [3.2404542, -1.5371385, -0.4985314],
    [-0.9692660, 1.8760108, 0.0415560],
    [0.0556434, -0.2040259, 1.0572252],
])  # fmt: skip


def xyY_to_rgb(x: np.ndarray, y: np.ndarray, big_y: np.ndarray) -> np.ndarray:
    """CIE xyY (broadcasting arrays) -> (..., 3) linear Rec.709 RGB, negatives clipped to 0."""
    x, y, big_y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(big_y, float))
    y = np.maximum(y, 1e-6)
    xyz = np.stack([x * big_y / y, big_y, (1.0 - x - y) * big_y / y], axis=-1)
    return np.maximum(xyz @ XYZ_TO_REC709.T, 0.0)


def planckian_xy(kelvin: float) -> tuple[float, float]:
    """CIE 1931 xy of a black body at ``kelvin`` (1667-25000 K; Kim et al. 2002 cubic fit)."""
    t = float(np.clip(kelvin, 1667.0, 25000.0))
    if t <= 4000.0:
        x = -0.2661239e9 / t**3 - 0.2343589e6 / t**2 + 0.8776956e3 / t + 0.179910
    else:
        x = -3.0258469e9 / t**3 + 2.1070379e6 / t**2 + 0.2226347e3 / t + 0.240390
    if t <= 2222.0:
        y = -1.1063814 * x**3 - 1.34811020 * x**2 + 2.18555832 * x - 0.20219683
    elif t <= 4000.0:
        y = -0.9549476 * x**3 - 1.37418593 * x**2 + 2.09137015 * x - 0.16748867
    else:
        y = 3.0817580 * x**3 - 5.87338670 * x**2 + 3.75112997 * x - 0.37001483
    return x, y


def kelvin_to_rgb(kelvin: float) -> np.ndarray:
    """(3,) linear Rec.709 RGB of a black body at ``kelvin``, scaled to luminance 1."""
    x, y = planckian_xy(kelvin)
    rgb = xyY_to_rgb(x, y, 1.0)
    return rgb / float(rgb @ np.array([0.2126, 0.7152, 0.0722]))


def hue_to_rgb(hue: float, saturation: float) -> np.ndarray:
    """(3,) linear RGB of a saturated light of hue in [0, 1), scaled to luminance 1.

    Strongly tinted sources (stage gels, LEDs) are not black bodies.
    """
    rgb = np.array(colorsys.hsv_to_rgb(hue % 1.0, float(saturation), 1.0)) ** 2.2  # display -> linear
    return rgb / max(float(rgb @ np.array([0.2126, 0.7152, 0.0722])), 1e-6)
