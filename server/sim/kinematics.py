"""Differential-drive kinematics: body velocities, wheel speeds, limits and pose integration.

Conventions (docs/design.md): world x forward, y left, theta counter-clockwise; positive v is
forward, positive omega turns left. v = r (w_R + w_L) / 2, omega = r (w_R - w_L) / d.
Here wheel speeds are rim speeds in m/s (r * w), which is what robots report and limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class DiffDriveGeometry:
    """Wheel radius r and wheel separation d in metres, wheel rim speed limit in m/s."""

    wheel_radius: float
    wheel_separation: float
    max_wheel_speed: float

    @property
    def max_linear_speed(self) -> float:
        return self.max_wheel_speed

    @property
    def max_angular_speed(self) -> float:
        """Turning on the spot with both wheels at their limit."""
        return 2.0 * self.max_wheel_speed / self.wheel_separation


# Pioneer 3-AT figures of docs/p2os.md: wheel diameter 0.215 m, separation 0.4 m,
# top speed 0.7 m/s.
P3AT = DiffDriveGeometry(wheel_radius=0.1075, wheel_separation=0.4, max_wheel_speed=0.7)


@dataclass
class Pose:
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0


def wheel_speeds(v: float, omega: float, geometry: DiffDriveGeometry) -> tuple[float, float]:
    """(right, left) rim speeds in m/s for body velocities (v, omega)."""
    half_track = geometry.wheel_separation / 2.0
    return v + omega * half_track, v - omega * half_track


def body_velocity(right: float, left: float, geometry: DiffDriveGeometry) -> tuple[float, float]:
    """(v, omega) for (right, left) rim speeds in m/s."""
    return (right + left) / 2.0, (right - left) / geometry.wheel_separation


def limit_to_wheels(v: float, omega: float, geometry: DiffDriveGeometry) -> tuple[float, float]:
    """Scale (v, omega) down so that neither wheel exceeds its limit.

    Both are scaled by the same factor, so the path's curvature is kept: the robot drives
    the arc the operator asked for, only slower.
    """
    right, left = wheel_speeds(v, omega, geometry)
    fastest = max(abs(right), abs(left))
    if fastest <= geometry.max_wheel_speed:
        return v, omega
    scale = geometry.max_wheel_speed / fastest
    return v * scale, omega * scale


def limit_velocity(v: float, omega: float, geometry: DiffDriveGeometry, max_linear: float,
                   max_angular: float) -> tuple[float, float]:
    """(v, omega) within the wheels' limit and within |v| <= max_linear and |omega| <=
    max_angular, scaled by one factor so that the curvature is kept. A speed cap below
    the wheels' limit caps the speed only: it does not cap turning on the spot."""
    v, omega = limit_to_wheels(v, omega, geometry)
    scale = min(1.0, max_linear / abs(v) if v else 1.0,
                max_angular / abs(omega) if omega else 1.0)
    return v * scale, omega * scale


def integrate_pose(pose: Pose, v: float, omega: float, dt: float) -> Pose:
    """Exact integration over dt of constant (v, omega): a straight segment or a circular arc."""
    theta = pose.theta
    if abs(omega) < 1e-9:
        x = pose.x + v * dt * math.cos(theta)
        y = pose.y + v * dt * math.sin(theta)
        new_theta = theta
    else:
        new_theta = theta + omega * dt
        radius = v / omega
        x = pose.x + radius * (math.sin(new_theta) - math.sin(theta))
        y = pose.y - radius * (math.cos(new_theta) - math.cos(theta))
    return Pose(x, y, math.atan2(math.sin(new_theta), math.cos(new_theta)))
