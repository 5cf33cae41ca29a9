"""`wristpilot serve` settings end to end, on real servers: a bad value is refused at
start naming its bound, the settings API takes exactly the CLI's bounds (in SI units)
with the same words, a client too slow with its request headers is disconnected, and
X-Forwarded-For is believed only from a proxy named with --trusted-proxy."""

from __future__ import annotations

import asyncio
import json
import math
import socket

import pytest

from server.config import ServerConfig
from server.settings import SettingError
from tests.support.cli import run_process
from tests.support.server import InProcessServer, ServerApi, ServerProcess
from tests.support.watch import WatchClient

HEADER_TIMEOUT = 1.0
# The CLI's edges: every one must be accepted by the settings API as it is.
EDGES = ["--dead-man", "2", "--max-roll", "90", "--max-pitch", "10", "--dead-band", "4.9",
         "--max-linear-accel", "10", "--max-angular-accel", "30"]


def refusal(**changes) -> str:
    with pytest.raises(SettingError) as refused:
        ServerConfig(**changes)
    return str(refused.value)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    # A process: the settings come from the command line, the header timeout's closing
    # line is in its log.
    process = ServerProcess(tmp_path_factory.mktemp("settings") / "data", extra_args=[
        *EDGES, "--header-timeout", f"{HEADER_TIMEOUT:g}", "--robot", "sim",
        "--robot", "sim"]).start()
    yield process
    process.stop()


@pytest.mark.parametrize("value", ["100", "-1", "nan", "inf"])
def test_a_dead_man_timeout_out_of_bounds_is_refused_at_start(tmp_path, value, cli):
    # `serve` run in this process: it refuses before it would serve (the variable's test
    # below runs the real command).
    result = cli("serve", "--http", "--no-qr", "--data-dir", str(tmp_path / "data"),
                 f"--dead-man={value}")
    assert result.returncode == 2
    assert refusal(dead_man_timeout=float(value)) in result.stderr
    assert "must be between 0.1 and 2 s" in result.stderr
    assert "WristPilot is starting" not in result.stdout


def test_the_variable_is_refused_the_same(tmp_path):
    # A real process: the variable from its environment, its exit status as a shell sees.
    result = run_process("serve", "--http", "--no-qr", "--data-dir", str(tmp_path / "data"),
                         env={"WRISTPILOT_DEAD_MAN_TIMEOUT": "100"})
    assert result.returncode == 2
    assert refusal(dead_man_timeout=100.0) in result.stderr


def test_the_settings_api_takes_the_cli_bounds_and_refuses_beyond_them(server):
    with server.client(admin=True) as api:
        got = api.get("/api/rigs/sim/settings")
        assert got.status_code == 200, got.text
        settings = got.json()
        assert settings["dead_man_timeout"] == 2.0
        assert settings["max_roll"] == pytest.approx(math.pi / 2)
        assert settings["max_pitch"] == pytest.approx(math.radians(10))
        assert (settings["max_linear_accel"], settings["max_angular_accel"]) == (10.0, 30.0)
        put_back = api.put("/api/rigs/sim/settings", json=settings)
        assert put_back.status_code == 200, put_back.text
        assert put_back.json() == settings

        too_long = api.put("/api/rigs/sim/settings", json={**settings,
                                                           "dead_man_timeout": 100})
        assert too_long.status_code == 422
        assert too_long.json()["detail"] == refusal(dead_man_timeout=100.0)
        # Python's json writes NaN as the bare word, which the server's parser reads.
        not_a_number = api.put("/api/rigs/sim/settings", content=json.dumps(
            {**settings, "dead_man_timeout": math.nan}),
            headers={"Content-Type": "application/json"})
        assert not_a_number.status_code == 422
        assert not_a_number.json()["detail"] == refusal(dead_man_timeout=math.nan)
        too_far = api.put("/api/rigs/sim/settings", json={**settings, "max_roll": 3.0})
        assert too_far.status_code == 422
        assert too_far.json()["detail"] == refusal(max_roll_deg=math.degrees(3.0))
        assert "must be between 10 and 90 degrees (--max-roll" in too_far.json()["detail"]
        wide = {**settings, "max_roll": math.radians(50), "max_pitch": math.radians(50),
                "dead_band": math.radians(26)}
        too_wide = api.put("/api/rigs/sim/settings", json=wide)
        assert too_wide.status_code == 422
        assert too_wide.json()["detail"] == refusal(dead_band_deg=26.0)
        assert api.get("/api/rigs/sim/settings").json() == settings  # nothing changed


def read_until_closed(sock: socket.socket) -> bytes:
    data = b""
    while chunk := sock.recv(4096):  # the socket's timeout fails the test if never closed
        data += chunk
    return data


def test_a_client_slow_with_its_headers_is_disconnected(server):
    with socket.create_connection(("127.0.0.1", server.port), timeout=10 * HEADER_TIMEOUT
                                  ) as half, socket.create_connection(
            ("127.0.0.1", server.port), timeout=10 * HEADER_TIMEOUT) as silent:
        half.sendall(b"GET /api/health HTT")
        answer = read_until_closed(half)
        assert answer.startswith(b"HTTP/1.1 408 ")
        assert b"request headers not complete within 1 s" in answer
        assert read_until_closed(silent).startswith(b"HTTP/1.1 408 ")
    with server.client() as api:  # a whole request is answered as ever
        assert api.get("/api/health").status_code == 200
    assert "request headers not complete within 1 s: connection closed" in server.log()


def test_a_websocket_outlives_the_header_timeout(server):
    token = server.pair("sim")

    async def connected_past_the_timeout() -> None:
        async with WatchClient(server.ws_url, token) as watch:
            await asyncio.sleep(3 * HEADER_TIMEOUT)
            await asyncio.wait_for(await watch.ws.ping(), 10)

    asyncio.run(connected_past_the_timeout())


def wrong_codes(process: ServerApi, forwarded_for: list[str], rig: str) -> list[int]:
    statuses = []
    with process.client() as api:
        for address in forwarded_for:
            response = api.post("/api/pair", json={"code": "000000", "rig": rig},
                                headers={"X-Forwarded-For": address})
            statuses.append(response.status_code)
    return statuses


def test_x_forwarded_for_from_loopback_is_not_believed_by_default(server):
    # Six addresses, but one connection's: the sixth guess is over the limit of five.
    statuses = wrong_codes(server, [f"10.0.0.{n}" for n in range(1, 7)], rig="sim-2")
    assert statuses == [401] * 5 + [429]


def test_x_forwarded_for_is_believed_from_a_trusted_proxy(tmp_path, migrated_sqlite):
    process = InProcessServer(tmp_path / "data", template=migrated_sqlite,
                              settings={"trusted_proxies": ("127.0.0.1",)}).start()
    try:
        assert wrong_codes(process, [f"10.0.0.{n}" for n in range(1, 7)],
                           rig="sim") == [401] * 6
        # Counted per forwarded address: one address's sixth guess is refused.
        assert wrong_codes(process, ["10.0.0.9"] * 6, rig="sim") == [401] * 5 + [429]
    finally:
        process.stop()

