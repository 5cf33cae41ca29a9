"""The settings table (server/settings.py) is the one source: `ServerConfig` (and so
`create_app`), the CLI, the environment, the settings API's schema, the numeric core's
defaults and the README all say what it says, and refuse what it refuses in its words."""

from __future__ import annotations

import math
from dataclasses import fields, replace
from pathlib import Path

import pytest

from server.api.app import create_app
from server.cli import build_parser
from server.config import ServerConfig
from server.control.controller import ControllerSettings
from server.control.mapping import MappingSettings
from server.control.safety import SafetySettings
from server.serving import uvicorn_config
from server.settings import BY_NAME, DEG, RIG_SETTINGS, SETTINGS, SettingError, with_table

README = Path(__file__).resolve().parents[2] / "README.md"
DEAD_MAN_BOUND = ("dead_man_timeout: must be between 0.1 and 2 s (--dead-man, "
                  "WRISTPILOT_DEAD_MAN_TIMEOUT)")
BAD_TIMEOUTS = ["100", "-1", "nan", "inf", "-inf", "0.099", "2.001"]


def serve_error(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as exit_info:
        build_parser().parse_args(["serve", *argv])
    assert exit_info.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("value", BAD_TIMEOUTS)
def test_create_app_refuses_a_dead_man_timeout_out_of_bounds(value):
    with pytest.raises(SettingError) as refused:
        create_app(ServerConfig(database_url="sqlite://", dead_man_timeout=float(value)))
    assert str(refused.value).startswith(DEAD_MAN_BOUND)


@pytest.mark.parametrize("value", BAD_TIMEOUTS)
def test_the_cli_and_the_environment_refuse_it_with_the_same_message(capsys, monkeypatch,
                                                                     value):
    with pytest.raises(SettingError) as refused:
        ServerConfig(dead_man_timeout=float(value))
    assert str(refused.value) in serve_error(capsys, f"--dead-man={value}")
    monkeypatch.setenv("WRISTPILOT_DEAD_MAN_TIMEOUT", value)
    assert str(refused.value) in serve_error(capsys)


def test_a_changed_config_is_checked_again():
    with pytest.raises(SettingError, match="max_roll: must be between 10 and 90 degrees"):
        replace(ServerConfig(), max_roll_deg=95.0)


@pytest.mark.parametrize(("changes", "message"), [
    ({"dead_band_deg": 26.0}, "dead_band: must be under half of max_roll and max_pitch"),
    ({"port": 70000}, "port: must be a whole number between 0 and 65535"),
    ({"max_linear": 0.0}, "max_linear: must be more than 0 m/s"),
    ({"max_angular_accel": math.nan}, "max_angular_accel: must be more than 0 and at most"),
    ({"header_timeout": 0.5}, "header_timeout: must be between 1 and 120 s"),
    ({"trusted_proxies": ("localhost",)}, "trusted_proxy: must be an IP address or network"),
])
def test_each_bad_value_is_named(changes, message):
    with pytest.raises(ValueError, match=message):
        ServerConfig(**changes)


def test_the_serve_flags_are_the_tables():
    serve = build_parser()._subparsers._group_actions[0].choices["serve"]
    flags = {flag for action in serve._actions for flag in action.option_strings}
    assert flags - {"-h", "--help"} == {s.flag for s in SETTINGS if s.flag}
    # Every flag `wristpilot serve` had before the table still exists.
    assert flags >= {"--host", "--port", "--http", "--cert", "--key", "--robot", "--course",
                     "--data-dir", "--database-url", "--max-roll", "--max-pitch",
                     "--dead-band", "--dead-man", "--cors-origin", "--log-format", "--no-qr"}


def test_every_numeric_setting_is_read_from_its_variable(monkeypatch):
    for setting in SETTINGS:
        if setting.numeric and setting.flag:
            value = setting.maximum if setting.maximum is not None else 7
            if setting.name == "dead_band":
                value = 20  # under half of the maximum angles set here too
            monkeypatch.setenv(setting.variable, str(value))
    args = build_parser().parse_args(["serve"])
    for setting in SETTINGS:
        if setting.numeric and setting.flag:
            expected = 20 if setting.name == "dead_band" else setting.maximum or 7
            assert getattr(args, setting.dest) == expected, setting.name


def test_a_flag_replaces_the_variables_list(monkeypatch):
    monkeypatch.setenv("WRISTPILOT_TRUSTED_PROXIES", "10.0.0.1, 10.0.0.2")
    assert build_parser().parse_args(["serve"]).trusted_proxy == ["10.0.0.1", "10.0.0.2"]
    args = build_parser().parse_args(["serve", "--trusted-proxy", "127.0.0.1",
                                      "--trusted-proxy", "::1"])
    assert args.trusted_proxy == ["127.0.0.1", "::1"]


def test_a_bad_variable_does_not_stop_other_commands(monkeypatch):
    monkeypatch.setenv("WRISTPILOT_DEAD_MAN_TIMEOUT", "100")
    monkeypatch.setenv("WRISTPILOT_PORT", "many")
    assert build_parser().parse_args(["db", "upgrade"]).command == "db"


@pytest.mark.parametrize("setting", RIG_SETTINGS, ids=lambda s: s.name)
def test_the_settings_api_has_the_cli_bounds(capsys, setting):
    schema = create_app(ServerConfig(database_url="sqlite://")).openapi()
    field = schema["components"]["schemas"]["RigSettings"]["properties"][setting.name]
    field = next((part for part in field.get("anyOf", [field]) if "type" in part
                  and part["type"] == "number"), field)
    bounds = {key: field[key] for key in ("minimum", "exclusiveMinimum", "maximum")
              if key in field}
    assert bounds == setting.si_bounds()
    assert bounds == {key: value * setting.scale for key, value in
                      (("exclusiveMinimum" if setting.above_minimum else "minimum",
                        setting.minimum), ("maximum", setting.maximum)) if value is not None}
    # The CLI takes the same edges: the bound itself (unless excluded), not beyond.
    others = ["--dead-band", "1"] if setting.name != "dead_band" else []
    if setting.maximum is not None:
        args = build_parser().parse_args(["serve", setting.flag, f"{setting.maximum:g}"])
        assert getattr(args, setting.dest) == setting.maximum
        beyond = f"{setting.maximum * 1.01 + 0.01:g}"
        assert f"{setting.name}: must be" in serve_error(capsys, setting.flag, beyond, *others)
    low = setting.minimum
    assert low is not None
    message = serve_error(capsys, setting.flag, f"{low - 0.01:g}", *others)
    assert f"{setting.name}: must be {setting.bounds_text()}" in message
    if setting.above_minimum:
        assert setting.name in serve_error(capsys, setting.flag, f"{low:g}")


def test_the_defaults_of_the_numeric_core_are_the_tables():
    def si(name: str) -> float:
        return BY_NAME[name].default_si()

    mapping, safety, controller = MappingSettings(), SafetySettings(), ControllerSettings()
    assert (mapping.max_roll, mapping.max_pitch, mapping.dead_band) == pytest.approx(
        (si("max_roll"), si("max_pitch"), si("dead_band")), abs=1e-15)
    assert (mapping.max_linear_accel, mapping.max_angular_accel) == (
        si("max_linear_accel"), si("max_angular_accel"))
    assert safety.timeout == si("dead_man_timeout")
    assert (controller.max_linear, controller.max_angular) == (si("max_linear"),
                                                               si("max_angular"))
    config = ServerConfig()
    for setting in SETTINGS:
        if setting.numeric and setting.field in {f.name for f in fields(config)}:
            assert getattr(config, setting.field) == setting.default, setting.name
    assert config.controller_settings() == ControllerSettings()
    assert BY_NAME["max_roll"].scale == DEG


def test_the_readme_table_is_the_tables():
    readme = README.read_text(encoding="utf-8")
    assert with_table(readme) == readme, (
        "README.md's settings table differs from server/settings.py: run "
        "`python -m server.settings --readme README.md`")


def test_no_proxy_is_trusted_unless_named():
    app = create_app(ServerConfig(database_url="sqlite://"))
    assert uvicorn_config(app, ServerConfig()).proxy_headers is False
    trusted = uvicorn_config(app, ServerConfig(trusted_proxies=("127.0.0.1",)))
    assert trusted.proxy_headers and trusted.forwarded_allow_ips == ["127.0.0.1"]


def test_get_settings_answers_whatever_the_rig_has(tmp_path):
    """GET /api/rigs/{rig}/settings once answered 500 for a value its own model refused;
    the rig's settings are checked when set, and a GET answers them as they are."""
    import asyncio

    import httpx

    from server.db.engine import upgrade

    url = f"sqlite:///{tmp_path / 'wristpilot.db'}"
    upgrade(url)
    app = create_app(ServerConfig(database_url=url, data_dir=tmp_path, admin_token="t"))

    async def get() -> httpx.Response:
        async with app.router.lifespan_context(app), httpx.AsyncClient(
                transport=httpx.ASGITransport(app), base_url="http://app") as client:
            app.state.wristpilot.rigs["sim"].controller.settings.safety.timeout = 100.0
            return await client.get("/api/rigs/sim/settings",
                                    headers={"Authorization": "Bearer t"})

    got = asyncio.run(get())
    assert got.status_code == 200, got.text
    assert got.json()["dead_man_timeout"] == 100.0
