"""Every setting of `wristpilot serve` in one table, and the checks of their values.

Each `Setting` names its command-line flag, its WRISTPILOT_* environment variable, its
default, unit, bounds and help. From this table come the CLI's flags (server/cli.py),
the self-check of `ServerConfig` (so `create_app` refuses what the CLI refuses), the
bounds of the settings API (`PUT /api/rigs/{rig}/settings`) and the README's settings
table (`python -m server.settings --markdown`). A bad value is refused everywhere with
the same message, naming the setting, its flag and variable, and the bound.

Values are given in the setting's own unit (degrees for wrist angles: only here, at the
edge); `Setting.scale` converts them to the SI units the rest of the code uses.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

Kind = Literal["float", "int", "str", "path", "switch", "list", "choice"]
DEG = math.pi / 180.0
ENV_PREFIX = "WRISTPILOT_"


class SettingError(ValueError):
    """A value a setting does not accept: str() is `name: reason`."""

    def __init__(self, setting: Setting, reason: str) -> None:
        super().__init__(f"{setting.name}: {reason}")
        self.setting = setting
        self.reason = reason


@dataclass(frozen=True)
class Setting:
    name: str  # the ServerConfig field (and the settings API's, for a rig's settings)
    flag: str | None  # None: set by the environment only
    env: str  # the variable's name after WRISTPILOT_
    kind: Kind
    default: Any  # in `unit`; None: none (or see default_text)
    help: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    above_minimum: bool = False  # the minimum itself is refused (a "more than" bound)
    scale: float = 1.0  # SI value = value * scale (degrees to radians)
    choices: tuple[str, ...] = ()
    default_text: str | None = None  # the README's default where `default` says too little
    item: Callable[[str], str] | None = None  # checks one item of a list, raising ValueError
    config: str | None = None  # the ServerConfig field when it is not `name`
    rig: bool = False  # also a per-rig setting of the settings API (SI there)

    @property
    def variable(self) -> str:
        return ENV_PREFIX + self.env

    @property
    def dest(self) -> str:
        """The argparse attribute: the flag's name, as cli.serve has always read it."""
        return (self.flag or self.env.lower()).lstrip("-").replace("-", "_")

    @property
    def field(self) -> str:
        return self.config or self.name

    @property
    def numeric(self) -> bool:
        return self.kind in ("float", "int")

    @property
    def where(self) -> str:
        return f"{self.flag}, {self.variable}" if self.flag else self.variable

    def bounds_text(self) -> str:
        """'between 0.1 and 2 s', 'more than 0 m/s', ...; '' when unbounded."""
        unit = f" {self.unit}" if self.unit else ""
        low, high = self.minimum, self.maximum
        if low is not None and high is not None and not self.above_minimum:
            return f"between {low:g} and {high:g}{unit}"
        parts = []
        if low is not None:
            parts.append(f"{'more than' if self.above_minimum else 'at least'} {low:g}")
        if high is not None:
            parts.append(f"at most {high:g}")
        return " and ".join(parts) + unit if parts else ""

    def _refuse(self, value: object) -> SettingError:
        shown = f"{value:g}" if isinstance(value, float | int) else repr(value)
        unit = f" {self.unit}" if self.unit and isinstance(value, float | int) and \
            math.isfinite(value) else ""
        need = " ".join(filter(None, ("a whole number" if self.kind == "int" else "",
                                      self.bounds_text()))) or "a number"
        return SettingError(self, f"must be {need} ({self.where}); got {shown}{unit}")

    def check(self, value: Any) -> Any:
        """value (in `unit`) if this setting takes it; SettingError otherwise."""
        return self._check(value, 1.0)

    def check_si(self, value: Any) -> Any:
        """As check(), for a value in SI units (the settings API's); compared with the
        bounds in SI, so that a bound converted there is still taken."""
        return self._check(value, self.scale)

    def _check(self, value: Any, scale: float) -> Any:
        if value is None and self.default is None and self.kind != "switch":
            return value
        if self.numeric:
            if isinstance(value, bool) or not isinstance(value, float | int):
                raise self._refuse(value)
            if self.kind == "int" and not float(value).is_integer():
                raise self._refuse(value)
            low = None if self.minimum is None else self.minimum * scale
            high = None if self.maximum is None else self.maximum * scale
            # NaN fails every comparison, so it is refused with the bounds too.
            if not math.isfinite(value) or (
                    low is not None and not (value > low if self.above_minimum
                                             else value >= low)) or (
                    high is not None and not value <= high):
                raise self._refuse(value / scale)
        elif self.kind == "choice" and value not in self.choices:
            raise SettingError(self, f"must be one of {', '.join(self.choices)} "
                                     f"({self.where}); got {value!r}")
        elif self.kind == "list" and isinstance(value, str | bytes):
            raise SettingError(self, f"must be a list of values ({self.where}); got {value!r}")
        elif self.kind == "list" and self.item is not None:
            for item in value:
                try:
                    self.item(item)
                except ValueError as exc:
                    raise SettingError(self, f"{exc} ({self.where}); got {item!r}") from None
        return value

    def parse(self, text: str) -> Any:
        """A flag's or variable's text to a checked value."""
        text = text.strip()
        if self.kind == "int":
            try:
                value: Any = int(text)
            except ValueError:
                raise self._refuse(text) from None
        elif self.kind == "float":
            try:
                value = float(text)
            except ValueError:
                raise self._refuse(text) from None
        elif self.kind == "switch":
            return text.lower() in {"1", "true", "yes", "on"}
        elif self.kind == "list":
            value = [part.strip() for part in text.split(",") if part.strip()]
        else:
            value = text
        return self.check(value)

    def si_bounds(self) -> dict[str, float]:
        """The bounds as JSON Schema keywords, in SI units (the settings API's schema)."""
        out: dict[str, float] = {}
        if self.minimum is not None:
            key = "exclusiveMinimum" if self.above_minimum else "minimum"
            out[key] = self.minimum * self.scale
        if self.maximum is not None:
            out["maximum"] = self.maximum * self.scale
        return out

    def default_si(self) -> Any:
        return self.default * self.scale if self.numeric and self.default is not None \
            else self.default


