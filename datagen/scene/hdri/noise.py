"""Seamless fractal value noise on 3D points, for clouds, textures and skylines.

Evaluated on direction vectors (or points on a plane), so an equirectangular map made
from it has no seam at the wrap-around and no pinching at the poles.
"""

from __future__ import annotations

import numpy as np

_LATTICE = 32  # random values per axis per octave; the lattice wraps around


def _smooth(t: np.ndarray) -> np.ndarray:
    return t * t * (3.0 - 2.0 * t)


def _value_noise(table: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Trilinear smooth interpolation of a (N, N, N) wrapping lattice at (..., 3) points."""
    n = table.shape[0]
    base = np.floor(p).astype(np.int64)
    f = _smooth(p - base)
    i0, i1 = base % n, (base + 1) % n
    out = 0.0
    for dx in (0, 1):
        ix = i1[..., 0] if dx else i0[..., 0]
        wx = f[..., 0] if dx else 1.0 - f[..., 0]
        for dy in (0, 1):
            iy = i1[..., 1] if dy else i0[..., 1]
            wy = f[..., 1] if dy else 1.0 - f[..., 1]
            for dz in (0, 1):
                iz = i1[..., 2] if dz else i0[..., 2]
                wz = f[..., 2] if dz else 1.0 - f[..., 2]
                out = out + wx * wy * wz * table[ix, iy, iz]
    return out


def fractal_noise(
    rng: np.random.Generator, points: np.ndarray, frequency: float, octaves: int = 4, persistence: float = 0.5
) -> np.ndarray:
    """(..., 3) points -> (...,) noise in about [-1, 1], mean ~0; deterministic given rng.

    ``frequency`` is lattice cells per unit length of the first octave; each next octave
    doubles it and scales its amplitude by ``persistence``.
    """
    points = np.asarray(points, float)
    total = np.zeros(points.shape[:-1])
    norm = 0.0
    amplitude, freq = 1.0, float(frequency)
    for _ in range(octaves):
        table = rng.uniform(-1.0, 1.0, (_LATTICE,) * 3)
        offset = rng.uniform(0.0, _LATTICE, 3)  # decorrelates the octaves' lattices
        total += amplitude * _value_noise(table, points * freq + offset)
        norm += amplitude
        amplitude *= persistence
        freq *= 2.0
    return total / norm
