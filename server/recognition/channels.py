"""The recognizer's channel layout and the fixed scale that makes channels comparable.

Six channels: accelerometer x, y, z (m/s^2, gravity included) and gyroscope x, y, z
(rad/s), device frame. Correlation is computed over all channels at once, so each
sensor is divided by a typical gesture amplitude first: otherwise a 10 m/s^2 swing
would outweigh a 3 rad/s one only because of the units.
"""

from __future__ import annotations

import numpy as np

from server.sensing.attitude import STANDARD_GRAVITY

CHANNEL_NAMES = ("ax", "ay", "az", "gx", "gy", "gz")
GYRO_SCALE = np.pi  # rad/s

IMU_CHANNEL_SCALE = np.array([1.0 / STANDARD_GRAVITY] * 3 + [1.0 / GYRO_SCALE] * 3)


def channel_scale(channels: int) -> np.ndarray:
    """Per-channel multipliers: the IMU's for 6 channels, unit for any other layout."""
    if channels == len(IMU_CHANNEL_SCALE):
        return IMU_CHANNEL_SCALE
    return np.ones(channels)
