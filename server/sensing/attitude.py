"""Tilt attitude filter: the direction of gravity in the watch's frame, from gyro and accel.

A complementary filter on the gravity vector (the tilt part of Mahony's filter): the
gyroscope propagates the estimate (a world-fixed vector seen from a rotating frame obeys
g' = g x omega), and the accelerometer pulls it back towards the measured specific
force with a time constant tau. The pull is weakened while the measured magnitude is far
from 1 g, i.e. during sharp gestures, when the accelerometer says little about gravity.
Yaw is unobservable without a magnetometer and is not needed: roll and pitch are tilts.

Written on plain floats rather than numpy: it runs once per sample on 3-vectors, where
numpy's per-call overhead would cost more than the arithmetic (see bench/).
"""

from __future__ import annotations

import math

STANDARD_GRAVITY = 9.80665


class TiltFilter:
    """Estimate of the unit 'up' vector (the accelerometer's reading at rest, normalised)."""

    def __init__(self, time_constant: float = 0.5, max_dt: float = 0.1) -> None:
        self.time_constant = time_constant
        self.max_dt = max_dt
        self.up = (0.0, 0.0, 1.0)
        self._last_t: float | None = None

    @property
    def initialised(self) -> bool:
        return self._last_t is not None

    def reset(self) -> None:
        self.up = (0.0, 0.0, 1.0)
        self._last_t = None

    def update(self, t: float, ax: float, ay: float, az: float,
               gx: float, gy: float, gz: float) -> tuple[float, float, float]:
        """Fold in one sample (t in s, accel in m/s^2 incl. gravity, gyro in rad/s)."""
        norm_a = math.sqrt(ax * ax + ay * ay + az * az)
        if self._last_t is None:
            self._last_t = t
            if norm_a > 1e-6:
                self.up = (ax / norm_a, ay / norm_a, az / norm_a)
            return self.up
        dt = t - self._last_t
        self._last_t = t
        if dt <= 0.0:
            return self.up
        if dt > self.max_dt:
            # A gap (dropped batch, stalled page): integrating across it would be a guess.
            dt = self.max_dt
        ux, uy, uz = self.up
        # Propagate by the gyro: u' = u x omega.
        px = ux + (uy * gz - uz * gy) * dt
        py = uy + (uz * gx - ux * gz) * dt
        pz = uz + (ux * gy - uy * gx) * dt
        if norm_a > 1e-6:
            deviation = abs(norm_a - STANDARD_GRAVITY) / STANDARD_GRAVITY
            trust = 1.0 if deviation < 0.1 else max(0.0, 1.0 - 5.0 * (deviation - 0.1))
            gain = trust * dt / (self.time_constant + dt)
            px += gain * (ax / norm_a - px)
            py += gain * (ay / norm_a - py)
            pz += gain * (az / norm_a - pz)
        norm_p = math.sqrt(px * px + py * py + pz * pz)
        if norm_p < 1e-9:
            return self.up
        self.up = (px / norm_p, py / norm_p, pz / norm_p)
        return self.up


def roll_pitch_from_up(ux: float, uy: float, uz: float) -> tuple[float, float]:
    """Roll (about x) and pitch (about y) of a frame whose 'up' reads (ux, uy, uz).

    Rolled by +phi about x, up reads (0, sin phi, cos phi); pitched by +theta about y it
    reads (-sin theta, 0, cos theta) (right-hand rule, DESIGN.md).
    """
    roll = math.atan2(uy, uz)
    pitch = math.atan2(-ux, math.sqrt(uy * uy + uz * uz))
    return roll, pitch
