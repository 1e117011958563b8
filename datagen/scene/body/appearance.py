"""Per-subject appearance: skin, hair, eyes, lips and clothes, drawn from the subject id.

Colours are linear-RGB floats in [0, 1] (what a renderer's base colour and the painted
texture of :mod:`datagen.scene.body.texture` want). Palettes are written in sRGB 0-255
for readability and converted. :func:`sample_appearance` draws everything from
``subject_rng(subject_id, APPEARANCE_STREAM)``, a stream independent of the phenotype's,
so subject 42 looks the same on every machine and a change to the body sampler never
changes its clothes.

Distributions:

- **Skin**: the Fitzpatrick type is uniform over I-VI (a balanced data set, not a census).
  Each type is a band of the individual typology angle ITA = atan((L* - 50) / b*) of
  measured skin colour (CIELAB, D65): I 55-60 deg, II 41-55, III 28-41, IV 10-28,
  V -30-10, VI -60 to -30; b* ~ N(13-19 by type, 1.5), a* ~ N(8.5-10.5, 1.5), and
  L* = 50 + b* tan(ITA), which gives L* about 69-75 for type I down to 28-42 for type VI.
  The tone within a type therefore varies in both lightness and yellowness.
- **Hair colour**: by skin type (blonde, red and light brown mostly for types I-III; black
  and dark brown for IV-VI), grey or white for 70% of the elderly and 4% of the others;
  each colour jittered 10% in brightness. **Style** (bald, balding, buzz, short, long) by
  sex and age: women mostly long (60%) or short (30%); men mostly short (50%) or buzz (25%),
  bald or balding for 10% of adults and 45% of elderly men, never for teenagers. The
  front hairline is raised by 0-2 cm (more for men).
- **Eyebrows**: the hair colour, darkened for light hair; density 0.55-1.
- **Iris**: blue, grey, green and hazel mostly for types I-II, brown for III, dark brown for
  IV-VI. Sclera an off-white. **Lips**: the skin colour in CIELAB, L* 5-12 lower, a* 8-16
  higher, b* 0-4 lower.
- **Shirt**: t-shirt 50% (sleeve 35-65% of the way from shoulder to elbow), long sleeves
  35%, tank top 15%; neckline crew 60%, v 25%, scoop 15%; hem from 8% below to 8% above
  the root bone (fractions of its height under the neck). Colour from a clothing palette
  weighted towards neutrals (white, black, greys, navy) with muted colours and a few
  brighter ones, jittered 8%. Pattern: solid 45%, stripes 25% (period 1-8 cm, 25-60% duty),
  checks 15% (period 2-8 cm), print 15% (smooth noise blobs, 3-12 cm); the second colour
  is drawn from the same palette until it differs clearly in lightness from the first.
- **Legwear**: trousers 70%, shorts 30% (ending 35-85% of the way from hip to knee),
  colour from a palette of denims, blacks, greys, khakis and a few colours.
- **Shoes**: uppers mostly white, black, brown or grey; soles white, black or gum.

Draw order (never reorder: it would change every subject): skin type, skin b*, skin ITA,
skin a*, greying, hair colour, hair brightness, hair style, hairline, eyebrow darkening, eyebrow
density, iris, sclera brightness, lip L*, lip a*, lip b*, shirt cut, neckline, sleeve
length, shirt hem, shirt colour (index, jitter), pattern, pattern colour (index, jitter,
up to 8 tries), pattern scale, pattern duty, legwear, shorts length, legwear colour
(index, jitter), shoe upper, sole, noise seed. Every draw happens whatever the earlier
choices were, so a choice never shifts the draws after it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np

from datagen.scene.body.phenotype import Phenotype, subject_rng
from datagen.srgb import srgb_to_linear

APPEARANCE_STREAM = 0xA99EA2

RGB = tuple[float, float, float]
HairStyle = Literal["bald", "balding", "buzz", "short", "long"]
ShirtCut = Literal["tshirt", "long_sleeve", "tank_top"]
Neckline = Literal["crew", "v", "scoop"]
Pattern = Literal["solid", "stripes", "checks", "print"]
Legwear = Literal["trousers", "shorts"]

HAIR_STYLES: tuple[str, ...] = ("bald", "balding", "buzz", "short", "long")
SHIRT_CUTS: tuple[str, ...] = ("tshirt", "long_sleeve", "tank_top")
NECKLINES: tuple[str, ...] = ("crew", "v", "scoop")
PATTERNS: tuple[str, ...] = ("solid", "stripes", "checks", "print")
LEGWEAR: tuple[str, ...] = ("trousers", "shorts")

# Fitzpatrick type -> (ITA band in degrees, mean b*, mean a*) of measured skin colour.
SKIN_TYPES: dict[int, tuple[tuple[float, float], float, float]] = {
    1: ((55.0, 60.0), 13.5, 8.5),
    2: ((41.0, 55.0), 15.5, 9.5),
    3: ((28.0, 41.0), 17.5, 10.0),
    4: ((10.0, 28.0), 19.0, 10.5),
    5: ((-30.0, 10.0), 17.5, 10.5),
    6: ((-60.0, -30.0), 13.0, 9.0),
}

HAIR_COLOURS_SRGB: dict[str, tuple[int, int, int]] = {
    "black": (22, 18, 16),
    "dark_brown": (48, 34, 25),
    "brown": (88, 61, 41),
    "light_brown": (132, 98, 66),
    "dark_blonde": (158, 124, 80),
    "blonde": (203, 168, 114),
    "auburn": (118, 54, 30),
    "red": (160, 74, 36),
    "grey": (146, 143, 139),
    "white": (214, 211, 204),
}
# Relative weights of the non-grey hair colours for skin types I..VI.
_HAIR_WEIGHTS: dict[str, tuple[float, ...]] = {
    "black": (0.3, 0.6, 2.0, 4.0, 5.0, 5.0),
    "dark_brown": (1.5, 2.0, 2.5, 2.0, 1.5, 1.0),
    "brown": (2.0, 2.0, 1.5, 0.6, 0.2, 0.05),
    "light_brown": (1.5, 1.2, 0.5, 0.1, 0.0, 0.0),
    "dark_blonde": (1.2, 0.8, 0.2, 0.0, 0.0, 0.0),
    "blonde": (1.2, 0.6, 0.1, 0.0, 0.0, 0.0),
    "auburn": (0.4, 0.3, 0.1, 0.0, 0.0, 0.0),
    "red": (0.4, 0.2, 0.05, 0.0, 0.0, 0.0),
}

IRIS_COLOURS_SRGB: dict[str, tuple[int, int, int]] = {
    "dark_brown": (45, 28, 18),
    "brown": (86, 53, 28),
    "amber": (128, 86, 40),
    "hazel": (112, 94, 54),
    "green": (84, 110, 70),
    "blue": (74, 108, 150),
    "light_blue": (120, 150, 180),
    "grey": (108, 118, 124),
}
_IRIS_WEIGHTS: dict[str, tuple[float, ...]] = {
    "dark_brown": (0.3, 0.6, 2.0, 6.0, 8.0, 9.0),
    "brown": (1.0, 1.5, 3.0, 3.0, 2.0, 1.0),
    "amber": (0.3, 0.4, 0.6, 0.4, 0.1, 0.0),
    "hazel": (1.2, 1.3, 1.2, 0.4, 0.1, 0.0),
    "green": (1.3, 1.0, 0.5, 0.1, 0.0, 0.0),
    "blue": (2.5, 1.8, 0.5, 0.05, 0.0, 0.0),
    "light_blue": (1.0, 0.6, 0.1, 0.0, 0.0, 0.0),
    "grey": (0.8, 0.5, 0.2, 0.05, 0.0, 0.0),
}

# Clothing palettes: (sRGB, relative weight). Neutrals dominate, as in real wardrobes.
TOP_PALETTE: tuple[tuple[tuple[int, int, int], float], ...] = (
    ((240, 240, 236), 3.0),  # white
    ((232, 224, 206), 1.5),  # cream
    ((160, 160, 158), 2.0),  # heather grey
    ((62, 64, 68), 2.0),  # charcoal
    ((28, 28, 30), 3.0),  # black
    ((32, 42, 72), 3.0),  # navy
    ((48, 80, 160), 1.0),  # royal blue
    ((150, 180, 210), 1.5),  # light blue
    ((90, 115, 150), 1.0),  # chambray
    ((30, 110, 115), 0.7),  # teal
    ((40, 80, 55), 1.0),  # forest green
    ((95, 100, 60), 1.0),  # olive
    ((160, 185, 160), 0.6),  # sage
    ((110, 30, 45), 1.0),  # burgundy
    ((180, 40, 40), 0.8),  # red
    ((225, 120, 100), 0.5),  # coral
    ((230, 170, 185), 0.6),  # pink
    ((205, 160, 50), 0.6),  # mustard
    ((185, 90, 45), 0.5),  # rust
    ((195, 175, 140), 1.0),  # khaki
    ((100, 70, 50), 0.7),  # brown
    ((150, 130, 180), 0.5),  # lavender
    ((85, 45, 85), 0.4),  # plum
    ((235, 210, 90), 0.3),  # yellow
)
LEGWEAR_PALETTE: tuple[tuple[tuple[int, int, int], float], ...] = (
    ((35, 45, 70), 3.0),  # dark denim
    ((70, 95, 135), 3.0),  # mid denim
    ((130, 155, 185), 1.5),  # light denim
    ((35, 35, 38), 2.0),  # black denim
    ((25, 25, 27), 2.0),  # black
    ((60, 62, 66), 1.5),  # charcoal
    ((120, 120, 122), 1.0),  # grey
    ((180, 160, 120), 1.5),  # khaki
    ((205, 190, 160), 0.7),  # beige
    ((30, 38, 62), 1.5),  # navy
    ((85, 90, 55), 1.0),  # olive
    ((95, 70, 50), 0.7),  # brown
    ((230, 230, 225), 0.3),  # white
    ((90, 30, 40), 0.3),  # burgundy
)
SHOE_PALETTE: tuple[tuple[tuple[int, int, int], float], ...] = (
    ((235, 235, 232), 3.0),  # white
    ((25, 25, 27), 3.0),  # black
    ((120, 120, 125), 1.0),  # grey
    ((35, 45, 75), 1.0),  # navy
    ((95, 60, 35), 1.5),  # brown leather
    ((170, 120, 75), 0.7),  # tan
    ((200, 185, 160), 0.5),  # beige
    ((170, 35, 35), 0.3),  # red
)
SOLE_PALETTE: tuple[tuple[tuple[int, int, int], float], ...] = (
    ((235, 233, 228), 3.0),  # white
    ((30, 30, 30), 2.0),  # black
    ((180, 130, 80), 1.0),  # gum
)

_COLOUR_FIELDS = (
    "skin_rgb",
    "hair_rgb",
    "eyebrow_rgb",
    "iris_rgb",
    "eye_white_rgb",
    "lip_rgb",
    "shirt_rgb",
    "shirt_pattern_rgb",
    "legwear_rgb",
    "shoes_rgb",
    "sole_rgb",
)


@dataclass(frozen=True)
class Appearance:
    """How one subject looks. Every colour is a linear-RGB triple in [0, 1].

    Attributes:
        skin_type: Fitzpatrick type 1 (lightest) .. 6 (darkest) the skin was drawn from.
        skin_lab: (L*, a*, b*) of the skin (CIELAB, D65); ``skin_rgb`` is its linear RGB.
        hair_style: bald, balding (a fringe round the back and sides), buzz (a shaved,
            skin-showing cap), short (to the nape, ears free) or long (over the ears, to
            the jaw and the back of the neck). ``hair_rgb`` its colour.
        hairline_m: how far the front hairline sits above the usual one, metres (0-0.02).
        eyebrow_rgb, eyebrow_density: eyebrow colour and opacity (0-1).
        iris_rgb, eye_white_rgb: iris and sclera. lip_rgb: lips.
        shirt: tshirt, long_sleeve or tank_top; neckline: crew, v or scoop.
        sleeve_length: where a t-shirt sleeve ends, as a fraction of shoulder to elbow.
        shirt_hem: the shirt's lower edge above the root bone head, as a fraction of the
            root-to-neck height (negative: below it).
        shirt_rgb: base colour; shirt_pattern: solid, stripes (horizontal), checks or print;
            shirt_pattern_rgb: the pattern's second colour; shirt_pattern_scale_m: its
            period (stripes, checks) or blob size (print), metres; shirt_pattern_duty:
            the stripes' share of the period in the second colour.
        legwear: trousers or shorts; shorts_length: where shorts end, as a fraction of
            hip to knee; legwear_rgb its colour.
        shoes_rgb, sole_rgb: shoe upper and sole.
        noise_seed: seeds the texture's noise (skin mottling, print, fabric grain).
        subject_id: the id it was sampled from, or None.
    """

    skin_type: int
    skin_lab: tuple[float, float, float]
    skin_rgb: RGB
    hair_style: HairStyle
    hair_rgb: RGB
    hairline_m: float
    eyebrow_rgb: RGB
    eyebrow_density: float
    iris_rgb: RGB
    eye_white_rgb: RGB
    lip_rgb: RGB
    shirt: ShirtCut
    neckline: Neckline
    sleeve_length: float
    shirt_hem: float
    shirt_rgb: RGB
    shirt_pattern: Pattern
    shirt_pattern_rgb: RGB
    shirt_pattern_scale_m: float
    shirt_pattern_duty: float
    legwear: Legwear
    shorts_length: float
    legwear_rgb: RGB
    shoes_rgb: RGB
    sole_rgb: RGB
    noise_seed: int
    subject_id: int | None = None

    def __post_init__(self) -> None:
        if self.skin_type not in SKIN_TYPES:
            raise ValueError(f"skin_type must be 1..6, got {self.skin_type}")
        for name in _COLOUR_FIELDS:
            rgb = np.asarray(getattr(self, name), dtype=np.float64)
            if rgb.shape != (3,) or not np.all((rgb >= 0.0) & (rgb <= 1.0)):
                raise ValueError(f"Appearance.{name} must be 3 linear-RGB floats in [0, 1], got {rgb}")
        for name, allowed in (
            ("hair_style", HAIR_STYLES),
            ("shirt", SHIRT_CUTS),
            ("neckline", NECKLINES),
            ("shirt_pattern", PATTERNS),
            ("legwear", LEGWEAR),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"Appearance.{name} must be one of {allowed}, got {getattr(self, name)!r}")
        for name, lo, hi in (
            ("hairline_m", 0.0, 0.05),
            ("eyebrow_density", 0.0, 1.0),
            ("sleeve_length", 0.1, 1.0),
            ("shirt_hem", -0.2, 0.3),
            ("shirt_pattern_scale_m", 0.005, 0.3),
            ("shirt_pattern_duty", 0.05, 0.95),
            ("shorts_length", 0.1, 1.0),
        ):
            if not lo <= getattr(self, name) <= hi:
                raise ValueError(f"Appearance.{name} = {getattr(self, name)} outside [{lo}, {hi}]")

    def to_dict(self) -> dict:
        """Plain JSON-ready values (tuples become lists), for task.json."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def default(cls) -> Appearance:
        """A plain figure: type III skin, short dark hair, blue crew t-shirt, denim, white shoes."""
        lab = (62.0, 10.0, 17.5)
        return cls(
            skin_type=3,
            skin_lab=lab,
            skin_rgb=_rgb(lab_to_linear_rgb(lab)),
            hair_style="short",
            hair_rgb=_srgb(HAIR_COLOURS_SRGB["dark_brown"]),
            hairline_m=0.0,
            eyebrow_rgb=_srgb(HAIR_COLOURS_SRGB["dark_brown"]),
            eyebrow_density=0.8,
            iris_rgb=_srgb(IRIS_COLOURS_SRGB["brown"]),
            eye_white_rgb=_srgb((235, 228, 218)),
            lip_rgb=_rgb(lab_to_linear_rgb((53.0, 22.0, 15.5))),
            shirt="tshirt",
            neckline="crew",
            sleeve_length=0.5,
            shirt_hem=0.0,
            shirt_rgb=_srgb((48, 80, 160)),
            shirt_pattern="solid",
            shirt_pattern_rgb=_srgb((48, 80, 160)),
            shirt_pattern_scale_m=0.04,
            shirt_pattern_duty=0.5,
            legwear="trousers",
            shorts_length=0.6,
            legwear_rgb=_srgb((70, 95, 135)),
            shoes_rgb=_srgb((235, 235, 232)),
            sole_rgb=_srgb((235, 233, 228)),
            noise_seed=0,
        )


