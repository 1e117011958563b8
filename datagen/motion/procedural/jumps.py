"""Jumps: countermovement jumps in place (optionally turning in the air), broad jumps
forward, and jumping jacks.

Between take-off and landing the pelvis follows the gravity parabola exactly
(``ballistics``). The push-off and the landing are quintic blends that meet the flight
with matching position, velocity and acceleration (-g: the legs stop pushing at
take-off and start braking at touch-down). Feet stay planted until take-off, rolling
onto their toes as the body rises, and land on the balls of the feet before the heels
come down.

A countermovement jump is the table ``JUMP_PHASES`` (crouch, push-off, flight, absorb,
rise: each phase's duration, pelvis path, what the feet do, trunk and arm keys) walked
once per jump; ``JUMP_STYLES`` holds what differs between jumping in place and forward.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from datagen.motion.procedural.axis_rotations import rot_z, yaw_pitch_roll
from datagen.motion.procedural.ballistics import (
    GRAVITY,
    GRAVITY_VECTOR,
    flight_position,
    launch_velocity,
    running_bounce,
)
from datagen.motion.procedural.body import SIDES, BodyDimensions
from datagen.motion.procedural.easing import eased_keys, quintic_hermite, smooth_keys, smootherstep, smoothstep
from datagen.motion.procedural.footsteps import FootPlant, SwingStyle, foot_track
from datagen.motion.procedural.plan import MotionPlan
from datagen.motion.procedural.pose import PoseTracks
from datagen.motion.procedural.smooth_noise import smooth_noise
from datagen.motion.procedural.standing import LATERAL, random_stance, relaxed_upper_body
from datagen.motion.procedural.support import support_pelvis

D2R = np.pi / 180.0
_TAKEOFF_REACH = 0.95  # legs this extended at take-off and touch-down (fraction of reach)


def _toe_pivot_ankle_height(body: BodyDimensions, pitch: float) -> float:
    """Ankle height above the floor with the heel raised by ``pitch`` (rad) about the toe."""
    foot = np.mean([body.legs[s].foot for s in SIDES], axis=0)
    c, s = np.cos(pitch), np.sin(pitch)
    rotated_z = s * foot[1] + c * foot[2]  # z of Rx(pitch) @ foot
    return body.toe_height - rotated_z


def _extended_root_height(body: BodyDimensions, pitch: float, horizontal: float) -> float:
    """Pelvis height with the feet on their toes (heel pitch ``pitch``) and the legs
    almost straight, the hips ``horizontal`` metres from above the ankles."""
    ankle_z = _toe_pivot_ankle_height(body, pitch)
    r = _TAKEOFF_REACH * body.leg_reach
    hip_z = ankle_z + np.sqrt(max(r * r - horizontal * horizontal, 0.01))
    return float(hip_z - np.mean([body.legs[s].hip[2] for s in SIDES]))


# -- the phases of one countermovement jump ------------------------------------------


@dataclass(frozen=True)
class TrunkKey:
    """A trunk pitch key within a phase: at fraction ``at`` of the phase, ``scale`` times one
    of the jump's drawn leans ("crouch", "take_off" or "upright")."""

    at: float
    lean: str
    scale: float = 1.0


@dataclass(frozen=True)
class ArmKey:
    """Both arms at the end of a phase, degrees: ``down_deg`` down from horizontal (about 80
    hangs them at the sides), elbows bent by ``elbow_deg``, raised forward by ``forward_deg``
    or, with ``swing``, by that fraction of the jump's drawn up-swing."""

    down_deg: float
    elbow_deg: float
    forward_deg: float = 0.0
    swing: float | None = None

    def forward(self, arm_swing: float) -> float:
        """Forward raise, radians, given the jump's up-swing ``arm_swing`` (radians)."""
        return self.swing * arm_swing if self.swing is not None else self.forward_deg * D2R


