"""The simulated world (server/sim/world.py): walls stop the robot without tunnelling at
any speed or turning rate, pins are touched once or knocked down, gates count in order;
and its scorer (server/sim/scoring.py) times from leaving the start zone to the goal."""

from __future__ import annotations

import math

import pytest

from server.sim.course import load_courses, parse_course
from server.sim.geometry import P3AT_FOOTPRINT, Segment, crosses
from server.sim.kinematics import Pose
from server.sim.scoring import score
from server.sim.world import (
    GATE_OUT_OF_ORDER,
    GATE_PASSED,
    LEFT_START,
    PIN_KNOCKED,
    PIN_TOUCHED,
    REACHED_GOAL,
    World,
)

HALF_LENGTH = P3AT_FOOTPRINT.half_length  # 0.254 m
STEP = 0.01


def course(kind: str = "building", **fields) -> object:
    data = {"format": 1, "kind": kind, "area": {"min": [0, 0], "max": [10, 10]},
            "start": {"zone": {"min": [0, 0], "max": [1, 1]},
                      "pose": {"x": 0.5, "y": 0.5, "theta": 0.0}}}
    if kind != "targets":
        data["goal"] = {"min": [9, 9], "max": [10, 10]}
    if kind == "building":
        data["walls"] = [[5.0, 2.0, 5.0, 8.0]]
        data["gates"] = [[9.0, 0.0, 9.0, 1.0]]
    data.update(fields)
    return parse_course(data, f"test-{kind}")


def drive(world: World, pose: Pose, v: float, omega: float, duration: float,
          step: float = STEP, check=None) -> Pose:
    """Commands held for duration, in 10 ms steps (and the remainder), as SimDriver does."""
    whole = int(duration / step + 1e-9)
    for dt in [step] * whole + ([duration - whole * step] if duration - whole * step > 1e-12
                                else []):
        before = pose
        pose = world.step(pose, v, omega, dt)
        if check is not None:
            check(before, pose)
    return pose


def events_of(world: World, kind: str) -> list:
    return [e for e in world.events if e.kind == kind]


# Walls ---------------------------------------------------------------------------------

WALL = Segment(5.0, 2.0, 5.0, 8.0)


def never_through(world: World):
    def check(before: Pose, after: Pose) -> None:
        assert not world.overlaps(after), after
        assert not crosses(before.x, before.y, after.x, after.y, WALL), (before, after)
    return check


@pytest.mark.parametrize("approach_deg", range(-75, 76, 15))
@pytest.mark.parametrize("v, omega, dt", [
    (0.7, 0.0, 0.01),  # top speed
    (0.35, 1.75, 0.01),  # turning hard: a wheel at its limit
    (0.7, -0.7, 0.01),
    (5.0, 0.0, 0.01),  # far beyond the robot: 5 cm per step
    (0.7, 0.0, 0.5),  # long steps...
    (0.7, 0.0, 3.0),  # ...one that would carry the whole robot past the wall
    (7.0, 0.0, 0.3),
])
def test_a_wall_stops_the_robot_at_any_speed_and_angle(approach_deg, v, omega, dt):
    world = World(course())
    heading = math.radians(approach_deg)
    # 1.2 m before the wall's middle, aimed at it.
    pose = Pose(5.0 - 1.2 * math.cos(heading), 5.0 - 1.2 * math.sin(heading), heading)
    world.reset(pose)
    end = drive(world, pose, v, omega, 3.0, step=dt, check=never_through(world))
    assert not world.overlaps(end)
    if omega == 0.0:
        assert world.blocked  # pressing against the wall...
        assert end.x < 5.0  # ...on its own side


@pytest.mark.parametrize("omega", [3.5, -3.5])
def test_fast_turning_beside_a_wall_neither_enters_nor_sticks(omega):
    world = World(course())
    # Side by side with the wall, 1 cm away: a spin would swing a corner into it.
    pose = Pose(5.0 - P3AT_FOOTPRINT.half_width - 0.01, 5.0, math.pi / 2)
    world.reset(pose)
    end = drive(world, pose, 0.0, omega, 2.0, check=never_through(world))
    assert world.blocked
    assert abs(end.theta - math.pi / 2) < 0.2  # it could only turn a little
    # Not stuck: driving the way its heading now leads from the wall is free.
    v = 0.5 if math.cos(end.theta) < 0.0 else -0.5
    moved = drive(world, end, v, 0.0, 1.0, check=never_through(world))
    assert math.hypot(moved.x - end.x, moved.y - end.y) == pytest.approx(0.5, abs=1e-9)
    assert moved.x < end.x
    assert not world.blocked


