"""Countermovement jumps: the phase table, each jump walking it in order, ballistic flights with
both feet off the floor, and landings that come back to standing."""

import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.motion.procedural import jumps
from datagen.motion.procedural.ballistics import GRAVITY
from datagen.motion.procedural.body import BodyDimensions
from datagen.motion.procedural.pose import solve_pose
from datagen.skeleton import JOINT_INDEX

FPS = 30.0
PHASE_NAMES = [p.name for p in jumps.JUMP_PHASES]
MODES = ("vertical", "forward")


def clip_times(seconds: float) -> np.ndarray:
    return np.arange(int(round(seconds * FPS))) / FPS


def sequence_and_motion(mode: str, seed: int, seconds: float = 7.0, body: BodyDimensions | None = None):
    """The planned jumps and the motion kind's output for one seed: the planner draws first, from
    the same generator state, so the timeline is the one the motion was built on."""
    body = body or BodyDimensions.from_offsets(None)
    t = clip_times(seconds)
    sequence = jumps.plan_jump_sequence(np.random.default_rng(seed), body, t, jumps.JUMP_STYLES[mode])
    motion = getattr(jumps, f"jump_{mode}")(np.random.default_rng(seed), body, t, FPS)
    return body, t, sequence, motion


def test_the_phase_table_is_a_countermovement_jump():
    assert PHASE_NAMES == ["crouch", "push_off", "flight", "absorb", "rise"]
    (flight,) = [p for p in jumps.JUMP_PHASES if p.root_path == "ballistic"]
    assert flight.duration_s is None and flight.feet == "airborne"  # its time follows from the apex
    i = jumps.JUMP_PHASES.index(flight)
    assert jumps.JUMP_PHASES[i - 1].feet == "heels_rising" and jumps.JUMP_PHASES[i + 1].feet == "heels_lowering"
    assert jumps.JUMP_PHASES[0].feet == jumps.JUMP_PHASES[-1].feet == "flat"
    assert jumps.JUMP_PHASES[-1].ends_at == "standing" and jumps.JUMP_PHASES[-1].arms == jumps.STANDING_ARMS
    assert len({p.ends_at for p in jumps.JUMP_PHASES}) == len(jumps.JUMP_PHASES)
    for phase in jumps.JUMP_PHASES:
        assert phase.root_path in ("eased", "ballistic")
        assert phase.duration_s is None or 0 < phase.duration_s[0] <= phase.duration_s[1]
        assert all(0 < key.at <= 1 for key in phase.trunk)
    for style in jumps.JUMP_STYLES.values():
        assert 0 < style.apex_m[0] <= style.apex_m[1] and 0 <= style.distance_m[0] <= style.distance_m[1]
    assert jumps.JUMP_STYLES["forward"].turns == ()  # broad jumps never turn


@pytest.mark.parametrize("mode", MODES)
def test_every_jump_walks_every_phase_in_order(mode):
    counts = set()
    for seed in range(8):
        seconds = 4.0 + seed * 2.0  # up to 18 s: long enough for the cap of three jumps
        body, t, sequence, motion = sequence_and_motion(mode, seed, seconds)
        assert 1 <= len(sequence.jumps) <= jumps.MAX_JUMPS
        counts.add(len(sequence.jumps))
        first_start = sequence.jumps[0].windows[0][0]
        assert jumps.FIRST_STAND_S[0] <= first_start - t[0] <= jumps.FIRST_STAND_S[1]
        previous_end = None
        for jump in sequence.jumps:
            assert len(jump.windows) == len(jumps.JUMP_PHASES)
            for phase, (start, end), duration in zip(jumps.JUMP_PHASES, jump.windows, jump.durations):
                assert end == pytest.approx(start + duration)
                if phase.duration_s is None:
                    assert duration == pytest.approx(2.0 * np.sqrt(2.0 * jump.apex / GRAVITY))
                    lo, hi = jumps.JUMP_STYLES[mode].apex_m
                    assert lo * body.scale <= jump.apex <= hi * body.scale
                else:
                    assert phase.duration_s[0] <= duration <= phase.duration_s[1]
            # Phases follow one another with no gap; a stand separates the jumps.
            assert all(a[1] == b[0] for a, b in zip(jump.windows, jump.windows[1:]))
            if previous_end is not None:
                assert jumps.STAND_BETWEEN_S[0] <= jump.windows[0][0] - previous_end <= jumps.STAND_BETWEEN_S[1]
            previous_end = jump.windows[-1][1]
        assert f"{len(sequence.jumps)} countermovement jump" in motion.description
    assert counts == {1, 2, 3}