@dataclass(frozen=True)
class JumpPhase:
    """One phase of a jump.

    duration_s: (low, high) seconds, drawn uniformly; None for the flight, whose time
        follows from the drawn apex.
    root_path: the pelvis path through the phase: "eased" (a quintic between the states at
        its ends, at rest or moving as at take-off and touch-down) or "ballistic" (the
        gravity parabola from the take-off state).
    feet: "flat" (planted), "heels_rising" (rolling onto the toes, up to the take-off
        pitch), "airborne" (both feet off the floor, toes pointed from the take-off to the
        landing pitch), "heels_lowering" (landing on the balls of the feet, heels down
        after ``HEELS_DOWN_FRACTION`` of the phase).
    ends_at: the pelvis state the phase ends in (see ``_pelvis_states``).
    trunk: trunk pitch keys within the phase; arms: both arms at its end.
    """

    name: str
    duration_s: tuple[float, float] | None
    root_path: str
    feet: str
    ends_at: str
    trunk: tuple[TrunkKey, ...]
    arms: ArmKey


STANDING_ARMS = ArmKey(down_deg=78, elbow_deg=15, forward_deg=5)

# A countermovement jump, in order: dip, push off onto the toes, fly, absorb the landing, stand up.
# Arms go back in the dip, forward and up through the take-off, forward on landing.
JUMP_PHASES: tuple[JumpPhase, ...] = (
    JumpPhase("crouch", (0.35, 0.6), "eased", "flat", "low",
              (TrunkKey(1.0, "crouch"),), ArmKey(80, 20, forward_deg=-45)),
    JumpPhase("push_off", (0.22, 0.32), "eased", "heels_rising", "take_off",
              (TrunkKey(1.0, "take_off"),), ArmKey(80, 15, swing=1.0)),
    JumpPhase("flight", None, "ballistic", "airborne", "touch_down",
              (TrunkKey(0.5, "take_off", 0.5), TrunkKey(1.0, "take_off", 0.6)), ArmKey(80, 30, swing=0.6)),
    JumpPhase("absorb", (0.3, 0.5), "eased", "heels_lowering", "absorbed",
              (TrunkKey(1.0, "crouch", 0.8),), ArmKey(80, 40, forward_deg=60)),
    JumpPhase("rise", (0.4, 0.7), "eased", "flat", "standing",
              (TrunkKey(1.0, "upright"),), STANDING_ARMS),
)  # fmt: skip
_FLIGHT_INDEX = next(i for i, p in enumerate(JUMP_PHASES) if p.root_path == "ballistic")


@dataclass(frozen=True)
class JumpStyle:
    """What differs between jumping in place and a broad jump; lengths in metres, scaled by the body.

    turns: the turns (radians) a jump draws from, with chance ``turn_chance``; () never turns.
    take_off_ahead_m / landing_behind_m: the pelvis ahead of the feet at take-off and
    behind them at touch-down.
    """

    kind: str
    apex_m: tuple[float, float]
    distance_m: tuple[float, float]
    turns: tuple[float, ...]
    turn_chance: float
    take_off_lean_deg: tuple[float, float]
    take_off_ahead_m: float
    landing_behind_m: float


JUMP_STYLES: dict[str, JumpStyle] = {
    "vertical": JumpStyle("jump_vertical", apex_m=(0.12, 0.35), distance_m=(0.0, 0.08),
                          turns=(0.0, 0.0, np.pi / 2, -np.pi / 2, np.pi), turn_chance=0.5,
                          take_off_lean_deg=(0, 8), take_off_ahead_m=0.02, landing_behind_m=0.0),
    "forward": JumpStyle("jump_forward", apex_m=(0.15, 0.3), distance_m=(0.5, 1.2), turns=(), turn_chance=0.0,
                         take_off_lean_deg=(15, 25), take_off_ahead_m=0.25, landing_behind_m=0.12),
}  # fmt: skip

