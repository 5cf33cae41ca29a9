"""A course set up on a rig (server/study/auto_scoring.py, server/sim/course_run.py): on
the simulated robot the world goes into the driver and the trial is scored by itself; on
a real robot the course is only drawn and scored by hand. The AutoScorer writes pins as
they are touched and stops the trial at the finish with the course's time."""

from __future__ import annotations

import asyncio

import pytest

from server.control.rig import Rig
from server.robots.base import DriverStatus, RobotDriver
from server.robots.sim import SimDriver
from server.sim.course import load_courses
from server.sim.kinematics import Pose
from server.study.auto_scoring import (
    AutoScorer,
    install_course,
    reset_course,
    start_auto_scoring,
)

COURSES = load_courses()


class RealRobot(RobotDriver):
    """Stands in for a real robot's driver: no world to put the course in."""

    kind = "p2os"
    max_linear = 0.7
    max_angular = 3.5

    def __init__(self) -> None:
        super().__init__()
        self._pose = Pose(3.0, 2.0, 1.0)

    async def start(self) -> None: ...

    async def close(self) -> None: ...

    async def _send(self, v: float, omega: float) -> None: ...

    async def stop(self) -> None: ...

    @property
    def pose(self) -> Pose:
        return self._pose

    @property
    def velocity(self) -> tuple[float, float]:
        return 0.0, 0.0

    @property
    def status(self) -> DriverStatus:
        return DriverStatus(self.kind, "connected")


def test_on_the_sim_rig_the_course_goes_into_the_driver_and_the_robot_to_its_start():
    rig = Rig("sim", SimDriver())
    assert rig.state()["course"] is None
    assert install_course(rig, COURSES["slalom"]) is True
    assert rig.driver.world is rig.course.world
    pose = rig.driver.pose
    assert (pose.x, pose.y, pose.theta) == (0.5, 1.65, 0.0)
    summary = rig.state()["course"]
    assert summary["name"] == "slalom" and summary["scoring"] == "auto"
    assert summary["pins_touched"] == 0 and summary["timer"]["running"] is False
    assert install_course(rig, None) is False
    assert rig.driver.world is None and rig.course is None


def test_a_moving_robot_is_not_moved_and_its_timer_runs_from_the_reset():
    driver = SimDriver()
    rig = Rig("sim", driver)
    driver.reset_pose(Pose(4.0, 0.6, 0.0))
    driver._set_velocity(0.3, 0.0)  # moving: never made to jump
    assert install_course(rig, COURSES["slalom"]) is False
    assert (driver.pose.x, driver.pose.y) == (4.0, 0.6)
    assert rig.course.score().running


def test_on_a_real_robot_the_course_is_drawn_and_scored_by_hand():
    rig = Rig("robot", RealRobot())
    assert install_course(rig, COURSES["building"]) is False
    assert rig.course.world is None and not rig.course.automatic
    assert rig.state()["course"] == {"name": "building", "kind": "building",
                                     "scoring": "manual"}
    assert (rig.driver.pose.x, rig.driver.pose.y) == (3.0, 2.0)  # untouched
    detail = rig.course.detail()
    assert detail["course"]["name"] == "building" and detail["state"] is None

    async def scenario():
        return start_auto_scoring(rig, {"id": 1, "course": "building"}, write, finish)

    async def write(pins):
        raise AssertionError("no automatic pins on a real robot")

    async def finish(pins, travel):
        raise AssertionError("no automatic stop on a real robot")

    assert asyncio.run(scenario()) is None


def test_a_trial_on_another_course_is_scored_by_hand():
    rig = Rig("sim", SimDriver())
    install_course(rig, COURSES["slalom"])

    async def scenario():
        return start_auto_scoring(rig, {"id": 1, "course": "targets"}, None, None)

    assert asyncio.run(scenario()) is None


def test_the_auto_scorer_writes_pins_as_touched_and_stops_at_the_goal():
    driver = SimDriver()
    rig = Rig("sim", driver)
    slalom = COURSES["slalom"]
    install_course(rig, slalom)
    world = rig.course.world
    written: list[int] = []  # pins newly touched, as the scorer adds them to the trial
    finished: list[float] = []

    async def scenario():
        scorer = None

        async def write(pins):
            written.append(pins)

        async def finish(travel):
            finished.append(travel)
            await scorer.stop()  # as WristPilot.stop_trial does, from within

        world.step(driver.pose, 0.0, 0.0, 1.0)  # some practice before the trial...
        scorer = start_auto_scoring(rig, {"id": 7, "course": "slalom"}, write, finish)
        assert scorer is not None and scorer.trial_id == 7
        assert world.t == 0.0  # ...is forgotten when the trial starts
        pose = driver.pose
        for _ in range(300):  # 3 s at 0.5 m/s: out of the zone at 1 s, into pin 0
            pose = world.step(pose, 0.5, 0.0, 0.01)
        await asyncio.sleep(0.2)
        assert written == [1] and finished == []
        pose = Pose(7.0, 0.6, 0.0)  # past the pins, 1 m before the goal
        for _ in range(300):
            pose = world.step(pose, 0.5, 0.0, 0.01)
        await asyncio.wait_for(scorer._task, 2.0)

    asyncio.run(scenario())
    assert written == [1]  # one pin, added once: the trial's count is the store's
    assert len(finished) == 1
    assert finished[0] == pytest.approx(3.0 + 2.0 - 1.0, abs=0.011)


def test_the_auto_scorer_can_be_stopped_before_the_finish():
    rig = Rig("sim", SimDriver())
    install_course(rig, COURSES["targets"])

    async def scenario():
        async def never(*_):
            raise AssertionError("stopped: nothing more is written")

        scorer = AutoScorer(rig.course, 3, never, never, poll=0.01)
        scorer.start()
        await asyncio.sleep(0.05)
        task = scorer._task
        await scorer.stop()
        return task

    task = asyncio.run(scenario())
    assert task.cancelled()


def test_reset_without_a_course_is_harmless():
    rig = Rig("sim", SimDriver())
    assert reset_course(rig) is False