def lab_to_linear_rgb(lab) -> np.ndarray:
    """(..., 3) CIELAB (D65) -> (..., 3) linear sRGB, clipped to [0, 1]."""
    lab = np.asarray(lab, dtype=np.float64)
    fy = (lab[..., 0] + 16.0) / 116.0
    f = np.stack([fy + lab[..., 1] / 500.0, fy, fy - lab[..., 2] / 200.0], axis=-1)
    delta = 6.0 / 29.0
    xyz = np.where(f > delta, f**3, 3 * delta**2 * (f - 4.0 / 29.0)) * np.array([0.95047, 1.0, 1.08883])
    m = np.array([[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.2040, 1.0570]])
    return np.clip(xyz @ m.T, 0.0, 1.0)


def linear_rgb_to_lab(rgb) -> np.ndarray:
    """(..., 3) linear sRGB -> (..., 3) CIELAB (D65)."""
    rgb = np.asarray(rgb, dtype=np.float64)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    t = (rgb @ m.T) / np.array([0.95047, 1.0, 1.08883])
    delta = 6.0 / 29.0
    f = np.where(t > delta**3, np.cbrt(t), t / (3 * delta**2) + 4.0 / 29.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]), 200.0 * (f[..., 1] - f[..., 2])], -1)


def luminance(rgb) -> np.ndarray:
    """(...) Rec.709 relative luminance of (..., 3) linear RGB."""
    return np.asarray(rgb, dtype=np.float64) @ np.array([0.2126, 0.7152, 0.0722])