MAX_JUMPS = 3
FIRST_STAND_S = (0.4, 1.0)  # standing before the first jump
STAND_BETWEEN_S = (0.3, 1.0)  # standing after each jump
SETTLE_S = 0.3  # another jump only if it ends at least this long before the clip does
SOFT_KNEES_M = 0.01  # standing pelvis this far below its rest height (scaled)
CROUCH_DEPTH_M = (0.15, 0.3)  # pelvis drop at the bottom of the dip (scaled)
CROUCH_BACK_M = 0.08  # pelvis back over the heels at the bottom of the dip (scaled)
TOUCH_DOWN_DROP_M = 0.01  # pelvis below the extended-leg height at touch-down
ABSORB_DEPTH = (0.8, 1.2)  # landing dip, times the jump's crouch depth
ABSORB_BACK_M = 0.06  # pelvis behind the feet at the bottom of the landing (scaled)
TOE_PITCH_TAKE_OFF_DEG = (35, 50)  # heel-up pitch of the feet leaving the floor
TOE_PITCH_LANDING_DEG = (20, 35)  # heel-up pitch of the feet meeting the floor
HEELS_DOWN_FRACTION = 0.6  # of the landing phase, when the heels are back on the floor
CROUCH_LEAN_DEG = (25, 40)
UPRIGHT_LEAN_DEG = (0, 4)
ARM_SWING_DEG = (100, 150)  # forward raise of the arms at take-off
FEET_TRAVEL_START, FEET_TRAVEL_SPAN = 0.15, 0.7  # fractions of the flight the feet travel over
TUCK_M = (0.05, 0.25)  # feet pulled up towards the pelvis mid-air (scaled)
BODY_SWAY = (1.0 * D2R, 0.05, 0.3)  # trunk pitch and roll noise: amplitude (rad), min and max Hz


@dataclass(frozen=True)
class PelvisState:
    """Pelvis position (3,), metres, velocity (3,) and acceleration (3,) at a phase boundary."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    @classmethod
    def at_rest(cls, position: np.ndarray) -> PelvisState:
        return cls(position, np.zeros(3), np.zeros(3))

    def triple(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.position, self.velocity, self.acceleration


@dataclass(frozen=True)
class RootSegment:
    """The pelvis from ``start`` to ``end`` (s): "hold" still at ``begin``, "eased" from ``begin``
    to ``finish``, or "ballistic" from ``begin``."""

    start: float
    end: float
    path: str
    begin: PelvisState
    finish: PelvisState

    def positions(self, tt: np.ndarray) -> np.ndarray:
        """(k,) times within the segment -> (k, 3) pelvis positions."""
        if self.path == "hold":
            return np.tile(self.begin.position, (tt.shape[0], 1))
        if self.path == "ballistic":
            return flight_position(tt, self.start, self.begin.position, self.begin.velocity)
        return quintic_hermite(tt, self.start, self.end, self.begin.triple(), self.finish.triple())


@dataclass(frozen=True)
class JumpDraws:
    """One jump's random choices (after its phase durations), lengths in metres, angles in radians."""

    distance: float
    turn: float
    crouch_depth: float
    take_off_lean: float
    toe_pitch_take_off: float
    toe_pitch_landing: float
    absorb_depth: float
    crouch_lean: float
    upright_lean: float
    arm_swing: float


@dataclass(frozen=True)
class PlannedJump:
    """One jump: each phase's (start, end) time and drawn duration (s), in ``JUMP_PHASES`` order,
    the flight's apex (m), its draws, and the heading (rad) before and after it."""

    windows: tuple[tuple[float, float], ...]
    durations: tuple[float, ...]
    apex: float
    draws: JumpDraws
    yaw_before: float
    yaw_after: float

    def window(self, name: str) -> tuple[float, float]:
        return self.windows[[p.name for p in JUMP_PHASES].index(name)]


@dataclass
class JumpKeys:
    """Key times (s) and values (rad) of the trunk pitch, the heading and both arms over a clip."""

    trunk_times: list[float]
    trunk_pitch: list[float]
    yaw_times: list[float] = field(default_factory=list)
    yaw: list[float] = field(default_factory=list)
    arm_times: list[float] = field(default_factory=list)
    arm_forward: list[float] = field(default_factory=list)
    arm_down: list[float] = field(default_factory=list)
    arm_elbow: list[float] = field(default_factory=list)

    def add_arms(self, when: float, arms: ArmKey, arm_swing: float) -> None:
        self.arm_times.append(when)
        self.arm_forward.append(arms.forward(arm_swing))
        self.arm_down.append(arms.down_deg * D2R)
        self.arm_elbow.append(arms.elbow_deg * D2R)

    def add_phase(self, phase: JumpPhase, start: float, duration: float, end: float, draws: JumpDraws) -> None:
        """The phase's trunk keys and its arms at ``end``."""
        leans = {"crouch": draws.crouch_lean, "take_off": draws.take_off_lean, "upright": draws.upright_lean}
        for key in phase.trunk:
            self.trunk_times.append(start + key.at * duration)
            self.trunk_pitch.append(key.scale * leans[key.lean])
        self.add_arms(end, phase.arms, draws.arm_swing)

    def add_turn(self, start: float, end: float, yaw_before: float, yaw_after: float) -> None:
        self.yaw_times += [start, end]
        self.yaw += [yaw_before, yaw_after]


