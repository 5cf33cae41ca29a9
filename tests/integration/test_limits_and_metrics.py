"""Limits answer with their documented error and are counted; /api/metrics speaks the
Prometheus text format; several rigs in one server, each with its own code and watch."""

from __future__ import annotations

import asyncio
import json
import math
import re

import httpx
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from tests.support.server import FIRST_PAIRING_CODE, ServerProcess
from tests.support.streams import drive_stream
from tests.support.watch import WatchClient


@pytest.fixture
def server(app_server):
    """The tests that take `server` need no process of their own: the app served from
    this process (the others start `wristpilot serve` with flags of their own)."""
    return app_server


def metric(text: str, name: str, **labels: str) -> float:
    """The value of one sample in Prometheus text, 0 when absent."""
    for line in text.splitlines():
        if line.startswith("#"):
            continue
        key, _, value = line.rpartition(" ")
        sample, _, label_text = key.partition("{")
        found = dict(re.findall(r'(\w+)="([^"]*)"', label_text))
        if sample == name and found == labels:
            return float(value)
    return 0.0


def test_limits_are_refused_and_counted_and_metrics_show_the_drive(server):
    token = server.pair()
    samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=1.0)

    async def scenario() -> None:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(samples)
            await watch.send_raw(json.dumps({"type": "imu", "seq": 10**6,
                                             "samples": [[1.0] * 7] * 1000}))
            error = await watch.wait_for(lambda m: m.get("type") == "error", 5.0)
            assert error is not None and error["code"] in ("too_large", "invalid_message")
        # The dead man after the stream stopped is one trip; a disconnect is not.
        await asyncio.sleep(0.2)

    asyncio.run(scenario())
    with server.client(admin=True) as c:
        big = c.post("/api/pair", content=b'{"code": "' + b"1" * 100_000 + b'"}',
                     headers={"Content-Type": "application/json"})
        assert big.status_code == 413 and "limit" in big.json()["detail"]
        text = c.get("/api/metrics")
        assert text.status_code == 200
        assert text.headers["content-type"].startswith("text/plain")
        body = text.text
    assert metric(body, "wristpilot_messages_total", socket="watch", type="imu") >= 50
    assert metric(body, "wristpilot_errors_total", code="http_413") >= 1
    assert metric(body, "wristpilot_sample_to_driver_seconds_count", rig="sim") >= 50
    assert metric(body, "wristpilot_sample_to_driver_seconds_bucket", rig="sim",
                  le="0.05") >= 50
    assert "wristpilot_control_overruns_total" in body
    assert "wristpilot_dead_man_trips_total" in body
    with server.client() as anonymous:
        assert anonymous.get("/api/metrics").status_code == 401


def test_too_many_sockets_from_one_client_are_refused(server):
    async def scenario() -> int | None:
        sockets = [await connect(f"{server.ws_url}/ws/console/sim") for _ in range(8)]
        try:
            async with connect(f"{server.ws_url}/ws/console/sim") as extra:
                first = json.loads(await asyncio.wait_for(extra.recv(), 5))
                assert first["code"] == "too_many_connections"
                with pytest.raises(ConnectionClosed):
                    await asyncio.wait_for(extra.recv(), 5)
                return extra.close_code
        finally:
            for ws in sockets:
                await ws.close()

    assert asyncio.run(scenario()) == 4429
    with server.client(admin=True) as c:
        body = c.get("/api/metrics").text
    assert metric(body, "wristpilot_errors_total", code="too_many_connections") == 1


def test_two_rigs_in_one_server_each_with_its_own_code_and_watch(tmp_path):
    server = ServerProcess(tmp_path / "data",
                           extra_args=["--robot", "left=sim", "--robot", "right=sim"]).start()
    try:
        with server.client(admin=True) as c:
            assert [r["rig"] for r in c.get("/api/rigs").json()["rigs"]] == ["left", "right"]
            right_code = c.get("/api/rigs/right/pairing").json()["code"]
            assert right_code != FIRST_PAIRING_CODE
        left = httpx.post(f"{server.base_url}/api/pair", json={"code": FIRST_PAIRING_CODE})
        right = httpx.post(f"{server.base_url}/api/pair", json={"code": right_code})
        assert left.json()["rig"] == "left" and right.json()["rig"] == "right"
        samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=1.0)

        async def scenario() -> None:
            async with WatchClient(server.ws_url, left.json()["token"]) as a, \
                    WatchClient(server.ws_url, right.json()["token"]) as b:
                assert (a.welcome["rig"], b.welcome["rig"]) == ("left", "right")
                await a.stream(samples)  # only the left watch drives

        asyncio.run(scenario())
        assert server.rig("left")["pose"]["x"] > 0.2
        assert server.rig("right")["pose"]["x"] == 0.0
    finally:
        server.stop()


def test_bad_robot_lists_are_refused(tmp_path):
    import subprocess
    import sys
    result = subprocess.run([sys.executable, "-m", "server.cli", "serve", "--http",
                             "--data-dir", str(tmp_path), "--robot", "a=sim", "--robot",
                             "a=sim"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "named twice" in result.stderr
