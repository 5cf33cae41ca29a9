"""Wrist angles to velocities (server/control/mapping.py)."""

import math

import numpy as np
import pytest

from server.control.mapping import (
    AccelerationLimiter,
    MappingSettings,
    VelocityMapping,
    dead_band_scale,
)

DEG = math.radians(1.0)


def mapping(**overrides):
    return VelocityMapping(MappingSettings(**overrides), max_linear=0.7, max_angular=3.5)


def test_gains_map_the_largest_comfortable_angle_to_the_maximum_velocity():
    m = mapping()
    k_r, k_p = m.gains
    s = m.settings
    assert k_r == pytest.approx(0.7 / (s.max_roll - s.dead_band))
    assert k_p == pytest.approx(3.5 / (s.max_pitch - s.dead_band))
    assert m(s.max_roll, 0.0)[0] == pytest.approx(0.7)
    assert m(0.0, s.max_pitch)[1] == pytest.approx(3.5)


def test_gains_follow_the_settings():
    m = mapping(max_roll=math.radians(40.0), max_pitch=math.radians(70.0),
                dead_band=math.radians(4.0))
    k_r, k_p = m.gains
    assert k_r == pytest.approx(0.7 / math.radians(36.0))
    assert k_p == pytest.approx(3.5 / math.radians(66.0))


@pytest.mark.parametrize("angle_deg", [0.0, 1.0, -3.0, 5.9, -6.0, 6.0])
def test_zero_inside_the_dead_band(angle_deg):
    m = mapping()
    assert m(angle_deg * DEG, angle_deg * DEG) == (0.0, 0.0)


def test_continuous_at_the_edge_of_the_dead_band():
    m = mapping()
    edge = m.settings.dead_band
    k_r, k_p = m.gains
    for eps in (1e-3, 1e-6, 1e-9):
        v, omega = m(edge + eps, edge + eps)
        assert 0.0 < v <= k_r * eps * (1 + 1e-6)
        assert 0.0 < omega <= k_p * eps * (1 + 1e-6)