@dataclass
class JumpSequence:
    """A clip's jumps and what they decide: the pelvis path, the foot plants and the keys."""

    jumps: list[PlannedJump]
    root_segments: list[RootSegment]
    plants: dict[str, list[FootPlant]]
    keys: JumpKeys


def _flight_time(apex: float) -> float:
    """Seconds in the air of a flight rising ``apex`` metres and falling back."""
    return 2.0 * np.sqrt(2.0 * apex / GRAVITY)


def _draw_phase_durations(
    rng: np.random.Generator, body: BodyDimensions, style: JumpStyle
) -> tuple[tuple[float, ...], float]:
    """Each phase's duration (s), in ``JUMP_PHASES`` order, and the flight's apex (m)."""
    durations, apex = [], 0.0
    for phase in JUMP_PHASES:
        if phase.duration_s is None:
            apex = rng.uniform(*style.apex_m) * body.scale
            durations.append(_flight_time(apex))
        else:
            durations.append(rng.uniform(*phase.duration_s))
    return tuple(durations), apex


def _draw_turn(rng: np.random.Generator, style: JumpStyle) -> float:
    if not style.turns:
        return 0.0
    return float(rng.choice(style.turns)) if rng.random() < style.turn_chance else 0.0


def _draw_jump(rng: np.random.Generator, body: BodyDimensions, style: JumpStyle) -> JumpDraws:
    """The jump's random choices, drawn in this order."""
    distance = rng.uniform(*style.distance_m) * body.scale
    turn = _draw_turn(rng, style)
    depth = rng.uniform(*CROUCH_DEPTH_M) * body.scale
    return JumpDraws(
        distance=distance,
        turn=turn,
        crouch_depth=depth,
        take_off_lean=rng.uniform(*style.take_off_lean_deg) * D2R,
        toe_pitch_take_off=rng.uniform(*TOE_PITCH_TAKE_OFF_DEG) * D2R,
        toe_pitch_landing=rng.uniform(*TOE_PITCH_LANDING_DEG) * D2R,
        absorb_depth=rng.uniform(*ABSORB_DEPTH) * depth,
        crouch_lean=rng.uniform(*CROUCH_LEAN_DEG) * D2R,
        upright_lean=rng.uniform(*UPRIGHT_LEAN_DEG) * D2R,
        arm_swing=rng.uniform(*ARM_SWING_DEG) * D2R,
    )


def _heading(yaw: float) -> np.ndarray:
    """(2,) the floor direction a body with heading ``yaw`` faces (-Y at 0)."""
    return np.array([np.sin(yaw), -np.cos(yaw)])


def _pelvis_xy(toes: dict, yaw: float, rest_centre: np.ndarray) -> np.ndarray:
    """(2,) pelvis over feet at ``toes`` (side -> (2,)) for a body facing ``yaw``."""
    return 0.5 * (toes["left"] + toes["right"]) - rot_z(np.array(yaw))[:2, :2] @ rest_centre


def _landing_toes(toes: dict, centre_xy: np.ndarray, shift: np.ndarray, turn: float) -> dict:
    """Where the feet land: moved by ``shift`` (2,) and turned by ``turn`` about the pelvis's vertical."""
    turning = rot_z(np.array(turn))[:2, :2]
    return {s: centre_xy + shift + turning @ (toes[s] - centre_xy) for s in SIDES}


