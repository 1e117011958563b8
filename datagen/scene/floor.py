"""The floor under the subject: its look, drawn per task (the render stage builds it in Blender).

Two kinds of floor, chosen by the environment map's source:

- under a **photographic** map, a *shadow catcher* (Cycles): the floor itself is not
  seen, the photographed ground of the map shows through it, and the subject's shadow
  and contact darkening are laid onto that ground, so the body stands on the photo;
- under a **procedural** (or a user's) map, a *material floor*: one of ``FLOOR_KINDS``
  (wood planks, concrete slabs, grass, a running track, carpet tiles, ceramic tiles),
  built from Blender's procedural texture nodes, its colours, sizes and orientation drawn
  from the task's generator.

Every look carries a material floor, drawn the same way whatever the source, so a
photographic map's floor falls back to it where there is no shadow catcher (Workbench
and EEVEE: ``datagen.render.scene_builder.add_ground``), and the generator consumes the
same draws for every source. Pure numpy (and the standard library): no Blender here.

Colours are linear Rec.709 albedos in [0, 1]; sizes are metres on the floor plane z = 0.
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

FLOOR_KINDS = ("wood", "concrete", "grass", "running_track", "carpet", "tiles")
HDRI_SOURCES = ("procedural", "photographic", "user")  # datagen.scene.hdri.bank.SOURCES
# Maps whose own ground is a photographed floor the subject can stand on.
SHADOW_CATCHER_SOURCES = ("photographic",)

Rgb = tuple[float, float, float]


def _srgb_to_linear(c: float) -> float:
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def _hsv(h: float, s: float, v: float) -> Rgb:
    """Linear RGB of a display (sRGB-encoded) HSV colour, the way colours are picked by eye."""
    r, g, b = colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1)))
    return (_srgb_to_linear(r), _srgb_to_linear(g), _srgb_to_linear(b))


def _scaled(rgb: Rgb, factor: float) -> Rgb:
    return tuple(float(np.clip(c * factor, 0.0, 1.0)) for c in rgb)  # type: ignore[return-value]


@dataclass(frozen=True)
class FloorMaterial:
    """A material floor, the parameters ``scene_builder`` turns into shader nodes.

    ``kind``: one of ``FLOOR_KINDS``. ``base_rgb``: the main albedo (also the Workbench
    colour). ``accent_rgb``: the second colour: wood grain, concrete stains, dry grass,
    track lane lines, carpet tile tint, tile grout. ``scale_m``: the pattern's main size
    (plank width, stain size, grass patch size, lane width, carpet tile side, tile side).
    ``detail_m``: its second size (plank length, slab joint spacing, blade size, lane line
    width, pile size, grout width). ``stagger``: row offset of planks/tiles as a fraction
    of their length, in [0, 1). ``variation``: piece-to-piece brightness variation in
    [0, 1). ``bump_strength``: the Bump node's strength in [0, 1].
    ``rotation_z_radians``: the pattern's heading about +Z.
    """

    kind: str
    base_rgb: Rgb
    accent_rgb: Rgb
    roughness: float
    scale_m: float
    detail_m: float
    stagger: float
    variation: float
    bump_strength: float
    rotation_z_radians: float

    def __post_init__(self) -> None:
        if self.kind not in FLOOR_KINDS:
            raise ValueError(f"FloorMaterial.kind {self.kind!r}, allowed: {', '.join(FLOOR_KINDS)}")
        for name in ("base_rgb", "accent_rgb"):
            rgb = getattr(self, name)
            if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
                raise ValueError(f"FloorMaterial.{name} {rgb}: three linear RGB values in [0, 1]")
        if not (self.scale_m > 0 and self.detail_m > 0):
            raise ValueError(f"FloorMaterial sizes must be > 0 m, got scale_m={self.scale_m}, detail_m={self.detail_m}")
        for name in ("roughness", "bump_strength"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"FloorMaterial.{name} {getattr(self, name)}, allowed: [0, 1]")
        for name in ("stagger", "variation"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"FloorMaterial.{name} {getattr(self, name)}, allowed: [0, 1)")

    @classmethod
    def sample(cls, rng: np.random.Generator, kind: str | None = None) -> FloorMaterial:
        """Draw a material floor: ``kind`` uniformly from ``FLOOR_KINDS`` unless given, then
        its parameters. Deterministic given the generator's state."""
        if kind is None:
            kind = FLOOR_KINDS[int(rng.integers(len(FLOOR_KINDS)))]
        if kind not in _SAMPLERS:
            raise ValueError(f"floor kind {kind!r}, allowed: {', '.join(FLOOR_KINDS)}")
        fields = _SAMPLERS[kind](rng)
        return cls(kind=kind, rotation_z_radians=float(rng.uniform(0.0, np.pi)), **fields)


