"""Fit the pelvis over the feet: heel rise, pelvis height and swing-leg reach for any foot schedule.

Given foot tracks (toe targets) and where the pelvis would like to be, this decides the
heel-up pitch of feet left behind, lowers the pelvis wherever a planted or low foot
would be out of reach, keeps high swing feet below the hip, and pulls unreachable
swing targets back into reach. Every standing, stepping or running kind goes through it.
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.foot_ik import LegGoal, leg_goal_from_toe
from datagen.motion.procedural.footsteps import FootTrack
from datagen.motion.procedural.reach import fit_root_height, max_root_height, pull_into_reach, raise_heels_for_reach

# A foot this low (toe-base and ankle joint heights, metres) counts as touching the floor
# (the contact rule of datagen.metrics, with a little margin): it must reach its target.
CONTACT_TOE_Z = 0.055
CONTACT_ANKLE_Z = 0.125


def _hips(root: np.ndarray, root_rotation: np.ndarray, body: BodyDimensions, side: str) -> np.ndarray:
    return root + np.einsum("tab,b->ta", root_rotation, body.legs[side].hip)


def support_pelvis(
    body: BodyDimensions,
    tracks: dict[str, FootTrack],
    root_xy: np.ndarray,
    root_rotation: np.ndarray,
    desired_z: np.ndarray,
    fps: float,
    smooth_s: float = 0.05,
    raise_heels: bool = True,
    knee_axes: dict[str, np.ndarray] | None = None,
) -> tuple[np.ndarray, dict[str, LegGoal], dict[str, np.ndarray]]:
    """Pelvis trajectory and leg goals for given foot tracks.

    Args:
        tracks: side -> FootTrack (modified in place: heel pitch, swing-foot height).
        root_xy: (T, 2) pelvis ground position; root_rotation: (T, 3, 3).
        desired_z: (T,) pelvis height wanted, metres (lowered only where needed).
        smooth_s: how smoothly the pelvis is lowered, seconds.
        raise_heels: let feet left behind roll onto their toes.
        knee_axes: optional side -> (T, 3) knee hinge directions (default: over the toes).

    Returns:
        (root (T, 3), side -> LegGoal, side -> (T,) bool frames on which the foot is held).
    """
    knee_axes = knee_axes or {}

    def goals() -> dict[str, LegGoal]:
        return {
            s: leg_goal_from_toe(body.legs[s], tracks[s].toe, tracks[s].yaw, tracks[s].pitch, knee_axes.get(s))
            for s in SIDES
        }

    scheduled = {s: tracks[s].pitch.copy() for s in SIDES}
    z = np.asarray(desired_z, dtype=np.float64)
    held: dict[str, np.ndarray] = {}
    for _ in range(2 if raise_heels else 1):
        root = np.column_stack([root_xy, z])
        if raise_heels:
            for s in SIDES:
                leg, tr = body.legs[s], tracks[s]
                tr.pitch = raise_heels_for_reach(
                    tr.toe,
                    tr.yaw,
                    scheduled[s],
                    tr.contact,
                    _hips(root, root_rotation, body, s),
                    leg.foot,
                    leg.reach,
                    fps,
                )
        legs = goals()
        # Feet must reach while planted and while still near the floor (lifting, landing).
        held = {
            s: tracks[s].contact | ((tracks[s].toe[:, 2] < CONTACT_TOE_Z) & (legs[s].ankle[:, 2] < CONTACT_ANKLE_Z))
            for s in SIDES
        }
        z = fit_root_height(z, max_root_height(root_xy, root_rotation, body, legs, held), fps, smooth_s=smooth_s)
    # A high swing foot must not pass through the hip (the leg would fold past it).
    ceiling = z - 0.5 * body.leg_reach
    for s in SIDES:
        tracks[s].toe[:, 2] = np.where(held[s], tracks[s].toe[:, 2], np.minimum(tracks[s].toe[:, 2], ceiling))
    legs = goals()
    root = np.column_stack([root_xy, z])
    for s in SIDES:
        legs[s].ankle = pull_into_reach(
            legs[s].ankle, _hips(root, root_rotation, body, s), body.legs[s].reach, ~held[s]
        )
        legs[s].free = ~held[s]
    return root, legs, held