def _pelvis_states(
    body: BodyDimensions,
    style: JumpStyle,
    draws: JumpDraws,
    take_off_xy: np.ndarray,
    yaw: float,
    land_xy: np.ndarray,
    new_yaw: float,
    flight_s: float,
    standing_z: float,
) -> dict[str, PelvisState]:
    """The pelvis at the end of each phase (``JumpPhase.ends_at``), for a jump from a stance whose
    pelvis stands at ``take_off_xy`` facing ``yaw`` to one at ``land_xy`` facing ``new_yaw``."""
    forward, new_forward = _heading(yaw), _heading(new_yaw)
    # Take-off: pelvis ahead of the toes for a broad jump, legs nearly straight, on the toes.
    ahead = style.take_off_ahead_m * body.scale
    behind = style.landing_behind_m * body.scale
    low = np.r_[take_off_xy + forward * (-CROUCH_BACK_M * body.scale), standing_z - draws.crouch_depth]
    take_off = np.r_[take_off_xy + forward * ahead, _extended_root_height(body, draws.toe_pitch_take_off, ahead)]
    touch_down = np.r_[
        land_xy - new_forward * behind,
        _extended_root_height(body, draws.toe_pitch_landing, behind) - TOUCH_DOWN_DROP_M,
    ]
    launch = launch_velocity(take_off, touch_down, flight_s)
    absorbed = np.r_[land_xy - new_forward * ABSORB_BACK_M * body.scale, standing_z - draws.absorb_depth]
    return {
        "low": PelvisState.at_rest(low),
        "take_off": PelvisState(take_off, launch, GRAVITY_VECTOR),  # the legs stop pushing: -g
        "touch_down": PelvisState(touch_down, launch + GRAVITY_VECTOR * flight_s, GRAVITY_VECTOR),
        "absorbed": PelvisState.at_rest(absorbed),
        "standing": PelvisState.at_rest(np.r_[land_xy, standing_z]),
    }


def plan_jump_sequence(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, style: JumpStyle) -> JumpSequence:
    """One to ``MAX_JUMPS`` jumps over clip times ``t`` (T,), each walking ``JUMP_PHASES``, with stands
    between them; as many as fit the clip (at least one)."""
    stance = random_stance(rng, body, width=(0.0, 0.06), stagger=(-0.03, 0.03))
    rest_centre = 0.5 * (body.rest_toe("left") + body.rest_toe("right"))[:2]
    standing_z = body.standing_pelvis_height - SOFT_KNEES_M * body.scale
    toe = {s: stance.toe_xy[s].copy() for s in SIDES}
    foot_yaw = dict(stance.yaw)
    yaw = 0.0
    keys = JumpKeys([t[0]], [rng.uniform(*UPRIGHT_LEAN_DEG) * D2R], yaw_times=[t[0]], yaw=[0.0])
    keys.add_arms(t[0], STANDING_ARMS, 0.0)
    plants = {s: [] for s in SIDES}
    on_since = {s: t[0] - 1.0 for s in SIDES}

    t_cur = t[0] + rng.uniform(*FIRST_STAND_S)
    standing = PelvisState.at_rest(np.r_[_pelvis_xy(toe, yaw, rest_centre), standing_z])
    segments = [RootSegment(t[0] - 1.0, t_cur, "hold", standing, standing)]
    jumps: list[PlannedJump] = []
    while len(jumps) < MAX_JUMPS:
        durations, apex = _draw_phase_durations(rng, body, style)
        if t_cur + (sum(durations) + SETTLE_S) > t[-1] and jumps:
            break
        draws = _draw_jump(rng, body, style)
        new_yaw = yaw + draws.turn
        take_off_xy = _pelvis_xy(toe, yaw, rest_centre)
        new_toe = _landing_toes(toe, take_off_xy, _heading(yaw) * draws.distance, draws.turn)
        flight_s = durations[_FLIGHT_INDEX]
        land_xy = _pelvis_xy(new_toe, new_yaw, rest_centre)
        states = _pelvis_states(body, style, draws, take_off_xy, yaw, land_xy, new_yaw, flight_s, standing_z)
        windows = []
        state = standing  # the pelvis at the start of each phase
        for phase, duration in zip(JUMP_PHASES, durations):
            start, end = t_cur, t_cur + duration
            segments.append(RootSegment(start, end, phase.root_path, state, states[phase.ends_at]))
            keys.add_phase(phase, start, duration, end, draws)
            if phase.feet == "airborne":
                # The feet leave the floor at take-off and the body turns in the air.
                for s in SIDES:
                    plants[s].append(FootPlant(tuple(toe[s]), foot_yaw[s], on_since[s], start))
                    on_since[s] = end
                keys.add_turn(start, end, yaw, new_yaw)
            windows.append((start, end))
            state, t_cur = states[phase.ends_at], end
        jumps.append(PlannedJump(tuple(windows), durations, apex, draws, yaw, new_yaw))
        toe, foot_yaw, yaw = new_toe, {s: foot_yaw[s] + draws.turn for s in SIDES}, new_yaw
        standing, t_stand = state, t_cur
        t_cur = t_stand + rng.uniform(*STAND_BETWEEN_S)
        segments.append(RootSegment(t_stand, t_cur, "hold", standing, standing))
    segments[-1] = replace(segments[-1], end=t[-1] + 1.0)  # the last stand lasts to the end
    for s in SIDES:
        plants[s].append(FootPlant(tuple(toe[s]), foot_yaw[s], on_since[s], t[-1] + 1.0))
    return JumpSequence(jumps, segments, plants, keys)