def _wood(rng: np.random.Generator) -> dict:
    # Oak, walnut, maple, pine, ash-grey: hue, saturation, value ranges of the stain.
    hue, sat, val = [(0.08, 0.6, 0.55), (0.06, 0.6, 0.3), (0.1, 0.4, 0.75), (0.09, 0.55, 0.7), (0.08, 0.12, 0.55)][
        int(rng.integers(5))
    ]
    base = _hsv(hue + rng.uniform(-0.015, 0.015), sat * rng.uniform(0.85, 1.15), val * rng.uniform(0.85, 1.1))
    return {
        "base_rgb": base,
        "accent_rgb": _scaled(base, rng.uniform(0.45, 0.7)),  # the grain, darker
        "roughness": float(rng.uniform(0.3, 0.7)),
        "scale_m": float(rng.uniform(0.08, 0.22)),  # plank width
        "detail_m": float(rng.uniform(0.6, 2.0)),  # plank length
        "stagger": float(rng.uniform(0.25, 0.75)),
        "variation": float(rng.uniform(0.15, 0.4)),
        "bump_strength": float(rng.uniform(0.1, 0.3)),
    }


def _concrete(rng: np.random.Generator) -> dict:
    grey = rng.uniform(0.35, 0.7)
    base = _hsv(rng.uniform(0.05, 0.6), rng.uniform(0.0, 0.08), grey)
    return {
        "base_rgb": base,
        "accent_rgb": _scaled(base, rng.uniform(0.65, 0.85)),  # stains
        "roughness": float(rng.uniform(0.75, 0.95)),
        "scale_m": float(rng.uniform(0.3, 2.0)),  # stain size
        "detail_m": float(rng.uniform(2.0, 5.0)),  # slab joints
        "stagger": 0.0,
        "variation": float(rng.uniform(0.0, 0.15)),
        "bump_strength": float(rng.uniform(0.1, 0.35)),
    }


def _grass(rng: np.random.Generator) -> dict:
    return {
        "base_rgb": _hsv(rng.uniform(0.22, 0.32), rng.uniform(0.55, 0.8), rng.uniform(0.3, 0.55)),
        "accent_rgb": _hsv(rng.uniform(0.13, 0.19), rng.uniform(0.45, 0.7), rng.uniform(0.4, 0.6)),  # dry patches
        "roughness": float(rng.uniform(0.85, 1.0)),
        "scale_m": float(rng.uniform(0.5, 3.0)),  # patch size
        "detail_m": float(rng.uniform(0.008, 0.03)),  # blade size
        "stagger": 0.0,
        "variation": float(rng.uniform(0.2, 0.5)),
        "bump_strength": float(rng.uniform(0.4, 0.8)),
    }


def _running_track(rng: np.random.Generator) -> dict:
    # Most tracks are red-brown polyurethane; some blue or green.
    hue, sat, val = [(0.025, 0.7, 0.6), (0.025, 0.7, 0.6), (0.6, 0.65, 0.5), (0.38, 0.55, 0.45)][int(rng.integers(4))]
    return {
        "base_rgb": _hsv(hue + rng.uniform(-0.01, 0.01), sat * rng.uniform(0.9, 1.1), val * rng.uniform(0.85, 1.1)),
        "accent_rgb": _hsv(0.0, 0.0, rng.uniform(0.85, 0.95)),  # white lane lines
        "roughness": float(rng.uniform(0.7, 0.9)),
        "scale_m": float(rng.uniform(1.0, 1.25)),  # lane width (1.22 m by the rules)
        "detail_m": float(rng.uniform(0.04, 0.06)),  # line width
        "stagger": 0.0,
        "variation": float(rng.uniform(0.05, 0.2)),
        "bump_strength": float(rng.uniform(0.1, 0.25)),
    }