def _rgb(x) -> RGB:
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return (float(x[0]), float(x[1]), float(x[2]))


def _srgb(c: tuple[int, int, int]) -> RGB:
    return _rgb(srgb_to_linear(np.asarray(c) / 255.0))


def _pick(u: float, options, weights) -> object:
    """The option that uniform ``u`` in [0, 1) falls on, by relative weight."""
    cdf = np.cumsum(np.asarray(weights, dtype=np.float64))
    return options[min(int(np.searchsorted(cdf / cdf[-1], u, side="right")), len(options) - 1)]


def _choice(rng: np.random.Generator, options, weights) -> object:
    """One option by relative weight (one uniform draw)."""
    return _pick(rng.random(), options, weights)


def _palette_base(rng: np.random.Generator, palette) -> np.ndarray:
    """A palette colour as it is, linear RGB (one draw)."""
    srgb = _choice(rng, [c for c, _ in palette], [w for _, w in palette])
    return np.asarray(srgb_to_linear(np.asarray(srgb) / 255.0))


def _palette_colour(rng: np.random.Generator, palette) -> np.ndarray:
    """A palette colour, linear RGB, its brightness and balance jittered by about 8% (three draws)."""
    base = _palette_base(rng, palette)
    jitter = np.exp(rng.normal(0.0, 0.08) + rng.normal(0.0, 0.025, 3))
    return np.clip(base * jitter, 0.0, 1.0)


