"""Train/val/test split grouped by body subject and by motion performer.

Two clips that share a subject or a performer are in one group (datagen.split_groups), and
a group goes to one split whole: no test window shares a body or a performer with training.
Groups are shuffled with the split seed and dealt to the splits by their frames, so the
shares hold by frames; the result is deterministic and written into the run.
"""

from __future__ import annotations

import numpy as np

from datagen.split_groups import clip_groups

SPLITS = ("train", "val", "test")


class SplitError(ValueError):
    """Too few independent groups for every split that should have some."""


def split_clips(
    clip_ids: list[str],
    subjects: list[str],
    performers: list[str],
    frames: list[int],
    shares: tuple[float, float, float],
    seed: int,
) -> dict[str, list[str]]:
    """{"train": [...], "val": [...], "test": [...]} clip ids."""
    groups = clip_groups(subjects, performers)
    count = max(groups) + 1 if groups else 0
    wanted = [s for s, share in zip(SPLITS, shares) if share > 0]
    if count < len(wanted):
        raise SplitError(
            f"{count} independent subject/performer group(s) among {len(clip_ids)} clips, but the "
            f"split asks for {len(wanted)} non-empty splits ({', '.join(wanted)}): add clips with other "
            f"subjects and performers, or set a share to 0 in [data] split"
        )
    group_frames = np.zeros(count)
    for g, n in zip(groups, frames):
        group_frames[g] += n
    # A stable order (by the group's smallest clip id), then a seeded shuffle.
    order = sorted(range(count), key=lambda g: min(c for c, gg in zip(clip_ids, groups) if gg == g))
    order = [order[k] for k in np.random.default_rng(seed).permutation(count)]
    assignment: dict[int, str] = {}
    # Every wanted split first gets one group, then groups go where the share is most lacking.
    for split, g in zip(wanted, order):
        assignment[g] = split
    totals = {s: 0.0 for s in SPLITS}
    for g, s in assignment.items():
        totals[s] += group_frames[g]
    for g in order[len(wanted) :]:
        lacking = max(wanted, key=lambda s: shares[SPLITS.index(s)] * group_frames.sum() - totals[s])
        assignment[g] = lacking
        totals[lacking] += group_frames[g]
    return {s: sorted(c for c, g in zip(clip_ids, groups) if assignment[g] == s) for s in SPLITS}
