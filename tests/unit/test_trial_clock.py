"""The course's clock when a trial ends (server/sim/course_run.py, server/study/
auto_scoring.py's course_clock): the timer stops with the trial and reads the same
however the world goes on; on a real robot the course frame zeroed at the confirmed
start maps odometry onto the course's start pose. And which input an interface needs
(server/study/trial_runner.py)."""

from __future__ import annotations

import math

import pytest

from server.sim.course import load_courses
from server.sim.course_run import CourseRun
from server.sim.kinematics import Pose
from server.sim.world import World
from server.study.auto_scoring import course_clock
from server.study.trial_runner import input_of

COURSES = load_courses()


def drive(world: World, pose: Pose, seconds: float, v: float = 0.5) -> Pose:
    for _ in range(int(seconds / 0.02)):
        pose = world.step(pose, v, 0.0, 0.02)
    return pose


def test_the_course_timer_stops_with_the_trial_and_keeps_its_reading():
    course = COURSES["slalom"]
    run = CourseRun(course, World(course))
    run.reset(course.start())
    assert course_clock(run) is None  # never left the start zone: no time
    run.resume_timer()
    pose = drive(run.world, course.start(), 2.0)  # out of the start zone (x = 1.0)
    assert run.score().running
    stopped = course_clock(run)
    assert stopped is not None and stopped > 0
    drive(run.world, pose, 1.0)  # the robot rolls on after Stop
    assert run.score().elapsed_s == pytest.approx(stopped)
    summary = run.summary()
    assert summary["timer"] == {"running": False, "elapsed_s": round(stopped, 3)}
    run.reset(course.start())  # the next trial: a fresh timer
    assert run.stopped_at is None and run.score().elapsed_s == 0.0


def test_without_a_world_there_is_no_course_clock():
    assert course_clock(CourseRun(COURSES["slalom"], None)) is None
    assert course_clock(None) is None


def test_a_zeroed_frame_maps_odometry_onto_the_course_start():
    course = COURSES["building"]
    run = CourseRun(course, None)
    origin = Pose(3.0, -2.0, math.pi / 2)  # where the robot stood when confirmed
    assert run.course_pose(origin) == origin  # not zeroed yet: as it is
    run.zero_frame(origin)
    start = course.start()
    at_start = run.course_pose(origin)
    assert (at_start.x, at_start.y, at_start.theta) == pytest.approx(
        (start.x, start.y, start.theta))
    # One metre ahead of the robot in odometry is one metre along the course's heading.
    ahead = run.course_pose(Pose(3.0, -1.0, math.pi / 2))
    assert (ahead.x, ahead.y) == pytest.approx(
        (start.x + math.cos(start.theta), start.y + math.sin(start.theta)))
    assert run.detail()["frame"]["origin"] == {"x": 3.0, "y": -2.0,
                                               "theta": round(math.pi / 2, 5)}


@pytest.mark.parametrize(("interface", "needs"), [
    ("smartwatch", "watch"), ("watch", "watch"), ("Smartwatch", "watch"),
    ("remote", "remote"), ("remote-control", "remote"), ("keyboard", None)])
def test_an_interface_s_name_says_which_input_it_needs(interface, needs):
    assert input_of(interface) == needs