def test_the_area_edge_is_a_wall():
    world = World(course())
    pose = Pose(2.0, 5.0, math.pi)  # driving towards x = 0
    world.reset(pose)
    end = drive(world, pose, 0.7, 0.0, 5.0)
    assert world.blocked
    assert end.x == pytest.approx(HALF_LENGTH, abs=1e-3)
    assert end.x >= HALF_LENGTH


def test_a_robot_put_inside_a_wall_can_drive_out():
    world = World(course())
    pose = Pose(5.0, 5.0, 0.0)  # straddling the wall
    assert world.overlaps(pose)
    world.reset(pose)
    out = drive(world, pose, -0.5, 0.0, 2.0)
    assert out.x == pytest.approx(4.0, abs=1e-9)
    assert not world.overlaps(out)
    # Once out, the wall holds again.
    back = drive(world, out, 0.7, 0.0, 3.0)
    assert back.x < 5.0 - HALF_LENGTH + 1e-9 and world.blocked


def test_the_robot_stops_within_a_millimetre_of_the_wall():
    world = World(course())
    pose = Pose(3.0, 5.0, 0.0)
    world.reset(pose)
    end = drive(world, pose, 0.7, 0.0, 4.0)
    gap = 5.0 - (end.x + HALF_LENGTH)
    assert 0.0 <= gap < 1e-3


# Pins ----------------------------------------------------------------------------------

def test_a_standing_pin_blocks_and_is_counted_once():
    slalom = load_courses()["slalom"]
    world = World(slalom)
    pose = slalom.start()
    world.reset(pose)
    pose = drive(world, pose, 0.5, 0.0, 3.0)  # into the first pin, then pushing on
    first_pin_x = slalom.pins[0][0]
    assert pose.x == pytest.approx(first_pin_x - slalom.pin_radius - HALF_LENGTH, abs=1e-3)
    pose = drive(world, pose, -0.5, 0.0, 0.5)  # back off, and hit it again
    pose = drive(world, pose, 0.5, 0.0, 1.0)
    assert world.touched == {0}
    assert [e.index for e in events_of(world, PIN_TOUCHED)] == [0]
    assert score(slalom, world.events, world.t).pins_touched == 1


def test_a_target_pin_is_knocked_down_and_then_no_longer_blocks():
    targets = load_courses()["targets"]
    world = World(targets)
    px, py = targets.pins[2]
    pose = Pose(px - 1.0, py, 0.0)  # teleported in front of target 2
    world.reset(pose)
    pose = drive(world, pose, 0.5, 0.0, 3.0)
    assert world.knocked == {2}
    assert [e.index for e in events_of(world, PIN_KNOCKED)] == [2]
    assert pose.x == pytest.approx(px + 0.5, abs=1e-6)  # drove on over the fallen pin
    assert not world.blocked
    result = score(targets, world.events, world.t)
    assert result.targets_remaining == len(targets.pins) - 1
    assert result.pins_touched is None


# Gates ---------------------------------------------------------------------------------

def gated_course():
    # Gate 0 across the upper half at x = 3, gate 1 across the lower half at x = 6.
    return course("slalom", gates=[[3.0, 5.0, 3.0, 10.0], [6.0, 0.0, 6.0, 5.0]])


def test_a_gate_passed_out_of_order_does_not_count():
    c = gated_course()
    world = World(c)
    pose = Pose(2.0, 2.5, 0.0)
    world.reset(pose)
    drive(world, pose, 0.7, 0.0, 10.0 / 0.7 * 0.6)  # along y = 2.5 through gate 1 only
    assert world.next_gate == 0
    assert [e.index for e in events_of(world, GATE_OUT_OF_ORDER)] == [1]
    assert events_of(world, GATE_PASSED) == []
    drive(world, Pose(2.0, 7.5, 0.0), 0.7, 0.0, 2.0)  # through gate 0
    drive(world, Pose(5.0, 2.5, 0.0), 0.7, 0.0, 2.0)  # then gate 1: now in order
    assert [e.index for e in events_of(world, GATE_PASSED)] == [0, 1]
    assert world.next_gate == 2
    drive(world, Pose(2.0, 7.5, 0.0), 0.7, 0.0, 2.0)  # again: nothing new
    assert [e.index for e in events_of(world, GATE_PASSED)] == [0, 1]


