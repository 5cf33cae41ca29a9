"""Driver selection from the --robot option: `sim` for now; `p2os:<device or
socket://host:port>` and `rosbridge:<ws url>` come with the robots issue."""

from __future__ import annotations

from server.robots.base import RobotDriver
from server.robots.sim import SimDriver


def make_driver(spec: str) -> RobotDriver:
    kind, _, target = spec.partition(":")
    if kind == "sim" and not target:
        return SimDriver()
    if kind in ("p2os", "rosbridge"):
        raise ValueError(f"--robot {spec}: the {kind} driver is not available yet; "
                         "use --robot sim")
    raise ValueError(f"--robot {spec!r}: expected sim, p2os:<device> or rosbridge:<ws url>")
