"""The tilt filter and roll/pitch of server/sensing/attitude.py (docs/design.md: rolled by +phi
about x the accelerometer reads (0, g sin phi, g cos phi); pitched by +theta about y it
reads (-g sin theta, 0, g cos theta))."""

import math

import numpy as np
import pytest

from server.control.safety import ATTITUDE_AGREEMENT
from server.sensing.attitude import STANDARD_GRAVITY, TiltFilter, roll_pitch_from_up

G = STANDARD_GRAVITY
ANGLES = [-1.2, -0.5, -0.1, 0.0, 0.05, 0.3, 0.9, 1.4]


def angle_between(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return math.acos(min(1.0, max(-1.0, cos)))


def run(filt, t0, duration, accel, gyro, dt=0.02):
    """Feed constant accel/gyro samples every dt for duration; return the last time fed."""
    t = t0
    for _ in range(int(round(duration / dt))):
        t += dt
        filt.update(t, *accel, *gyro)
    return t


@pytest.mark.parametrize("phi", ANGLES)
def test_roll_example_of_the_design(phi):
    roll, pitch = roll_pitch_from_up(0.0, G * math.sin(phi), G * math.cos(phi))
    assert roll == pytest.approx(phi, abs=1e-12)
    assert pitch == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("theta", ANGLES)
def test_pitch_example_of_the_design(theta):
    roll, pitch = roll_pitch_from_up(-G * math.sin(theta), 0.0, G * math.cos(theta))
    assert pitch == pytest.approx(theta, abs=1e-12)
    assert roll == pytest.approx(0.0, abs=1e-12)


def test_flat_face_up_is_zero():
    assert roll_pitch_from_up(0.0, 0.0, G) == (0.0, 0.0)


@pytest.mark.parametrize("accel", [(0.0, 0.0, G), (0.0, G * math.sin(0.6), G * math.cos(0.6)),
                                   (-3.0, 2.0, 8.0), (5.0, -5.0, -6.0)])
def test_first_sample_takes_the_accelerometer_direction(accel):
    filt = TiltFilter()
    assert not filt.initialised
    up = filt.update(0.0, *accel, 0.0, 0.0, 0.0)
    assert filt.initialised
    assert angle_between(up, accel) < 1e-9
    assert math.hypot(*up) == pytest.approx(1.0)


@pytest.mark.parametrize("accel", [(0.0, G * math.sin(0.35), G * math.cos(0.35)),
                                   (-G * math.sin(0.5), 0.0, G * math.cos(0.5)),
                                   (2.0, -3.0, 9.0)])
def test_at_rest_converges_to_the_accelerometer_direction(accel):
    filt = TiltFilter(time_constant=0.5)
    filt.update(0.0, 0.0, 0.0, G, 0.0, 0.0, 0.0)  # start flat
    initial = angle_between(filt.up, accel)
    t = run(filt, 0.0, 0.1, accel, (0.0, 0.0, 0.0))
    # A filter, not a jump: after 0.1 s (a fifth of tau) it has moved only part of the way.
    partial = angle_between(filt.up, accel)
    assert 0.05 * initial < partial < 0.95 * initial
    run(filt, t, 5.0, accel, (0.0, 0.0, 0.0))
    assert angle_between(filt.up, accel) < math.radians(0.1)
    assert math.hypot(*filt.up) == pytest.approx(1.0)


@pytest.mark.parametrize("phi", [0.3, -0.8])
def test_filter_reports_the_design_roll_at_rest(phi):
    filt = TiltFilter()
    run(filt, 0.0, 3.0, (0.0, G * math.sin(phi), G * math.cos(phi)), (0.0, 0.0, 0.0))
    roll, pitch = roll_pitch_from_up(*filt.up)
    assert roll == pytest.approx(phi, abs=1e-6)
    assert pitch == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("axis, rate", [("x", 1.0), ("x", -2.0), ("y", 1.5), ("y", -0.7)])
@pytest.mark.parametrize("with_accel", [True, False])
def test_constant_gyro_rotation_turns_the_estimate_by_rate_times_time(axis, rate, with_accel):
    filt = TiltFilter()
    dt, duration = 0.01, 0.6
    filt.update(0.0, 0.0, 0.0, G, 0.0, 0.0, 0.0)
    gyro = (rate, 0.0, 0.0) if axis == "x" else (0.0, rate, 0.0)
    t = 0.0
    for i in range(1, int(round(duration / dt)) + 1):
        t = i * dt
        a = rate * t
        if not with_accel:
            accel = (0.0, 0.0, 0.0)  # no accelerometer term at all: gyro only
        elif axis == "x":
            accel = (0.0, G * math.sin(a), G * math.cos(a))
        else:
            accel = (-G * math.sin(a), 0.0, G * math.cos(a))
        filt.update(t, *accel, *gyro)
    roll, pitch = roll_pitch_from_up(*filt.up)
    turned, other = (roll, pitch) if axis == "x" else (pitch, roll)
    assert turned == pytest.approx(rate * duration, rel=0.03)
    assert other == pytest.approx(0.0, abs=1e-6)


def test_sharp_linear_acceleration_does_not_pull_the_estimate():
    filt = TiltFilter()
    t = run(filt, 0.0, 1.0, (0.0, 0.0, G), (0.0, 0.0, 0.0))
    # A sharp push forward: |a| about 1.8 g. Taken at face value it would be a 57 deg pitch.
    push = (15.0, 0.0, G)
    assert abs(roll_pitch_from_up(*push)[1]) > math.radians(50)
    run(filt, t, 0.3, push, (0.0, 0.0, 0.0))
    roll, pitch = roll_pitch_from_up(*filt.up)
    assert abs(pitch) < math.radians(1.0)
    assert abs(roll) < math.radians(1.0)


def test_acceleration_near_one_g_is_trusted():
    # The same direction as above but with |a| = g: this is a tilt and is followed.
    filt = TiltFilter()
    t = run(filt, 0.0, 1.0, (0.0, 0.0, G), (0.0, 0.0, 0.0))
    tilt = np.array([15.0, 0.0, G])
    tilt = tuple(G * tilt / np.linalg.norm(tilt))
    run(filt, t, 0.3, tilt, (0.0, 0.0, 0.0))
    assert abs(roll_pitch_from_up(*filt.up)[1]) > math.radians(20)


def test_gap_in_time_is_capped_at_max_dt_for_the_gyro():
    filt = TiltFilter(max_dt=0.1)
    filt.update(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # no accelerometer term: gyro only
    filt.update(10.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)  # 10 s gap at 1 rad/s
    roll, _ = roll_pitch_from_up(*filt.up)
    # Rotated by rate * max_dt = 0.1 rad (to first order), not by 10 rad.
    assert roll == pytest.approx(0.1, rel=0.01)


def test_after_a_gap_the_estimate_restarts_from_gravity_when_the_accelerometer_tells_it():
    # The wrist was rolled while the stream paused (the page slept): the estimate from
    # before the gap says nothing any more. Until December 2026 one capped step moved it
    # a sixth of the way, and the safety layer took the wrist for near neutral.
    filt = TiltFilter(time_constant=0.5, max_dt=0.1)
    filt.update(0.0, 0.0, 0.0, G, 0.0, 0.0, 0.0)
    tilted = (0.0, G * math.sin(0.8), G * math.cos(0.8))
    filt.update(5.0, *tilted, 0.0, 0.0, 0.0)
    roll, _ = roll_pitch_from_up(*filt.up)
    assert roll == pytest.approx(0.8)
    assert filt.error == pytest.approx(0.0, abs=1e-6)


def test_after_a_gap_in_mid_motion_one_capped_step_is_taken_and_no_agreement_claimed():
    filt = TiltFilter(time_constant=0.5, max_dt=0.1)
    filt.update(0.0, 0.0, 0.0, G, 0.0, 0.0, 0.0)
    swinging = (0.0, 1.5 * G * math.sin(0.8), 1.5 * G * math.cos(0.8))  # 1.5 g: a gesture
    filt.update(5.0, *swinging, 0.0, 0.0, 0.0)
    roll, _ = roll_pitch_from_up(*filt.up)
    assert roll == pytest.approx(0.0, abs=1e-9)  # the accelerometer is not trusted at 1.5 g
    assert filt.error == math.inf


@pytest.mark.parametrize("gap", [0.02, 0.1])
def test_one_wild_gyro_sample_is_never_integrated(gap):
    filt = TiltFilter()
    t = run(filt, 0.0, 1.0, (0.0, 0.0, G), (0.0, 0.0, 0.0))
    filt.update(t + gap, 0.0, 0.0, G, 0.0, 35.0, 0.0)  # one glitch, the wrist still
    worst = 0.0
    for k in range(1, 50):
        filt.update(t + gap + 0.02 * k, 0.0, 0.0, G, 0.0, 0.0, 0.0)
        worst = max(worst, abs(roll_pitch_from_up(*filt.up)[1]))
    assert worst < 1e-9


def test_a_real_rotation_is_followed_through_the_median():
    filt = TiltFilter()
    t = run(filt, 0.0, 0.5, (0.0, 0.0, G), (0.0, 0.0, 0.0))
    for k in range(1, 26):  # 0.5 s at 1 rad/s about x, accelerometer left flat
        filt.update(t + 0.02 * k, 0.0, 0.0, G, 1.0, 0.0, 0.0)
    roll, _ = roll_pitch_from_up(*filt.up)
    assert 0.25 < roll < 0.48  # 0.48 integrated one sample late, less the pull to flat


def test_error_is_the_angle_to_the_accelerometers_gravity():
    filt = TiltFilter()
    t = run(filt, 0.0, 1.0, (0.0, 0.0, G), (0.0, 0.0, 0.0))
    assert filt.error == pytest.approx(0.0, abs=1e-9)
    filt.update(t + 0.02, 0.0, G * math.sin(0.3), G * math.cos(0.3), 0.0, 0.0, 0.0)
    assert 0.2 < filt.error < 0.3  # one step of the pull towards 0.3 rad
    filt.update(t + 0.04, 0.0, 0.0, 2 * G, 0.0, 0.0, 0.0)
    assert filt.error == math.inf


@pytest.mark.parametrize("dt", [0.0, -0.5])
def test_repeated_or_backward_time_changes_nothing(dt):
    filt = TiltFilter()
    t = run(filt, 0.0, 0.5, (0.0, 0.0, G), (0.0, 0.0, 0.0))
    before = filt.up
    filt.update(t + dt, 0.0, G, 0.0, 3.0, 0.0, 0.0)
    assert filt.up == before


def test_reset_forgets_the_estimate():
    filt = TiltFilter()
    run(filt, 0.0, 1.0, (0.0, G, 0.0), (0.0, 0.0, 0.0))
    filt.reset()
    assert not filt.initialised
    assert filt.up == (0.0, 0.0, 1.0)
    up = filt.update(3.0, 0.0, 0.0, -G, 0.0, 0.0, 0.0)
    assert up == pytest.approx((0.0, 0.0, -1.0))


def test_a_biased_gyro_still_agrees_with_gravity_well_enough_to_arm():
    filt = TiltFilter()
    run(filt, 0.0, 5.0, (0.0, 0.0, G), (0.15, -0.1, 0.05))  # an uncalibrated gyroscope
    assert filt.error < ATTITUDE_AGREEMENT
