"""A course's automatic scoring, from the world's events alone (pure).

The timer starts when the robot's centre leaves the start zone (on a targets course, at
the first knocked target if that comes first) and stops:
- slalom and building: when the centre enters the goal after every gate, in order
  (a course without gates: at the first entry);
- targets: when the last target falls.
What happens after that (a pin touched past the goal) does not count. Pins touched are
those of standing pins (slalom, building); targets remaining those still up.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from server.sim.course import Course
from server.sim.world import (
    GATE_PASSED,
    LEFT_START,
    PIN_KNOCKED,
    PIN_TOUCHED,
    REACHED_GOAL,
    Event,
)


@dataclass(frozen=True)
class Score:
    started_at: float | None  # world time (s) the timer started
    finished_at: float | None  # world time it stopped
    elapsed_s: float  # timer reading at `now`
    pins_touched: int | None  # None on a targets course
    targets_remaining: int | None  # None unless a targets course
    gates_passed: int
    gates_total: int

    @property
    def running(self) -> bool:
        return self.started_at is not None and self.finished_at is None

    @property
    def finished(self) -> bool:
        return self.finished_at is not None

    @property
    def travel_time_s(self) -> float | None:
        return self.elapsed_s if self.finished else None

    def to_json(self) -> dict:
        return {"timer": {"running": self.running, "elapsed_s": round(self.elapsed_s, 3)},
                "finished": self.finished,
                "travel_time_s": None if self.travel_time_s is None
                else round(self.travel_time_s, 3),
                "pins_touched": self.pins_touched, "targets_remaining": self.targets_remaining,
                "gates_passed": self.gates_passed, "gates_total": self.gates_total}


def score(course: Course, events: Iterable[Event], now: float) -> Score:
    """The score at world time `now` of a run that produced `events` (in time order)."""
    targets = course.pins_are_targets
    started: float | None = None
    finished: float | None = None
    touched = knocked = gates = 0
    for event in events:
        if finished is not None:
            break
        if event.kind == LEFT_START:
            if started is None:
                started = event.t
        elif event.kind == PIN_TOUCHED:
            touched += 1
        elif event.kind == PIN_KNOCKED:
            knocked += 1
            if targets:
                if started is None:
                    started = event.t
                if knocked == len(course.pins):
                    finished = event.t
        elif event.kind == GATE_PASSED:
            gates += 1
        elif event.kind == REACHED_GOAL and not targets and started is not None \
                and gates == len(course.gates):
            finished = event.t
    if started is None:
        elapsed = 0.0
    else:
        elapsed = max(0.0, (finished if finished is not None else now) - started)
    return Score(started_at=started, finished_at=finished, elapsed_s=elapsed,
                 pins_touched=None if targets else touched,
                 targets_remaining=len(course.pins) - knocked if targets else None,
                 gates_passed=gates, gates_total=len(course.gates))
