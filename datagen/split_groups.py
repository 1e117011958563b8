"""Clips that must stay in one split: those sharing a body subject or a motion performer.

Two clips that share a subject (``body:0042``) or a performer (``cmu:07``, a generator
seed) are in one group, transitively (connected components). The trainer deals whole
groups to its train/val/test splits (trainer.train.split); the render farm reports a job's
groups before rendering it, because a job whose bodies are shared across performers can
leave the split one group that holds every clip.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence


def clip_groups(subjects: Sequence[str], performers: Sequence[str]) -> list[int]:
    """Group index per clip (numbered by first appearance): connected components of the
    shared-subject / shared-performer graph. ``subjects`` and ``performers``: one per clip."""
    parent = list(range(len(subjects)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    first_seen: dict[str, int] = {}
    for i, keys in enumerate(zip(subjects, performers)):
        for key in (f"subject={keys[0]}", f"performer={keys[1]}"):
            if key in first_seen:
                parent[find(i)] = find(first_seen[key])
            else:
                first_seen[key] = i
    roots = [find(i) for i in range(len(subjects))]
    numbering = {r: k for k, r in enumerate(dict.fromkeys(roots))}
    return [numbering[r] for r in roots]


def largest_group(subjects: Sequence[str], performers: Sequence[str]) -> tuple[int, int]:
    """(number of groups, clips in the largest) among the clips."""
    sizes = Counter(clip_groups(subjects, performers))
    return len(sizes), max(sizes.values(), default=0)
