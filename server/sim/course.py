"""Courses as data files: the format, its strict validation, and the catalogue.

A course is one JSON file; its name is the file name without `.json` (lower-case letters,
digits, `-` and `_`, up to 32 characters: the name a study's trials use). The built-in
courses are in `server/sim/courses/`; a lab's own go in `<data-dir>/courses/`, where a
file of the same name replaces the built-in one. Coordinates are metres in the world
frame (x forward along the course, y to the left), angles radians counter-clockwise.

    {
      "format": 1,                                    required, always 1
      "kind": "slalom",                               required: slalom | targets | building
      "title": "Slalom",                              optional (default: the name)
      "description": "Weave between the pins.",       optional
      "area": {"min": [0, 0], "max": [9.0, 3.3]},     required: the course's rectangle;
                                                      its edges are walls
      "start": {                                      required
        "zone": {"min": [0, 0], "max": [1.0, 3.3]},   the timer starts when the robot's
                                                      centre leaves it
        "pose": {"x": 0.5, "y": 1.65, "theta": 0.0}   where the robot is put, in the zone
      },
      "goal": {"min": [8.0, 0], "max": [9.0, 3.3]},   slalom, building (required); not
                                                      targets. Reached when the robot's
                                                      centre enters it
      "pin_radius": 0.05,                             optional, 0.01 to 0.5 (default 0.05)
      "pins": [[1.5, 1.65], [2.5, 1.65]],             pin centres. slalom and building:
                                                      obstacles, touching one is counted
                                                      once; targets (required, at least
                                                      one): knocked down on contact
      "walls": [[3.0, 0.0, 3.0, 2.0]],                optional ([x1, y1, x2, y2] each);
                                                      building: required
      "gates": [[5.0, 0.0, 5.0, 2.0]]                 slalom, building (required in a
                                                      building, at least one); not
                                                      targets. To be crossed by the
                                                      robot's centre in this order,
                                                      either way, before the goal counts
    }

A file is refused, with its path and the problem, when: it is not JSON, a field is
missing, unknown or of the wrong type, a number is not finite, the kind or format is
unknown; a rectangle has no area; the start zone, the goal, a pin's disc, a wall or a
gate is not inside the area; the start pose is outside the start zone, or the robot's
footprint there (the P3-AT's, server/sim/geometry.py) leaves the area or touches a wall
or a pin; the start zone and the goal overlap; a wall or gate has zero length; two pins
overlap, or a pin overlaps a wall; two walls overlap. Walls may meet at a point that is
an end of one of them (an L corner, a T-junction); they overlap when they lie on one
line and share a stretch, or cross at a point inside both (1 micrometre tolerance).
Walls may lie along the area's edges.

Reading the files is the only I/O here; parse_course() is pure.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from server.sim.geometry import (
    EPS,
    P3AT_FOOTPRINT,
    Footprint,
    Rect,
    Segment,
    box_hits_circle,
    box_hits_segment,
    point_segment_distance,
    wall_conflict,
)
from server.sim.kinematics import Pose

FORMAT = 1
KINDS = ("slalom", "targets", "building")
NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9_\-]{0,31}$")
DEFAULT_PIN_RADIUS = 0.05
PIN_RADIUS_RANGE = (0.01, 0.5)
MAX_ITEMS = 1000  # per list: the pairwise wall check stays well under a second
MAX_COORDINATE = 10_000.0  # m: lengths and areas computed from coordinates stay finite
BUILTIN_DIR = Path(__file__).with_name("courses")

_FIELDS = {"format", "kind", "title", "description", "area", "start", "goal", "pin_radius",
           "pins", "walls", "gates"}
_REQUIRED = {"format", "kind", "area", "start"}
_BY_KIND: dict[str, dict[str, set[str]]] = {
    "slalom": {"required": {"goal"}, "forbidden": set()},
    "targets": {"required": {"pins"}, "forbidden": {"goal", "gates"}},
    "building": {"required": {"goal", "walls", "gates"}, "forbidden": set()},
}


class CourseError(ValueError):
    """A course file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class Course:
    name: str
    kind: str
    title: str
    description: str
    area: Rect
    start_zone: Rect
    start_pose: tuple[float, float, float]  # x, y, theta
    goal: Rect | None
    pins: tuple[tuple[float, float], ...]
    pin_radius: float
    walls: tuple[Segment, ...]
    gates: tuple[Segment, ...]
    source: str = "builtin"  # "builtin" or "lab"

    @property
    def pins_are_targets(self) -> bool:
        """Targets are knocked down on contact; other pins stand and block."""
        return self.kind == "targets"

    def start(self) -> Pose:
        return Pose(*self.start_pose)

    def obstacles(self) -> tuple[Segment, ...]:
        """Every wall the robot meets: the course's and the area's edges."""
        return self.walls + self.area.edges()

    def to_json(self) -> dict:
        """The geometry as the API gives it: the file's fields, every one present."""
        def rect(r: Rect | None) -> dict | None:
            return None if r is None else {"min": [r.x_min, r.y_min], "max": [r.x_max, r.y_max]}

        def seg(s: Segment) -> list[float]:
            return [s.ax, s.ay, s.bx, s.by]

        x, y, theta = self.start_pose
        return {"name": self.name, "kind": self.kind, "title": self.title,
                "description": self.description, "source": self.source, "format": FORMAT,
                "area": rect(self.area),
                "start": {"zone": rect(self.start_zone), "pose": {"x": x, "y": y,
                                                                  "theta": theta}},
                "goal": rect(self.goal), "pin_radius": self.pin_radius,
                "pins": [list(p) for p in self.pins], "walls": [seg(w) for w in self.walls],
                "gates": [seg(g) for g in self.gates]}