def _carpet(rng: np.random.Generator) -> dict:
    base = _hsv(rng.uniform(0.0, 1.0), rng.uniform(0.1, 0.5), rng.uniform(0.25, 0.6))
    return {
        "base_rgb": base,
        "accent_rgb": _scaled(base, rng.uniform(0.6, 0.85)),  # every other carpet tile's pile
        "roughness": 1.0,
        "scale_m": float(rng.uniform(0.4, 0.6)),  # carpet tile side
        "detail_m": float(rng.uniform(0.003, 0.01)),  # pile
        "stagger": float(rng.choice([0.0, 0.5])),
        "variation": float(rng.uniform(0.05, 0.25)),
        "bump_strength": float(rng.uniform(0.2, 0.45)),
    }


def _tiles(rng: np.random.Generator) -> dict:
    # White, beige, grey, terracotta, slate ceramic.
    hue, sat, val = [(0.1, 0.05, 0.9), (0.1, 0.2, 0.82), (0.6, 0.03, 0.65), (0.05, 0.55, 0.6), (0.58, 0.15, 0.35)][
        int(rng.integers(5))
    ]
    base = _hsv(hue + rng.uniform(-0.02, 0.02), sat, val * rng.uniform(0.9, 1.05))
    return {
        "base_rgb": base,
        "accent_rgb": _hsv(0.1, rng.uniform(0.0, 0.1), rng.uniform(0.25, 0.75)),  # grout
        "roughness": float(rng.uniform(0.15, 0.5)),
        "scale_m": float(rng.uniform(0.15, 0.6)),  # tile side
        "detail_m": float(rng.uniform(0.004, 0.012)),  # grout width
        "stagger": float(rng.choice([0.0, 0.0, 0.5])),
        "variation": float(rng.uniform(0.0, 0.15)),
        "bump_strength": float(rng.uniform(0.2, 0.5)),
    }


_SAMPLERS = {
    "wood": _wood,
    "concrete": _concrete,
    "grass": _grass,
    "running_track": _running_track,
    "carpet": _carpet,
    "tiles": _tiles,
}


@dataclass(frozen=True)
class GroundLook:
    """The floor of one task: its material, and whether it is a shadow catcher instead.

    ``shadow_catcher``: the floor shows the environment map's own photographed ground
    with the subject's shadow on it (Cycles); ``material`` is then the fallback for
    engines without a shadow catcher.
    """

    material: FloorMaterial
    shadow_catcher: bool = False

    @property
    def kind(self) -> str:
        """``"shadow_catcher"`` or the material's kind."""
        return "shadow_catcher" if self.shadow_catcher else self.material.kind

    @property
    def rgb(self) -> Rgb:
        """The floor's flat colour (Workbench's)."""
        return self.material.base_rgb

    @classmethod
    def sample(cls, rng: np.random.Generator, hdri_source: str = "procedural") -> GroundLook:
        """Draw the floor for a task lit by a map of ``hdri_source`` (an ``HdriEntry.source``:
        one of ``HDRI_SOURCES``): a shadow catcher for photographic maps, and a material
        floor (``FloorMaterial.sample``) always. Deterministic given the generator's state;
        the draws do not depend on ``hdri_source``."""
        if hdri_source not in HDRI_SOURCES:
            raise ValueError(f"GroundLook.sample: hdri_source {hdri_source!r}, allowed: {', '.join(HDRI_SOURCES)}")
        return cls(FloorMaterial.sample(rng), shadow_catcher=hdri_source in SHADOW_CATCHER_SOURCES)
