"""Server configuration: command-line flags, then WRISTPILOT_* environment variables,
then defaults, all as server/settings.py's table gives them. A ServerConfig checks itself
against that table, so `create_app` refuses what the CLI refuses. Degrees appear only
here, at the edge; the rest is SI."""

from __future__ import annotations

import math
import os
import re
import secrets
from dataclasses import dataclass, field, fields
from pathlib import Path

from server.control.controller import ControllerSettings
from server.control.mapping import MappingSettings
from server.control.safety import SafetySettings
from server.settings import check_values


def env(name: str, default: str | None = None) -> str | None:
    return os.environ.get(f"WRISTPILOT_{name}", default)


def env_flag(name: str) -> bool:
    """A WRISTPILOT_* switch: 1, true, yes or on (any case) turn it on."""
    return (env(name) or "").strip().lower() in {"1", "true", "yes", "on"}


RIG_NAME = re.compile(r"^[a-z0-9][a-z0-9_\-]{0,31}$")


def rig_specs(values: list[str]) -> tuple[tuple[str, str], ...]:
    """--robot values, each SPEC or NAME=SPEC, to (name, spec) pairs. Unnamed rigs are
    called sim (the simulator) or robot, then sim-2, robot-2, ... when repeated."""
    out: list[tuple[str, str]] = []
    for value in values or ["sim"]:
        name, sep, spec = value.partition("=")
        if not sep or ":" in name or "/" in name:  # no name given (a URL may hold "=")
            name, spec = "", value
        elif not RIG_NAME.match(name):
            raise ValueError(f"--robot {value}: rig name {name!r} must be lower-case "
                             "letters, digits, - or _, up to 32 characters")
        if not name:
            base = "sim" if spec == "sim" else "robot"
            name, n = base, 1
            while name in (taken for taken, _ in out):
                n += 1
                name = f"{base}-{n}"
        if name in (taken for taken, _ in out):
            raise ValueError(f"--robot {value}: rig {name!r} is named twice")
        out.append((name, spec))
    return tuple(out)


def default_data_dir() -> Path:
    return Path(env("DATA_DIR") or Path.cwd() / "data")


@dataclass
class ServerConfig:
    host: str = "0.0.0.0"
    port: int = 8443
    http: bool = False
    cert: Path | None = None
    key: Path | None = None
    # (rig name, driver spec) of every rig, e.g. (("sim", "sim"),); see rig_specs().
    robots: tuple[tuple[str, str], ...] = (("sim", "sim"),)
    course: str | None = None
    data_dir: Path = field(default_factory=default_data_dir)
    database_url: str | None = None
    admin_token: str = field(default_factory=lambda: secrets.token_urlsafe(24))
    pairing_code: str | None = None
    control_rate: float = 50.0
    max_roll_deg: float = 50.0
    max_pitch_deg: float = 50.0
    dead_band_deg: float = 6.0
    max_linear: float | None = None  # m/s; None: the robot's maximum
    max_angular: float | None = None  # rad/s; None: the robot's maximum
    max_linear_accel: float = 1.0  # m/s^2
    max_angular_accel: float = 3.0  # rad/s^2
    dead_man_timeout: float = 0.5
    pairing_ttl: float = 300.0
    cors_origins: tuple[str, ...] = ()
    header_timeout: float = 10.0  # s for a request's headers (server/serving.py)
    # Reverse proxies whose X-Forwarded-For is believed; none by default.
    trusted_proxies: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        """Raises settings.SettingError (a ValueError) naming the first bad setting."""
        check_values({f.name: getattr(self, f.name) for f in fields(self)})

    def controller_settings(self) -> ControllerSettings:
        mapping = MappingSettings(max_roll=math.radians(self.max_roll_deg),
                                  max_pitch=math.radians(self.max_pitch_deg),
                                  dead_band=math.radians(self.dead_band_deg),
                                  max_linear_accel=self.max_linear_accel,
                                  max_angular_accel=self.max_angular_accel)
        mapping.validate()
        return ControllerSettings(mapping=mapping,
                                  safety=SafetySettings(timeout=self.dead_man_timeout),
                                  max_linear=self.max_linear, max_angular=self.max_angular)
