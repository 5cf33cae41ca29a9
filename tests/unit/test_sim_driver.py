"""The simulated Pioneer (server/robots/sim.py). Each test runs its own event loop with
asyncio.run; durations are generous and the driver's motion is compared with its own
clock, never with a wall-clock budget."""

import asyncio
import math
import time

import pytest

from server.robots import sim as sim_module
from server.robots.sim import SimDriver
from server.sim.kinematics import P3AT, Pose, limit_to_wheels, wheel_speeds


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, timeout=20.0))


def test_drives_forward_at_the_commanded_speed():
    async def scenario():
        driver = SimDriver(watchdog=5.0)
        await driver.start()
        try:
            assert driver.status.status == "connected"
            t_before = time.monotonic()
            assert await driver.send(0.5, 0.0) is True
            t_sent = time.monotonic()
            assert driver.commanded == (0.5, 0.0)
            await asyncio.sleep(0.15)
            # Measured from the poses reached: on open floor, what was commanded.
            assert driver.velocity == pytest.approx((0.5, 0.0), abs=1e-9)
            x1 = driver.pose.x
            await asyncio.sleep(0.15)
            x2 = driver.pose.x
            assert 0.0 < x1 <= x2  # the pose advances by itself while driving
            t_stop_before = time.monotonic()
            await driver.stop()  # integrates up to now, then stops
            t_stop_after = time.monotonic()
            pose = driver.pose
        finally:
            await driver.close()
        step = driver.step
        assert 0.5 * (t_stop_before - t_sent - step) - 1e-9 <= pose.x
        assert pose.x <= 0.5 * (t_stop_after - t_before + step) + 1e-9
        assert pose.y == pytest.approx(0.0, abs=1e-12)
        assert pose.theta == pytest.approx(0.0, abs=1e-12)

    run(scenario())


def test_turning_follows_the_kinematics():
    async def scenario():
        driver = SimDriver(watchdog=5.0)
        await driver.start()
        try:
            await driver.send(0.3, 1.0)
            await asyncio.sleep(0.3)
            await driver.stop()
            return driver.pose
        finally:
            await driver.close()

    pose = run(scenario())
    assert pose.theta > 0.2  # positive omega turns left...
    assert pose.y > 0.0  # ...and drifts to the left
    # On the circle of radius v / omega about (0, R).
    radius = 0.3 / 1.0
    assert math.hypot(pose.x, pose.y - radius) == pytest.approx(radius, abs=1e-9)


@pytest.mark.parametrize("v, omega", [(2.0, 0.0), (-1.5, 0.0), (0.6, 3.0), (0.0, 10.0)])
def test_commands_beyond_the_limits_are_clamped_keeping_curvature(v, omega):
    async def scenario():
        driver = SimDriver(watchdog=5.0)
        await driver.start()
        try:
            assert await driver.send(v, omega) is True
            return driver.commanded
        finally:
            await driver.close()

    lv, lw = run(scenario())
    assert (lv, lw) == pytest.approx(limit_to_wheels(v, omega, P3AT))
    right, left = wheel_speeds(lv, lw, P3AT)
    assert max(abs(right), abs(left)) == pytest.approx(0.7)
    if v:
        assert lw / lv == pytest.approx(omega / v)


def test_limits_are_the_p3at_ones():
    driver = SimDriver()
    assert driver.max_linear == pytest.approx(0.7)
    assert driver.max_angular == pytest.approx(2 * 0.7 / 0.4)


def test_a_stale_command_is_refused():
    async def scenario():
        driver = SimDriver(watchdog=5.0, command_timeout=0.5)
        await driver.start()
        try:
            accepted = await driver.send(0.5, 0.0, stamp=time.monotonic() - 1.0)
            await asyncio.sleep(0.1)
            return accepted, driver.velocity, driver.pose
        finally:
            await driver.close()

    accepted, velocity, pose = run(scenario())
    assert accepted is False
    assert velocity == (0.0, 0.0)
    assert (pose.x, pose.y, pose.theta) == (0.0, 0.0, 0.0)


def test_a_fresh_stamped_command_is_accepted():
    async def scenario():
        driver = SimDriver(watchdog=5.0)
        await driver.start()
        try:
            return await driver.send(0.2, 0.0, stamp=time.monotonic()), driver.commanded
        finally:
            await driver.close()

    assert run(scenario()) == (True, (0.2, 0.0))