def _sample_root_path(segments: list[RootSegment], t: np.ndarray) -> np.ndarray:
    """(T, 3) pelvis positions at times ``t`` (T,) along the segments."""
    root = np.zeros((t.shape[0], 3))
    for segment in segments:
        m = (t >= segment.start) & (t < segment.end)
        if np.any(m):
            root[m] = segment.positions(t[m])
    return root


def _pitch_feet_by_phase(tracks: dict, jumps: list[PlannedJump], t: np.ndarray) -> np.ndarray:
    """Heel-up pitch of both feet through each jump's phases (``JumpPhase.feet``), written into
    ``tracks``; returns the (T,) mask of airborne frames."""
    in_flight = np.zeros(t.shape[0], dtype=bool)
    for jump in jumps:
        pitch_off, pitch_on = jump.draws.toe_pitch_take_off, jump.draws.toe_pitch_landing
        for phase, (a, b) in zip(JUMP_PHASES, jump.windows):
            if phase.feet == "heels_rising":
                m = (t >= a) & (t <= b)
                pitch = pitch_off * smoothstep((t[m] - a) / (b - a)) ** 1.5
            elif phase.feet == "airborne":
                m = (t > a) & (t < b)
                in_flight |= m
                pitch = pitch_off + (pitch_on - pitch_off) * smoothstep((t[m] - a) / (b - a))
            elif phase.feet == "heels_lowering":
                m = (t >= a) & (t <= b)
                pitch = pitch_on * (1.0 - smootherstep((t[m] - a) / (HEELS_DOWN_FRACTION * (b - a))))
            else:
                continue
            for s in SIDES:
                tracks[s].pitch[m] = pitch
    return in_flight


def _lift_feet_in_flight(
    rng: np.random.Generator,
    body: BodyDimensions,
    tracks: dict,
    jumps: list[PlannedJump],
    root: np.ndarray,
    t: np.ndarray,
    yaw: np.ndarray,
) -> None:
    """In the air the feet leave the floor with the body, swing to the landing spot and turn
    with the body; written into ``tracks``."""
    n = t.shape[0]
    for jump in jumps:
        for phase, (t_to, t_ld) in zip(JUMP_PHASES, jump.windows):
            if phase.feet != "airborne":
                continue
            air = (t > t_to) & (t < t_ld)
            if not np.any(air):
                continue
            u = (t[air] - t_to) / (t_ld - t_to)
            i_to = max(np.searchsorted(t, t_to) - 1, 0)
            i_ld = min(np.searchsorted(t, t_ld), n - 1)
            # Toes hang below the pelvis by the take-off drop, shortened by a tuck mid-air.
            drop0 = _pelvis_at(root, t, t_to) - body.toe_height
            drop1 = _pelvis_at(root, t, t_ld) - body.toe_height
            travel = smootherstep((u - FEET_TRAVEL_START) / FEET_TRAVEL_SPAN)
            for s in SIDES:
                tr = tracks[s]
                start, end = tr.toe[i_to].copy(), tr.toe[i_ld].copy()
                tr.toe[air, :2] = start[:2] + (end[:2] - start[:2]) * travel[:, None]
                tuck = rng.uniform(*TUCK_M) * body.scale * np.sin(np.pi * u) ** 2
                tr.toe[air, 2] = root[air, 2] - (drop0 + (drop1 - drop0) * u) + tuck
                tr.contact[air] = False
                # The feet turn with the body (a half turn must not unwind the other way).
                tr.yaw[air] = tr.yaw[i_to] + (yaw[air] - yaw[i_to])