@pytest.mark.parametrize("angle_deg", [7.0, 10.0, 20.0, 33.3, 49.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_linear_beyond_the_dead_band_with_the_sign_of_the_angle(angle_deg, sign):
    m = mapping()
    k_r, k_p = m.gains
    band = m.settings.dead_band
    angle = sign * angle_deg * DEG
    v, omega = m(angle, angle)
    assert v == pytest.approx(sign * k_r * (angle_deg * DEG - band))
    assert omega == pytest.approx(sign * k_p * (angle_deg * DEG - band))


def test_roll_drives_v_only_and_pitch_drives_omega_only():
    m = mapping()
    v, omega = m(30 * DEG, 0.0)
    assert v > 0 and omega == 0.0
    v, omega = m(0.0, 30 * DEG)
    assert v == 0.0 and omega > 0


@pytest.mark.parametrize("angle_deg", [50.0, 60.0, 89.0, 90.0])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_saturates_at_the_max_angles(angle_deg, sign):
    m = mapping()
    assert m(sign * angle_deg * DEG, sign * angle_deg * DEG) == pytest.approx(
        (sign * 0.7, sign * 3.5))


def test_monotonic_in_the_angle():
    m = mapping()
    angles = np.radians(np.linspace(-90.0, 90.0, 721))
    v = np.array([m(a, 0.0)[0] for a in angles])
    omega = np.array([m(0.0, a)[1] for a in angles])
    assert np.all(np.diff(v) >= 0.0)
    assert np.all(np.diff(omega) >= 0.0)
    assert v.min() == pytest.approx(-0.7) and v.max() == pytest.approx(0.7)


def test_dead_band_scale_is_odd_and_bounded():
    for a in np.linspace(-2.0, 2.0, 81):
        s = dead_band_scale(a, 0.1, 1.0)
        assert -1.0 <= s <= 1.0
        assert dead_band_scale(-a, 0.1, 1.0) == -s


def test_near_neutral():
    m = mapping()
    assert m.near_neutral(0.0, 0.0)
    assert m.near_neutral(5 * DEG, -5 * DEG)
    assert not m.near_neutral(7 * DEG, 0.0)
    assert not m.near_neutral(0.0, -7 * DEG)


# Acceleration limiter -------------------------------------------------------------------


def test_limiter_bounds_the_change_per_step_and_reaches_the_target():
    limiter = AccelerationLimiter(max_linear_accel=1.0, max_angular_accel=3.0)
    dt = 0.02
    previous = (0.0, 0.0)
    for _ in range(60):
        v, omega = limiter.step(0.5, -1.5, dt)
        assert abs(v - previous[0]) <= 1.0 * dt + 1e-12
        assert abs(omega - previous[1]) <= 3.0 * dt + 1e-12
        previous = (v, omega)
    assert previous == pytest.approx((0.5, -1.5))
    # Once there it stays there.
    assert limiter.step(0.5, -1.5, dt) == pytest.approx((0.5, -1.5))


def test_limiter_takes_the_time_the_acceleration_allows():
    limiter = AccelerationLimiter(max_linear_accel=1.0, max_angular_accel=3.0)
    dt = 0.02
    steps = 0
    while limiter.step(0.5, 0.0, dt)[0] < 0.5 - 1e-12:
        steps += 1
        assert steps < 1000
    # 0.5 m/s at 1 m/s^2 takes 0.5 s: 25 steps of 20 ms.
    assert steps + 1 == pytest.approx(0.5 / (1.0 * dt), abs=1)


def test_limiter_slows_down_at_the_same_rate():
    limiter = AccelerationLimiter(1.0, 3.0)
    for _ in range(100):
        limiter.step(0.6, 2.0, 0.02)
    v, omega = limiter.step(-0.6, -2.0, 0.02)
    assert v == pytest.approx(0.6 - 0.02)
    assert omega == pytest.approx(2.0 - 0.06)


def test_limiter_passes_small_changes_unchanged():
    limiter = AccelerationLimiter(1.0, 3.0)
    assert limiter.step(0.01, 0.05, 0.02) == pytest.approx((0.01, 0.05))


def test_limiter_reset_is_an_immediate_zero():
    limiter = AccelerationLimiter(1.0, 3.0)
    for _ in range(100):
        limiter.step(0.6, 2.0, 0.02)
    limiter.reset()
    assert (limiter.v, limiter.omega) == (0.0, 0.0)
    # And ramps up again from zero.
    assert limiter.step(0.6, 2.0, 0.02) == pytest.approx((0.02, 0.06))


# Settings validation --------------------------------------------------------------------


def test_default_settings_are_valid():
    MappingSettings().validate()


@pytest.mark.parametrize("field, value", [
    ("max_roll", math.radians(5.0)),
    ("max_roll", math.radians(95.0)),
    ("max_roll", float("nan")),
    ("max_pitch", 0.0),
    ("max_pitch", math.radians(120.0)),
    ("dead_band", -0.01),
    ("dead_band", math.radians(25.0)),
    ("dead_band", float("nan")),
    ("max_linear_accel", 0.0),
    ("max_linear_accel", -1.0),
    ("max_angular_accel", 0.0),
    ("max_angular_accel", float("nan")),
])
def test_validate_rejects_bad_values_naming_the_field(field, value):
    settings = MappingSettings(**{field: value})
    with pytest.raises(ValueError, match=f"^{field}"):
        settings.validate()


def test_dead_band_must_be_under_half_the_smaller_max_angle():
    MappingSettings(max_roll=math.radians(20.0), dead_band=math.radians(9.9)).validate()
    with pytest.raises(ValueError, match="dead_band"):
        MappingSettings(max_roll=math.radians(20.0), dead_band=math.radians(10.0)).validate()