def proxy_address(text: str) -> str:
    """A --trusted-proxy value: an IP address or network (uvicorn's forwarded_allow_ips)."""
    try:
        ipaddress.ip_network(text, strict=False)
    except ValueError:
        raise ValueError("must be an IP address or network, e.g. 127.0.0.1 or "
                         "10.0.0.0/8") from None
    return text


SETTINGS: tuple[Setting, ...] = (
    Setting("host", "--host", "HOST", "str", "0.0.0.0", "address to listen on"),
    Setting("port", "--port", "PORT", "int", 8443, "port to listen on",
            minimum=0, maximum=65535),
    Setting("http", "--http", "HTTP", "switch", False,
            "plain HTTP, for localhost development and tests"),
    Setting("cert", "--cert", "CERT", "path", None,
            "certificate file (e.g. made with mkcert)", default_text="self-signed"),
    Setting("key", "--key", "KEY", "path", None, "its private key",
            default_text="self-signed"),
    Setting("robot", "--robot", "ROBOT", "list", None,
            "sim | p2os:<serial device or socket://host:port> | rosbridge:<ws url>; repeat "
            "for several rigs, optionally named: NAME=SPEC", default_text="`sim`",
            config="robots"),
    Setting("course", "--course", "COURSE", "str", None,
            "set this course up on the rig (built-in: slalom, targets, building; a lab's "
            "own in <data-dir>/courses/NAME.json)"),
    Setting("data_dir", "--data-dir", "DATA_DIR", "path", None,
            "database, certificate, recordings, courses", default_text="`./data`"),
    Setting("database_url", "--database-url", "DATABASE_URL", "str", None,
            "any SQLAlchemy URL", default_text="SQLite in the data dir"),
    Setting("max_roll", "--max-roll", "MAX_ROLL", "float", 50.0,
            "wrist roll that gives full speed", unit="degrees", minimum=10.0, maximum=90.0,
            scale=DEG, config="max_roll_deg", rig=True),
    Setting("max_pitch", "--max-pitch", "MAX_PITCH", "float", 50.0,
            "wrist pitch that gives the full turning rate", unit="degrees", minimum=10.0,
            maximum=90.0, scale=DEG, config="max_pitch_deg", rig=True),
    Setting("dead_band", "--dead-band", "DEAD_BAND", "float", 6.0,
            "around neutral that gives no motion (under half of --max-roll and "
            "--max-pitch)", unit="degrees", minimum=0.0, maximum=30.0, scale=DEG,
            config="dead_band_deg", rig=True),
    Setting("max_linear", "--max-linear", "MAX_LINEAR", "float", None,
            "cap on the robot's speed", unit="m/s", minimum=0.0, above_minimum=True,
            default_text="the robot's maximum", rig=True),
    Setting("max_angular", "--max-angular", "MAX_ANGULAR", "float", None,
            "cap on the robot's turning rate", unit="rad/s", minimum=0.0,
            above_minimum=True, default_text="the robot's maximum", rig=True),
    Setting("max_linear_accel", "--max-linear-accel", "MAX_LINEAR_ACCEL", "float", 1.0,
            "how fast the commanded speed may change", unit="m/s^2", minimum=0.0,
            maximum=10.0, above_minimum=True, rig=True),
    Setting("max_angular_accel", "--max-angular-accel", "MAX_ANGULAR_ACCEL", "float", 3.0,
            "how fast the commanded turning rate may change", unit="rad/s^2", minimum=0.0,
            maximum=30.0, above_minimum=True, rig=True),
    Setting("dead_man_timeout", "--dead-man", "DEAD_MAN_TIMEOUT", "float", 0.5,
            "without a fresh sample for this long the robot is stopped", unit="s",
            minimum=0.1, maximum=2.0, rig=True),
    Setting("header_timeout", "--header-timeout", "HEADER_TIMEOUT", "float", 10.0,
            "a connection that has not sent a request's headers within this is closed",
            unit="s", minimum=1.0, maximum=120.0),
    Setting("trusted_proxy", "--trusted-proxy", "TRUSTED_PROXIES", "list", None,
            "a reverse proxy whose X-Forwarded-For is believed (repeatable); without one "
            "the client's address is the connection's", default_text="none",
            item=proxy_address, config="trusted_proxies"),
    Setting("cors_origin", "--cors-origin", "CORS_ORIGINS", "list", None,
            "allow this origin to call the API from a browser (repeatable), e.g. a "
            "packaged Tizen app's origin", default_text="none (closed)",
            config="cors_origins"),
    Setting("log_format", "--log-format", "LOG_FORMAT", "choice", "text",
            "json: one JSON object per log line, for a log collector",
            choices=("text", "json")),
    Setting("no_qr", "--no-qr", "NO_QR", "switch", False, "do not print the QR code"),
    Setting("admin_token", None, "ADMIN_TOKEN", "str", None,
            "the console's admin token (for automation)", default_text="random"),
    Setting("pairing_code", None, "PAIRING_CODE", "str", None,
            "the first rig's first pairing code (for automation)", default_text="random"),
)
BY_NAME: dict[str, Setting] = {s.name: s for s in SETTINGS}
RIG_SETTINGS: tuple[Setting, ...] = tuple(s for s in SETTINGS if s.rig)


