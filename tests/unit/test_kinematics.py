"""Differential-drive kinematics of server/sim/kinematics.py (docs/design.md conventions:
x forward, y left, theta counter-clockwise; v = r(wR+wL)/2, omega = r(wR-wL)/d)."""

import math

import numpy as np
import pytest

from server.sim.kinematics import (
    P3AT,
    DiffDriveGeometry,
    Pose,
    body_velocity,
    integrate_pose,
    limit_to_wheels,
    limit_velocity,
    wheel_speeds,
)

GEOMETRIES = [P3AT, DiffDriveGeometry(wheel_radius=0.05, wheel_separation=0.23,
                                      max_wheel_speed=0.3)]


@pytest.mark.parametrize("geometry", GEOMETRIES)
@pytest.mark.parametrize("v, omega", [(0.0, 0.0), (0.4, 0.0), (-0.3, 0.0), (0.0, 1.2),
                                      (0.0, -2.0), (0.25, 0.8), (-0.5, 1.7), (0.1, -0.3)])
def test_wheel_speeds_and_body_velocity_round_trip(geometry, v, omega):
    right, left = wheel_speeds(v, omega, geometry)
    assert body_velocity(right, left, geometry) == pytest.approx((v, omega), abs=1e-12)


@pytest.mark.parametrize("geometry", GEOMETRIES)
def test_body_velocity_follows_the_design_formulas(geometry):
    rng = np.random.default_rng(0)
    r, d = geometry.wheel_radius, geometry.wheel_separation
    for w_right, w_left in rng.uniform(-8.0, 8.0, (20, 2)):  # wheel rates in rad/s
        v, omega = body_velocity(r * w_right, r * w_left, geometry)  # rim speeds in m/s
        assert v == pytest.approx(r * (w_right + w_left) / 2)
        assert omega == pytest.approx(r * (w_right - w_left) / d)


def test_turning_left_speeds_up_the_right_wheel():
    right, left = wheel_speeds(0.0, 1.0, P3AT)
    assert right > 0 > left
    assert right == pytest.approx(P3AT.wheel_separation / 2)


@pytest.mark.parametrize("v, omega", [(0.5, 0.0), (2.0, 0.0), (-3.0, 0.0), (0.0, 10.0),
                                      (1.0, 2.0), (0.6, -3.0), (-0.8, 4.0), (0.69, 0.5)])
def test_limit_to_wheels_caps_each_wheel_and_keeps_curvature(v, omega):
    lv, lw = limit_to_wheels(v, omega, P3AT)
    right, left = wheel_speeds(lv, lw, P3AT)
    assert max(abs(right), abs(left)) <= 0.7 + 1e-12
    # Same direction for both, scaled by one factor (so the arc is unchanged).
    scale = lv / v if v else lw / omega
    assert 0.0 < scale <= 1.0
    assert lv == pytest.approx(v * scale)
    assert lw == pytest.approx(omega * scale)
    fastest = max(abs(s) for s in wheel_speeds(v, omega, P3AT))
    if fastest > 0.7:
        # Slowed only as much as needed: the fastest wheel is at its limit.
        assert max(abs(right), abs(left)) == pytest.approx(0.7)
    else:
        assert (lv, lw) == (v, omega)


def test_p3at_limits():
    assert P3AT.max_wheel_speed == 0.7
    assert P3AT.max_linear_speed == pytest.approx(0.7)
    # Turning on the spot with both wheels at 0.7 m/s.
    right, left = wheel_speeds(0.0, P3AT.max_angular_speed, P3AT)
    assert (right, left) == pytest.approx((0.7, -0.7))


@pytest.mark.parametrize("theta", [0.0, math.pi / 3, -2.0, math.pi])
def test_straight_line(theta):
    pose = integrate_pose(Pose(1.0, -2.0, theta), 0.4, 0.0, 2.5)
    assert pose.x == pytest.approx(1.0 + 1.0 * math.cos(theta))
    assert pose.y == pytest.approx(-2.0 + 1.0 * math.sin(theta))
    assert math.cos(pose.theta) == pytest.approx(math.cos(theta))
    assert math.sin(pose.theta) == pytest.approx(math.sin(theta))


