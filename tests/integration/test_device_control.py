"""Device tokens listed and revoked from the console, and the console taking control
of a rig away from its watch: the watch is disconnected at once (the robot stops) and
kept out until the console allows it back."""

from __future__ import annotations

import asyncio
import json

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from tests.support.watch import WatchClient


@pytest.fixture
def server(app_server):
    """These tests need no process of their own (no signal, no kill, no memory
    measured): the app served from this process, over a copy of a migrated database."""
    return app_server


async def refused_with(server, token: str) -> int | None:
    """The close code a hello with this token gets (None if it was welcomed)."""
    async with connect(f"{server.ws_url}/ws/watch") as ws:
        await ws.send(json.dumps({"type": "hello", "protocol": 1, "token": token,
                                  "hand": "right", "device": "pytest"}))
        try:
            first = json.loads(await asyncio.wait_for(ws.recv(), 5))
            if first.get("type") == "welcome":
                return None
            await asyncio.wait_for(ws.recv(), 5)
        except ConnectionClosed:
            pass
        return ws.close_code


async def wait_closed(watch: WatchClient) -> int | None:
    try:
        await asyncio.wait_for(watch.ws.wait_closed(), 5)
    except TimeoutError:
        return None
    return watch.ws.close_code


def test_the_console_takes_control_and_gives_it_back(server):
    first, second = server.pair(), server.pair()

    async def scenario() -> None:
        async with WatchClient(server.ws_url, first) as watch:
            devices = server.client(admin=True).get("/api/devices").json()["devices"]
            assert [d["connected"] for d in devices] == [True, False]
            assert await refused_with(server, second) == 4409  # one controlling watch
            taken = server.post("/api/rigs/sim/control", {}).json()
            assert taken["taken_from"] == devices[0]["id"]
            assert taken["watch"]["connected"] is False and taken["mode"] == "autonomous"
            assert await wait_closed(watch) == 4410
            error = [m for m in watch.received if m.get("type") == "error"]
            assert error and error[-1]["code"] == "control_taken"
        assert await refused_with(server, first) == 4410  # kept out
        assert await refused_with(server, second) is None  # another watch may drive
        with server.client(admin=True) as c:
            assert c.delete("/api/rigs/sim/control").status_code == 200
        assert await refused_with(server, first) is None

    asyncio.run(scenario())


def test_a_revoked_token_disconnects_its_watch_and_cannot_come_back(server):
    token = server.pair()

    async def scenario() -> None:
        async with WatchClient(server.ws_url, token) as watch:
            with server.client(admin=True) as c:
                device = c.get("/api/devices").json()["devices"][0]
                revoked = c.post(f"/api/devices/{device['id']}/revoke")
                assert revoked.status_code == 200
                assert revoked.json()["devices"][0]["revoked"] is True
                assert c.post("/api/devices/999/revoke").status_code == 404
            assert await wait_closed(watch) == 4401
        assert await refused_with(server, token) == 4401
        assert server.rig()["watch"]["connected"] is False

    asyncio.run(scenario())
