"""A course set up on a rig: the course, and on a simulated rig the world that applies it
(walls, pins, gates) and scores it automatically. On a real robot there is no world: the
course is there to be drawn and the trial is scored by hand.

Pure: the rig's state and the API read `summary()` and `detail()`; the shell
(server/study/auto_scoring.py) installs, resets and reads it.
"""

from __future__ import annotations

from server.sim.course import Course
from server.sim.kinematics import Pose
from server.sim.scoring import Score, score
from server.sim.world import World

MAX_EVENTS_SHOWN = 200


class CourseRun:
    def __init__(self, course: Course, world: World | None) -> None:
        self.course = course
        self.world = world

    @property
    def automatic(self) -> bool:
        return self.world is not None

    def reset(self, pose: Pose) -> None:
        if self.world is not None:
            self.world.reset(pose)

    def score(self) -> Score | None:
        world = self.world
        return None if world is None else score(self.course, world.events, world.t)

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
                "timer": {"running": current.running,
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
            return out
        world = self.world
        assert world is not None  # a score comes from the world
        out["state"] = {"t": round(world.t, 3), **current.to_json(),
                        "touched_pins": sorted(world.touched),
                        "knocked_pins": sorted(world.knocked),
                        "next_gate": world.next_gate, "blocked": world.blocked,
                        "events": [e.to_json() for e in world.events[-MAX_EVENTS_SHOWN:]]}
        return out
