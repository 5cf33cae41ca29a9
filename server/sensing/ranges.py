"""The physical range of a watch's motion sensors: no real sample exceeds it, so a value
beyond it (in a live batch or in an imported recording) is an error, never a motion."""

from __future__ import annotations

from server.sensing.attitude import STANDARD_GRAVITY

MAX_ACCEL = 16 * STANDARD_GRAVITY  # m/s^2: beyond any watch accelerometer's range
MAX_RATE = 35.0  # rad/s: about 2000 deg/s, a gyroscope's widest range
