"""Gravity: free-flight parabolas for jumps and the flight phases of running.

World Z is up; gravity is 9.81 m/s^2 downward. Between take-off and landing the pelvis
follows p(t) = p0 + v0 (t - t0) + g (t - t0)^2 / 2 exactly.
"""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81  # m/s^2
GRAVITY_VECTOR = np.array([0.0, 0.0, -GRAVITY])


def launch_velocity(p0: np.ndarray, p1: np.ndarray, flight_time: float) -> np.ndarray:
    """(3,) velocity at take-off that carries the pelvis from ``p0`` to ``p1`` (3,) in ``flight_time`` s."""
    return (np.asarray(p1) - np.asarray(p0)) / flight_time - 0.5 * GRAVITY_VECTOR * flight_time


def flight_position(t: np.ndarray, t0: float, p0: np.ndarray, v0: np.ndarray) -> np.ndarray:
    """(T,) times -> (T, 3) positions on the parabola from ``p0`` with velocity ``v0`` at ``t0``."""
    dt = (np.asarray(t, dtype=np.float64) - t0)[:, None]
    return np.asarray(p0) + np.asarray(v0) * dt + 0.5 * GRAVITY_VECTOR * dt * dt


def running_bounce(t: np.ndarray, first_touchdown: float, step_period: float, stance: float) -> np.ndarray:
    """(T,) vertical pelvis offset of a run, metres, relative to its height at touchdown.

    Each step is a stance of ``stance`` s (the pelvis dips like a half sine, entering and
    leaving with the flight's vertical speed) followed by a ballistic flight of
    ``step_period - stance`` s. With no flight (``stance >= step_period``) the pelvis
    just dips and rises once per step.
    """
    flight = max(step_period - stance, 0.0)
    tau = np.mod(np.asarray(t, dtype=np.float64) - first_touchdown, step_period)
    if flight <= 1e-6:
        return -0.02 * np.sin(np.pi * tau / step_period)
    vz = 0.5 * GRAVITY * flight
    dip = vz * stance / np.pi  # half-sine amplitude whose end slopes match +-vz
    in_stance = tau < stance
    tf = tau - stance
    return np.where(in_stance, -dip * np.sin(np.pi * tau / stance), vz * tf - 0.5 * GRAVITY * tf * tf)
