"""Plane geometry for the simulated world: rectangles, wall segments, the robot's footprint
and the exact tests the world and the course validator need (footprint against a wall or
a pin, a point path across a gate, two walls overlapping).

Plain floats, metres and radians, no I/O. Walls and gates are segments of zero thickness;
the footprint is an oriented rectangle centred on the robot's pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Geometric tolerance of the course validator: 1 micrometre.
EPS = 1e-6


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle, closed: its edges belong to it."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    @property
    def width(self) -> float:
        return self.x_max - self.x_min

    @property
    def height(self) -> float:
        return self.y_max - self.y_min

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """The point is inside, at least `margin` from the edges (a negative margin
        allows that much outside)."""
        return (self.x_min + margin <= x <= self.x_max - margin
                and self.y_min + margin <= y <= self.y_max - margin)

    def contains_rect(self, other: Rect, tolerance: float = EPS) -> bool:
        return (other.x_min >= self.x_min - tolerance and other.y_min >= self.y_min - tolerance
                and other.x_max <= self.x_max + tolerance
                and other.y_max <= self.y_max + tolerance)

    def overlaps(self, other: Rect, tolerance: float = EPS) -> bool:
        """The two share more than an edge: an intersection of positive area."""
        return (min(self.x_max, other.x_max) - max(self.x_min, other.x_min) > tolerance
                and min(self.y_max, other.y_max) - max(self.y_min, other.y_min) > tolerance)

    def edges(self) -> tuple[Segment, Segment, Segment, Segment]:
        a, b, c, d = ((self.x_min, self.y_min), (self.x_max, self.y_min),
                      (self.x_max, self.y_max), (self.x_min, self.y_max))
        return (Segment(*a, *b), Segment(*b, *c), Segment(*c, *d), Segment(*d, *a))


@dataclass(frozen=True)
class Segment:
    """From (ax, ay) to (bx, by)."""

    ax: float
    ay: float
    bx: float
    by: float

    @property
    def length(self) -> float:
        return math.hypot(self.bx - self.ax, self.by - self.ay)


@dataclass(frozen=True)
class Footprint:
    """The robot's outline: a rectangle `length` along its heading and `width` across,
    centred on the pose (the P3-AT turns about the middle of its body)."""

    length: float
    width: float

    @property
    def half_length(self) -> float:
        return self.length / 2.0

    @property
    def half_width(self) -> float:
        return self.width / 2.0

    @property
    def circumradius(self) -> float:
        """How far the farthest point (a corner) is from the centre."""
        return math.hypot(self.half_length, self.half_width)


# Pioneer 3-AT body as public robot models give it (docs/p2os.md): 0.508 m long,
# 0.497 m wide. ARIA's RobotLength of 0.626 m counts the bumpers, which give way.
P3AT_FOOTPRINT = Footprint(length=0.508, width=0.497)


def orient(ax: float, ay: float, bx: float, by: float, px: float, py: float) -> float:
    """Twice the signed area of (a, b, p): positive when p is left of a -> b."""
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


def point_segment_distance(px: float, py: float, s: Segment) -> float:
    dx, dy = s.bx - s.ax, s.by - s.ay
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return math.hypot(px - s.ax, py - s.ay)
    t = max(0.0, min(1.0, ((px - s.ax) * dx + (py - s.ay) * dy) / length2))
    return math.hypot(px - (s.ax + t * dx), py - (s.ay + t * dy))


def wall_conflict(s: Segment, t: Segment, eps: float = EPS) -> str | None:
    """Why two walls may not both be in a course, or None if they may.

    Walls may meet at a point that is an end of at least one of them: an L corner (end to
    end), a T-junction (an end on the other's side), or two walls in line meeting end to
    end. They conflict when they lie on one line and share a stretch longer than `eps`
    ("overlap"), or when they cross at a point more than `eps` inside both ("cross").
    """
    length = s.length
    ux, uy = (s.bx - s.ax) / length, (s.by - s.ay) / length
    # Signed distances of t's ends from s's line, and of s's ends from t's line.
    d_ta = (t.ax - s.ax) * -uy + (t.ay - s.ay) * ux
    d_tb = (t.bx - s.ax) * -uy + (t.by - s.ay) * ux
    if abs(d_ta) <= eps and abs(d_tb) <= eps:
        a = (t.ax - s.ax) * ux + (t.ay - s.ay) * uy
        b = (t.bx - s.ax) * ux + (t.by - s.ay) * uy
        shared = min(max(a, b), length) - max(min(a, b), 0.0)
        return f"overlap (in line, sharing {shared:.3f} m)" if shared > eps else None
    t_length = t.length
    vx, vy = (t.bx - t.ax) / t_length, (t.by - t.ay) / t_length
    d_sa = (s.ax - t.ax) * -vy + (s.ay - t.ay) * vx
    d_sb = (s.bx - t.ax) * -vy + (s.by - t.ay) * vx
    straddles_s = (d_ta > eps and d_tb < -eps) or (d_ta < -eps and d_tb > eps)
    straddles_t = (d_sa > eps and d_sb < -eps) or (d_sa < -eps and d_sb > eps)
    if straddles_s and straddles_t:
        k = d_sa / (d_sa - d_sb)
        x, y = s.ax + k * (s.bx - s.ax), s.ay + k * (s.by - s.ay)
        return f"cross at ({x:.3f}, {y:.3f})"
    return None


def box_hits_segment(x: float, y: float, cos_t: float, sin_t: float, half_length: float,
                     half_width: float, s: Segment) -> bool:
    """The footprint at (x, y) with heading (cos_t, sin_t) and the segment share a point.

    The segment is taken into the robot's frame and clipped against the box
    (Liang-Barsky): exact for a zero-thickness wall.
    """
    ax, ay = s.ax - x, s.ay - y
    bx, by = s.bx - x, s.by - y
    px, py = ax * cos_t + ay * sin_t, -ax * sin_t + ay * cos_t
    qx, qy = bx * cos_t + by * sin_t, -bx * sin_t + by * cos_t
    dx, dy = qx - px, qy - py
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, px + half_length), (dx, half_length - px),
                 (-dy, py + half_width), (dy, half_width - py)):
        if p == 0.0:
            if q < 0.0:
                return False
            continue
        r = q / p
        if p < 0.0:
            if r > t1:
                return False
            t0 = max(t0, r)
        else:
            if r < t0:
                return False
            t1 = min(t1, r)
    return True


def box_hits_circle(x: float, y: float, cos_t: float, sin_t: float, half_length: float,
                    half_width: float, cx: float, cy: float, radius: float) -> bool:
    """The footprint and the disc of `radius` about (cx, cy) share a point."""
    ax, ay = cx - x, cy - y
    px, py = ax * cos_t + ay * sin_t, -ax * sin_t + ay * cos_t
    dx = max(abs(px) - half_length, 0.0)
    dy = max(abs(py) - half_width, 0.0)
    return dx * dx + dy * dy <= radius * radius


def crosses(x0: float, y0: float, x1: float, y1: float, gate: Segment) -> bool:
    """The move (x0, y0) -> (x1, y1) crosses the gate's line within the gate.

    Leaving one side counts, arriving on the line counts; starting on the line does not,
    so a path that stops on the line and goes on crosses it once.
    """
    o0 = orient(gate.ax, gate.ay, gate.bx, gate.by, x0, y0)
    o1 = orient(gate.ax, gate.ay, gate.bx, gate.by, x1, y1)
    if not ((o0 < 0.0 <= o1) or (o0 > 0.0 >= o1)):
        return False
    oa = orient(x0, y0, x1, y1, gate.ax, gate.ay)
    ob = orient(x0, y0, x1, y1, gate.bx, gate.by)
    return (oa <= 0.0 <= ob) or (ob <= 0.0 <= oa)
