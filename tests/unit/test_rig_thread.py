"""The rig's control loop runs on a thread of its own (server/control/control_thread.py):
a web event loop that is held up (a large response encoded, an import, a flood) only
stops the input, and the dead man, on the control thread's clock, still stops the robot.

The robot here is a driver double that notes each command with the thread and the time
it came in; the rig, its controller, its loop and its thread are the real ones."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from server.control.rig import Rig
from server.robots.base import DriverStatus, RobotDriver
from server.sim.kinematics import Pose


class NotingDriver(RobotDriver):
    """Every send and stop, with when (monotonic) and on which thread."""

    kind = "noting"

    def __init__(self) -> None:
        super().__init__(command_timeout=0.5)
        self.calls: list[tuple[str, float, float, str]] = []  # (what, v, t, thread)
        self._v = 0.0
        self.started_on: str | None = None

    @property
    def max_linear(self) -> float:
        return 0.7

    @property
    def max_angular(self) -> float:
        return 3.5

    async def start(self) -> None:
        self.started_on = threading.current_thread().name

    async def close(self) -> None:
        await self.stop()

    async def _send(self, v: float, omega: float) -> None:
        self._v = v
        self.calls.append(("send", v, time.monotonic(), threading.current_thread().name))

    async def stop(self) -> None:
        self._v = 0.0
        self.calls.append(("stop", 0.0, time.monotonic(), threading.current_thread().name))

    @property
    def pose(self) -> Pose:
        return Pose()

    @property
    def velocity(self) -> tuple[float, float]:
        return self._v, 0.0

    @property
    def status(self) -> DriverStatus:
        return DriverStatus(self.kind, "connected")


def run(coroutine):  # noqa: ANN001, ANN201
    return asyncio.run(asyncio.wait_for(coroutine, timeout=60.0))


async def drive_by_remote(rig: Rig, owner: object, seconds: float) -> None:
    """The remote's button held with the stick centred (arming), then full forward."""
    await rig.claim_remote(owner)
    rig.handle_remote(owner, 0.0, 0.0, True)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rig.handle_remote(owner, 1.0, 0.0, True)
        await asyncio.sleep(0.02)


def test_the_dead_man_stops_the_robot_while_the_web_loop_is_held_up():
    driver = NotingDriver()

    async def scenario() -> tuple[float, float]:
        rig = Rig("sim", driver)
        await rig.start()
        try:
            owner = object()
            await drive_by_remote(rig, owner, 0.6)
            assert driver.velocity[0] > 0.1, driver.calls[-5:]  # it was driving
            last_input = time.monotonic()
            time.sleep(2.0)  # the web loop is stuck: no input, no task runs on it
            held_until = time.monotonic()
            return last_input, held_until
        finally:
            await rig.close()

    last_input, held_until = run(scenario())
    assert driver.started_on == "rig-sim"  # the driver lives on the rig's own thread
    stops = [t for what, v, t, thread in driver.calls
             if what == "stop" and last_input < t < held_until and thread == "rig-sim"]
    # Stopped while the web loop could do nothing, by the control thread.
    assert stops, driver.calls[-10:]
    moving_after = [t for what, v, t, _ in driver.calls
                    if what == "send" and v != 0.0 and t > stops[0]]
    assert not moving_after  # and nothing started it again


def test_requests_from_the_web_side_reach_the_driver_on_its_thread():
    driver = NotingDriver()

    async def scenario() -> None:
        rig = Rig("sim", driver)
        await rig.start()
        try:
            await rig.set_estop(True)
        finally:
            await rig.close()

    run(scenario())
    estop = [call for call in driver.calls if call[0] == "stop"]
    assert estop and all(thread == "rig-sim" for *_, thread in estop)


def test_a_rig_that_is_never_started_runs_everything_on_its_caller():
    """Unit tests and tools build a Rig without its thread: calls still work."""
    driver = NotingDriver()

    async def scenario() -> None:
        rig = Rig("sim", driver)
        await rig.set_estop(True)
        state = rig.state()
        assert state["estop"] is True

    run(scenario())
    assert [what for what, *_ in driver.calls] == ["stop"]
    assert driver.calls[0][3] == threading.current_thread().name


@pytest.mark.parametrize("blocked_s", [0.0, 1.0])
def test_consoles_hear_the_state_from_the_control_thread(blocked_s: float):
    """State published by the control loop reaches a console's queue on the web loop,
    also after the web loop was held up."""
    driver = NotingDriver()

    async def scenario() -> list[dict]:
        rig = Rig("sim", driver)
        await rig.start()
        queue = rig.subscribe()
        try:
            time.sleep(blocked_s)
            owner = object()
            await drive_by_remote(rig, owner, 0.3)
            got = []
            while len(got) < 3:
                got.append(await asyncio.wait_for(queue.get(), 10.0))
            return got
        finally:
            rig.unsubscribe(queue)
            await rig.close()

    messages = run(scenario())
    assert all(message["type"] == "state" for message in messages)
    assert any(message["input"] == "remote" for message in messages)


class FaultingDriver(NotingDriver):
    """Connected until told otherwise; then a fault, with its reason."""

    fault: str | None = None

    @property
    def status(self) -> DriverStatus:
        if self.fault is None:
            return DriverStatus(self.kind, "connected")
        return DriverStatus(self.kind, "fault", self.fault)


def test_why_the_robot_cannot_be_driven_is_told_as_of_now_not_of_the_last_tick():
    """The mode switch and a trial's start refuse a robot that cannot be driven with the
    driver's reason; a fault that came after the last control tick is the one named (the
    last tick's reason still said the robot was fine, or named an older state)."""
    driver = FaultingDriver()

    async def scenario() -> tuple[str | None, str | None]:
        rig = Rig("sim", driver)
        await rig._tick(time.monotonic(), 0.02)  # the last tick: connected
        driver.fault = "no odometry on /odom after 1 s: check the topic and its type"
        return rig.robot_reason, rig.drive_refusal()

    last_tick, now = run(scenario())
    assert last_tick is None
    assert now == "robot fault: no odometry on /odom after 1 s: check the topic and its type"
