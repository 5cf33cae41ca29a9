"""The safety layer: dead man, neutral-before-motion interlock, stillness for calibration.

- Dead man: no fresh sample for `timeout` (default 0.5 s, as diff_drive_controller's
  cmd_vel_timeout) means stale: the command is zero and the watch and console show it.
- Interlock: motion is allowed only once the wrist has been seen near neutral. On
  entering Teleoperated the neutral itself is captured first, when the wrist has been
  still for `settle_time` (so it is not taken in the middle of the Circle that switched
  mode); after a stale period motion resumes only once the wrist is back near neutral.
  Both judge the wrist by the tilt filter's estimate, so both wait for it to agree with
  the accelerometer's gravity (within ATTITUDE_AGREEMENT): after a gap in the stream, or
  a jolt, the estimate may not have caught up with a wrist that moved meanwhile.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

# rad (6 degrees) between the estimate and the accelerometer. Not tighter: a gyroscope
# bias b leaves the filter b * tau off gravity when still (0.05 rad at 0.1 rad/s), and a
# wrist that could never be "caught up" would never arm.
ATTITUDE_AGREEMENT = 0.1


class Arming(StrEnum):
    OFF = "off"  # not teleoperated
    SETTLING = "settling"  # waiting for the wrist to be still to capture neutral
    WAIT_NEUTRAL = "wait_neutral"  # waiting for the wrist to come back near neutral
    ARMED = "armed"  # motion allowed


@dataclass
class SafetySettings:
    # timeout's default and bounds (0.1 to 2 s) are server/settings.py's dead_man_timeout.
    timeout: float = 0.5  # s without a fresh sample before the dead man trips
    settle_time: float = 0.3  # s of stillness before neutral is captured
    still_rate: float = 0.4  # rad/s: below this the wrist counts as still


class DeadMan:
    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self.last_fresh: float | None = None

    def feed(self, sample_time: float) -> None:
        if self.last_fresh is None or sample_time > self.last_fresh:
            self.last_fresh = sample_time

    def is_fresh(self, stamp: float, now: float) -> bool:
        return now - stamp <= self.timeout

    def stale(self, now: float) -> bool:
        return self.last_fresh is None or not self.is_fresh(self.last_fresh, now)

    def reset(self) -> None:
        self.last_fresh = None


class Interlock:
    def __init__(self, settings: SafetySettings) -> None:
        self.settings = settings
        self.state = Arming.OFF
        self._still_since: float | None = None

    def engage(self) -> None:
        """Entering Teleoperated: capture neutral first."""
        self.state = Arming.SETTLING
        self._still_since = None

    def disengage(self) -> None:
        self.state = Arming.OFF
        self._still_since = None

    def on_stale(self) -> None:
        if self.state is Arming.ARMED:
            self.state = Arming.WAIT_NEUTRAL

    def settle(self, now: float, angular_rate: float) -> bool:
        """While SETTLING: True once the wrist has been still long enough (capture now)."""
        if angular_rate > self.settings.still_rate:
            self._still_since = None
            return False
        if self._still_since is None:
            self._still_since = now
        if now - self._still_since >= self.settings.settle_time:
            self.state = Arming.ARMED
            return True
        return False

    def check_neutral(self, near_neutral: bool) -> None:
        if self.state is Arming.WAIT_NEUTRAL and near_neutral:
            self.state = Arming.ARMED

    @property
    def armed(self) -> bool:
        return self.state is Arming.ARMED
