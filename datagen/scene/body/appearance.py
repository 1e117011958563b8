"""Per-subject appearance: skin tone, hair, eyes, lips and clothing, in linear RGB.

Colours are linear-RGB floats in [0, 1] (what a renderer's base colour wants; the
palettes below are written in sRGB 0-255 for readability and converted). Everything
is drawn from a Generator seeded from the subject id on a stream independent of the
shape's, so an appearance is reproducible and does not shift when the shape sampler
changes.

Garment choices also decide the mesh's region labels (:mod:`datagen.scene.body.regions`):
short or long sleeves, trousers or shorts, and the hair style (which is geometry too).
The shirt pattern is defined on the *rest-pose* vertex positions (metres), see
:func:`shirt_pattern_mask`, so a renderer that keeps those positions as an attribute
reproduces it exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from datagen.scene.body.anatomy import HAIR_STYLES, HairStyle
from datagen.scene.body.shape import BodyShape, sample_body_shape, subject_rng
from datagen.srgb import srgb_to_linear

APPEARANCE_STREAM = 0xA99EA2

PatternType = Literal["solid", "stripes", "checks"]
PATTERN_TYPES: tuple[str, ...] = ("solid", "stripes", "checks")
SleeveLength = Literal["short", "long"]
Legwear = Literal["trousers", "shorts"]

RGB = tuple[float, float, float]


def _lin(r: int, g: int, b: int) -> np.ndarray:
    return srgb_to_linear(np.array([r, g, b]) / 255.0)


# Fitzpatrick-like skin types I..VI (sRGB of typical cheek tones).
SKIN_TONES_SRGB: tuple[tuple[int, int, int], ...] = (
    (241, 214, 196),
    (226, 187, 159),
    (199, 155, 120),
    (164, 117, 84),
    (117, 79, 55),
    (70, 48, 36),
)
HAIR_COLOURS_SRGB: dict[str, tuple[int, int, int]] = {
    "black": (24, 20, 18),
    "dark_brown": (52, 36, 27),
    "brown": (92, 63, 41),
    "light_brown": (138, 100, 66),
    "blonde": (198, 163, 110),
    "auburn": (132, 62, 33),
    "grey": (150, 146, 140),
    "white": (212, 208, 202),
}
EYE_COLOURS_SRGB: dict[str, tuple[int, int, int]] = {
    "dark_brown": (40, 27, 20),
    "brown": (66, 42, 28),
    "hazel": (92, 72, 42),
    "green": (66, 84, 56),
    "blue": (62, 86, 112),
    "grey": (84, 92, 98),
}
LEGWEAR_COLOURS_SRGB: tuple[tuple[int, int, int], ...] = (
    (52, 74, 112),
    (40, 55, 85),
    (30, 30, 34),
    (85, 88, 92),
    (150, 135, 105),
    (95, 70, 50),
    (70, 78, 52),
    (120, 40, 40),
    (170, 170, 165),
)
SHOE_COLOURS_SRGB: tuple[tuple[int, int, int], ...] = (
    (22, 22, 24),
    (235, 235, 230),
    (90, 60, 40),
    (110, 110, 115),
    (40, 50, 90),
    (160, 40, 35),
)


@dataclass(frozen=True)
class Appearance:
    """How one subject looks. Every colour is linear RGB in [0, 1].

    Attributes:
        skin_type: Fitzpatrick-like type 1 (lightest) .. 6 (darkest) the skin was drawn from.
        skin_rgb, lip_rgb, eye_rgb (iris), eye_white_rgb (sclera), hair_rgb: body colours.
        hair_style: "short" (a cap), "long" (a bob to the jaw over the ears) or "none".
        shirt_rgb: base colour; shirt_pattern: "solid", "stripes" (horizontal) or
            "checks"; shirt_pattern_rgb: colour of the stripes/checks;
            shirt_pattern_scale_m: pattern period, metres; sleeves: "short" or "long".
        legwear: "trousers" or "shorts"; legwear_rgb its colour.
        shoes_rgb: shoe colour.
        subject_id: the id it was sampled from, or None.
    """

    skin_type: int
    skin_rgb: RGB
    lip_rgb: RGB
    eye_rgb: RGB
    eye_white_rgb: RGB
    hair_rgb: RGB
    hair_style: HairStyle
    shirt_rgb: RGB
    shirt_pattern: PatternType
    shirt_pattern_rgb: RGB
    shirt_pattern_scale_m: float
    sleeves: SleeveLength
    legwear: Legwear
    legwear_rgb: RGB
    shoes_rgb: RGB
    subject_id: int | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.skin_type <= 6:
            raise ValueError(f"skin_type must be 1..6, got {self.skin_type}")
        for name in (
            "skin_rgb",
            "lip_rgb",
            "eye_rgb",
            "eye_white_rgb",
            "hair_rgb",
            "shirt_rgb",
            "shirt_pattern_rgb",
            "legwear_rgb",
            "shoes_rgb",
        ):
            rgb = np.asarray(getattr(self, name))
            if rgb.shape != (3,) or not np.all((rgb >= 0) & (rgb <= 1)):
                raise ValueError(f"Appearance.{name} must be 3 linear-RGB floats in [0, 1], got {rgb}")
        if self.hair_style not in HAIR_STYLES:
            raise ValueError(f"hair_style must be one of {HAIR_STYLES}, got {self.hair_style!r}")
        if self.shirt_pattern not in PATTERN_TYPES:
            raise ValueError(f"shirt_pattern must be one of {PATTERN_TYPES}, got {self.shirt_pattern!r}")
        if self.sleeves not in ("short", "long") or self.legwear not in ("trousers", "shorts"):
            raise ValueError(f"bad garment choice: sleeves={self.sleeves!r}, legwear={self.legwear!r}")
        if not 0.005 <= self.shirt_pattern_scale_m <= 0.5:
            raise ValueError(f"shirt_pattern_scale_m out of range: {self.shirt_pattern_scale_m}")

    @classmethod
    def default(cls) -> Appearance:
        """A plain mannequin like the reference picture: blue shirt, grey trousers, dark shoes."""
        blue = _rgb(_lin(60, 120, 200))
        return cls(
            skin_type=2,
            skin_rgb=_rgb(_lin(226, 187, 159)),
            lip_rgb=_rgb(_lin(170, 100, 95)),
            eye_rgb=_rgb(_lin(40, 27, 20)),
            eye_white_rgb=_rgb(_lin(225, 220, 212)),
            hair_rgb=_rgb(_lin(40, 30, 24)),
            hair_style="short",
            shirt_rgb=blue,
            shirt_pattern="solid",
            shirt_pattern_rgb=blue,
            shirt_pattern_scale_m=0.05,
            sleeves="short",
            legwear="trousers",
            legwear_rgb=_rgb(_lin(72, 74, 96)),
            shoes_rgb=_rgb(_lin(24, 24, 26)),
        )


def _rgb(x: np.ndarray) -> RGB:
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return (float(x[0]), float(x[1]), float(x[2]))


def _pick(rng: np.random.Generator, options, p=None):
    return options[int(rng.choice(len(options), p=None if p is None else np.asarray(p) / np.sum(p)))]


def _garment_colour(rng: np.random.Generator) -> np.ndarray:
    """A plausible garment colour, linear RGB: muted hues plus whites, greys and blacks."""
    if rng.random() < 0.3:
        v = _pick(rng, (0.08, 0.2, 0.45, 0.7, 0.92))
        return srgb_to_linear(np.full(3, v) + rng.normal(0, 0.02, 3))
    hue = rng.random()
    sat = float(rng.beta(2.0, 2.2))
    val = float(rng.uniform(0.25, 0.92))
    rgb = np.clip(np.abs((hue * 6.0 + np.array([0.0, 4.0, 2.0])) % 6.0 - 3.0) - 1.0, 0.0, 1.0)  # HSV -> RGB
    return srgb_to_linear(val * (1.0 - sat + sat * rgb))


def sample_appearance(subject: int | np.random.Generator, shape: BodyShape | None = None) -> Appearance:
    """The appearance of subject ``subject`` (an id >= 0, or a Generator to draw from).

    With an id and no ``shape``, the subject's own shape is used for the sex-dependent
    choices (hair style); with a Generator and no shape, a sex blend of 0.5 is assumed.
    """
    if isinstance(subject, np.random.Generator):
        rng, subject_id = subject, None
        sex = 0.5 if shape is None else shape.sex_blend
    else:
        subject_id = int(subject)
        rng = subject_rng(subject_id, APPEARANCE_STREAM)
        sex = (shape if shape is not None else sample_body_shape(subject_id)).sex_blend

    # Skin: uniform over the six types (a balanced data set), jittered in brightness and hue.
    skin_type = int(rng.integers(1, 7))
    base = srgb_to_linear(np.array(SKIN_TONES_SRGB[skin_type - 1]) / 255.0)
    skin = base * np.exp(rng.normal(0.0, 0.08)) * (1.0 + rng.normal(0.0, 0.03, 3))
    lips = skin * np.array([0.78, 0.52, 0.52]) * np.exp(rng.normal(0.0, 0.08))

    # Hair: darker skin types mostly have dark hair; grey/white hair at any type.
    names = tuple(HAIR_COLOURS_SRGB)
    light = max(0.0, (3.5 - skin_type) / 2.5)  # 1 for type I, 0 from type IV
    weights = {
        "black": 1.0 + 2.0 * (1 - light),
        "dark_brown": 1.5,
        "brown": 1.2 * (0.4 + light),
        "light_brown": 1.0 * light,
        "blonde": 1.0 * light,
        "auburn": 0.4 * light,
        "grey": 0.35,
        "white": 0.12,
    }
    hair_name = _pick(rng, names, [weights[n] for n in names])
    hair = _lin(*HAIR_COLOURS_SRGB[hair_name]) * np.exp(rng.normal(0.0, 0.1))
    hair_style = _pick(
        rng, ("short", "long", "none"), [0.85 - 0.6 * sex - 0.12 * (1 - sex), 0.15 + 0.6 * sex, 0.12 * (1 - sex)]
    )
    eye_names = tuple(EYE_COLOURS_SRGB)
    eye_w = [2.0 + (1 - light), 1.5, 0.5, 0.4 * light, 0.9 * light, 0.3 * light]
    eye = _lin(*EYE_COLOURS_SRGB[_pick(rng, eye_names, eye_w)])
    eye_white = _lin(226, 221, 212) * np.exp(rng.normal(0.0, 0.05))

    # Clothes.
    shirt = _garment_colour(rng)
    pattern = _pick(rng, PATTERN_TYPES, [0.5, 0.3, 0.2])
    second = _garment_colour(rng)
    if np.abs(np.log((second.mean() + 0.02) / (shirt.mean() + 0.02))) < 0.6:  # keep the pattern visible
        second = np.clip(shirt * 4.0, 0, 1) if shirt.mean() < 0.2 else shirt * 0.2
    scale = float(rng.uniform(0.02, 0.09))
    sleeves = _pick(rng, ("short", "long"), [0.55, 0.45])
    legwear = _pick(rng, ("trousers", "shorts"), [0.75, 0.25])
    legwear_rgb = _lin(*LEGWEAR_COLOURS_SRGB[int(rng.integers(len(LEGWEAR_COLOURS_SRGB)))]) * np.exp(rng.normal(0, 0.1))
    shoes = _lin(*SHOE_COLOURS_SRGB[_pick(rng, range(len(SHOE_COLOURS_SRGB)), [4, 2, 1.5, 1, 0.7, 0.5])])
    return Appearance(
        skin_type=skin_type,
        skin_rgb=_rgb(skin),
        lip_rgb=_rgb(lips),
        eye_rgb=_rgb(eye),
        eye_white_rgb=_rgb(eye_white),
        hair_rgb=_rgb(hair),
        hair_style=hair_style,
        shirt_rgb=_rgb(shirt),
        shirt_pattern=pattern,
        shirt_pattern_rgb=_rgb(second if pattern != "solid" else shirt),
        shirt_pattern_scale_m=scale,
        sleeves=sleeves,
        legwear=legwear,
        legwear_rgb=_rgb(legwear_rgb),
        shoes_rgb=_rgb(shoes),
        subject_id=subject_id,
    )


def shirt_pattern_mask(rest_points: np.ndarray, appearance: Appearance) -> np.ndarray:
    """(N,) bool: True where the shirt shows its pattern colour at rest-pose points (N, 3) metres.

    Stripes are horizontal bands (period ``shirt_pattern_scale_m`` in z, 40% duty);
    checks alternate squares of that size in (x, z), seen from the front.
    """
    p = np.asarray(rest_points, dtype=np.float64).reshape(-1, 3)
    period = appearance.shirt_pattern_scale_m
    if appearance.shirt_pattern == "stripes":
        return (p[:, 2] / period) % 1.0 < 0.4
    if appearance.shirt_pattern == "checks":
        return (np.floor(p[:, 0] / period) + np.floor(p[:, 2] / period)) % 2 == 1
    return np.zeros(len(p), dtype=bool)