def skin_lab(rng: np.random.Generator, skin_type: int) -> tuple[float, float, float]:
    """(L*, a*, b*) of a skin of Fitzpatrick type ``skin_type`` (three draws: b*, ITA, a*)."""
    (ita_lo, ita_hi), b_mean, a_mean = SKIN_TYPES[skin_type]
    b = float(np.clip(rng.normal(b_mean, 1.5), b_mean - 3.0, b_mean + 3.0))
    ita = float(rng.uniform(ita_lo, ita_hi))
    a = float(np.clip(rng.normal(a_mean, 1.5), a_mean - 3.5, a_mean + 3.5))
    return (50.0 + b * float(np.tan(np.radians(ita))), a, b)


def _hair_style(rng: np.random.Generator, phenotype: Phenotype) -> str:
    if phenotype.female:
        weights = {"bald": 0.005, "balding": 0.005, "buzz": 0.04, "short": 0.30, "long": 0.65}
    else:
        bald = {"teenager": 0.0, "adult": 0.10, "elderly": 0.45}[phenotype.life_stage]
        weights = {"bald": 0.4 * bald, "balding": 0.6 * bald, "buzz": 0.25, "short": 0.50, "long": 0.08}
    return str(_choice(rng, HAIR_STYLES, [weights[s] for s in HAIR_STYLES]))