def check_dead_band(dead_band: float, max_roll: float, max_pitch: float) -> None:
    """The dead band (radians, as the wrist angles) must leave room for motion."""
    if not dead_band < min(max_roll, max_pitch) / 2:
        raise SettingError(BY_NAME["dead_band"], (
            f"must be under half of max_roll and max_pitch ({BY_NAME['dead_band'].where}); "
            f"got {dead_band / DEG:g} degrees with max_roll {max_roll / DEG:g} and "
            f"max_pitch {max_pitch / DEG:g} degrees"))


def check_values(values: Mapping[str, Any]) -> None:
    """Checks the settings among values (by ServerConfig field, in each setting's unit)
    and the rules between them."""
    for setting in SETTINGS:
        if setting.field in values:
            setting.check(values[setting.field])
    angles = [BY_NAME[name].field for name in ("dead_band", "max_roll", "max_pitch")]
    if all(field in values for field in angles):
        check_dead_band(*(values[field] * DEG for field in angles))


def _cell(text: str) -> str:
    # Escaped, or Markdown would take <ws url> for an HTML tag and | for a column.
    return text.replace("|", "\\|").replace("<", "\\<").replace(">", "\\>")


def markdown_table() -> str:
    """The README's settings table."""
    rows = ["| option | environment | default | bounds | meaning |",
            "| --- | --- | --- | --- | --- |"]
    for s in SETTINGS:
        option = f"`{s.flag}`" if s.flag else "(environment only)"
        env = f"`{s.variable}`" + (" (comma-separated)" if s.kind == "list" else "")
        if s.default_text is not None:
            default = s.default_text
        elif s.kind == "switch":
            default = "off"
        elif s.default is None:
            default = "none"
        elif s.numeric:
            default = f"{s.default:g} {s.unit}".strip()
        else:
            default = f"`{s.default}`"
        bounds = s.bounds_text() if s.numeric else ", ".join(f"`{c}`" for c in s.choices)
        rows.append(f"| {option} | {env} | {default} | {bounds} | {_cell(s.help)} |")
    return "\n".join(rows) + "\n"


TABLE_START = ("<!-- settings-table: generated by `python -m server.settings --markdown`; "
               "edit server/settings.py -->\n")
TABLE_END = "<!-- /settings-table -->\n"


def with_table(readme: str) -> str:
    """readme with the text between its settings-table markers replaced by the table."""
    start = readme.index(TABLE_START) + len(TABLE_START)
    return readme[:start] + markdown_table() + readme[readme.index(TABLE_END, start):]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m server.settings",
                                     description="The settings of `wristpilot serve`.")
    parser.add_argument("--markdown", action="store_true",
                        help="print the README's settings table")
    parser.add_argument("--readme", type=Path,
                        help="rewrite the table between this file's settings-table markers")
    args = parser.parse_args(argv)
    if args.readme:
        args.readme.write_text(with_table(args.readme.read_text(encoding="utf-8")),
                               encoding="utf-8")
    else:
        sys.stdout.write(markdown_table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
