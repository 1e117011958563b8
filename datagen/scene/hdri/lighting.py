"""Per-clip lighting: which environment of the bank, turned how far, how bright."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from datagen.scene.hdri.bank import HdriEntry

DEFAULT_INTENSITY_RANGE = (0.6, 1.6)


class LightingSample(NamedTuple):
    """``entry``; ``rotation_z_radians`` in [0, 2 pi): turn the environment about +Z by this
    (a feature seen in direction d moves to R_z(angle) d, see ``equirect.rotate_about_z``);
    ``intensity_multiplier``: scale the map's radiance by this."""

    entry: HdriEntry
    rotation_z_radians: float
    intensity_multiplier: float


def sample_lighting(
    rng: np.random.Generator, bank: Sequence[HdriEntry], intensity_range: tuple[float, float] = DEFAULT_INTENSITY_RANGE
) -> LightingSample:
    """Draw a clip's lighting: an environment uniformly from ``bank``, a rotation about the
    vertical uniform over the circle, an intensity log-uniform in ``intensity_range``.

    Deterministic given the generator's state (three draws, in that order).
    """
    if len(bank) == 0:
        raise ValueError("sample_lighting: the HDRI bank is empty")
    lo, hi = intensity_range
    if not 0 < lo <= hi:
        raise ValueError(f"sample_lighting: bad intensity range {intensity_range}")
    entry = bank[int(rng.integers(len(bank)))]
    rotation = float(rng.uniform(0.0, 2.0 * np.pi))
    intensity = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    return LightingSample(entry, rotation, intensity)
