"""The simulated robot's world on a course: walls and pins stop it, target pins fall,
gates and zones are noticed, and every such moment is kept as an event with its time.

Pure and synchronous: step(pose, v, omega, dt) moves the robot by exact arcs
(server/sim/kinematics.py) and returns where it ends up. Collisions: the step is split so
that no point of the footprint travels more than MAX_TRAVEL (1 cm) per sub-step, and
each sub-step's end pose is tested exactly against every wall (segments, the area's
edges among them) and standing pin. A sub-step that would touch one is cut back by
bisection to the last free pose (within micrometres of contact) and the robot stops
there for the rest of the step: no sliding. A zero-thickness wall can therefore never be
crossed, whatever the speed or dt, and the robot always ends outside every wall. What is
already overlapped at the start of a sub-step (a course switched under a robot that was
not moved) does not block, so a robot never gets stuck inside a wall.

Pins are discs of the course's pin_radius. Slalom and building pins stand: they block
like walls and the first contact with each counts it as touched (once). Target pins
fall at the first contact: the target is visited and the pin no longer blocks. Zones
and gates concern the robot's centre: it leaves the start zone, enters the goal, and
crosses gates (either way); a gate counts only when it is the next one in order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from server.sim.course import Course
from server.sim.geometry import (
    P3AT_FOOTPRINT,
    Footprint,
    box_hits_circle,
    box_hits_segment,
    crosses,
)
from server.sim.kinematics import Pose, integrate_pose

MAX_TRAVEL = 0.01  # m: the farthest any point of the footprint moves in one sub-step
BISECTIONS = 12  # cuts a blocked sub-step to within MAX_TRAVEL / 4096 of contact
MAX_EVENTS = 10_000

# Event kinds.
LEFT_START = "left_start"
REACHED_GOAL = "reached_goal"
PIN_TOUCHED = "pin_touched"
PIN_KNOCKED = "pin_knocked"
GATE_PASSED = "gate_passed"
GATE_OUT_OF_ORDER = "gate_out_of_order"


@dataclass(frozen=True)
class Event:
    t: float  # s of world time since the course was reset
    kind: str
    index: int | None = None  # the pin or gate

    def to_json(self) -> dict:
        out: dict = {"t": round(self.t, 4), "kind": self.kind}
        if self.index is not None:
            out["index"] = self.index
        return out


class World:
    def __init__(self, course: Course, footprint: Footprint = P3AT_FOOTPRINT) -> None:
        self.course = course
        self.footprint = footprint
        self._walls = course.obstacles()
        # Bounding boxes: a wall farther than the footprint's reach is not tested.
        self._wall_boxes = [(min(w.ax, w.bx), max(w.ax, w.bx), min(w.ay, w.by),
                             max(w.ay, w.by)) for w in self._walls]
        self.t = 0.0
        self.events: list[Event] = []
        self.touched: set[int] = set()
        self.knocked: set[int] = set()
        self.next_gate = 0
        self.blocked = False  # the last step ended against something

    # State ------------------------------------------------------------------------

    def reset(self, pose: Pose) -> None:
        """Back to the beginning: pins standing, no gate passed, no events, time zero.

        A robot that is not in the start zone has left it already: the timer runs from
        now.
        """
        self.t = 0.0
        self.events = []
        self.touched = set()
        self.knocked = set()
        self.next_gate = 0
        self.blocked = False
        if not self.course.start_zone.contains(pose.x, pose.y):
            self._event(LEFT_START)

    def _event(self, kind: str, index: int | None = None, t: float | None = None) -> None:
        if len(self.events) < MAX_EVENTS:
            self.events.append(Event(self.t if t is None else t, kind, index))

    # Collisions -------------------------------------------------------------------

    def _hits(self, pose: Pose) -> set[tuple[str, int]]:
        """The walls and standing pins the footprint at pose shares a point with."""
        fp = self.footprint
        hl, hw, reach = fp.half_length, fp.half_width, fp.circumradius
        x, y = pose.x, pose.y
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        hits: set[tuple[str, int]] = set()
        for i, (x0, x1, y0, y1) in enumerate(self._wall_boxes):
            if x + reach < x0 or x - reach > x1 or y + reach < y0 or y - reach > y1:
                continue
            if box_hits_segment(x, y, c, s, hl, hw, self._walls[i]):
                hits.add(("wall", i))
        if not self.course.pins_are_targets:
            r = self.course.pin_radius
            for j, (px, py) in enumerate(self.course.pins):
                if abs(px - x) <= reach + r and abs(py - y) <= reach + r and \
                        box_hits_circle(x, y, c, s, hl, hw, px, py, r):
                    hits.add(("pin", j))
        return hits

    def overlaps(self, pose: Pose) -> bool:
        """The footprint at pose touches a wall, the area's edge or a standing pin."""
        return bool(self._hits(pose))

    def _blocking(self, start: Pose, end: Pose, start_hits: set | None
                  ) -> tuple[set[tuple[str, int]], set | None]:
        """What end touches that start did not; start's hits are computed when needed."""
        hits = self._hits(end)
        if not hits:
            return hits, start_hits
        if start_hits is None:
            start_hits = self._hits(start)
        return hits - start_hits, start_hits

    # Motion -----------------------------------------------------------------------

    def step(self, pose: Pose, v: float, omega: float, dt: float) -> Pose:
        """Drive (v, omega) for dt from pose; the pose reached, stopped by what it meets."""
        if dt <= 0.0:
            return pose
        t0 = self.t
        self.blocked = False
        if v == 0.0 and omega == 0.0:
            self.t = t0 + dt
            return pose
        travel = (abs(v) + abs(omega) * self.footprint.circumradius) * dt
        n = max(1, math.ceil(travel / MAX_TRAVEL))
        h = dt / n
        for k in range(n):
            end = integrate_pose(pose, v, omega, h)
            blocking, start_hits = self._blocking(pose, end, None)
            if blocking:
                free, hit = 0.0, 1.0
                for _ in range(BISECTIONS):
                    mid = (free + hit) / 2.0
                    found = self._blocking(pose, integrate_pose(pose, v, omega, mid * h),
                                           start_hits)[0]
                    if found:
                        hit, blocking = mid, found
                    else:
                        free = mid
                end = integrate_pose(pose, v, omega, free * h) if free > 0.0 else pose
                t = t0 + (k + free) * h
                self._moved(pose, end, t)
                # What it touched first, not what the whole sub-step would have reached.
                for what, index in sorted(blocking):
                    if what == "pin" and index not in self.touched:
                        self.touched.add(index)
                        self._event(PIN_TOUCHED, index, t)
                self.blocked = True
                pose = end
                break
            self._moved(pose, end, t0 + (k + 1) * h)
            pose = end
        self.t = t0 + dt
        return pose

    def _moved(self, start: Pose, end: Pose, t: float) -> None:
        """The robot went from start to end (one sub-step) at time t: knocks, gates,
        zones."""
        course = self.course
        if course.pins_are_targets and len(self.knocked) < len(course.pins):
            fp = self.footprint
            c, s = math.cos(end.theta), math.sin(end.theta)
            for j, (px, py) in enumerate(course.pins):
                if j not in self.knocked and box_hits_circle(
                        end.x, end.y, c, s, fp.half_length, fp.half_width, px, py,
                        course.pin_radius):
                    self.knocked.add(j)
                    self._event(PIN_KNOCKED, j, t)
        for i, gate in enumerate(course.gates):
            if i < self.next_gate or not crosses(start.x, start.y, end.x, end.y, gate):
                continue
            if i == self.next_gate:
                self.next_gate += 1
                self._event(GATE_PASSED, i, t)
            else:
                self._event(GATE_OUT_OF_ORDER, i, t)
        zone = course.start_zone
        if zone.contains(start.x, start.y) and not zone.contains(end.x, end.y):
            self._event(LEFT_START, None, t)
        goal = course.goal
        if goal is not None and goal.contains(end.x, end.y) and \
                not goal.contains(start.x, start.y):
            self._event(REACHED_GOAL, None, t)