@pytest.mark.parametrize("mode", MODES)
def test_flights_are_ballistic_with_both_feet_off_the_floor(mode):
    for seed in range(4):
        body, t, sequence, motion = sequence_and_motion(mode, seed)
        q, root = solve_pose(motion.tracks, body, FPS)
        positions = forward_kinematics(q, body.offsets, root).positions
        toes_z = positions[:, [JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]], 2]  # (T, 2) toe bases
        pelvis_z = motion.tracks.root_position[:, 2]
        for jump in sequence.jumps:
            start, end = jump.window("flight")
            air = (t > start) & (t < end)
            assert air.sum() >= 5
            u = (t - start) / (end - start)
            for leg in motion.tracks.legs.values():
                assert leg.free[air].all()  # both feet in the air on every flight frame
            assert toes_z[air].min() > body.toe_height - 1e-6  # never below their planted height
            assert toes_z[air & (u > 0.25) & (u < 0.75)].min() > body.toe_height + 0.1
            # The pelvis falls freely: constant -g vertical acceleration throughout the flight.
            np.testing.assert_allclose(np.diff(pelvis_z[air], 2) * FPS * FPS, -GRAVITY, atol=1e-6)
            # On the floor through the dip: toes planted at their height.
            crouch = (t >= jump.window("crouch")[0]) & (t < jump.window("crouch")[1])
            np.testing.assert_allclose(toes_z[crouch], body.toe_height, atol=1e-6)
            assert not motion.tracks.legs["left"].free[crouch].any()


@pytest.mark.parametrize("mode", MODES)
def test_landings_absorb_and_return_to_standing_height(mode):
    taller = BodyDimensions.from_offsets(BodyDimensions.from_offsets(None).offsets * 1.1)
    body, t, sequence, motion = sequence_and_motion(mode, 3, seconds=9.0, body=taller)
    standing_z = body.standing_pelvis_height - jumps.SOFT_KNEES_M * body.scale
    pelvis_z = motion.tracks.root_position[:, 2]
    for jump in sequence.jumps:
        # The planned path: every jump ends exactly at standing height.
        rise_start, rise_end = jump.window("rise")
        segment = next(s for s in sequence.root_segments if s.start == rise_start)
        assert segment.finish.position[2] == pytest.approx(standing_z, abs=1e-12)
        # The motion: below standing while absorbing the landing, back up after the rise.
        absorb_end = jump.window("absorb")[1]
        assert np.interp(absorb_end, t, pelvis_z) < standing_z - 0.05 * body.scale
        after = (t >= rise_end) & (t < rise_end + jumps.STAND_BETWEEN_S[0])
        assert after.any() and np.abs(pelvis_z[after] - standing_z).max() < 0.01 * body.scale
        dip = (t >= jump.window("crouch")[0]) & (t <= jump.window("crouch")[1])
        assert pelvis_z[dip].min() < standing_z - 0.1 * body.scale  # the countermovement


def test_broad_jumps_land_ahead_and_jumps_in_place_turn_by_the_drawn_turn():
    body, _, sequence, _ = sequence_and_motion("forward", 1, seconds=8.0)
    for plants in sequence.plants.values():
        for jump, before, after in zip(sequence.jumps, plants, plants[1:]):
            travelled = np.subtract(after.toe_xy, before.toe_xy)
            # Facing -Y at heading 0: each landing is the drawn distance further along -Y.
            np.testing.assert_allclose(travelled, [0.0, -jump.draws.distance], atol=1e-12)
            lo, hi = jumps.JUMP_STYLES["forward"].distance_m
            assert lo * body.scale <= jump.draws.distance <= hi * body.scale
    turning = 0
    for seed in range(12):
        _, _, sequence, _ = sequence_and_motion("vertical", seed)
        for jump in sequence.jumps:
            assert jump.draws.turn in jumps.JUMP_STYLES["vertical"].turns
            assert jump.yaw_after == pytest.approx(jump.yaw_before + jump.draws.turn)
            turning += jump.draws.turn != 0.0
    assert turning > 0


@pytest.mark.parametrize("kind", ["jump_vertical", "jump_forward", "jumping_jacks"])
def test_the_same_generator_state_gives_the_same_motion(kind):
    body, t = BodyDimensions.from_offsets(None), clip_times(5.0)
    a = getattr(jumps, kind)(np.random.default_rng(5), body, t, FPS)
    b = getattr(jumps, kind)(np.random.default_rng(5), body, t, FPS)
    assert a.kind == b.kind == kind and a.description == b.description
    np.testing.assert_array_equal(a.tracks.root_position, b.tracks.root_position)
    for side in a.tracks.legs:
        np.testing.assert_array_equal(a.tracks.legs[side].ankle, b.tracks.legs[side].ankle)
