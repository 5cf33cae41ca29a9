"""Synthetic watch streams from the physical wrist model, as the watch would send them."""

from __future__ import annotations

import numpy as np

from server.recognition.synthetic import (
    SIM_RATE_HZ,
    gesture_angles,
    gesture_duration,
    imu_from_motion,
    min_jerk,
    sample_at_rate,
)

RATE_HZ = 50.0


def pronation(hand: str, angle: float) -> float:
    """The model's forearm roll (about the axis towards the hand) for a pronation by angle:
    little finger up, which is positive wrist roll, i.e. forward, on either wrist."""
    return -angle if hand == "right" else angle


def drive_stream(hand: str = "right", rest: float = 1.0, settle: float = 1.2,
                 roll_angle: float = np.radians(30.0), hold: float = 2.0,
                 pitch_angle: float = 0.0, seed: int = 7) -> tuple[np.ndarray, dict]:
    """Rest, a Circle, stillness (neutral is captured), then a wrist roll held.

    Returns (samples (n, 6) at 50 Hz, times of the phases in s).
    """
    rng = np.random.default_rng(seed)
    circle_at = rest
    roll_at = rest + gesture_duration("circle") + settle
    duration = roll_at + 0.5 + hold
    t = np.arange(0.0, duration, 1.0 / SIM_RATE_HZ)
    azimuth, elevation, roll = gesture_angles("circle", t, circle_at)
    ramp = min_jerk((t - roll_at) / 0.5)
    roll = roll + pronation(hand, roll_angle) * ramp
    elevation = elevation + pitch_angle * ramp
    imu = imu_from_motion(t, azimuth, elevation, roll, hand=hand)
    samples = sample_at_rate(t, imu, RATE_HZ, rng, 0.05, 0.01)
    return samples, {"circle": circle_at, "roll": roll_at, "end": duration}


def rest_stream(duration: float, hand: str = "right", seed: int = 3) -> np.ndarray:
    t = np.arange(0.0, duration, 1.0 / SIM_RATE_HZ)
    zeros = np.zeros_like(t)
    imu = imu_from_motion(t, zeros, zeros, zeros, hand=hand)
    return sample_at_rate(t, imu, RATE_HZ, np.random.default_rng(seed), 0.05, 0.01)


def circle_stream(hand: str = "right", lead: float = 0.2, seed: int = 11) -> np.ndarray:
    """A Circle from a still wrist at the neutral posture, with a little rest around it."""
    duration = lead + gesture_duration("circle") + lead
    t = np.arange(0.0, duration, 1.0 / SIM_RATE_HZ)
    azimuth, elevation, roll = gesture_angles("circle", t, lead)
    imu = imu_from_motion(t, azimuth, elevation, roll, hand=hand)
    return sample_at_rate(t, imu, RATE_HZ, np.random.default_rng(seed), 0.05, 0.01)
