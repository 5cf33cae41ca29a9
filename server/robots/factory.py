"""Driver selection from the --robot option.

    sim
    p2os:<serial device or socket://host:port>[?baud=9600&max_v=0.7&max_omega=3.5
         &accel=1.0&decel=2.0&rot_accel=3.0&rot_decel=6.0]
    rosbridge:<ws:// or wss:// URL>[?cmd_vel=/cmd_vel&odom=/odom&stamped=0
         &max_v=0.7&max_omega=3.5&odom_timeout=3&ca=<certificate file>&check_name=1]

Options are query parameters in SI units (m/s, rad/s, m/s^2, rad/s^2, s); `odom=none`
turns odometry off (the speed shown is then the one commanded); `odom_timeout` is how
long after connecting odometry may take before its absence is a fault. Building a driver
opens nothing: cli.serve builds one just to check the option.
"""

from __future__ import annotations

import math
from pathlib import Path
from urllib.parse import parse_qsl, urlsplit

from server.robots.base import RobotDriver
from server.robots.p2os import P2osDriver, P2osOptions
from server.robots.rosbridge import RosbridgeDriver, RosbridgeOptions
from server.robots.sim import SimDriver

USAGE = "expected sim, p2os:<device or socket://host:port> or rosbridge:<ws:// or wss:// url>"
P2OS_FLOATS = {"max_v": "max_linear", "max_omega": "max_angular", "accel": "accel",
               "decel": "decel", "rot_accel": "rot_accel", "rot_decel": "rot_decel"}
ROSBRIDGE_FLOATS = {"max_v": "max_linear", "max_omega": "max_angular",
                    "odom_timeout": "odom_timeout"}


def _query(spec: str, query: str, known: set[str]) -> dict[str, str]:
    pairs = parse_qsl(query, keep_blank_values=True)
    options: dict[str, str] = {}
    for key, value in pairs:
        if key not in known:
            raise ValueError(f"--robot {spec}: unknown option {key!r} "
                             f"(known: {', '.join(sorted(known))})")
        if key in options:
            raise ValueError(f"--robot {spec}: option {key!r} given twice")
        options[key] = value
    return options


def _positive(spec: str, key: str, value: str) -> float:
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"--robot {spec}: {key} must be a positive number, got {value!r}")
    return number


def _flag(spec: str, key: str, value: str) -> bool:
    lowered = value.strip().lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off", ""):
        return False
    raise ValueError(f"--robot {spec}: {key} must be 1 or 0, got {value!r}")


def _topic(spec: str, key: str, value: str) -> str:
    if not value or any(c.isspace() for c in value) or not value.isprintable():
        raise ValueError(f"--robot {spec}: {key} must be a ROS topic name, got {value!r}")
    return value


def make_p2os(spec: str, target: str) -> P2osDriver:
    device, _, query = target.partition("?")
    if not device:
        raise ValueError(f"--robot {spec}: give a serial device (p2os:/dev/ttyUSB0) or "
                         "a simulator's address (p2os:socket://127.0.0.1:8101)")
    if device.lower().startswith("socket://"):
        parts = urlsplit(device)
        try:
            port = parts.port
        except ValueError:
            port = None
        if not parts.hostname or port is None:
            raise ValueError(f"--robot {spec}: expected socket://host:port")
    options = _query(spec, query, {"baud", *P2OS_FLOATS})
    values: dict = {}
    for key, value in options.items():
        if key == "baud":
            if not value.isdigit() or int(value) <= 0:
                raise ValueError(f"--robot {spec}: baud must be a positive integer")
            values["baud"] = int(value)
        else:
            values[P2OS_FLOATS[key]] = _positive(spec, key, value)
    return P2osDriver(device, P2osOptions(**values))


def make_rosbridge(spec: str, target: str) -> RosbridgeDriver:
    url, _, query = target.partition("?")
    parts = urlsplit(url)
    if parts.scheme.lower() not in ("ws", "wss") or not parts.hostname:
        raise ValueError(f"--robot {spec}: expected rosbridge:ws://host:9090 "
                         "(or wss://)")
    try:
        parts.port  # noqa: B018 (raises on a malformed port)
    except ValueError as exc:
        raise ValueError(f"--robot {spec}: {exc}") from None
    options = _query(spec, query, {"cmd_vel", "odom", "stamped", "ca", "check_name",
                                   *ROSBRIDGE_FLOATS})
    values: dict = {}
    for key, value in options.items():
        if key == "cmd_vel":
            values["cmd_vel"] = _topic(spec, key, value)
        elif key == "odom":
            values["odom"] = None if value.lower() in ("", "none") else _topic(spec, key,
                                                                                 value)
        elif key in ("stamped", "check_name"):
            values[key] = _flag(spec, key, value)
        elif key == "ca":
            if not Path(value).is_file():
                raise ValueError(f"--robot {spec}: ca: no such file {value!r}")
            values["ca"] = value
        else:
            values[ROSBRIDGE_FLOATS[key]] = _positive(spec, key, value)
    if "odom_timeout" in values and values.get("odom", "/odom") is None:
        raise ValueError(f"--robot {spec}: odom_timeout needs odometry (odom=none turns "
                         "it off)")
    if values.get("check_name") is False and "ca" not in values:
        raise ValueError(f"--robot {spec}: check_name=0 needs ca=<the certificate to trust>")
    return RosbridgeDriver(url, RosbridgeOptions(**values))


def make_driver(spec: str) -> RobotDriver:
    kind, _, target = spec.partition(":")
    if kind == "sim" and not target:
        return SimDriver()
    if kind == "p2os":
        return make_p2os(spec, target)
    if kind == "rosbridge":
        return make_rosbridge(spec, target)
    raise ValueError(f"--robot {spec!r}: {USAGE}")
