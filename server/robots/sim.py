"""The simulated robot: a differential-drive Pioneer 3-AT integrated at a fixed step.

Commands are clamped through the wheel-speed limits (keeping curvature) and executed
at once; the pose is integrated exactly in fixed steps (default 10 ms), catching up with
the wall clock. Like the Pioneer's firmware it has a watchdog: with no command for
`watchdog` seconds it stops by itself, and the catching up honours it, so however long
the process was held up (a stall, SIGSTOP) the robot never moves more than `watchdog`
seconds past its last command. The velocity it reports is measured from the pose it
reached, so a robot pushing against a pin reports standing still. Given a world
(server/sim/world.py), each step goes through it: walls and pins stop the robot, and
the course notes what happens.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import threading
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
        self._world = world  # None: open floor
        self.geometry = geometry
        self.step = step
        self.watchdog = watchdog
        self._pose = Pose()
        self._v = 0.0
        self._omega = 0.0
        self._last_command = 0.0
        self._measured = (0.0, 0.0)  # (v, omega) over the last step, from the poses
        # The pose is stepped on the control thread and reset or given a world from the
        # web side (a course set up): one at a time.
        self._lock = threading.RLock()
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

    @property
    def world(self) -> World | None:
        return self._world

    @world.setter
    def world(self, world: World | None) -> None:
        with self._lock:
            self._world = world

    @property
    def commanded(self) -> tuple[float, float]:
        """(v, omega) the robot is told to drive, whether or not it gets anywhere."""
        return self._v, self._omega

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

    def _set_velocity(self, v: float, omega: float, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        moving = abs(v) > 1e-9 or abs(omega) > 1e-9
        was_moving = abs(self._v) > 1e-9 or abs(self._omega) > 1e-9
        if moving and not was_moving:
            self.moving_since = now
        elif was_moving and not moving:
            self.stopped_at = now
        self._v, self._omega = v, omega

    async def _send(self, v: float, omega: float) -> None:
        with self._lock:
            now = time.monotonic()
            self._advance(now)
            self._last_command = now
            self._set_velocity(*limit_to_wheels(v, omega, self.geometry), now)

    async def stop(self) -> None:
        with self._lock:
            now = time.monotonic()
            self._advance(now)
            self._set_velocity(0.0, 0.0, now)

    def _advance(self, now: float) -> None:
        """Step up to now, the watchdog checked before each step: a gap of any length is
        driven at the last command only until the watchdog's deadline, then stood still."""
        deadline = self._last_command + self.watchdog
        while self._sim_time + self.step <= now:
            if (self._v or self._omega) and self._sim_time + self.step > deadline:
                self._set_velocity(0.0, 0.0, max(deadline, self._sim_time))
            before = self._pose
            if self._world is None:
                self._pose = integrate_pose(before, self._v, self._omega, self.step)
            else:
                self._pose = self._world.step(before, self._v, self._omega, self.step)
            self._sim_time += self.step
            self._measured = self._measure(before, self._pose, self.step)

    @staticmethod
    def _measure(before: Pose, after: Pose, dt: float) -> tuple[float, float]:
        """Body velocities that took the robot from one pose to the next."""
        dx, dy = after.x - before.x, after.y - before.y
        heading = (before.theta + after.theta) / 2.0
        forward = dx * math.cos(heading) + dy * math.sin(heading)
        turn = math.atan2(math.sin(after.theta - before.theta),
                          math.cos(after.theta - before.theta))
        return forward / dt, turn / dt

    async def _run(self) -> None:
        while True:
            with self._lock:
                self._advance(time.monotonic())
            await asyncio.sleep(self.step)

    def reset_pose(self, pose: Pose | None = None) -> None:
        with self._lock:
            self._pose = pose or Pose()
            self._measured = (0.0, 0.0)

    @property
    def pose(self) -> Pose:
        return self._pose

    @property
    def velocity(self) -> tuple[float, float]:
        """As measured over the last step; (0, 0) as soon as the robot is told to stop."""
        if not (self._v or self._omega):
            return 0.0, 0.0
        return self._measured

    @property
    def status(self) -> DriverStatus:
        return DriverStatus(self.kind, "connected" if self._task else "disconnected",
                            stopped_at=self.stopped_at, speed_source="measured")