def _jump_sequence(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float, mode: str) -> MotionPlan:
    """One to three jumps (``mode``: vertical | forward) with stands between them."""
    style = JUMP_STYLES[mode]
    n = t.shape[0]
    sequence = plan_jump_sequence(rng, body, t, style)
    keys = sequence.keys
    root = _sample_root_path(sequence.root_segments, t)
    # Feet: planted, heels rising through the push-off, toes pointed in the air.
    tracks = {s: foot_track(sequence.plants[s], t, body.toe_height, SwingStyle(height=0.0)) for s in SIDES}
    in_flight = _pitch_feet_by_phase(tracks, sequence.jumps, t)
    yaw = smooth_keys(t, keys.yaw_times, keys.yaw) if len(keys.yaw_times) > 1 else np.zeros(n)
    pitch = eased_keys(t, keys.trunk_times, keys.trunk_pitch) + smooth_noise(rng, t, *BODY_SWAY)
    root_rotation = yaw_pitch_roll(yaw, pitch, smooth_noise(rng, t, *BODY_SWAY))
    _lift_feet_in_flight(rng, body, tracks, sequence.jumps, root, t, yaw)
    root_full, legs, _ = support_pelvis(
        body, tracks, root[:, :2].copy(), root_rotation, root[:, 2].copy(), fps, smooth_s=0.04, raise_heels=False
    )
    # The flight is ballistic: never let the reach fit touch it.
    root_full[in_flight] = root[in_flight]
    upper = relaxed_upper_body(rng, t, liveliness=0.5)
    # The spine bends with the body's pitch and the head looks the other way to keep the gaze level.
    upper.trunk_flex = upper.trunk_flex + 0.35 * (pitch - pitch[0])
    upper.head_pitch = upper.head_pitch - 0.6 * (pitch - pitch[0])
    fwd, down, elbow = (smooth_keys(t, keys.arm_times, k) for k in (keys.arm_forward, keys.arm_down, keys.arm_elbow))
    for s in SIDES:
        arm = upper.arms[s]
        arm.forward, arm.down, arm.elbow = fwd + 0.05 * LATERAL[s] * np.sin(t), down, elbow
    pose = PoseTracks(root_full, root_rotation, upper.local_rotations(), legs)
    return MotionPlan(style.kind, pose, _describe_jumps(sequence.jumps, mode))


def _describe_jumps(jumps: list[PlannedJump], mode: str) -> str:
    count = len(jumps)
    total_turn = sum(j.draws.turn for j in jumps)
    what = "in place" if mode == "vertical" else f"forward {sum(j.draws.distance for j in jumps):.2f} m in total"
    turn_txt = f", turning {abs(np.rad2deg(total_turn)):.0f} degrees" if abs(total_turn) > 1e-3 else ""
    highest = max(j.apex for j in jumps)
    return f"{count} countermovement jump{'s' if count > 1 else ''} {what}{turn_txt}, up to {highest:.2f} m high"


def _pelvis_at(root: np.ndarray, t: np.ndarray, when: float) -> float:
    """Pelvis height (interpolated) at time ``when``."""
    return float(np.interp(when, t, root[:, 2]))


