"""The floor under the subject: its look, drawn per task (the render stage builds it in Blender)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GroundLook:
    """The floor's material: linear-RGB colour, roughness, and a checker tile size (0: none)."""

    rgb: tuple[float, float, float]
    roughness: float
    tile_m: float

    @classmethod
    def sample(cls, rng: np.random.Generator) -> GroundLook:
        grey = rng.uniform(0.05, 0.6)
        tint = rng.uniform(-0.05, 0.05, 3)
        rgb = tuple(float(np.clip(grey + t, 0.02, 0.9)) for t in tint)
        tile = float(rng.choice([0.0, 0.0, 0.3, 0.5, 1.0]))
        return cls(rgb, float(rng.uniform(0.3, 0.95)), tile)
