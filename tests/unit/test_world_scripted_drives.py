"""Scripted drives through the built-in courses, stepped at 10 ms without real time: a
known command sequence gives the travel time, pin count and gates worked out from the
geometry by hand. Also the simulated driver with a world: the wall holds in real time."""

from __future__ import annotations

import asyncio
import math

import pytest

from server.robots.sim import SimDriver
from server.sim.course import load_courses
from server.sim.kinematics import Pose
from server.sim.scoring import score
from server.sim.world import LEFT_START, World

V = 0.5  # m/s on the straights
OMEGA = 1.5  # rad/s turning on the spot
STEP = 0.01

# Past pin i on alternate sides (pins on y = 1.65 at x = 1.5 .. 7.5), then into the goal.
WAYPOINTS = [(1.5 + i, 1.0 if i % 2 == 0 else 2.3) for i in range(7)] + [(8.5, 1.0)]


def waypoint_commands(x: float, y: float, theta: float, waypoints=WAYPOINTS
                      ) -> list[tuple[float, float, float]]:
    """(v, omega, duration): turn on the spot towards each waypoint, drive straight to it."""
    commands = []
    for wx, wy in waypoints:
        heading = math.atan2(wy - y, wx - x)
        turn = math.atan2(math.sin(heading - theta), math.cos(heading - theta))
        commands.append((0.0, math.copysign(OMEGA, turn), abs(turn) / OMEGA))
        commands.append((V, 0.0, math.hypot(wx - x, wy - y) / V))
        x, y, theta = wx, wy, heading
    return commands


def run(world: World, pose: Pose, commands) -> Pose:
    for v, omega, duration in commands:
        whole = int(duration / STEP + 1e-9)
        for _ in range(whole):
            pose = world.step(pose, v, omega, STEP)
        if duration - whole * STEP > 1e-12:
            pose = world.step(pose, v, omega, duration - whole * STEP)
    return pose


@pytest.fixture
def slalom():
    return load_courses()["slalom"]


def test_a_clean_weave_scores_its_time_and_no_pins(slalom):
    world = World(slalom)
    start = slalom.start()
    world.reset(start)
    commands = waypoint_commands(start.x, start.y, start.theta)
    end = run(world, start, commands)
    result = score(slalom, world.events, world.t)
    # The first straight runs from (0.5, 1.65) to (1.5, 1.0); it leaves the start zone
    # (x = 1.0) half-way along. The goal's edge is 0.5 m before the last waypoint.
    first_straight = math.hypot(1.0, 0.65)
    expected = (sum(d for _, _, d in commands) - commands[0][2]
                - (first_straight / 2) / V - 0.5 / V)
    assert result.finished
    assert result.pins_touched == 0
    assert result.travel_time_s == pytest.approx(expected, abs=0.011)
    assert expected == pytest.approx(29.58, abs=0.01)  # the same sum, once by hand
    assert (end.x, end.y) == pytest.approx((8.5, 1.0), abs=1e-6)
    assert not world.blocked


def test_touching_a_pin_then_weaving_counts_it_once_and_times_from_first_leaving(slalom):
    world = World(slalom)
    start = slalom.start()
    world.reset(start)
    # Straight at the first pin: the front touches it when the centre is at
    # 1.5 - 0.05 - 0.254 = 1.196 m, after 0.696 m; the robot pushes on for the rest.
    contact_x = slalom.pins[0][0] - slalom.pin_radius - 0.254
    pushing = 2.0
    back = (contact_x - start.x) / V  # reversing that far puts it back on the start pose
    pose = run(world, start, [(V, 0.0, pushing), (-V, 0.0, back)])
    assert (pose.x, pose.y) == pytest.approx((start.x, start.y), abs=1e-4)
    commands = waypoint_commands(start.x, start.y, start.theta)
    run(world, pose, commands)
    result = score(slalom, world.events, world.t)
    assert result.pins_touched == 1
    assert result.finished
    # The timer started the first time it left the zone (x = 1.0, 1 s in) and kept going
    # while it re-entered the zone and left again.
    assert len([e for e in world.events if e.kind == LEFT_START]) == 2
    goal_at = (pushing + back + sum(d for _, _, d in commands) - 0.5 / V)
    assert result.travel_time_s == pytest.approx(goal_at - 1.0, abs=0.011)


def test_the_building_path_passes_every_gate_in_order_and_reaches_the_goal():
    building = load_courses()["building"]
    world = World(building)
    start = building.start()  # (0.75, 1.0), facing along the corridor
    world.reset(start)
    path = [(2.5, 1.4),  # to the free side of the corridor's narrowing at x = 3.5
            (9.6, 1.4),  # along the corridor, through gate 0 at x = 5
            (9.6, 4.5),  # north through the door at x 9 .. 10.2 (gate 1)
            (7.0, 4.5), (7.0, 5.6),  # round the cabinet's south-west corner
            (4.5, 5.6),  # west through the door at y 5 .. 6.2 (gate 2)
            (1.5, 6.75)]  # into the goal
    commands = waypoint_commands(start.x, start.y, start.theta, path)
    end = run(world, start, commands)
    assert not world.blocked and (end.x, end.y) == pytest.approx((1.5, 6.75), abs=1e-6)
    result = score(building, world.events, world.t)
    assert result.gates_passed == 3 and result.finished
    # The start zone ends at x = 1.5, 0.75 / 1.75 along the first straight; the goal's
    # edge x = 2.5 is a third of the way along the last one from its end.
    first, last = math.hypot(1.75, 0.4), math.hypot(3.0, 1.15)
    expected = (sum(d for _, _, d in commands) - commands[0][2]
                - (0.75 / 1.75) * first / V - last / 3 / V)
    assert result.travel_time_s == pytest.approx(expected, abs=0.011)


def test_the_sim_driver_with_a_world_stops_at_the_wall():
    """Real time, short: the driver's own 10 ms steps go through the world."""
    building = load_courses()["building"]
    world = World(building)

    async def scenario() -> Pose:
        driver = SimDriver(watchdog=5.0, world=world)
        # Facing the corridor's narrowing wall (x = 3.5, y 0 .. 0.8), 3 cm from contact.
        driver.reset_pose(Pose(3.5 - 0.254 - 0.03, 0.6, 0.0))
        await driver.start()
        try:
            await driver.send(0.7, 0.0)
            await asyncio.sleep(0.3)  # long enough to cross it ten times over
            await driver.stop()
            return driver.pose
        finally:
            await driver.close()

    pose = asyncio.run(asyncio.wait_for(scenario(), 10.0))
    assert pose.x == pytest.approx(3.5 - 0.254, abs=1e-3)
    assert pose.x <= 3.5 - 0.254
    assert not world.overlaps(pose)
