"""The procedural motion generator: determinism, coverage, and physical plausibility of clean clips.

Quality figures use ``datagen.metrics`` / ``datagen.joint_limits`` when they import, and a
small local implementation of the same contact rule otherwise (toe-base joint z <= 5 cm
and ankle z <= 12 cm means the foot touches the floor).
"""

from __future__ import annotations

import re
from collections import Counter

import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.motion.clip import MotionClip
from datagen.motion.procedural import CATEGORY_ORDER, MOTION_KINDS, generate_clip, generate_library
from datagen.motion.procedural.body import BodyDimensions
from datagen.motion.procedural.limb_ik import solve_two_bone
from datagen.rotations import matrix_to_quat_wxyz
from datagen.skeleton import JOINT_INDEX, NUM_JOINTS, canonical_rest_offsets

try:  # the metric owners' definitions, when present
    from datagen.metrics import foot_skating as _metric_foot_skating
except ImportError:  # pragma: no cover - exercised only before datagen.metrics exists
    _metric_foot_skating = None
try:
    from datagen.joint_limits import joint_limit_violation_degrees
except ImportError:  # pragma: no cover
    joint_limit_violation_degrees = None

FOOT = [JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]]
ANKLE = [JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"]]
GRAVITY = 9.81

# Largest frame-to-frame change of a non-root local rotation at 30 fps, degrees. Kicks,
# punches and running knees legitimately move at 900-1300 deg/s.
MAX_STEP_DEG = {"idle": 25.0, "locomotion": 50.0, "dynamic": 50.0, "edge-case": 40.0}
MAX_SKATING_MM = 1.0  # the requirement is "well under 2 mm/frame"
MAX_PENETRATION_M = 0.01
MAX_LIMIT_VIOLATION_DEG = 5.0


def positions_of(clip: MotionClip) -> np.ndarray:
    """(T, J, 3) world joint positions of a clip."""
    return forward_kinematics(clip.rotations_quat_wxyz, clip.offsets, clip.root_translation).positions


def local_foot_skating(positions: np.ndarray) -> float:
    """mm/frame of toe-base travel over frame pairs in contact on both frames (height rule)."""
    toe, ankle = positions[:, FOOT], positions[:, ANKLE]
    contact = (toe[..., 2] <= 0.05) & (ankle[..., 2] <= 0.12)
    pairs = contact[1:] & contact[:-1]
    travel = 1000.0 * np.linalg.norm(np.diff(toe[..., :2], axis=0), axis=-1)
    return float(travel[pairs].mean()) if pairs.any() else 0.0


def foot_skating(positions: np.ndarray) -> float:
    if _metric_foot_skating is not None:
        return _metric_foot_skating(positions)
    return local_foot_skating(positions)


def max_rotation_step_deg(clip: MotionClip) -> float:
    """Largest angle between consecutive local rotations of any non-root joint, degrees."""
    q = clip.rotations_quat_wxyz[:, 1:]
    dots = np.abs(np.sum(q[1:] * q[:-1], axis=-1)).clip(max=1.0)
    return float(np.degrees(2.0 * np.arccos(dots)).max())


def flight_runs(positions: np.ndarray) -> list[np.ndarray]:
    """Runs of consecutive frames on which both feet (ankles and toe bases) are above 5 cm."""
    airborne = np.flatnonzero(positions[:, FOOT + ANKLE, 2].min(axis=1) > 0.05)
    if airborne.size == 0:
        return []
    return [r for r in np.split(airborne, np.flatnonzero(np.diff(airborne) > 1) + 1) if r.size]


@pytest.fixture(scope="module")
def category_batches() -> dict[str, list[MotionClip]]:
    """Six clips per category (the kind drawn at random per clip)."""
    return {c: [generate_clip(c, seed=2024, index=i) for i in range(6)] for c in CATEGORY_ORDER}


@pytest.fixture(scope="module")
def one_clip_per_kind() -> dict[str, MotionClip]:
    return {
        k: generate_clip(None, seed=77, index=i, kind=k)
        for i, k in enumerate(k for ks in MOTION_KINDS.values() for k in ks)
    }


# ---------------------------------------------------------------------------------------
# Identity and determinism


@pytest.mark.parametrize("category", CATEGORY_ORDER)
def test_same_seed_and_index_give_a_bit_identical_clip(category):
    a = generate_clip(category, seed=5, index=3)
    b = generate_clip(category, seed=5, index=3)
    assert a.clip_id == b.clip_id and a.description == b.description and a.source == b.source
    assert np.array_equal(a.rotations_quat_wxyz, b.rotations_quat_wxyz)
    assert np.array_equal(a.root_translation, b.root_translation)
    assert np.array_equal(a.offsets, b.offsets)


def test_different_seed_or_index_gives_a_different_clip():
    base = generate_clip("locomotion", seed=5, index=3, kind="walk")
    for other in (
        generate_clip("locomotion", seed=6, index=3, kind="walk"),
        generate_clip("locomotion", seed=5, index=4, kind="walk"),
    ):
        same_shape = other.rotations_quat_wxyz.shape == base.rotations_quat_wxyz.shape
        assert not (same_shape and np.array_equal(other.rotations_quat_wxyz, base.rotations_quat_wxyz))
        assert not np.allclose(other.root_translation[0], base.root_translation[0])


def test_library_spreads_clips_evenly_over_the_four_categories():
    clips = generate_library(8, seed=11)
    assert Counter(c.category for c in clips) == {c: 2 for c in CATEGORY_ORDER}
    assert len({c.clip_id for c in clips}) == 8
    for i, c in enumerate(clips):
        kind = c.source.split(":", 1)[1]
        assert c.source.startswith("procedural:") and kind in MOTION_KINDS[c.category]
        assert c.clip_id == f"proc-11-{i:05d}-{kind}"
        assert c.performer_id == f"proc:11-{i}"
        assert re.search(r"[a-z]{3,}", c.description)
        assert c.fps == 30.0 and 4.0 <= c.duration_s <= 10.0
        assert np.array_equal(c.offsets, canonical_rest_offsets())
    assert [c.clip_id for c in generate_library(8, seed=11, category="idle")][0].startswith("proc-11-00000-idle")


def test_fps_and_duration_are_honoured():
    clip = generate_clip("dynamic", seed=1, index=2, fps=60.0, duration_s=3.0)
    assert clip.fps == 60.0 and clip.num_frames == 180


def test_unknown_category_or_kind_is_refused():
    with pytest.raises(ValueError, match="category"):
        generate_clip("flying", seed=0, index=0)
    with pytest.raises(ValueError, match="kind"):
        generate_clip(None, seed=0, index=0, kind="moonwalk")
    with pytest.raises(ValueError, match="not idle"):
        generate_clip("idle", seed=0, index=0, kind="run")


# ---------------------------------------------------------------------------------------
# Physical plausibility


def _check_quality(clip: MotionClip) -> None:
    q = clip.rotations_quat_wxyz
    assert q.shape == (clip.num_frames, NUM_JOINTS, 4)
    assert np.isfinite(q).all() and np.isfinite(clip.root_translation).all()
    assert np.abs(np.linalg.norm(q, axis=-1) - 1.0).max() < 1e-6, clip.clip_id
    pos = positions_of(clip)
    assert foot_skating(pos) < MAX_SKATING_MM, (clip.clip_id, foot_skating(pos))
    assert local_foot_skating(pos) < MAX_SKATING_MM, clip.clip_id
    assert pos[..., 2].min() > -MAX_PENETRATION_M, (clip.clip_id, pos[..., 2].min())
    if joint_limit_violation_degrees is not None:
        worst = float(joint_limit_violation_degrees(q).max())
        assert worst <= MAX_LIMIT_VIOLATION_DEG, (clip.clip_id, worst)
    step = max_rotation_step_deg(clip) * clip.fps / 30.0
    assert step < MAX_STEP_DEG[clip.category], (clip.clip_id, step)


@pytest.mark.parametrize("category", CATEGORY_ORDER)
def test_every_clip_of_a_category_batch_is_physically_plausible(category, category_batches):
    for clip in category_batches[category]:
        assert clip.category == category
        _check_quality(clip)


def test_every_motion_kind_is_physically_plausible(one_clip_per_kind):
    for clip in one_clip_per_kind.values():
        _check_quality(clip)


def test_feet_rest_on_the_floor_when_standing(category_batches):
    # Grounded: the planted toe-base joints sit at their rest height (2.5 cm), not above or below.
    for clip in category_batches["idle"]:
        toe_z = positions_of(clip)[:, FOOT, 2]
        assert np.abs(toe_z.min() - 0.025) < 0.002, clip.clip_id


def test_locomotion_travels_and_idle_stays_put(one_clip_per_kind, category_batches):
    for kind in ("walk", "jog", "run", "walk_backward"):
        clip = one_clip_per_kind[kind]
        assert np.linalg.norm(clip.root_translation[-1, :2] - clip.root_translation[0, :2]) > 1.0, kind
    for clip in category_batches["idle"] + [one_clip_per_kind[k] for k in MOTION_KINDS["idle"]]:
        drift = np.linalg.norm(clip.root_translation[:, :2] - clip.root_translation[0, :2], axis=-1).max()
        assert drift < 0.5, (clip.clip_id, drift)


@pytest.mark.parametrize("kind", ["jump_vertical", "jump_forward"])
def test_jumps_leave_the_ground_on_a_ballistic_path(kind):
    for index in range(3):
        clip = generate_clip(None, seed=9, index=index, kind=kind)
        runs = [r for r in flight_runs(positions_of(clip)) if r.size >= 4]
        assert runs, f"{clip.clip_id}: both feet never above 5 cm"
        for r in runs:
            t = r / clip.fps
            z = clip.root_translation[r, 2]
            a2, a1, a0 = np.polyfit(t, z, 2)
            assert abs(2.0 * a2 + GRAVITY) < 0.05 * GRAVITY, (clip.clip_id, 2.0 * a2)
            assert np.abs(np.polyval([a2, a1, a0], t) - z).max() < 1e-3
            for axis in (0, 1):  # no horizontal force in the air: constant velocity
                xy = clip.root_translation[r, axis]
                assert np.abs(np.polyval(np.polyfit(t, xy, 1), t) - xy).max() < 1e-3


def test_falls_and_lying_down_end_low_resting_on_the_floor():
    for kind in ("lie_down", "fall_forward", "fall_backward"):
        for index in range(2):
            clip = generate_clip(None, seed=13, index=index, kind=kind)
            pos = positions_of(clip)
            pelvis_end = clip.root_translation[-1, 2]
            assert pelvis_end < 0.4, (clip.clip_id, pelvis_end)
            body = [j for j in range(NUM_JOINTS) if j not in FOOT + ANKLE]
            lowest = pos[-1, body, 2].min()
            assert 0.0 <= lowest < 0.1, (clip.clip_id, lowest)  # resting on the floor, not hovering
    crawl = generate_clip(None, seed=13, index=0, kind="crawl")
    wrists = positions_of(crawl)[:, [JOINT_INDEX["left_wrist"], JOINT_INDEX["right_wrist"]], 2]
    assert wrists.min() < 0.06 and crawl.root_translation[:, 2].max() < 0.6


def test_getting_up_ends_standing():
    clip = generate_clip(None, seed=13, index=1, kind="get_up")
    assert clip.root_translation[0, 2] < 0.4 < 0.85 < clip.root_translation[-1, 2]


@pytest.mark.parametrize("kind", ["walk", "run", "idle_step", "front_kick", "kneel", "crawl"])
def test_a_bigger_body_gets_the_motion_fitted_to_its_bones(kind):
    offsets = canonical_rest_offsets() * 1.15
    clip = generate_clip(None, seed=21, index=0, kind=kind, offsets=offsets)
    assert np.array_equal(clip.offsets, offsets)
    _check_quality(clip)
    pos = positions_of(clip)
    assert abs(pos[:, FOOT, 2].min() - 0.025 * 1.15) < 0.003  # feet on the floor at this body's size
    standard = generate_clip(None, seed=21, index=0, kind=kind)
    assert clip.root_translation[:, 2].max() > standard.root_translation[:, 2].max() + 0.05


# ---------------------------------------------------------------------------------------
# The analytic two-bone IK under everything


def test_two_bone_ik_puts_the_ankle_on_reachable_targets_for_any_proportions():
    rng = np.random.default_rng(0)
    for scale in (0.8, 1.0, 1.25):
        body = BodyDimensions.from_offsets(canonical_rest_offsets() * scale)
        leg = body.legs["left"]
        n = 64
        hip = rng.normal(0.0, 0.1, (n, 3)) + [0.0, 0.0, 0.9 * scale]
        direction = rng.normal(0.0, 1.0, (n, 3)) * [0.4, 0.4, 0.1] + [0.0, 0.0, -1.0]
        direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
        target = hip + direction * rng.uniform(0.3, 0.97, (n, 1)) * leg.reach
        parent = np.tile(np.eye(3), (n, 1, 1))
        sol = solve_two_bone(
            hip, parent, leg.thigh, leg.shin, [1.0, 0.0, 0.0], target, np.tile([1.0, 0.0, 0.0], (n, 1))
        )
        local = np.tile(np.eye(3), (n, NUM_JOINTS, 1, 1))
        local[:, JOINT_INDEX["left_hip"]] = sol.upper_local
        local[:, JOINT_INDEX["left_knee"]] = sol.middle_local
        root = hip - leg.hip
        pos = forward_kinematics(matrix_to_quat_wxyz(local), body.offsets, root).positions
        assert np.abs(pos[:, JOINT_INDEX["left_ankle"]] - target).max() < 1e-9
        assert sol.reached.all() and (sol.hinge_angle >= 0.0).all()
