"""The rig's controller: one control tick from the latest attitude, gestures and safety.

Plain synchronous code: the rig loop feeds it attitudes, gestures, connection changes
and the experimenter's requests, and asks it for a Command once per tick. The input is
the watch, or the remote control (the study's baseline): the remote's stick goes through
the same limits, acceleration limits and dead man; it drives only while its dead-man
button is held, and only after the stick was centred when the button was pressed. A Command
says what to send: stream (v, omega) while Teleoperated; one explicit stop when motion
must end (mode change, dead man, e-stop, disconnect); nothing otherwise, so idle zeros
never block another command source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from server.control.mapping import (
    AccelerationLimiter,
    MappingSettings,
    VelocityMapping,
    stick_centred,
)
from server.control.modes import Mode, ModeMachine, Transition
from server.control.safety import (
    ATTITUDE_AGREEMENT,
    Arming,
    DeadMan,
    Interlock,
    SafetySettings,
)
from server.sensing.wrist import WristAngles, WristSettings

Vector3 = tuple[float, float, float]


class Command(NamedTuple):
    v: float
    omega: float
    send: bool  # stream this command to the driver
    stop: bool  # motion must end now: send one explicit stop, bypassing acceleration limits


@dataclass
class ControllerSettings:
    mapping: MappingSettings = field(default_factory=MappingSettings)
    safety: SafetySettings = field(default_factory=SafetySettings)
    wrist: WristSettings = field(default_factory=WristSettings)
    max_linear: float | None = None  # m/s cap below the robot's limit
    max_angular: float | None = None  # rad/s cap below the robot's limit


class Controller:
    def __init__(self, robot_max_linear: float, robot_max_angular: float,
                 settings: ControllerSettings | None = None) -> None:
        self.settings = settings or ControllerSettings()
        self.robot_max_linear = robot_max_linear
        self.robot_max_angular = robot_max_angular
        self.modes = ModeMachine()
        self.dead_man = DeadMan(self.settings.safety.timeout)
        self.interlock = Interlock(self.settings.safety)
        self.wrist = WristAngles(self.settings.wrist)
        self.limiter = AccelerationLimiter(self.settings.mapping.max_linear_accel,
                                           self.settings.mapping.max_angular_accel)
        self.mapping = self._make_mapping()
        self.up: Vector3 = (0.0, 0.0, 1.0)
        self.angular_rate = 0.0
        self.attitude_error = math.inf
        self.roll = 0.0
        self.pitch = 0.0
        self.watch_connected = False
        self.source = "watch"  # or "remote"
        self.remote_held = False
        self.remote_armed = False
        self.remote_axes = (0.0, 0.0)  # (forward, turn), -1..1
        self._stop_pending = False
        self._stale = False

    def _make_mapping(self) -> VelocityMapping:
        s = self.settings
        linear = self.robot_max_linear if s.max_linear is None else min(s.max_linear,
                                                                          self.robot_max_linear)
        angular = self.robot_max_angular if s.max_angular is None else min(
            s.max_angular, self.robot_max_angular)
        return VelocityMapping(s.mapping, linear, angular)

    def apply_settings(self, settings: ControllerSettings) -> None:
        settings.mapping.validate()
        self.settings = settings
        self.wrist.settings = settings.wrist
        self.dead_man.timeout = settings.safety.timeout
        self.interlock.settings = settings.safety
        self.limiter.max_linear_accel = settings.mapping.max_linear_accel
        self.limiter.max_angular_accel = settings.mapping.max_angular_accel
        self.mapping = self._make_mapping()

    # Inputs -------------------------------------------------------------------------

    @property
    def mode(self) -> Mode:
        return self.modes.mode

    def on_attitude(self, sample_time: float, up: Vector3, angular_rate: float,
                    attitude_error: float, now: float) -> None:
        """The latest attitude (attitude_error: rad between the estimate and the
        accelerometer's gravity, TiltFilter.error); samples older than the dead-man
        timeout are not acted on."""
        if not self.dead_man.is_fresh(sample_time, now):
            return
        self.dead_man.feed(sample_time)
        self.up = up
        self.angular_rate = angular_rate
        self.attitude_error = attitude_error

    def on_gesture(self, gesture: str, sample_time: float, now: float) -> Transition | None:
        """A recognised gesture; None when it is too old to act upon."""
        if not self.dead_man.is_fresh(sample_time, now):
            return None
        before = self.modes.mode
        transition = self.modes.on_gesture(gesture)
        self._after_mode_change(before)
        return transition

    def request_mode(self, mode: Mode) -> bool:
        before = self.modes.mode
        if mode is Mode.TELEOPERATED and not (self.watch_connected or self.source == "remote"):
            return False
        ok = self.modes.request(mode)
        self._after_mode_change(before)
        return ok

    def set_estop(self, engaged: bool) -> None:
        before = self.modes.mode
        self.modes.set_estop(engaged)
        if engaged:
            self._stop_pending = True
        self._after_mode_change(before)

    def set_remote_active(self, active: bool) -> None:
        """The remote control takes over (Teleoperated, not moving until its button is
        held with the stick centred) or gives back (Autonomous and stop)."""
        before = self.modes.mode
        self.source = "remote" if active else "watch"
        self.remote_held = self.remote_armed = False
        self.remote_axes = (0.0, 0.0)
        self.dead_man.reset()
        self._stop_pending = True
        if active:
            self.modes.request(Mode.TELEOPERATED)
        else:
            self.modes.request(Mode.AUTONOMOUS)
        self._after_mode_change(before)

    def on_remote(self, forward: float, turn: float, held: bool, sample_time: float,
                  now: float) -> None:
        """The remote's latest stick and dead-man button, stamped when received."""
        if self.source != "remote" or not self.dead_man.is_fresh(sample_time, now):
            return
        if held and not self.remote_held:
            self.remote_armed = stick_centred(forward, turn)
        elif held and not self.remote_armed and stick_centred(forward, turn):
            self.remote_armed = True
        if held:
            self.dead_man.feed(sample_time)
            self.remote_axes = (forward, turn)
        else:
            if self.remote_held:
                self._stop_pending = True  # released: stop now
            self.remote_axes = (0.0, 0.0)
            # Armed only while held: a status that said armed after the release would
            # report a press that the server has not seen yet.
            self.remote_armed = False
        self.remote_held = held

    def set_watch_connected(self, connected: bool) -> None:
        self.watch_connected = connected
        if not connected and self.source == "watch":
            before = self.modes.mode
            self.modes.request(Mode.AUTONOMOUS)
            self.dead_man.reset()
            self._stop_pending = True
            self._after_mode_change(before)

    def _after_mode_change(self, before: Mode) -> None:
        after = self.modes.mode
        if after is before:
            return
        if after is Mode.TELEOPERATED:
            self.interlock.engage()
            self.limiter.reset()
        else:
            self.interlock.disengage()
            self._stop_pending = True

    # The tick -----------------------------------------------------------------------

    @property
    def stale(self) -> bool:
        return self._stale

    def tick(self, now: float, dt: float) -> Command:
        if self.source == "remote":
            return self._drive_remote(now, dt)
        stale = self.dead_man.stale(now) and (self.watch_connected
                                              or self.modes.mode is Mode.TELEOPERATED)
        self._stale = stale
        if self.modes.mode is not Mode.TELEOPERATED:
            command = self._stop_or_idle()
        elif stale:
            self.interlock.on_stale()
            if self.interlock.state is Arming.SETTLING:
                self.interlock.engage()  # restart the stillness count
            self.limiter.reset()
            command = Command(0.0, 0.0, True, True)
        else:
            command = self._teleoperate(now, dt)
        return command

    def _drive_remote(self, now: float, dt: float) -> Command:
        self.roll = self.pitch = 0.0
        self._stale = self.remote_held and self.dead_man.stale(now)
        if self.modes.mode is not Mode.TELEOPERATED or not self.remote_held or self._stale:
            if self._stale:  # frames stopped while held: stop, and re-arm at centre
                self.remote_held = self.remote_armed = False
                self._stop_pending = True
            return self._stop_or_idle()
        self._stop_pending = False
        if not self.remote_armed:
            self.limiter.reset()
            return Command(0.0, 0.0, True, False)
        v, omega = self.mapping.remote(*self.remote_axes)
        v, omega = self.limiter.step(v, omega, dt)
        return Command(v, omega, True, False)

    def _stop_or_idle(self) -> Command:
        self.limiter.reset()
        self.roll = self.pitch = 0.0
        if self._stop_pending:
            self._stop_pending = False
            return Command(0.0, 0.0, False, True)
        return Command(0.0, 0.0, False, False)

    def _teleoperate(self, now: float, dt: float) -> Command:
        self._stop_pending = False
        settling = self.interlock.state is Arming.SETTLING
        caught_up = self.attitude_error <= ATTITUDE_AGREEMENT
        # An estimate that has not caught up is not still: no neutral taken from it.
        rate = self.angular_rate if caught_up else math.inf
        if settling and self.interlock.settle(now, rate):
            self.wrist.set_neutral(self.up)
        self.roll, self.pitch = self.wrist.relative(self.up)
        self.interlock.check_neutral(caught_up
                                     and self.mapping.near_neutral(self.roll, self.pitch))
        if not self.interlock.armed:
            self.limiter.reset()
            return Command(0.0, 0.0, True, False)
        v, omega = self.mapping(self.roll, self.pitch)
        v, omega = self.limiter.step(v, omega, dt)
        return Command(v, omega, True, False)

    def status(self) -> dict:
        return {
            "mode": str(self.modes.mode),
            "estop": self.modes.estop,
            "stale": self._stale,
            "armed": self.interlock.armed,
            "arming": str(self.interlock.state),
            "roll": self.roll,
            "pitch": self.pitch,
        }

