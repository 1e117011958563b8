"""What a motion kind returns: the pose description plus words about it."""

from __future__ import annotations

from dataclasses import dataclass

from datagen.motion.procedural.pose import PoseTracks


@dataclass
class MotionPlan:
    """A planned clip: ``kind`` (e.g. ``walk``), its PoseTracks, and a one-line description."""

    kind: str
    tracks: PoseTracks
    description: str
