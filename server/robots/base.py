"""The robot driver interface.

A driver is started and closed by the rig, takes body velocity commands (v in m/s,
omega in rad/s, stamped with the server's monotonic time), stops on request and
reports the robot's pose and its connection status. Every command carries a stamp; a
driver never acts on one older than its command timeout (a command queued behind a
stall must not drive the robot later). Drivers must also stop the robot by themselves
when commands stop arriving (watchdog), whatever the rig does.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass

from server.sim.kinematics import Pose


@dataclass(frozen=True)
class DriverStatus:
    kind: str
    status: str  # "connecting" | "connected" | "disconnected" | "error"
    detail: str = ""
    # Server monotonic time (s) at which the robot last came to a stop, where known:
    # lets a console (and the tests) tell how long stopping took.
    stopped_at: float | None = None

    def to_json(self) -> dict:
        out: dict = {"kind": self.kind, "status": self.status}
        if self.detail:
            out["detail"] = self.detail
        if self.stopped_at is not None:
            out["stopped_at"] = round(self.stopped_at, 4)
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
