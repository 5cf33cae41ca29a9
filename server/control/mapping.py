"""Wrist angles to body velocities: v = K_r roll, omega = K_p pitch, with a dead band,
saturation and acceleration limits; and the remote control's stick to the same
velocities, within the same limits.

K_r is chosen so that the largest comfortable wrist roll (max_roll, default 50 degrees)
gives the robot's maximum linear velocity, and likewise K_p for pitch and the maximum
angular velocity (Villani et al.). Within the dead band around neutral the command is
zero; past it the command grows linearly from zero, so there is no jump at its edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class MappingSettings:
    # Defaults as server/settings.py's table gives them (tests/unit/test_settings.py).
    max_roll: float = math.radians(50.0)
    max_pitch: float = math.radians(50.0)
    dead_band: float = math.radians(6.0)
    max_linear_accel: float = 1.0  # m/s^2
    max_angular_accel: float = 3.0  # rad/s^2

    def validate(self) -> None:
        for name in ("max_roll", "max_pitch"):
            value = getattr(self, name)
            if not math.radians(10.0) <= value <= math.pi / 2:
                raise ValueError(f"{name}: must be between 10 and 90 degrees")
        if not 0.0 <= self.dead_band < min(self.max_roll, self.max_pitch) / 2:
            raise ValueError("dead_band: must be at least 0 and under half the max wrist angle")
        for name in ("max_linear_accel", "max_angular_accel"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name}: must be positive")


def dead_band_scale(angle: float, dead_band: float, max_angle: float) -> float:
    """-1..1: zero within the dead band, linear beyond it, saturated at max_angle."""
    magnitude = abs(angle)
    if magnitude <= dead_band:
        return 0.0
    fraction = min(1.0, (magnitude - dead_band) / (max_angle - dead_band))
    return math.copysign(fraction, angle)


@dataclass
class VelocityMapping:
    settings: MappingSettings
    max_linear: float  # m/s
    max_angular: float  # rad/s

    @property
    def gains(self) -> tuple[float, float]:
        """(K_r, K_p) past the dead band, in (m/s)/rad and (rad/s)/rad."""
        s = self.settings
        return (self.max_linear / (s.max_roll - s.dead_band),
                self.max_angular / (s.max_pitch - s.dead_band))

    def __call__(self, roll: float, pitch: float) -> tuple[float, float]:
        s = self.settings
        return (self.max_linear * dead_band_scale(roll, s.dead_band, s.max_roll),
                self.max_angular * dead_band_scale(pitch, s.dead_band, s.max_pitch))

    def near_neutral(self, roll: float, pitch: float) -> bool:
        band = self.settings.dead_band
        return abs(roll) <= band and abs(pitch) <= band

    def remote(self, forward: float, turn: float) -> tuple[float, float]:
        """A stick's deflections (-1..1; turn +1 is to the left, counter-clockwise) to
        (v, omega): full deflection gives the same maximum speeds as a full wrist angle."""
        return (self.max_linear * dead_band_scale(forward, REMOTE_DEAD_BAND, 1.0),
                self.max_angular * dead_band_scale(turn, REMOTE_DEAD_BAND, 1.0))


REMOTE_DEAD_BAND = 0.08  # of full stick deflection: a gamepad stick at rest is not at 0


def stick_centred(forward: float, turn: float) -> bool:
    return abs(forward) <= REMOTE_DEAD_BAND and abs(turn) <= REMOTE_DEAD_BAND


class AccelerationLimiter:
    """Limits how fast (v, omega) may change per step; reset() for a hard stop."""

    def __init__(self, max_linear_accel: float, max_angular_accel: float) -> None:
        self.max_linear_accel = max_linear_accel
        self.max_angular_accel = max_angular_accel
        self.v = 0.0
        self.omega = 0.0

    def reset(self) -> None:
        self.v = 0.0
        self.omega = 0.0

    def step(self, v: float, omega: float, dt: float) -> tuple[float, float]:
        dv = self.max_linear_accel * dt
        dw = self.max_angular_accel * dt
        self.v += min(dv, max(-dv, v - self.v))
        self.omega += min(dw, max(-dw, omega - self.omega))
        return self.v, self.omega
