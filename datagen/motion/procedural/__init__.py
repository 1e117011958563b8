"""Procedural motion: deterministic clean clips in four categories (idle, locomotion, dynamic, edge-case).

Public API::

    generate_clip(category, seed, index, fps=30.0, duration_s=None, offsets=None, kind=None) -> MotionClip
    generate_library(count, seed, category=None, fps=30.0) -> list[MotionClip]
    MOTION_KINDS: category -> tuple of motion kinds

Every clip is planned as a root trajectory and foot (knee, hand) contact schedules,
solved with analytic two-bone IK on the performer's own rest offsets, with the upper
body layered on top; see ``generator`` for how randomness and placement work.
"""

from datagen.motion.procedural.generator import (
    CATEGORY_ORDER,
    KINDS,
    category_of,
    generate_clip,
    generate_library,
    kinds_of,
)

MOTION_KINDS: dict[str, tuple[str, ...]] = {category: tuple(kinds) for category, kinds in KINDS.items()}

__all__ = ["CATEGORY_ORDER", "MOTION_KINDS", "category_of", "generate_clip", "generate_library", "kinds_of"]
