"""Per-subject body shape parameters and their deterministic sampling.

A subject is an ``int`` id. Everything about a synthetic body (shape here, skin and
clothes in :mod:`datagen.scene.body.appearance`) is drawn from a ``numpy.random.Generator``
seeded from that id, so subject 42 is the same person on every machine. In shards the
subject is written as a namespaced string, ``f"body:{id:04d}"`` (``body:0042``): see
:func:`body_subject_key`.

The distributions aim at the adult population, not at a clinical fit: stature
1.50-2.00 m with a sex-dependent mean, BMI 17-38 around a median of 24, and widths
and girths that follow stature, sex and BMI with individual jitter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Seed-sequence stream tags: the shape and the appearance of one subject come from
# independent streams of the same id, so adding a draw to one never shifts the other.
SHAPE_STREAM = 0x5EA9E
SUBJECT_KEY_PREFIX = "body:"

STATURE_RANGE_M = (1.50, 2.00)
LEG_RATIO_RANGE = (0.92, 1.08)
BMI_RANGE = (17.0, 38.0)
GIRTH_RANGE = (0.75, 1.40)


def body_subject_key(subject_id: int) -> str:
    """The shard string of a synthetic subject: ``body_subject_key(42) == "body:0042"``."""
    subject_id = _check_subject_id(subject_id)
    return f"{SUBJECT_KEY_PREFIX}{subject_id:04d}"


def parse_body_subject_key(key: str) -> int:
    """``"body:0042"`` -> 42; raises ValueError on any other namespace."""
    if not key.startswith(SUBJECT_KEY_PREFIX):
        raise ValueError(f"not a synthetic body subject key (want 'body:NNNN'): {key!r}")
    return _check_subject_id(int(key[len(SUBJECT_KEY_PREFIX) :]))


def subject_rng(subject_id: int, stream: int) -> np.random.Generator:
    """A Generator seeded from (subject id, stream tag); the only source of subject randomness."""
    return np.random.default_rng(np.random.SeedSequence([_check_subject_id(subject_id), int(stream)]))


def _check_subject_id(subject_id: int) -> int:
    if isinstance(subject_id, bool) or not isinstance(subject_id, (int, np.integer)):
        raise TypeError(f"subject id must be an int, got {type(subject_id).__name__}")
    if subject_id < 0:
        raise ValueError(f"subject id must be >= 0, got {subject_id}")
    return int(subject_id)


@dataclass(frozen=True)
class BodyShape:
    """The parameters of one synthetic body. Lengths in metres.

    Attributes:
        stature_m: standing height, sole to top of the scalp (hair not included).
        leg_ratio: hip-to-ankle length relative to a canonical-proportioned body of the
            same stature (1.0 = canonical; >1 long legs, short trunk).
        shoulder_width_m: distance between the left and right shoulder (glenohumeral)
            joint centres.
        hip_width_m: distance between the left and right hip joint centres.
        limb_girth: arm and leg radius multiplier (1.0 = canonical mannequin).
        torso_girth: trunk and neck width/depth multiplier (1.0 = canonical mannequin).
        bmi: body-mass index, kg/m^2. The girths are drawn correlated with it; the
            geometry itself only reads the girths (and ``bmi`` for the belly).
        sex_blend: sex-dimorphic blend in [0, 1]: 0 = male-typical shape (broad
            shoulders, narrow hips, flat chest), 1 = female-typical (narrower shoulders,
            wider pelvis, breasts, narrower waist).
        subject_id: the id it was sampled from, or None for a hand-made shape.
    """

    stature_m: float
    leg_ratio: float
    shoulder_width_m: float
    hip_width_m: float
    limb_girth: float
    torso_girth: float
    bmi: float
    sex_blend: float
    subject_id: int | None = None

    def __post_init__(self) -> None:
        checks = {
            "stature_m": (self.stature_m, (1.2, 2.3)),
            "leg_ratio": (self.leg_ratio, (0.8, 1.2)),
            "shoulder_width_m": (self.shoulder_width_m, (0.22, 0.50)),
            "hip_width_m": (self.hip_width_m, (0.10, 0.26)),
            "limb_girth": (self.limb_girth, (0.6, 1.6)),
            "torso_girth": (self.torso_girth, (0.6, 1.6)),
            "bmi": (self.bmi, (12.0, 50.0)),
            "sex_blend": (self.sex_blend, (0.0, 1.0)),
        }
        for name, (value, (lo, hi)) in checks.items():
            if not np.isfinite(value) or not lo <= value <= hi:
                raise ValueError(f"BodyShape.{name}={value!r} is outside [{lo}, {hi}]")

    @property
    def body_mass_kg(self) -> float:
        """Mass implied by BMI and stature, kg."""
        return float(self.bmi * self.stature_m**2)

    @property
    def subject_key(self) -> str | None:
        """``"body:NNNN"`` for a sampled shape, None for a hand-made one."""
        return None if self.subject_id is None else body_subject_key(self.subject_id)

    @classmethod
    def canonical(cls) -> BodyShape:
        """The 1.75 m body whose rest offsets equal ``datagen.skeleton.canonical_rest_offsets()``."""
        return cls(
            stature_m=1.75,
            leg_ratio=1.0,
            shoulder_width_m=0.35,
            hip_width_m=0.17,
            limb_girth=1.0,
            torso_girth=1.0,
            bmi=23.0,
            sex_blend=0.5,
        )


def _truncated_normal(rng: np.random.Generator, mean: float, sd: float, lo: float, hi: float) -> float:
    """One draw of N(mean, sd) restricted to [lo, hi] by rejection (no pile-up at the bounds)."""
    for _ in range(1000):
        x = rng.normal(mean, sd)
        if lo <= x <= hi:
            return float(x)
    return float(np.clip(mean, lo, hi))


def sample_body_shape(subject_id: int) -> BodyShape:
    """The body of subject ``subject_id`` (>= 0), deterministic across runs and machines.

    Draw order (never reorder: it would change every subject): sex, stature, leg ratio,
    BMI, widths, girths.
    """
    rng = subject_rng(subject_id, SHAPE_STREAM)
    # Bimodal sex blend: most bodies near either end, some in between.
    female = rng.random() < 0.5
    tail = float(rng.beta(1.4, 6.0))
    sex = 1.0 - tail if female else tail

    # Stature: adult means ~1.765 m (male) / 1.63 m (female), sd ~7.5 cm.
    stature = _truncated_normal(rng, 1.765 - 0.135 * sex, 0.078, *STATURE_RANGE_M)
    z_stature = (stature - (1.765 - 0.135 * sex)) / 0.078
    # Taller people tend to have relatively longer legs.
    leg_ratio = _truncated_normal(rng, 1.0 + 0.006 * z_stature, 0.028, *LEG_RATIO_RANGE)
    bmi = float(np.clip(24.0 * np.exp(rng.normal(0.0, 0.15)), *BMI_RANGE))
    fat = np.log(bmi / 24.0)  # ~N(0, 0.15): drives the widths and girths together

    # Widths are proportional to stature, with sex dimorphism in opposite directions.
    shoulder = stature * (0.206 - 0.014 * sex) * (1.0 + 0.035 * rng.standard_normal() + 0.10 * fat)
    hip = stature * (0.094 + 0.012 * sex) * (1.0 + 0.04 * rng.standard_normal() + 0.25 * fat)
    limb = np.exp(0.55 * fat + 0.05 * rng.standard_normal()) * (1.02 - 0.06 * sex)
    torso = np.exp(0.65 * fat + 0.05 * rng.standard_normal())
    return BodyShape(
        stature_m=stature,
        leg_ratio=leg_ratio,
        shoulder_width_m=float(np.clip(shoulder, 0.26, 0.46)),
        hip_width_m=float(np.clip(hip, 0.13, 0.22)),
        limb_girth=float(np.clip(limb, *GIRTH_RANGE)),
        torso_girth=float(np.clip(torso, *GIRTH_RANGE)),
        bmi=bmi,
        sex_blend=float(sex),
        subject_id=int(subject_id),
    )
