"""Jumps: countermovement jumps in place (optionally turning in the air), broad jumps
forward, and jumping jacks.

Between take-off and landing the pelvis follows the gravity parabola exactly
(``ballistics``). The push-off and the landing are quintic blends that meet the flight
with matching position, velocity and acceleration (-g: the legs stop pushing at
take-off and start braking at touch-down). Feet stay planted until take-off, rolling
onto their toes as the body rises, and land on the balls of the feet before the heels
come down.
"""

from __future__ import annotations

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


def _jump_sequence(rng: np.random.Generator, body: BodyDimensions, t: np.ndarray, fps: float, mode: str) -> MotionPlan:
    """One to three jumps (``mode``: vertical | forward) with stands between them."""
    n = t.shape[0]
    stance = random_stance(rng, body, width=(0.0, 0.06), stagger=(-0.03, 0.03))
    yaw0 = 0.0
    toe = {s: stance.toe_xy[s].copy() for s in SIDES}
    foot_yaw = dict(stance.yaw)
    rest_centre = 0.5 * (body.rest_toe("left") + body.rest_toe("right"))[:2]

    # Piecewise pelvis trajectory: list of (t0, t1, function(times) -> (k, 3)).
    pieces = []
    pitch_keys_t, pitch_keys_v = [t[0]], [rng.uniform(0, 4) * D2R]
    yaw_keys_t, yaw_keys_v = [t[0]], [0.0]
    arm_t, arm_fwd, arm_down, arm_elbow = [t[0]], [5 * D2R], [78 * D2R], [15 * D2R]
    plants = {s: [] for s in SIDES}
    foot_pitch_events = []  # (t_start_rise, t_takeoff, t_land, t_heel_down, p_to, p_land)
    flights = []
    standing_z = body.standing_pelvis_height - 0.01 * body.scale

    def pelvis_xy(toes: dict, yaw: float) -> np.ndarray:
        return 0.5 * (toes["left"] + toes["right"]) - rot_z(np.array(yaw))[:2, :2] @ rest_centre

    t_cur = t[0] + rng.uniform(0.4, 1.0)
    p_stand = np.r_[pelvis_xy(toe, yaw0), standing_z]
    pieces.append((t[0] - 1.0, t_cur, lambda tt, p=p_stand.copy(): np.tile(p, (tt.shape[0], 1))))
    on_since = {s: t[0] - 1.0 for s in SIDES}
    jumps = 0
    total_turn = 0.0
    distance_total = 0.0
    heights = []
    while jumps < 3:
        crouch_s = rng.uniform(0.35, 0.6)
        push_s = rng.uniform(0.22, 0.32)
        apex = rng.uniform(0.12, 0.35) * body.scale if mode == "vertical" else rng.uniform(0.15, 0.3) * body.scale
        flight_s = 2.0 * np.sqrt(2.0 * apex / GRAVITY)
        absorb_s = rng.uniform(0.3, 0.5)
        rise_s = rng.uniform(0.4, 0.7)
        need = crouch_s + push_s + flight_s + absorb_s + rise_s + 0.3
        if t_cur + need > t[-1] and jumps > 0:
            break
        forward = np.array([np.sin(yaw0), -np.cos(yaw0)])
        if mode == "forward":
            distance = rng.uniform(0.5, 1.2) * body.scale
            turn = 0.0
        else:
            distance = rng.uniform(0.0, 0.08) * body.scale
            turn = float(rng.choice([0.0, 0.0, np.pi / 2, -np.pi / 2, np.pi])) if rng.random() < 0.5 else 0.0
        depth = rng.uniform(0.15, 0.3) * body.scale
        lean_to = (rng.uniform(15, 25) if mode == "forward" else rng.uniform(0, 8)) * D2R
        p_to_pitch = rng.uniform(35, 50) * D2R
        p_land_pitch = rng.uniform(20, 35) * D2R
        t_c0, t_c1 = t_cur, t_cur + crouch_s
        t_to = t_c1 + push_s
        t_ld = t_to + flight_s
        t_ab = t_ld + absorb_s
        t_up = t_ab + rise_s
        # Take-off: pelvis ahead of the toes for a broad jump, legs nearly straight, on the toes.
        ahead = (0.25 if mode == "forward" else 0.02) * body.scale
        centre_xy = pelvis_xy(toe, yaw0)
        p_low = np.r_[centre_xy + forward * (-0.08 * body.scale), standing_z - depth]
        p_to = np.r_[centre_xy + forward * ahead, _extended_root_height(body, p_to_pitch, ahead)]
        new_yaw = yaw0 + turn
        new_toe = {}
        landing_shift = forward * distance
        for s in SIDES:
            # Feet turn with the body about the pelvis's vertical axis.
            rel = toe[s] - centre_xy
            new_toe[s] = centre_xy + landing_shift + rot_z(np.array(turn))[:2, :2] @ rel
        land_centre = pelvis_xy(new_toe, new_yaw)
        behind = (0.12 if mode == "forward" else 0.0) * body.scale
        new_forward = np.array([np.sin(new_yaw), -np.cos(new_yaw)])
        p_ld = np.r_[land_centre - new_forward * behind, _extended_root_height(body, p_land_pitch, behind) - 0.01]
        v_to = launch_velocity(p_to, p_ld, flight_s)
        v_ld = v_to + GRAVITY_VECTOR * flight_s
        p_absorb = np.r_[land_centre - new_forward * 0.06 * body.scale, standing_z - rng.uniform(0.8, 1.2) * depth]
        p_up = np.r_[land_centre, standing_z]
        g = GRAVITY_VECTOR
        z3 = np.zeros(3)
        pieces += [
            (
                t_c0,
                t_c1,
                lambda tt, a=t_c0, b=t_c1, p0=p_stand.copy(), p1=p_low: quintic_hermite(
                    tt, a, b, (p0, z3, z3), (p1, z3, z3)
                ),
            ),
            (
                t_c1,
                t_to,
                lambda tt, a=t_c1, b=t_to, p0=p_low, p1=p_to, v1=v_to: quintic_hermite(
                    tt, a, b, (p0, z3, z3), (p1, v1, g)
                ),
            ),
            (t_to, t_ld, lambda tt, a=t_to, p0=p_to, v0=v_to: flight_position(tt, a, p0, v0)),
            (
                t_ld,
                t_ab,
                lambda tt, a=t_ld, b=t_ab, p0=p_ld, v0=v_ld, p1=p_absorb: quintic_hermite(
                    tt, a, b, (p0, v0, g), (p1, z3, z3)
                ),
            ),
            (
                t_ab,
                t_up,
                lambda tt, a=t_ab, b=t_up, p0=p_absorb, p1=p_up: quintic_hermite(tt, a, b, (p0, z3, z3), (p1, z3, z3)),
            ),
        ]
        flights.append((t_to, t_ld))
        for s in SIDES:
            plants[s].append(FootPlant(tuple(toe[s]), foot_yaw[s], on_since[s], t_to))
            on_since[s] = t_ld
        foot_pitch_events.append((t_c1, t_to, t_ld, t_ab, p_to_pitch, p_land_pitch))
        crouch_lean = rng.uniform(25, 40) * D2R
        pitch_keys_t += [t_c1, t_to, t_to + 0.5 * flight_s, t_ld, t_ab, t_up]
        pitch_keys_v += [crouch_lean, lean_to, 0.5 * lean_to, 0.6 * lean_to, crouch_lean * 0.8, rng.uniform(0, 4) * D2R]
        yaw_keys_t += [t_to, t_ld]
        yaw_keys_v += [yaw0, new_yaw]
        # Arms: back in the dip, forward and up through take-off, forward on landing.
        up_fwd = rng.uniform(100, 150) * D2R
        arm_t += [t_c1, t_to, t_ld, t_ab, t_up]
        arm_fwd += [-45 * D2R, up_fwd, 0.6 * up_fwd, 60 * D2R, 5 * D2R]
        arm_down += [80 * D2R, 80 * D2R, 80 * D2R, 80 * D2R, 78 * D2R]
        arm_elbow += [20 * D2R, 15 * D2R, 30 * D2R, 40 * D2R, 15 * D2R]
        toe, foot_yaw, yaw0 = new_toe, {s: foot_yaw[s] + turn for s in SIDES}, new_yaw
        p_stand = p_up
        total_turn += turn
        distance_total += distance
        heights.append(apex)
        jumps += 1
        t_cur = t_up + rng.uniform(0.3, 1.0)
        pieces.append((t_up, t_cur, lambda tt, p=p_up.copy(): np.tile(p, (tt.shape[0], 1))))
    pieces[-1] = (pieces[-1][0], t[-1] + 1.0, pieces[-1][2])
    for s in SIDES:
        plants[s].append(FootPlant(tuple(toe[s]), foot_yaw[s], on_since[s], t[-1] + 1.0))

    root = np.zeros((n, 3))
    for a, b, fn in pieces:
        m = (t >= a) & (t < b)
        if np.any(m):
            root[m] = fn(t[m])
    # Feet: planted, heels rising through the push-off, toes pointed in the air.
    tracks = {s: foot_track(plants[s], t, body.toe_height, SwingStyle(height=0.0)) for s in SIDES}
    in_flight = np.zeros(n, dtype=bool)
    for t_c1, t_to, t_ld, t_ab, p_to_p, p_ld_p in foot_pitch_events:
        push = (t >= t_c1) & (t <= t_to)
        air = (t > t_to) & (t < t_ld)
        land = (t >= t_ld) & (t <= t_ab)
        in_flight |= air
        for s in SIDES:
            tr = tracks[s]
            tr.pitch[push] = p_to_p * smoothstep((t[push] - t_c1) / (t_to - t_c1)) ** 1.5
            u = (t[air] - t_to) / (t_ld - t_to)
            tr.pitch[air] = p_to_p + (p_ld_p - p_to_p) * smoothstep(u)
            tr.pitch[land] = p_ld_p * (1.0 - smootherstep((t[land] - t_ld) / (0.6 * (t_ab - t_ld))))
    yaw = smooth_keys(t, yaw_keys_t, yaw_keys_v) if len(yaw_keys_t) > 1 else np.zeros(n)
    pitch = eased_keys(t, pitch_keys_t, pitch_keys_v) + smooth_noise(rng, t, 1.0 * D2R, 0.05, 0.3)
    root_rotation = yaw_pitch_roll(yaw, pitch, smooth_noise(rng, t, 1.0 * D2R, 0.05, 0.3))
    # In the air the feet leave the floor with the body and swing to the landing spot.
    for t_to, t_ld in flights:
        air = (t > t_to) & (t < t_ld)
        if not np.any(air):
            continue
        u = (t[air] - t_to) / (t_ld - t_to)
        i_to = np.searchsorted(t, t_to) - 1
        i_ld = np.searchsorted(t, t_ld)
        for s in SIDES:
            tr = tracks[s]
            start = tr.toe[max(i_to, 0)].copy()
            end = tr.toe[min(i_ld, n - 1)].copy()
            travel = smootherstep((u - 0.15) / 0.7)
            tr.toe[air, :2] = start[:2] + (end[:2] - start[:2]) * travel[:, None]
            # Toes hang below the pelvis by the take-off drop, shortened by a tuck mid-air.
            drop0 = _pelvis_at(root, t, t_to) - body.toe_height
            drop1 = _pelvis_at(root, t, t_ld) - body.toe_height
            tuck = rng.uniform(0.05, 0.25) * body.scale * np.sin(np.pi * u) ** 2
            tr.toe[air, 2] = root[air, 2] - (drop0 + (drop1 - drop0) * u) + tuck
            tr.contact[air] = False
            # The feet turn with the body in the air (a half turn must not unwind the other way).
            tr.yaw[air] = tr.yaw[max(i_to, 0)] + (yaw[air] - yaw[max(i_to, 0)])
    desired_z = root[:, 2].copy()
    root_xy = root[:, :2].copy()
    root_full, legs, held = support_pelvis(
        body, tracks, root_xy, root_rotation, desired_z, fps, smooth_s=0.04, raise_heels=False
    )
    # The flight is ballistic: never let the reach fit touch it.
    root_full[in_flight] = root[in_flight]
    upper = relaxed_upper_body(rng, t, liveliness=0.5)
    upper.trunk_flex = upper.trunk_flex + 0.35 * (pitch - pitch[0])
    upper.head_pitch = upper.head_pitch - 0.6 * (pitch - pitch[0])
    fwd = smooth_keys(t, arm_t, arm_fwd)
    down = smooth_keys(t, arm_t, arm_down)
    elbow = smooth_keys(t, arm_t, arm_elbow)
    for s in SIDES:
        arm = upper.arms[s]
        arm.forward, arm.down, arm.elbow = fwd + 0.05 * LATERAL[s] * np.sin(t), down, elbow
    what = "in place" if mode == "vertical" else f"forward {distance_total:.2f} m in total"
    turn_txt = f", turning {abs(np.rad2deg(total_turn)):.0f} degrees" if abs(total_turn) > 1e-3 else ""
    description = (
        f"{jumps} countermovement jump{'s' if jumps > 1 else ''} {what}{turn_txt}, up to {max(heights):.2f} m high"
    )
    kind = "jump_vertical" if mode == "vertical" else "jump_forward"
    return MotionPlan(kind, PoseTracks(root_full, root_rotation, upper.local_rotations(), legs), description)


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
