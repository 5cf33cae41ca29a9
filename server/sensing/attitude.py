"""Tilt attitude filter: the direction of gravity in the watch's frame, from gyro and accel.

A complementary filter on the gravity vector (the tilt part of Mahony's filter): the
gyroscope propagates the estimate (a world-fixed vector seen from a rotating frame obeys
g' = g x omega), and the accelerometer pulls it back towards the measured specific
force with a time constant tau. The pull is weakened while the measured magnitude is far
from 1 g, i.e. during sharp gestures, when the accelerometer says little about gravity.
Yaw is unobservable without a magnetometer and is not needed: roll and pitch are tilts.

Robust to what a watch's stream does to it:
- a gap (dropped batches, a page that slept): nothing can be integrated across it, so
  when the accelerometer can tell gravity at the first sample after it (about 1 g) the
  estimate restarts from it; otherwise the filter goes on from where it was;
- a one-sample gyroscope glitch: the gyroscope is taken as the median of its last three
  samples, per axis, so a single wild reading is never integrated (a real rotation lasts
  many samples, and is delayed by one);
- `error` says how far the estimate is from the accelerometer's gravity (rad; infinite
  while the accelerometer cannot tell), so that the safety layer never takes a neutral
  or arms on an estimate that has not caught up.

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
        # The last sample's specific force and its norm, when it was about 1 g.
        self._gravity: tuple[float, float, float, float] | None = None
        self._last_t: float | None = None
        self._gyro_seen = 0  # samples in the median's history (0 to 2), since a (re)start
        self._g1 = self._g2 = (0.0, 0.0, 0.0)  # the two gyro samples before, oldest first

    @property
    def initialised(self) -> bool:
        return self._last_t is not None

    @property
    def error(self) -> float:
        """Angle (rad) between the estimate and the last sample's gravity; infinite when
        that sample was not about 1 g. Worked out when asked (the controller asks once a
        batch), not on every sample."""
        if self._gravity is None:
            return math.inf
        ax, ay, az, norm_a = self._gravity
        ux, uy, uz = self.up
        return math.acos(max(-1.0, min(1.0, (ux * ax + uy * ay + uz * az) / norm_a)))

    def reset(self) -> None:
        self.up = (0.0, 0.0, 1.0)
        self._gravity = None
        self._last_t = None
        self._gyro_seen = 0

    def _median_gyro(self, gx: float, gy: float, gz: float) -> tuple[float, float, float]:
        first, second = self._g1, self._g2
        self._g1, self._g2 = second, (gx, gy, gz)
        if self._gyro_seen < 2:
            self._gyro_seen += 1
            return gx, gy, gz
        return (_median3(first[0], second[0], gx), _median3(first[1], second[1], gy),
                _median3(first[2], second[2], gz))

    def _restart(self, t: float, ax: float, ay: float, az: float, norm_a: float) -> None:
        self._last_t = t
        self._gyro_seen = 0
        if norm_a > 1e-6:
            self.up = (ax / norm_a, ay / norm_a, az / norm_a)
            self._gravity = (ax, ay, az, norm_a) if _trust(norm_a) == 1.0 else None

    def update(self, t: float, ax: float, ay: float, az: float,
               gx: float, gy: float, gz: float) -> tuple[float, float, float]:
        """Fold in one sample (t in s, accel in m/s^2 incl. gravity, gyro in rad/s)."""
        norm_a = math.sqrt(ax * ax + ay * ay + az * az)
        if self._last_t is None:
            self._restart(t, ax, ay, az, norm_a)
            return self.up
        dt = t - self._last_t
        if dt <= 0.0:
            self._last_t = t
            return self.up
        if dt > self.max_dt:
            # A gap (dropped batch, stalled page): integrating across it would be a guess.
            if _trust(norm_a) == 1.0:
                self._restart(t, ax, ay, az, norm_a)
                return self.up
            dt = self.max_dt
            self._gyro_seen = 0
        self._last_t = t
        gx, gy, gz = self._median_gyro(gx, gy, gz)
        ux, uy, uz = self.up
        # Propagate by the gyro: u' = u x omega.
        px = ux + (uy * gz - uz * gy) * dt
        py = uy + (uz * gx - ux * gz) * dt
        pz = uz + (ux * gy - uy * gx) * dt
        deviation = abs(norm_a - STANDARD_GRAVITY) / STANDARD_GRAVITY
        trust = 1.0 if deviation < 0.1 else _trust(norm_a)
        if trust > 0.0:
            gain = trust * dt / (self.time_constant + dt)
            px += gain * (ax / norm_a - px)
            py += gain * (ay / norm_a - py)
            pz += gain * (az / norm_a - pz)
        norm_p = math.sqrt(px * px + py * py + pz * pz)
        if norm_p < 1e-9:
            return self.up
        self.up = (px / norm_p, py / norm_p, pz / norm_p)
        self._gravity = (ax, ay, az, norm_a) if trust == 1.0 else None
        return self.up


def _median3(a: float, b: float, c: float) -> float:
    if a > b:
        a, b = b, a
    return a if c < a else b if c > b else c


def _trust(norm_a: float) -> float:
    """How far the accelerometer tells gravity: 1 within 10 % of 1 g, down to 0 at 30 %
    (sharp gestures, when it says little about it)."""
    if norm_a <= 1e-6:
        return 0.0
    deviation = abs(norm_a - STANDARD_GRAVITY) / STANDARD_GRAVITY
    return 1.0 if deviation < 0.1 else max(0.0, 1.0 - 5.0 * (deviation - 0.1))


def roll_pitch_from_up(ux: float, uy: float, uz: float) -> tuple[float, float]:
    """Roll (about x) and pitch (about y) of a frame whose 'up' reads (ux, uy, uz).

    Rolled by +phi about x, up reads (0, sin phi, cos phi); pitched by +theta about y it
    reads (-sin theta, 0, cos theta) (right-hand rule, docs/design.md).
    """
    roll = math.atan2(uy, uz)
    pitch = math.atan2(-ux, math.sqrt(uy * uy + uz * uz))
    return roll, pitch
