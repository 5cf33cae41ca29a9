"""`wristpilot serve` settings from WRISTPILOT_* environment variables, under the names
the README's Settings table gives."""

from __future__ import annotations

import pytest

from server.cli import build_parser


def serve_args(monkeypatch, **environment: str):
    for name, value in environment.items():
        monkeypatch.setenv(f"WRISTPILOT_{name}", value)
    return build_parser().parse_args(["serve"])


@pytest.mark.parametrize("value", ["1", "true", "YES", "on"])
def test_switches_take_the_usual_spellings(monkeypatch, value):
    args = serve_args(monkeypatch, HTTP=value, NO_QR=value)
    assert args.http and args.no_qr


@pytest.mark.parametrize("value", ["", "0", "false", "no"])
def test_switches_are_off_otherwise(monkeypatch, value):
    args = serve_args(monkeypatch, HTTP=value, NO_QR=value)
    assert not args.http and not args.no_qr


def test_the_readmes_names_set_the_options(monkeypatch):
    args = serve_args(monkeypatch, DEAD_MAN_TIMEOUT="0.8", CORS_ORIGINS="https://a.example,"
                      "https://b.example", PORT="9443", DEAD_BAND="4")
    assert args.dead_man == 0.8
    assert args.cors_origin == ["https://a.example", "https://b.example"]
    assert (args.port, args.dead_band) == (9443, 4.0)
