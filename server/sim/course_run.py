"""A course set up on a rig: the course, and on a simulated rig the world that applies it
(walls, pins, gates) and scores it automatically. On a real robot there is no world: the
course is there to be drawn and the trial is scored by hand.

On a real robot the course frame is zeroed where the experimenter confirmed the robot
stands at the start (`zero_frame`): odometry from there on maps onto the course's start
pose (`course_pose`).

When its trial stops, the course's timer stops too (`stop_timer`): the score is then
read at that moment, whatever the world does after.

Pure: the rig's state and the API read `summary()` and `detail()`; the shell
(server/study/auto_scoring.py) installs, resets and reads it.
"""

from __future__ import annotations

import math
import time

from server.sim.course import Course
from server.sim.kinematics import Pose
from server.sim.scoring import Score, score
from server.sim.world import World

MAX_EVENTS_SHOWN = 200


class CourseRun:
    def __init__(self, course: Course, world: World | None) -> None:
        self.course = course
        self.world = world
        self.stopped_at: float | None = None  # world time the timer was stopped
        self.frame_origin: Pose | None = None  # odometry at the confirmed start
        self.frame_zeroed_at: float | None = None  # epoch s

    @property
    def automatic(self) -> bool:
        return self.world is not None

    def reset(self, pose: Pose) -> None:
        self.stopped_at = None
        if self.world is not None:
            self.world.reset(pose)

    def stop_timer(self) -> Score | None:
        """The trial ended: the score stays as it is now (None without a world)."""
        world = self.world
        if world is None:
            return None
        if self.stopped_at is None:
            self.stopped_at = world.t
        return self.score()

    def resume_timer(self) -> None:
        """The trial did not stop after all: the timer runs on from the world's time."""
        self.stopped_at = None

    def score(self) -> Score | None:
        world = self.world
        if world is None:
            return None
        if self.stopped_at is None:
            return score(self.course, world.events, world.t)
        # The world appends on the control thread: a slice taken once.
        events = [e for e in world.events[:] if e.t <= self.stopped_at]
        return score(self.course, events, self.stopped_at)

    def zero_frame(self, odometry: Pose) -> None:
        """The robot stands at the course's start (the experimenter says so): this
        odometry pose is the course's start pose from now on."""
        self.frame_origin = odometry
        self.frame_zeroed_at = time.time()

    def course_pose(self, odometry: Pose) -> Pose:
        """An odometry pose in the course's frame (as it is without a zeroed frame)."""
        origin = self.frame_origin
        if origin is None:
            return odometry
        start = self.course.start()
        dx, dy = odometry.x - origin.x, odometry.y - origin.y
        turn = start.theta - origin.theta
        c, s = math.cos(turn), math.sin(turn)
        return Pose(start.x + c * dx - s * dy, start.y + s * dx + c * dy,
                    math.atan2(math.sin(odometry.theta + turn),
                               math.cos(odometry.theta + turn)))

    def _frame(self) -> dict | None:
        origin = self.frame_origin
        if origin is None:
            return None
        return {"origin": {"x": round(origin.x, 4), "y": round(origin.y, 4),
                           "theta": round(origin.theta, 5)},
                "zeroed_at": self.frame_zeroed_at}

    def summary(self) -> dict:
        """The small entry of the rig's state."""
        current = self.score()
        out: dict = {"name": self.course.name, "kind": self.course.kind,
                     "scoring": "auto" if self.automatic else "manual"}
        if current is None:
            return out
        targets = self.course.pins_are_targets
        return {**out, "pins_touched": current.pins_touched,
                "targets_left": current.targets_remaining,
                "gates_passed": current.gates_passed if not targets else None,
                "timer": {"running": current.running and self.stopped_at is None,
                          "elapsed_s": round(current.elapsed_s, 3)},
                "finished": current.finished}

    def detail(self) -> dict:
        """The course's geometry and its live state."""
        fp = (self.world.footprint if self.world is not None else None)
        out: dict = {"course": self.course.to_json(),
                     "scoring": "auto" if self.automatic else "manual",
                     "robot": None if fp is None else {"length": fp.length,
                                                       "width": fp.width}}
        current = self.score()
        if current is None:
            out["state"] = None
            out["frame"] = self._frame()
            return out
        world = self.world
        assert world is not None  # a score comes from the world
        timer = {"running": current.running and self.stopped_at is None,
                 "elapsed_s": round(current.elapsed_s, 3),
                 "stopped": self.stopped_at is not None}
        out["state"] = {"t": round(world.t, 3), **current.to_json(), "timer": timer,
                        "touched_pins": sorted(world.touched),
                        "knocked_pins": sorted(world.knocked),
                        "next_gate": world.next_gate, "blocked": world.blocked,
                        "events": [e.to_json() for e in world.events[-MAX_EVENTS_SHOWN:]]}
        return out