def jump_vertical(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Countermovement jumps in place, sometimes turning in the air."""
    return _jump_sequence(rng, body, t, fps, "vertical")


def jump_forward(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Standing broad jumps forward."""
    return _jump_sequence(rng, body, t, fps, "forward")


def jumping_jacks(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float) -> MotionPlan:
    """Jumping jacks: hops on the balls of the feet, feet apart with arms overhead, then together."""
    n = t.shape[0]
    stance = random_stance(rng, body, width=(-0.02, 0.0), stagger=(0.0, 0.0), toe_out_deg=(5, 12))
    period = rng.uniform(0.55, 0.7)
    flight = rng.uniform(0.16, 0.22)
    ground = period - flight
    wide = rng.uniform(0.18, 0.28) * body.scale
    ball = rng.uniform(25, 32) * D2R  # on the balls of the feet
    t_start = t[0] + rng.uniform(0.4, 0.9)
    count = max(2, int((t[-1] - t_start - 0.8) // period))
    plants = {s: [FootPlant(tuple(stance.toe_xy[s]), stance.yaw[s], t[0] - 1.0, t_start)] for s in SIDES}
    for k in range(count):
        t_on = t_start + flight + k * period
        last = k == count - 1
        for s in SIDES:
            xy = stance.toe_xy[s] + np.array([LATERAL[s] * wide * (k % 2 == 0), 0.0])
            plants[s].append(
                FootPlant(
                    tuple(xy), stance.yaw[s], t_on, t[-1] + 1.0 if last else t_on + ground, pitch=0.0 if last else ball
                )
            )
    swing = SwingStyle(height=0.05 * body.scale, rise=0.5, fall=0.5, lift_delay=0.5, land_delay=0.5, strike=True)
    tracks = {s: foot_track(plants[s], t, body.toe_height, swing) for s in SIDES}
    centre = 0.5 * (tracks["left"].toe[:, :2] + tracks["right"].toe[:, :2])
    rest_centre = 0.5 * (body.rest_toe("left") + body.rest_toe("right"))[:2]
    root_xy = centre - rest_centre
    touchdown_z = _extended_root_height(body, ball, 0.0) - 0.02 * body.scale
    hop = (t >= t_start) & (t < t_start + flight + (count - 1) * period)
    bounce = running_bounce(t, t_start + flight, period, ground)
    z = np.where(hop, touchdown_z + bounce, 0.0)
    # Ease into the first hop and out of the last one with a dip.
    first_to = t_start
    z_stand = body.standing_pelvis_height - 0.01 * body.scale
    vz = 0.5 * GRAVITY * flight
    pre = t < first_to
    z[pre] = _blend_to_takeoff(t[pre], first_to, z_stand, touchdown_z, vz, flight)
    last_land = t_start + flight + (count - 1) * period
    post = t >= last_land
    z[post] = quintic_hermite(np.clip(t[post], last_land, last_land + 0.5), last_land, last_land + 0.5,
                              (touchdown_z, -vz, -GRAVITY), (z_stand - 0.03, 0.0, 0.0))  # fmt: skip
    z[post & (t > last_land + 0.5)] = z_stand - 0.03
    in_flight = ~(tracks["left"].contact | tracks["right"].contact)
    yaw = np.zeros(n) + smooth_noise(rng, t, 2 * D2R, 0.05, 0.2)
    root_rotation = yaw_pitch_roll(yaw, np.full(n, rng.uniform(0, 5) * D2R), np.zeros(n))
    root, legs, _ = support_pelvis(body, tracks, root_xy, root_rotation, z, fps, smooth_s=0.03, raise_heels=False)
    root[in_flight, 2] = z[in_flight]
    upper = relaxed_upper_body(rng, t, liveliness=0.4)
    # Arms rise over one hop and fall over the next: overhead when the feet land apart.
    phase = np.pi * (t - t_start - flight + period) / period
    active = smootherstep((t - (t_start - 0.5 * period)) / (0.5 * period)) * (1.0 - smootherstep((t - last_land) / 0.5))
    spread = active * (0.5 - 0.5 * np.cos(phase))
    for s in SIDES:
        arm = upper.arms[s]
        arm.down = 78 * D2R + (-75 * D2R - 78 * D2R) * spread
        arm.elbow = 15 * D2R + 10 * D2R * spread
        arm.forward = 5 * D2R + 10 * D2R * spread
    description = f"{count} jumping jacks, one every {period:.2f} s, feet {2 * wide:.2f} m apart"
    return MotionPlan("jumping_jacks", PoseTracks(root, root_rotation, upper.local_rotations(), legs), description)


def _blend_to_takeoff(tt: np.ndarray, t_to: float, z_stand: float, z_to: float, vz: float, flight: float) -> np.ndarray:
    """Standing, a small dip, then up to take-off height with the hop's launch speed."""
    dip_t = t_to - 0.45
    out = np.full(tt.shape, z_stand)
    a = (tt >= dip_t) & (tt < t_to - 0.2)
    out[a] = quintic_hermite(tt[a], dip_t, t_to - 0.2, (z_stand, 0.0, 0.0), (z_stand - 0.06, 0.0, 0.0))
    b = tt >= t_to - 0.2
    out[b] = quintic_hermite(tt[b], t_to - 0.2, t_to, (z_stand - 0.06, 0.0, 0.0), (z_to, vz, -GRAVITY))
    return out