def test_the_goal_counts_only_after_every_gate_in_order():
    c = gated_course()
    world = World(c)
    start = c.start()
    world.reset(start)
    drive(world, start, 0.5, 0.0, 2.0)  # out of the start zone
    goal_entry = Pose(9.5, 8.0, math.pi / 2)
    drive(world, goal_entry, 0.5, 0.0, 3.0)  # into the goal before any gate
    assert len(events_of(world, REACHED_GOAL)) == 1
    assert not score(c, world.events, world.t).finished
    drive(world, Pose(2.0, 7.5, 0.0), 0.7, 0.0, 2.0)
    drive(world, Pose(5.0, 2.5, 0.0), 0.7, 0.0, 2.0)
    t_in = world.t
    drive(world, goal_entry, 0.5, 0.0, 3.0)  # 1 m to the goal's edge at y = 9
    result = score(c, world.events, world.t)
    assert result.finished and result.gates_passed == 2
    left = events_of(world, LEFT_START)[0].t
    assert result.travel_time_s == pytest.approx(t_in + 2.0 - left, abs=0.011)


# The scorer's timer --------------------------------------------------------------------

def test_the_timer_starts_on_leaving_the_start_zone_and_stops_at_the_goal():
    slalom = load_courses()["slalom"]
    world = World(slalom)
    pose = slalom.start()  # x = 0.5; the zone ends at x = 1.0
    world.reset(pose)
    pose = drive(world, pose, 0.0, 1.0, 0.5)  # turning in the zone: no timer
    pose = drive(world, Pose(0.5, 1.65, 0.0), 0.0, 0.0, 0.5)
    before = score(slalom, world.events, world.t)
    assert not before.running and before.elapsed_s == 0.0 and before.started_at is None
    pose = drive(world, Pose(0.5, 0.5, 0.0), 0.5, 0.0, 2.0)  # below the pins: x 0.5 -> 1.5
    running = score(slalom, world.events, world.t)
    assert running.running and not running.finished
    assert running.started_at == pytest.approx(1.0 + 1.0, abs=0.011)
    assert running.elapsed_s == pytest.approx(1.0, abs=0.011)
    pose = drive(world, pose, 0.5, 0.0, 14.0)  # x 1.5 -> 8.5: the goal at x = 8.0
    done = score(slalom, world.events, world.t)
    assert done.finished and not done.running
    assert done.travel_time_s == pytest.approx(7.0 / 0.5, abs=0.011)
    assert done.pins_touched == 0
    # Later events do not change a finished score.
    later = score(slalom, world.events, world.t + 100.0)
    assert later.travel_time_s == done.travel_time_s


def test_a_robot_reset_outside_the_start_zone_has_its_timer_running():
    slalom = load_courses()["slalom"]
    world = World(slalom)
    world.reset(Pose(4.0, 0.6, 0.0))
    assert [e.kind for e in world.events] == [LEFT_START]
    assert score(slalom, world.events, 2.5).elapsed_s == 2.5


def test_targets_stop_the_timer_when_the_last_one_falls():
    targets = parse_course({
        "format": 1, "kind": "targets", "area": {"min": [0, 0], "max": [9, 3.3]},
        "start": {"zone": {"min": [0, 0], "max": [1, 3.3]},
                  "pose": {"x": 0.5, "y": 1.65, "theta": 0.0}},
        "pins": [[3.0, 1.65], [6.0, 1.65]]}, "two-targets")
    world = World(targets)
    pose = targets.start()
    world.reset(pose)
    drive(world, pose, 0.5, 0.0, 12.0)
    result = score(targets, world.events, world.t)
    assert result.finished and result.targets_remaining == 0
    # Left the zone at x = 1.0 (t = 1 s); the second pin falls when the front reaches it.
    second = 6.0 - targets.pin_radius - HALF_LENGTH
    assert result.travel_time_s == pytest.approx((second - 1.0) / 0.5, abs=0.011)


def test_reset_puts_the_course_back():
    slalom = load_courses()["slalom"]
    world = World(slalom)
    pose = slalom.start()
    world.reset(pose)
    drive(world, pose, 0.5, 0.0, 3.0)
    assert world.touched and world.events
    world.reset(slalom.start())
    assert world.touched == set() and world.events == [] and world.t == 0.0
    assert not score(slalom, world.events, world.t).running