def sample_appearance(subject_id: int, phenotype: Phenotype) -> Appearance:
    """The appearance of subject ``subject_id`` (>= 0) with its phenotype (for sex and age).

    Deterministic per id; the draw order is the module docstring's.
    """
    rng = subject_rng(subject_id, APPEARANCE_STREAM)

    skin_type = int(rng.integers(1, 7))
    lab = skin_lab(rng, skin_type)
    skin = lab_to_linear_rgb(lab)

    names = list(_HAIR_WEIGHTS)
    greying = 0.70 if phenotype.life_stage == "elderly" else 0.04
    grey_draw, colour_draw = rng.random(), rng.random()
    if grey_draw < greying:
        hair_name = "grey" if grey_draw < 0.6 * greying else "white"
    else:
        hair_name = str(_pick(colour_draw, names, [_HAIR_WEIGHTS[n][skin_type - 1] for n in names]))
    hair = np.asarray(srgb_to_linear(np.asarray(HAIR_COLOURS_SRGB[hair_name]) / 255)) * np.exp(rng.normal(0, 0.1))
    hair_style = _hair_style(rng, phenotype)
    hairline = float(rng.uniform(0.0, 0.02 if not phenotype.female else 0.008))
    # Light hair has darker brows; grey hair keeps some of its old colour in the brows.
    brow_dark = float(rng.uniform(0.55, 0.85))
    eyebrow = hair * (brow_dark if luminance(hair) > 0.1 else 1.0)
    eyebrow_density = float(rng.uniform(0.55, 1.0))
    iris_names = list(IRIS_COLOURS_SRGB)
    iris_name = str(_choice(rng, iris_names, [_IRIS_WEIGHTS[n][skin_type - 1] for n in iris_names]))
    sclera = np.asarray(srgb_to_linear(np.array([235, 228, 218]) / 255)) * np.exp(rng.normal(0.0, 0.05))
    lip_lab = (
        lab[0] - float(rng.uniform(5.0, 12.0)),
        lab[1] + float(rng.uniform(8.0, 16.0)),
        lab[2] - float(rng.uniform(0.0, 4.0)),
    )

    shirt = str(_choice(rng, SHIRT_CUTS, [0.50, 0.35, 0.15]))
    neckline = str(_choice(rng, NECKLINES, [0.6, 0.25, 0.15] if not phenotype.female else [0.45, 0.3, 0.25]))
    sleeve_length = float(rng.uniform(0.35, 0.65))
    shirt_hem = float(rng.uniform(-0.08, 0.08))
    shirt_rgb = _palette_colour(rng, TOP_PALETTE)
    pattern = str(_choice(rng, PATTERNS, [0.45, 0.25, 0.15, 0.15]))
    second = _contrasting_colour(rng, shirt_rgb)
    scale_draw = rng.random()
    scale = {"stripes": (0.01, 0.08), "checks": (0.02, 0.08), "print": (0.03, 0.12)}.get(pattern, (0.04, 0.04))
    duty = float(rng.uniform(0.25, 0.6))

    legwear = str(_choice(rng, LEGWEAR, [0.7, 0.3]))
    shorts_length = float(rng.uniform(0.35, 0.85))
    legwear_rgb = _palette_colour(rng, LEGWEAR_PALETTE)
    shoes = _palette_base(rng, SHOE_PALETTE)
    sole = _palette_base(rng, SOLE_PALETTE)
    noise_seed = int(rng.integers(0, 2**31 - 1))

    return Appearance(
        skin_type=skin_type,
        skin_lab=tuple(float(v) for v in lab),
        skin_rgb=_rgb(skin),
        hair_style=hair_style,
        hair_rgb=_rgb(hair),
        hairline_m=hairline,
        eyebrow_rgb=_rgb(eyebrow),
        eyebrow_density=eyebrow_density,
        iris_rgb=_srgb(IRIS_COLOURS_SRGB[iris_name]),
        eye_white_rgb=_rgb(sclera),
        lip_rgb=_rgb(lab_to_linear_rgb(lip_lab)),
        shirt=shirt,
        neckline=neckline,
        sleeve_length=sleeve_length,
        shirt_hem=shirt_hem,
        shirt_rgb=_rgb(shirt_rgb),
        shirt_pattern=pattern,
        shirt_pattern_rgb=_rgb(shirt_rgb if pattern == "solid" else second),
        shirt_pattern_scale_m=float(scale[0] + scale_draw * (scale[1] - scale[0])),
        shirt_pattern_duty=duty,
        legwear=legwear,
        shorts_length=shorts_length,
        legwear_rgb=_rgb(legwear_rgb),
        shoes_rgb=_rgb(shoes),
        sole_rgb=_rgb(sole),
        noise_seed=noise_seed,
        subject_id=int(subject_id),
    )


def _contrasting_colour(rng: np.random.Generator, base: np.ndarray, tries: int = 8) -> np.ndarray:
    """A palette colour whose CIELAB lightness differs from ``base``'s by 20 or more (2 x ``tries`` draws).

    Always makes every draw, so the stream stays in step whichever try succeeds; if none
    does, the base is lightened or darkened instead.
    """
    base_l = float(linear_rgb_to_lab(base)[0])
    found = None
    for _ in range(tries):
        colour = _palette_colour(rng, TOP_PALETTE)
        if found is None and abs(float(linear_rgb_to_lab(colour)[0]) - base_l) >= 20.0:
            found = colour
    if found is None:
        found = np.clip(base * 4.0, 0, 1) if base_l < 50 else base * 0.2
    return found