def test_driving_forward_along_x():
    pose = integrate_pose(Pose(), 0.5, 0.0, 2.0)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((1.0, 0.0, 0.0))


@pytest.mark.parametrize("omega", [0.7, -1.3])
def test_full_circle_returns_to_start(omega):
    start = Pose(0.3, 0.2, 0.5)
    pose = start
    steps = 100
    period = 2 * math.pi / abs(omega)
    for _ in range(steps):
        pose = integrate_pose(pose, 0.4, omega, period / steps)
    assert (pose.x, pose.y) == pytest.approx((start.x, start.y), abs=1e-9)
    assert math.cos(pose.theta - start.theta) == pytest.approx(1.0)


@pytest.mark.parametrize("v, omega, dt", [(0.5, 0.5, 1.0), (0.3, -0.8, 2.0), (-0.2, 1.0, 0.7)])
def test_arc_matches_closed_form(v, omega, dt):
    theta0 = 0.4
    pose = integrate_pose(Pose(0.0, 0.0, theta0), v, omega, dt)
    radius = v / omega
    # Centre of the circle is to the left of the heading at distance radius.
    cx, cy = -radius * math.sin(theta0), radius * math.cos(theta0)
    theta1 = theta0 + omega * dt
    assert pose.x == pytest.approx(cx + radius * math.sin(theta1))
    assert pose.y == pytest.approx(cy - radius * math.cos(theta1))
    assert math.sin(pose.theta) == pytest.approx(math.sin(theta1))
    assert math.cos(pose.theta) == pytest.approx(math.cos(theta1))
    # The robot stays on the circle.
    assert math.hypot(pose.x - cx, pose.y - cy) == pytest.approx(abs(radius))


def test_positive_omega_turns_left():
    pose = integrate_pose(Pose(), 0.5, 0.5, 1.0)
    assert pose.x > 0.0
    assert pose.y > 0.0
    assert pose.theta > 0.0
    right_turn = integrate_pose(Pose(), 0.5, -0.5, 1.0)
    assert right_turn.y < 0.0
    assert right_turn.theta < 0.0


def test_turning_on_the_spot_does_not_move():
    pose = integrate_pose(Pose(1.0, 1.0, 0.0), 0.0, 1.0, 1.0)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((1.0, 1.0, 1.0))


def test_theta_is_wrapped():
    pose = integrate_pose(Pose(), 0.0, 1.0, 4.0)
    assert -math.pi <= pose.theta <= math.pi
    assert pose.theta == pytest.approx(4.0 - 2 * math.pi)


@pytest.mark.parametrize("v, omega", [(0.5, 0.0), (0.4, 0.9), (-0.3, -1.5), (0.2, 1e-10)])
def test_many_small_steps_agree_with_one_big_step(v, omega):
    start = Pose(0.5, -0.5, 2.0)
    big = integrate_pose(start, v, omega, 3.0)
    small = start
    for _ in range(300):
        small = integrate_pose(small, v, omega, 0.01)
    assert (small.x, small.y) == pytest.approx((big.x, big.y), abs=1e-9)
    assert math.cos(small.theta - big.theta) == pytest.approx(1.0, abs=1e-12)


def test_a_speed_cap_below_the_wheels_caps_speed_and_keeps_the_arc():
    assert limit_velocity(0.0, 3.5, P3AT, 0.3, 3.5) == pytest.approx((0.0, 3.5))
    assert limit_velocity(0.6, 1.0, P3AT, 0.3, 3.5) == pytest.approx((0.3, 0.5))
    assert limit_velocity(0.2, -5.0, P3AT, 0.3, 2.0) == pytest.approx((0.08, -2.0))
    v, omega = limit_velocity(0.7, 3.5, P3AT, 0.7, 3.5)  # the wheels' limit applies too
    assert max(abs(v + omega * 0.2), abs(v - omega * 0.2)) == pytest.approx(0.7)
    assert v / omega == pytest.approx(0.2)