def test_watchdog_stops_the_robot_when_commands_stop():
    async def scenario():
        driver = SimDriver(watchdog=0.2)
        await driver.start()
        try:
            sent = time.monotonic()  # before: the driver stamps the command inside send
            await driver.send(0.4, 0.5)
            await asyncio.sleep(0.5)
            velocity = driver.velocity
            stopped_at = driver.stopped_at
            x = driver.pose.x
            await asyncio.sleep(0.1)
            return velocity, stopped_at, sent, x, driver.pose.x
        finally:
            await driver.close()

    velocity, stopped_at, sent, x_then, x_later = run(scenario())
    assert velocity == (0.0, 0.0)
    assert stopped_at is not None and stopped_at - sent >= 0.2
    assert x_later == x_then  # no longer moving


def test_watchdog_does_not_trip_while_commands_keep_coming():
    async def scenario():
        driver = SimDriver(watchdog=0.4)
        await driver.start()
        try:
            for _ in range(30):
                await driver.send(0.3, 0.0)
                await asyncio.sleep(0.02)
            return driver.velocity
        finally:
            await driver.close()

    assert run(scenario()) == pytest.approx((0.3, 0.0), abs=1e-9)


def test_stop_zeroes_at_once():
    async def scenario():
        driver = SimDriver(watchdog=5.0)
        await driver.start()
        try:
            await driver.send(0.5, 1.0)
            await asyncio.sleep(0.05)
            await driver.stop()
            velocity = driver.velocity
            pose = driver.pose
            await asyncio.sleep(0.1)
            return velocity, pose, driver.pose
        finally:
            await driver.close()

    velocity, at_stop, later = run(scenario())
    assert velocity == (0.0, 0.0)
    assert (later.x, later.y, later.theta) == pytest.approx((at_stop.x, at_stop.y,
                                                             at_stop.theta), abs=1e-12)
    assert at_stop.x > 0.0


def test_close_stops_the_robot():
    async def scenario():
        driver = SimDriver(watchdog=5.0)
        await driver.start()
        await driver.send(0.5, 0.0)
        await driver.close()
        return driver

    driver = run(scenario())
    assert driver.velocity == (0.0, 0.0)
    assert driver.status.status == "disconnected"
    assert driver.stopped_at is not None


def test_reset_pose():
    driver = SimDriver()
    driver.reset_pose(Pose(1.0, 2.0, 0.5))
    assert (driver.pose.x, driver.pose.y, driver.pose.theta) == (1.0, 2.0, 0.5)
    driver.reset_pose()
    assert (driver.pose.x, driver.pose.y, driver.pose.theta) == (0.0, 0.0, 0.0)


def test_a_driver_never_started_stops_without_replaying_the_time_since_boot(monkeypatch):
    """close() of a rig whose start failed stops its driver; that must be immediate, not
    an integration of every 10 ms step since the machine booted (time.monotonic())."""
    steps = []
    real = sim_module.integrate_pose

    def counting(pose, v, omega, dt):
        steps.append(dt)
        return real(pose, v, omega, dt)

    monkeypatch.setattr(sim_module, "integrate_pose", counting)

    async def scenario():
        driver = SimDriver()
        await driver.stop()
        await driver.close()
        return driver

    driver = run(scenario())
    assert driver.velocity == (0.0, 0.0)
    assert len(steps) <= 10


def test_a_stalled_process_never_carries_the_robot_past_its_watchdog():
    """The whole gap since the last step is caught up at once after a stall (SIGSTOP, a
    blocked loop): it is driven at the last command only until the watchdog's deadline."""
    async def scenario():
        driver = SimDriver(watchdog=0.3)
        await driver.start()
        try:
            await driver.send(0.6, 0.0)
            time.sleep(1.5)  # the loop is held up: no step, no watchdog check meanwhile
            await driver.stop()  # catches up with the 1.5 s at once
            return driver.pose, driver.stopped_at
        finally:
            await driver.close()

    pose, stopped_at = run(scenario())
    # 0.6 m/s for at most 0.3 s and one step, not for the 1.5 s of the stall (0.9 m).
    assert pose.x <= 0.6 * (0.3 + 0.01) + 1e-9
    assert pose.x >= 0.6 * 0.3 - 0.6 * 0.02
    assert stopped_at is not None


def test_a_robot_held_by_an_obstacle_measures_no_speed():
    from server.sim.course import load_courses
    from server.sim.world import World

    course = load_courses()["slalom"]
    world = World(course)
    start = course.start()

    async def scenario():
        driver = SimDriver(watchdog=5.0, world=world)
        driver.reset_pose(start)
        await driver.start()
        try:
            # Backwards from the start pose into the area's edge behind it.
            for _ in range(150):
                await driver.send(-0.6, 0.0)
                await asyncio.sleep(0.02)
            return driver.commanded, driver.velocity, driver.pose
        finally:
            await driver.close()

    commanded, measured, pose = run(scenario())
    assert commanded[0] == pytest.approx(-0.6)
    assert measured == pytest.approx((0.0, 0.0), abs=1e-6)  # pushing, going nowhere
