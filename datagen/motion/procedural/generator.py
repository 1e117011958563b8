"""Public entry points: one procedural clip per (seed, index), and libraries of them.

Every random choice of a clip comes from ``numpy.random.default_rng([seed, index])``,
so the same (seed, index) reproduces the clip bit for bit. A kind plans the motion in
a canonical frame (starting at the origin, facing -Y); the clip is then turned to a
random starting yaw and moved to a random starting position.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from datagen.motion.clip import MotionClip
from datagen.motion.procedural import crawl, dance, falls, floor_moves, gait, idle, jumps, spin, strikes
from datagen.motion.procedural.body import BodyDimensions
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import solve_pose
from datagen.yaw import rotate_about_z

KindFunction = Callable[[np.random.Generator, BodyDimensions, np.ndarray, float], MotionPlan]

CATEGORY_ORDER: tuple[str, ...] = ("idle", "locomotion", "dynamic", "edge-case")

# category -> kind -> (planner, (shortest, longest) default duration in seconds)
KINDS: dict[str, dict[str, tuple[KindFunction, tuple[float, float]]]] = {
    "idle": {
        "idle_breathe": (idle.idle_breathe, (4.0, 10.0)),
        "idle_weight_shift": (idle.idle_weight_shift, (5.0, 10.0)),
        "idle_look_around": (idle.idle_look_around, (4.0, 10.0)),
        "idle_gesture": (idle.idle_gesture, (5.0, 10.0)),
        "idle_step": (idle.idle_step, (4.0, 9.0)),
    },
    "locomotion": {
        "walk": (gait.walk, (4.0, 10.0)),
        "jog": (gait.jog, (4.0, 8.0)),
        "run": (gait.run, (4.0, 7.0)),
        "walk_backward": (gait.walk_backward, (4.0, 8.0)),
        "sidestep": (gait.sidestep, (4.0, 7.0)),
    },
    "dynamic": {
        "jump_vertical": (jumps.jump_vertical, (4.0, 8.0)),
        "jump_forward": (jumps.jump_forward, (4.0, 8.0)),
        "jumping_jacks": (jumps.jumping_jacks, (4.0, 8.0)),
        "front_kick": (strikes.front_kick, (4.0, 8.0)),
        "punches": (strikes.punches, (4.0, 9.0)),
        "spin": (spin.spin, (4.0, 7.0)),
        "dance": (dance.dance, (5.0, 10.0)),
    },
    "edge-case": {
        "crouch": (floor_moves.crouch, (4.0, 9.0)),
        "kneel": (floor_moves.kneel_down, (5.0, 10.0)),
        "lie_down": (floor_moves.lie_down, (6.0, 10.0)),
        "get_up": (floor_moves.get_up, (6.0, 10.0)),
        "fall_forward": (falls.fall_forward, (4.0, 8.0)),
        "fall_backward": (falls.fall_backward, (4.0, 8.0)),
        "crawl": (crawl.crawl, (4.0, 9.0)),
    },
}

START_AREA_M = 2.0  # clips start anywhere within +-2 m of the origin


def kinds_of(category: str) -> tuple[str, ...]:
    """The motion kinds of a category, in a fixed order."""
    if category not in KINDS:
        raise ValueError(f"unknown procedural category {category!r}; known: {', '.join(KINDS)}")
    return tuple(KINDS[category])


def category_of(kind: str) -> str:
    """The category a motion kind belongs to."""
    for category, kinds in KINDS.items():
        if kind in kinds:
            return category
    raise ValueError(
        f"unknown procedural motion kind {kind!r}; known: {', '.join(k for c in KINDS.values() for k in c)}"
    )


def generate_clip(
    category: str | None,
    seed: int,
    index: int,
    fps: float = 30.0,
    duration_s: float | None = None,
    offsets: np.ndarray | None = None,
    kind: str | None = None,
) -> MotionClip:
    """One clean procedural clip.

    Args:
        category: idle | locomotion | dynamic | edge-case, or None to take the category
            from ``kind`` or, without a kind, from ``index`` (round robin).
        seed, index: the clip's identity; all randomness comes from default_rng([seed, index]).
        fps: frames per second.
        duration_s: clip length in seconds; None draws one from the kind's usual range.
        offsets: (J, 3) performer rest offsets, metres; None means the canonical body.
        kind: a specific motion kind (e.g. ``walk``); None draws one of the category's.

    Returns:
        A MotionClip with rotations (T, J, 4) quat_wxyz and root translation (T, 3).
    """
    if kind is not None:
        kind_category = category_of(kind)
        if category is not None and category != kind_category:
            raise ValueError(f"kind {kind!r} is {kind_category}, not {category}")
        category = kind_category
    elif category is None:
        category = CATEGORY_ORDER[index % len(CATEGORY_ORDER)]
    names = kinds_of(category)
    rng = np.random.default_rng([int(seed), int(index)])
    start_yaw = float(rng.uniform(-np.pi, np.pi))
    start_xy = rng.uniform(-START_AREA_M, START_AREA_M, size=2)
    drawn = names[int(rng.integers(len(names)))]
    kind = kind or drawn
    planner, (shortest, longest) = KINDS[category][kind]
    duration = float(rng.uniform(shortest, longest)) if duration_s is None else float(duration_s)
    if not (fps > 0 and duration > 0):
        raise ValueError(f"fps and duration must be positive, got fps={fps}, duration={duration}")
    t = np.arange(max(2, int(round(duration * fps)))) / fps
    body = BodyDimensions.from_offsets(offsets)
    plan = planner(rng, body, t, fps)
    quat, root = solve_pose(plan.tracks, body, fps)
    quat, root = rotate_about_z(quat[None], root[None], np.array([start_yaw]))
    quat, root = quat[0], root[0].copy()
    root[:, :2] += start_xy
    return MotionClip(
        clip_id=f"proc-{seed}-{index:05d}-{plan.kind}",
        rotations_quat_wxyz=quat,
        root_translation=root,
        offsets=body.offsets.copy(),
        fps=float(fps),
        category=category,
        source=f"procedural:{plan.kind}",
        performer_id=f"proc:{seed}-{index}",
        description=f"{plan.description}; starts facing yaw {np.rad2deg(start_yaw):.0f} deg",
    )


def generate_library(count: int, seed: int, category: str | None = None, fps: float = 30.0) -> list[MotionClip]:
    """``count`` clips with indices 0..count-1; without a category they cycle through all four."""
    return [generate_clip(category, seed, i, fps=fps) for i in range(count)]
