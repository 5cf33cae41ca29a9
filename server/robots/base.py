"""The robot driver interface.

A driver is started and closed by the rig, takes body velocity commands (v in m/s,
omega in rad/s, stamped with the server's monotonic time), stops on request and
reports the robot's pose and its connection status. Every command carries a stamp; a
driver never acts on one older than its command timeout (a command queued behind a
stall must not drive the robot later). Drivers must also stop the robot by themselves
when commands stop arriving (watchdog), whatever the rig does.

Drivers run on the rig's event loop, so nothing here may block it: start() returns
without waiting for the robot (the status says "connecting"), and send() and stop() only
hand the newest command to the driver's own I/O. The rig watches `status`: anything but
"connected" puts it in Autonomous with a zero command.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

from server.sim.kinematics import Pose


@dataclass(frozen=True)
class DriverStatus:
    kind: str
    # "connecting" (not yet connected), "connected", "fault" (the link failed or the
    # robot reports a condition that stops it: the driver keeps retrying, the detail
    # says why) or "disconnected" (not started, or closed).
    status: str
    detail: str = ""
    # Server monotonic time (s) at which the robot last came to a stop, where known:
    # lets a console (and the tests) tell how long stopping took.
    stopped_at: float | None = None
    target: str | None = None  # what the driver connects to (device, URL)
    robot: dict | None = None  # the robot's own description, e.g. name and subclass
    battery: float | None = None  # V
    stall: dict | None = None  # {"left": bool, "right": bool}
    bumpers: dict | None = None  # {"front": [segment numbers pressed], "rear": [...]}
    motors_enabled: bool | None = None
    stop_button: bool | None = None  # the robot's own STOP button is pressed
    # The last motion command put on the wire: {"name", "v" (m/s), "omega" (rad/s),
    # "at" (monotonic s)}.
    last_command: dict | None = None
    odometry: dict | None = None  # the robot's reported pose {"x", "y", "theta"}, m, rad
    # Where the driver's velocity (the speed a console shows) comes from: "measured"
    # (the robot's own report, or a simulation's kinematics) or "commanded" (the last
    # command sent, when the robot reports no motion: say so, it may not be moving).
    speed_source: str = "measured"

    @property
    def ready(self) -> bool:
        """The robot can be driven."""
        return self.status == "connected"

    def to_json(self) -> dict:
        out: dict = {"kind": self.kind, "status": self.status}
        if self.detail:
            out["detail"] = self.detail
        if self.stopped_at is not None:
            out["stopped_at"] = round(self.stopped_at, 4)
        for key in ("target", "robot", "battery", "stall", "bumpers", "motors_enabled",
                    "stop_button", "last_command", "odometry", "speed_source"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        return out


class RobotDriver(ABC):
    kind: str = "abstract"

    def __init__(self, command_timeout: float = 0.5) -> None:
        self.command_timeout = command_timeout

    @property
    @abstractmethod
    def max_linear(self) -> float:
        """Top forward speed, m/s."""

    @property
    @abstractmethod
    def max_angular(self) -> float:
        """Top turning rate, rad/s."""

    @abstractmethod
    async def start(self) -> None: ...

    @abstractmethod
    async def close(self) -> None:
        """Stop the robot, then release the connection."""

    async def send(self, v: float, omega: float, stamp: float | None = None) -> bool:
        """Command body velocities; False (and nothing sent) if the command is stale."""
        if stamp is not None and time.monotonic() - stamp > self.command_timeout:
            return False
        await self._send(v, omega)
        return True

    @abstractmethod
    async def _send(self, v: float, omega: float) -> None: ...

    @abstractmethod
    async def stop(self) -> None:
        """Zero velocity now, overriding deceleration where the robot allows it."""

    async def emergency_stop(self) -> None:
        """The e-stop: zero now by the strongest means the robot has (default: stop)."""
        await self.stop()

    @property
    @abstractmethod
    def pose(self) -> Pose: ...

    @property
    @abstractmethod
    def velocity(self) -> tuple[float, float]:
        """(v, omega) the robot is executing, as far as the driver knows."""

    @property
    @abstractmethod
    def status(self) -> DriverStatus: ...


class LimitsFromOptions:
    """max_linear and max_angular read from the driver's options (p2os, rosbridge),
    which carry the configured limits under those names."""

    options: Any

    @property
    def max_linear(self) -> float:
        return self.options.max_linear

    @property
    def max_angular(self) -> float:
        return self.options.max_angular