class _Reader:
    """Typed access to the parsed JSON; every complaint names the file and the field."""

    def __init__(self, label: str) -> None:
        self.label = label

    def fail(self, where: str, problem: str) -> CourseError:
        return CourseError(f"{self.label}: {where}: {problem}" if where
                           else f"{self.label}: {problem}")

    def fields(self, value: object, where: str, required: set[str],
               known: set[str]) -> dict:
        if not isinstance(value, dict):
            raise self.fail(where, f"must be an object, got {_kind_of(value)}")
        unknown = sorted(set(value) - known)
        if unknown:
            raise self.fail(_join(where, unknown[0]),
                            f"unknown field (known: {', '.join(sorted(known))})")
        missing = sorted(required - set(value))
        if missing:
            raise self.fail(_join(where, missing[0]), "missing")
        return value

    def number(self, value: object, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(where, f"must be a number, got {_kind_of(value)}")
        # An int too large for a float (OverflowError) is no finite number either; and a
        # coordinate beyond MAX_COORDINATE would overflow what is computed from it.
        try:
            finite = math.isfinite(value)
        except OverflowError:
            finite = False
        if not finite:
            raise self.fail(where, "not a finite number")
        if abs(value) > MAX_COORDINATE:
            raise self.fail(where, f"{float(value):g} is beyond {MAX_COORDINATE:g} (metres "
                                   "and radians expected)")
        return float(value)

    def numbers(self, value: object, where: str, count: int, what: str) -> list[float]:
        if not isinstance(value, list) or len(value) != count:
            raise self.fail(where, f"must be {what}")
        return [self.number(v, f"{where}[{i}]") for i, v in enumerate(value)]

    def items(self, value: object, where: str) -> list:
        if not isinstance(value, list):
            raise self.fail(where, f"must be a list, got {_kind_of(value)}")
        if len(value) > MAX_ITEMS:
            raise self.fail(where, f"at most {MAX_ITEMS} entries, got {len(value)}")
        return value

    def text(self, value: object, where: str) -> str:
        if not isinstance(value, str):
            raise self.fail(where, f"must be a string, got {_kind_of(value)}")
        if len(value) > 5000:
            raise self.fail(where, "at most 5000 characters")
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise self.fail(where, "not Unicode text (a lone surrogate escape, \\ud800 to "
                                   "\\udfff)") from None
        return value

    def rect(self, value: object, where: str) -> Rect:
        obj = self.fields(value, where, {"min", "max"}, {"min", "max"})
        x0, y0 = self.numbers(obj["min"], f"{where}.min", 2, "[x, y]")
        x1, y1 = self.numbers(obj["max"], f"{where}.max", 2, "[x, y]")
        if not (x1 - x0 > EPS and y1 - y0 > EPS):
            raise self.fail(where, f"max {[x1, y1]} must be above min {[x0, y0]} in x and y")
        return Rect(x0, y0, x1, y1)

    def segment(self, value: object, where: str) -> Segment:
        segment = Segment(*self.numbers(value, where, 4, "[x1, y1, x2, y2]"))
        if segment.length <= EPS:
            raise self.fail(where, "has zero length")
        return segment


def _kind_of(value: object) -> str:
    if value is None:
        return "null"
    return {bool: "a boolean", int: "a number", float: "a number", str: "a string",
            list: "a list", dict: "an object"}.get(type(value), type(value).__name__)


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _fmt_rect(r: Rect) -> str:
    return f"[{r.x_min:g}, {r.y_min:g}]..[{r.x_max:g}, {r.y_max:g}]"


def parse_course(data: object, name: str, label: str | None = None, source: str = "builtin",
                 footprint: Footprint = P3AT_FOOTPRINT) -> Course:
    """A course from its parsed JSON; raises CourseError naming `label` (the file)."""
    r = _Reader(label or name)
    if not NAME_PATTERN.match(name):
        raise r.fail("", f"course name {name!r} (the file name) must be lower-case letters, "
                         "digits, - and _, up to 32 characters")
    top = r.fields(data, "", _REQUIRED, _FIELDS)
    if top["format"] != FORMAT or isinstance(top["format"], bool):
        raise r.fail("format", f"must be {FORMAT}, got {top['format']!r}")
    kind = top["kind"]
    if kind not in KINDS:
        raise r.fail("kind", f"unknown kind {kind!r} (known: {', '.join(KINDS)})")
    rules = _BY_KIND[kind]
    for key in sorted(rules["required"]):
        if key not in top:
            raise r.fail(key, f"missing (a {kind} course needs it)")
    for key in sorted(rules["forbidden"]):
        if key in top:
            raise r.fail(key, f"not used by a {kind} course: remove it")

    title = r.text(top.get("title", name), "title")
    description = r.text(top.get("description", ""), "description")
    area = r.rect(top["area"], "area")
    start = r.fields(top["start"], "start", {"zone", "pose"}, {"zone", "pose"})
    zone = r.rect(start["zone"], "start.zone")
    pose_obj = r.fields(start["pose"], "start.pose", {"x", "y", "theta"}, {"x", "y", "theta"})
    px, py, ptheta = (r.number(pose_obj[k], f"start.pose.{k}") for k in ("x", "y", "theta"))
    pose = (px, py, ptheta)
    if not -2 * math.pi <= pose[2] <= 2 * math.pi:
        raise r.fail("start.pose.theta", f"{pose[2]:g} is beyond 2 pi: radians expected "
                                         f"({pose[2]:g} degrees is "
                                         f"{math.radians(pose[2]):.4g} rad)")
    goal = r.rect(top["goal"], "goal") if "goal" in top else None
    pin_radius = r.number(top.get("pin_radius", DEFAULT_PIN_RADIUS), "pin_radius")
    pins = tuple(_pair(r.numbers(p, f"pins[{i}]", 2, "[x, y]"))
                 for i, p in enumerate(r.items(top.get("pins", []), "pins")))
    walls = tuple(r.segment(w, f"walls[{i}]")
                  for i, w in enumerate(r.items(top.get("walls", []), "walls")))
    gates = tuple(r.segment(g, f"gates[{i}]")
                  for i, g in enumerate(r.items(top.get("gates", []), "gates")))
    for key, values in (("pins", pins), ("walls", walls), ("gates", gates)):
        if key in rules["required"] and not values:
            raise r.fail(key, f"a {kind} course needs at least one")

    # Where things are.
    if not area.contains_rect(zone):
        raise r.fail("start.zone", f"{_fmt_rect(zone)} is not inside the area "
                                   f"{_fmt_rect(area)}")
    if goal is not None:
        if not area.contains_rect(goal):
            raise r.fail("goal", f"{_fmt_rect(goal)} is not inside the area {_fmt_rect(area)}")
        if goal.overlaps(zone):
            raise r.fail("goal", "overlaps the start zone")
        for i, gate in enumerate(gates):
            # The goal counts when it is entered; a gate passed inside it would need the
            # robot to leave and enter again, and the course could not be finished.
            if any(goal.contains(x, y, margin=-EPS) for x, y in ((gate.ax, gate.ay),
                                                                 (gate.bx, gate.by))):
                raise r.fail(f"gates[{i}]", f"an end is inside the goal {_fmt_rect(goal)}: a "
                                            "gate must be passed before the goal is entered")
    low, high = PIN_RADIUS_RANGE
    if not low <= pin_radius <= high:
        raise r.fail("pin_radius", f"must be from {low} to {high} m, got {pin_radius}")
    for i, (x, y) in enumerate(pins):
        if not area.contains(x, y, margin=pin_radius - EPS):
            raise r.fail(f"pins[{i}]", f"the pin at ({x:g}, {y:g}) is not inside the area "
                                       f"{_fmt_rect(area)}")
        for j in range(i):
            if math.hypot(x - pins[j][0], y - pins[j][1]) < 2 * pin_radius - EPS:
                raise r.fail(f"pins[{i}]", f"overlaps pins[{j}]")
    for name_, items in (("walls", walls), ("gates", gates)):
        for i, s in enumerate(items):
            for x, y in ((s.ax, s.ay), (s.bx, s.by)):
                if not area.contains(x, y, margin=-EPS):
                    raise r.fail(f"{name_}[{i}]", f"the end ({x:g}, {y:g}) is not inside the "
                                                  f"area {_fmt_rect(area)}")
    for i, s in enumerate(walls):
        for j in range(i):
            problem = wall_conflict(walls[j], s)
            if problem is not None:
                raise r.fail(f"walls[{i}]", f"walls[{j}] and walls[{i}] {problem}; walls may "
                                            "meet only at an end of one of them")
    for i, (x, y) in enumerate(pins):
        for j, s in enumerate(walls):
            if point_segment_distance(x, y, s) < pin_radius - EPS:
                raise r.fail(f"pins[{i}]", f"the pin at ({x:g}, {y:g}) overlaps walls[{j}]")

    # The robot at its start.
    x, y, theta = pose
    if not zone.contains(x, y):
        raise r.fail("start.pose", f"({x:g}, {y:g}) is not inside the start zone "
                                   f"{_fmt_rect(zone)}")
    c, sn = math.cos(theta), math.sin(theta)
    hl, hw = footprint.half_length, footprint.half_width
    for sx, sy in ((hl, hw), (hl, -hw), (-hl, hw), (-hl, -hw)):
        # Inside by more than EPS: a footprint on the edge counts as through it (the world
        # lets a robot that overlaps something at the start move out of it).
        if not area.contains(x + sx * c - sy * sn, y + sx * sn + sy * c, margin=EPS):
            raise r.fail("start.pose", f"the robot ({footprint.length} m x "
                                       f"{footprint.width} m) at ({x:g}, {y:g}) sticks out "
                                       "of the area")
    for j, wall in enumerate(walls):
        if box_hits_segment(x, y, c, sn, hl, hw, wall):
            raise r.fail("start.pose", f"the robot ({footprint.length} m x {footprint.width} "
                                       f"m) at ({x:g}, {y:g}) is inside walls[{j}]")
    for j, (px, py) in enumerate(pins):
        if box_hits_circle(x, y, c, sn, hl, hw, px, py, pin_radius):
            raise r.fail("start.pose", f"the robot at ({x:g}, {y:g}) touches pins[{j}]")

    return Course(name=name, kind=kind, title=title, description=description, area=area,
                  start_zone=zone, start_pose=pose, goal=goal, pins=pins,
                  pin_radius=pin_radius, walls=walls, gates=gates, source=source)


def _pair(values: list[float]) -> tuple[float, float]:
    x, y = values
    return x, y


class _NotFinite(Exception):
    pass


def _reject_constant(token: str) -> float:
    raise _NotFinite(token)


def _no_duplicates(pairs: list[tuple[str, object]]) -> dict:
    out: dict = {}
    for key, value in pairs:
        if key in out:
            raise _Duplicate(key)
        out[key] = value
    return out


class _Duplicate(Exception):
    pass


def load_course_file(path: Path, source: str = "lab") -> Course:
    label = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise CourseError(f"{label}: cannot be read: {exc}") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant,
                          object_pairs_hook=_no_duplicates)
    except _NotFinite as exc:
        raise CourseError(f"{label}: {exc} is not a finite number") from None
    except _Duplicate as exc:
        raise CourseError(f"{label}: field {exc} appears twice in one object") from None
    except json.JSONDecodeError as exc:
        raise CourseError(f"{label}: not valid JSON: line {exc.lineno} column {exc.colno}: "
                          f"{exc.msg}") from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise CourseError(f"{label}: not valid JSON: {exc}") from None
    except RecursionError:
        raise CourseError(f"{label}: not valid JSON: nested too deeply") from None
    return parse_course(data, path.stem, label, source)


def course_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.glob("*.json") if p.is_file()) if folder.is_dir() else []


def load_courses(data_dir: Path | None = None) -> dict[str, Course]:
    """The built-in courses, then the lab's (`<data_dir>/courses/*.json`), which add to
    them or replace one of the same name; by name, sorted."""
    found = {p.stem: load_course_file(p, "builtin") for p in course_files(BUILTIN_DIR)}
    if data_dir is not None:
        found.update({p.stem: load_course_file(p, "lab")
                      for p in course_files(data_dir / "courses")})
    return dict(sorted(found.items()))
