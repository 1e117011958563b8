"""Keep the pelvis low enough that both feet can reach their targets.

Motion kinds first say where the pelvis would like to be; this module lowers it,
smoothly and only where needed, so every ankle target lies within the leg's reach with
the knee no straighter than at rest. Planted feet then stay exactly planted.
"""

from __future__ import annotations

import numpy as np

from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.envelope import smooth_upper_envelope
from datagen.motion.procedural.foot_ik import LegGoal, foot_rotation

REACH_MARGIN = 0.985  # fraction of the straight-knee reach the planner lets a leg use


def max_root_height(
    root_xy: np.ndarray, root_rotation: np.ndarray, body: BodyDimensions, legs: dict[str, LegGoal],
    contact: dict[str, np.ndarray] | None = None, margin: float = REACH_MARGIN,
) -> np.ndarray:  # fmt: skip
    """Highest pelvis z (T,) at which the ankle targets are reachable.

    Args:
        root_xy: (T, 2) pelvis ground position; root_rotation: (T, 3, 3).
        legs: side -> LegGoal with (T, 3) ankle targets.
        contact: side -> (T,) bool, the frames on which that foot must reach (planted);
            None means every frame. A swinging foot only points its leg at its target.
    """
    allowed = np.full(root_xy.shape[0], np.inf)
    for side in SIDES:
        leg = body.legs[side]
        h = np.einsum("tab,b->ta", root_rotation, leg.hip)  # pelvis -> hip, world axes
        ankle = legs[side].ankle
        d2 = np.sum((root_xy + h[:, :2] - ankle[:, :2]) ** 2, axis=-1)
        r = margin * leg.reach
        height = ankle[:, 2] - h[:, 2] + np.sqrt(np.maximum(r * r - d2, 0.0))
        if contact is not None:
            height = np.where(contact[side], height, np.inf)
        allowed = np.minimum(allowed, height)
    return allowed


def fit_root_height(desired_z: np.ndarray, allowed_z: np.ndarray, fps: float, smooth_s: float = 0.12) -> np.ndarray:
    """Lower ``desired_z`` (T,) to stay under ``allowed_z`` (T,), smoothly, and only near violations."""
    deficit = np.maximum(np.asarray(desired_z) - np.asarray(allowed_z), 0.0)
    return desired_z - smooth_upper_envelope(deficit, max(1, int(round(smooth_s * fps))))


def raise_heels_for_reach(
    toe: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, planted: np.ndarray, hip: np.ndarray,
    foot_offset: np.ndarray, reach: float, fps: float, margin: float = 0.96, max_pitch: float = np.deg2rad(55.0),
) -> np.ndarray:  # fmt: skip
    """Heel-up pitch (T,) that keeps a planted foot's ankle within reach of a hip moving away.

    A planted foot left behind by the body rolls onto its toe: raising the heel pivots
    the ankle about the toe-base joint, up and toward the hip, so the leg keeps its
    grip without the pelvis sinking. Only frames with ``planted`` set are examined; the
    extra pitch is spread smoothly (never below what is needed) into the neighbouring
    frames, so the foot leaves the floor with its heel up and lowers it in the air. A
    foot ahead of the hip is left alone: landing feet are reached by lowering the pelvis.

    Args:
        toe: (T, 3) toe-base targets; yaw, pitch: (T,) radians; planted: (T,) bool.
        hip: (T, 3) hip joint positions; foot_offset: (3,) ankle -> toe offset.
        reach: straight-knee hip -> ankle distance, metres; margin: fraction of it allowed.
    """
    heading = np.stack([np.sin(yaw), -np.cos(yaw)], axis=-1)
    behind = np.sum((toe[:, :2] - hip[:, :2]) * heading, axis=-1) < 0.0
    planted = planted & behind
    candidates = np.linspace(0.0, max_pitch, 61)  # (K,)
    T = toe.shape[0]
    cand = np.maximum(candidates[None, :], pitch[:, None])  # (T, K): never lower than planned
    rot = foot_rotation(np.repeat(yaw, cand.shape[1]), cand.reshape(-1)).reshape(T, -1, 3, 3)
    ankle = toe[:, None, :] - np.einsum("tkab,b->tka", rot, foot_offset)
    ok = np.linalg.norm(ankle - hip[:, None, :], axis=-1) <= margin * reach  # (T, K)
    first = np.where(ok.any(axis=1), np.argmax(ok, axis=1), cand.shape[1] - 1)
    needed = cand[np.arange(T), first]
    excess = np.where(planted, needed - pitch, 0.0)
    return pitch + smooth_upper_envelope(excess, max(1, int(round(0.04 * fps))))


def pull_into_reach(
    ankle: np.ndarray, hip: np.ndarray, reach: float, free: np.ndarray, margin: float = REACH_MARGIN
) -> np.ndarray:
    """Move unreachable ankle targets (T, 3) of a swinging foot toward the hip.

    On ``free`` (T,) frames (the foot in the air) a target beyond ``margin * reach`` of
    ``hip`` (T, 3) is brought back onto that sphere, so a swing leg stays a little bent
    instead of locking straight and snapping back. Other frames are returned unchanged.
    """
    d = ankle - hip
    dist = np.linalg.norm(d, axis=-1)
    limit = margin * reach
    scale = np.where(free & (dist > limit), limit / np.maximum(dist, 1e-9), 1.0)
    return hip + d * scale[:, None]
