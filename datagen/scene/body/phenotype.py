"""A subject's Anny phenotype, drawn from its id.

A subject is an ``int`` id. Everything about a synthetic body (phenotype here, skin and
clothes in :mod:`datagen.scene.body.appearance`) is drawn from a ``numpy.random.Generator``
seeded from that id, so subject 42 is the same person on every machine. In shards the
subject is written as a namespaced string, ``f"body:{id:04d}"`` (``body:0042``): see
:func:`body_subject_key`.

The distribution (Anny's phenotype values are 0-1; its age anchors are baby 0, child 1/3,
young adult 2/3, old 1):

- life stage: 80% adults (age 0.64-0.80, young to middle-aged), 10% teenagers (0.53-0.62),
  10% elderly (0.86-1.0);
- sex: half female; ``gender`` near its end (0 male, 1 female) for most, a beta tail
  towards the middle for some;
- stature: adult men N(1.765 m, 7.8 cm), women N(1.63 m, 7.2 cm), teenagers 8% shorter,
  the elderly 2% shorter, truncated to 1.45-2.02 m; ``height`` is solved so Anny's body
  has that stature (Anny's stature is linear in ``height`` at a fixed age and gender);
- build: ``weight`` beta(2.2, 2.4) (lean to heavy), ``muscle`` beta(2.0, 2.4),
  ``proportions`` uniform 0.1-0.9.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

# Seed-sequence stream tags: the phenotype and the appearance of one subject come from
# independent streams of the same id, so adding a draw to one never shifts the other.
PHENOTYPE_STREAM = 0x5EA9E
SUBJECT_KEY_PREFIX = "body:"
STATURE_RANGE_M = (1.45, 2.02)
LIFE_STAGES = {"adult": (0.80, (0.64, 0.80)), "teenager": (0.10, (0.53, 0.62)), "elderly": (0.10, (0.86, 1.0))}


def body_subject_key(subject_id: int) -> str:
    """The shard string of a synthetic subject: ``body_subject_key(42) == "body:0042"``."""
    subject_id = _check_subject_id(subject_id)
    return f"{SUBJECT_KEY_PREFIX}{subject_id:04d}"


def parse_body_subject_key(key: str) -> int:
    """``"body:0042"`` -> 42; raises ValueError on any other namespace."""
    number = key[len(SUBJECT_KEY_PREFIX) :]
    if not key.startswith(SUBJECT_KEY_PREFIX) or not number.isdigit():
        raise ValueError(f"not a synthetic body subject key (want 'body:NNNN', NNNN digits): {key!r}")
    return _check_subject_id(int(number))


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
class Phenotype:
    """Anny's six phenotype values (each 0-1) plus what they were drawn for.

    ``stature_m``: the standing height the ``height`` value was solved for (sole to scalp).
    ``life_stage``: adult, teenager or elderly. ``female``: the drawn sex.
    """

    gender: float
    age: float
    muscle: float
    weight: float
    height: float
    proportions: float
    stature_m: float
    life_stage: str
    female: bool
    subject_id: int | None = None

    def anny_kwargs(self) -> dict[str, float]:
        """What ``anny.Anny.forward`` takes as ``phenotype_kwargs``."""
        return {k: getattr(self, k) for k in ("gender", "age", "muscle", "weight", "height", "proportions")}

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def default(cls) -> Phenotype:
        """Anny's own default body (every value 0.5, between its child and young-adult anchors):
        a 1.63 m figure, for the rig template."""
        return cls(0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 1.633, "anny-default", False)


def _truncated_normal(rng: np.random.Generator, mean: float, sd: float, lo: float, hi: float) -> float:
    """One draw of N(mean, sd) restricted to [lo, hi] by rejection (no pile-up at the bounds)."""
    for _ in range(1000):
        x = rng.normal(mean, sd)
        if lo <= x <= hi:
            return float(x)
    return float(np.clip(mean, lo, hi))


def anny_stature(phenotype: dict[str, float]) -> float:
    """Standing height of Anny's rest body for these phenotype values, metres."""
    from datagen.scene.body.anny_model import anny_rest

    vertices = anny_rest(phenotype).vertices
    return float(vertices[:, 2].max() - vertices[:, 2].min())


def sample_phenotype(subject_id: int) -> Phenotype:
    """The phenotype of subject ``subject_id`` (>= 0), deterministic across runs and machines.

    Draw order (never reorder: it would change every subject): life stage, sex, gender,
    age, stature, weight, muscle, proportions. Solving ``height`` runs Anny twice.
    """
    rng = subject_rng(subject_id, PHENOTYPE_STREAM)
    stages = list(LIFE_STAGES)
    stage = stages[int(rng.choice(len(stages), p=[LIFE_STAGES[s][0] for s in stages]))]
    female = bool(rng.random() < 0.5)
    tail = float(rng.beta(1.2, 9.0))
    gender = 1.0 - tail if female else tail
    age = float(rng.uniform(*LIFE_STAGES[stage][1]))
    mean = (1.63 if female else 1.765) * {"adult": 1.0, "teenager": 0.92, "elderly": 0.98}[stage]
    stature = _truncated_normal(rng, mean, 0.072 if female else 0.078, *STATURE_RANGE_M)
    weight, muscle = float(rng.beta(2.2, 2.4)), float(rng.beta(2.0, 2.4))
    proportions = float(rng.uniform(0.1, 0.9))
    values = {"gender": gender, "age": age, "muscle": muscle, "weight": weight, "proportions": proportions}
    low, high = anny_stature(values | {"height": 0.0}), anny_stature(values | {"height": 1.0})
    height = float(np.clip((stature - low) / (high - low), 0.0, 1.0))
    return Phenotype(
        gender=gender,
        age=age,
        muscle=muscle,
        weight=weight,
        height=height,
        proportions=proportions,
        stature_m=low + height * (high - low),
        life_stage=stage,
        female=female,
        subject_id=int(subject_id),
    )
