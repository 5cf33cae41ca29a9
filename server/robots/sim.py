"""The simulated robot: a differential-drive Pioneer 3-AT integrated at a fixed step.

Commands are clamped through the wheel-speed limits (keeping curvature) and executed
at once; the pose is integrated exactly in fixed steps (default 10 ms), catching up with
the wall clock. Like the Pioneer's firmware it has a watchdog: with no command for
`watchdog` seconds it stops by itself. Given a world (server/sim/world.py), each step
goes through it: walls and pins stop the robot, and the course notes what happens.
"""

from __future__ import annotations

import asyncio
import contextlib
import time

from server.robots.base import DriverStatus, RobotDriver
from server.sim.kinematics import P3AT, DiffDriveGeometry, Pose, integrate_pose, limit_to_wheels
from server.sim.world import World


class SimDriver(RobotDriver):
    kind = "sim"

    def __init__(self, geometry: DiffDriveGeometry = P3AT, step: float = 0.01,
                 watchdog: float = 0.5, command_timeout: float = 0.5,
                 world: World | None = None) -> None:
        super().__init__(command_timeout)
        self.world = world  # None: open floor
        self.geometry = geometry
        self.step = step
        self.watchdog = watchdog
        self._pose = Pose()
        self._v = 0.0
        self._omega = 0.0
        self._last_command = 0.0
        self._task: asyncio.Task | None = None
        self._sim_time = time.monotonic()
        self.stopped_at: float | None = None  # monotonic time motion last ended
        self.moving_since: float | None = None

    @property
    def max_linear(self) -> float:
        return self.geometry.max_linear_speed

    @property
    def max_angular(self) -> float:
        return self.geometry.max_angular_speed

    async def start(self) -> None:
        self._sim_time = time.monotonic()
        self._task = asyncio.create_task(self._run(), name="sim-robot")

    async def close(self) -> None:
        await self.stop()
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    def _set_velocity(self, v: float, omega: float) -> None:
        now = time.monotonic()
        moving = abs(v) > 1e-9 or abs(omega) > 1e-9
        was_moving = abs(self._v) > 1e-9 or abs(self._omega) > 1e-9
        if moving and not was_moving:
            self.moving_since = now
        elif was_moving and not moving:
            self.stopped_at = now
        self._v, self._omega = v, omega

    async def _send(self, v: float, omega: float) -> None:
        self._advance(time.monotonic())
        self._last_command = time.monotonic()
        self._set_velocity(*limit_to_wheels(v, omega, self.geometry))

    async def stop(self) -> None:
        self._advance(time.monotonic())
        self._set_velocity(0.0, 0.0)

    def _advance(self, now: float) -> None:
        while self._sim_time + self.step <= now:
            if self.world is None:
                self._pose = integrate_pose(self._pose, self._v, self._omega, self.step)
            else:
                self._pose = self.world.step(self._pose, self._v, self._omega, self.step)
            self._sim_time += self.step

    async def _run(self) -> None:
        while True:
            now = time.monotonic()
            self._advance(now)
            moving = self._v or self._omega
            if moving and now - self._last_command > self.watchdog:
                self._set_velocity(0.0, 0.0)
            await asyncio.sleep(self.step)

    def reset_pose(self, pose: Pose | None = None) -> None:
        self._pose = pose or Pose()

    @property
    def pose(self) -> Pose:
        return self._pose

    @property
    def velocity(self) -> tuple[float, float]:
        return self._v, self._omega

    @property
    def status(self) -> DriverStatus:
        return DriverStatus(self.kind, "connected" if self._task else "disconnected",
                            stopped_at=self.stopped_at)
