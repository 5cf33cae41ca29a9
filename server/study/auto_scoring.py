"""Courses on rigs, and the automatic scoring of trials on a simulated one.

install_course() sets a course up on a rig: on the simulated robot its world goes into
the driver (walls and pins stop the robot) and the course scores itself; on a real robot
the course is only there to be drawn and trials are scored by hand. reset_course() puts
the course back to its beginning (pins standing, no gate passed, timer off), and the
robot on its start pose when it is standing still: a moving robot is never made to jump.

AutoScorer follows a running trial on such a rig: every touched pin goes into the trial
as it happens (store.update_trial), and at the goal, or when the last target falls, the
trial is stopped with the course's travel time. course_clock() stops the course's timer
when the trial stops and reads it. Given the trial's telemetry writer
(TelemetryWriter.record_event), it also puts the course's events into the trial's
telemetry as they happen, stamped with the trial's clock, so that a replay can mark
them: {"course_event": "left_start" | "pin_touched" | "pin_knocked" | "gate_passed" |
"gate_out_of_order" | "reached_goal", "index": pin or gate (when there is one),
"world_t": s of course time}, and at the finish {"course_event": "finished",
"travel_time_s": s, "pins_touched": n}. Part of the async shell; the scoring itself is
server/sim/scoring.py.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable

from server.control.rig import Rig
from server.robots.sim import SimDriver
from server.sim.course import Course
from server.sim.course_run import CourseRun
from server.sim.world import World

log = logging.getLogger(__name__)

POLL_S = 0.05


def standing_still(rig: Rig) -> bool:
    """Not told to move: a simulated robot held by a pin measures no speed, yet would
    drive off from wherever it is put."""
    driver = rig.driver
    v, omega = driver.commanded if isinstance(driver, SimDriver) else driver.velocity
    return abs(v) < 1e-9 and abs(omega) < 1e-9


def install_course(rig: Rig, course: Course | None) -> bool:
    """Set the course up on the rig (None: no course); True if the robot was put on the
    course's start pose."""
    driver = rig.driver
    if course is None:
        if isinstance(driver, SimDriver):
            driver.world = None
        rig.course = None
        return False
    run = CourseRun(course, World(course) if isinstance(driver, SimDriver) else None)
    rig.course = run
    if isinstance(driver, SimDriver):
        driver.world = run.world
    return reset_course(rig)


def reset_course(rig: Rig) -> bool:
    """The rig's course back to its beginning; True if the robot was put on the start
    pose (only a simulated robot that stands still is)."""
    run = rig.course
    if run is None:
        return False
    driver = rig.driver
    moved = False
    if isinstance(driver, SimDriver) and standing_still(rig):
        driver.reset_pose(run.course.start())
        moved = True
    run.reset(driver.pose)
    return moved


def course_clock(run: CourseRun | None) -> float | None:
    """The course's time as the trial stops: its timer is stopped there (it would run on
    while the robot rolls or is driven after Stop); the travel time at the goal, the
    timer's reading if stopped on the way, None if the robot never left the start."""
    if run is None:
        return None
    current = run.stop_timer()
    if current is None or current.started_at is None:
        return None
    return current.elapsed_s


PinsWriter = Callable[[int], Awaitable[object]]  # pins newly touched, added to the trial's
Finisher = Callable[[float], Awaitable[object]]  # the travel time; the pins are counted
EventWriter = Callable[[dict], object]  # TelemetryWriter.record_event


class AutoScorer:
    """Writes a course's score into a running trial; ends it at the finish. Pins are added
    to the trial's count as they are touched, never written over it: the experimenter
    counts there too (a pin the simulation did not see, a touch taken back)."""

    def __init__(self, run: CourseRun, trial_id: int, write_pins: PinsWriter,
                 finish: Finisher, poll: float = POLL_S,
                 record_event: EventWriter | None = None) -> None:
        self.run = run
        self.trial_id = trial_id
        self.write_pins = write_pins
        self.finish = finish
        self.poll = poll
        self.record_event = record_event
        self._task: asyncio.Task | None = None
        self._events: list | None = None  # the world's event list last read
        self._reported = 0  # how many of its events went into the trial

    def _report_events(self) -> None:
        """The world's new events into the trial's telemetry (once each)."""
        world = self.run.world
        if self.record_event is None or world is None:
            return
        events = world.events
        if events is not self._events:  # a reset gives the world a new list
            self._events, self._reported = events, 0
        # The world appends on the control thread: take a slice once, count what it held.
        new = events[self._reported:]
        for event in new:
            entry: dict = {"course_event": event.kind, "world_t": round(event.t, 4)}
            if event.index is not None:
                entry["index"] = event.index
            try:
                self.record_event(entry)
            except Exception:  # telemetry is best effort; the scoring goes on
                log.exception("trial %s: could not record a course event", self.trial_id)
        self._reported += len(new)

    def start(self) -> None:
        self._task = asyncio.create_task(self._follow(), name=f"auto-score-{self.trial_id}")

    async def _follow(self) -> None:
        written = 0  # a trial starts with no pins
        while True:
            current = self.run.score()
            if current is None:
                return
            self._report_events()
            pins = current.pins_touched
            if pins is not None and pins > written:
                try:
                    await self.write_pins(pins - written)
                    written = pins
                except Exception:  # retried at the next poll; the trial goes on
                    log.exception("trial %s: could not save the pin count", self.trial_id)
            if current.finished:
                travel_time_s = current.travel_time_s
                assert travel_time_s is not None  # a finished score has its travel time
                if self.record_event is not None:
                    with contextlib.suppress(Exception):
                        self.record_event({"course_event": "finished",
                                           "travel_time_s": round(travel_time_s, 4),
                                           "pins_touched": pins})
                try:
                    await self.finish(travel_time_s)
                except Exception:  # e.g. the experimenter stopped it a moment before
                    log.warning("trial %s: not stopped at the finish", self.trial_id,
                                exc_info=True)
                return
            await asyncio.sleep(self.poll)

    async def stop(self) -> None:
        """Stop following (the trial ended). Safe from within the finish itself."""
        task, self._task = self._task, None
        if task is None or task is asyncio.current_task():
            return
        self._report_events()  # what happened since the last poll (server/app.py stops the
        # scorer before the writer, so these still go into the trial's last chunk)
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


def start_auto_scoring(rig: Rig, trial: dict, write_pins: PinsWriter,
                       finish: Finisher,
                       record_event: EventWriter | None = None) -> AutoScorer | None:
    """For a trial that just started on the rig: reset the course and follow it, when the
    rig scores automatically (simulated, with the trial's course set up). None otherwise:
    the trial is scored by hand. `record_event` (the trial's TelemetryWriter.record_event)
    receives the course's events for the trial's telemetry."""
    run = rig.course
    if run is None or not run.automatic:
        return None
    if trial.get("course") != run.course.name:
        log.warning("trial %s is on course %r but rig %s has %r set up: scored by hand",
                    trial.get("id"), trial.get("course"), rig.name, run.course.name)
        return None
    reset_course(rig)
    scorer = AutoScorer(run, trial["id"], write_pins, finish, record_event=record_event)
    scorer.start()
    return scorer
