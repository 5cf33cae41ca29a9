"""A watch that stops reading its socket cannot hold the rig, over a real server and real
WebSockets: once the server's sends to it stall, it is dropped within the dead-man time
(the rig goes Autonomous and stops), and the console's take-control and revoke answer
while it is stuck, instead of waiting forever on a close handshake that cannot be sent.

The watch here reads nothing once it has stopped (its transport stops reading, and its
receive buffer is small), and it sends frames that the server answers at length (an
unknown message type is echoed in the error frame), so the way back fills within a
second or two instead of minutes.
"""

from __future__ import annotations

import asyncio
import json
import math
import socket
import time

import httpx
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from tests.integration.test_limits_and_metrics import metric
from tests.integration.test_stream_faults import still_at
from tests.support.server import ADMIN_TOKEN, ServerProcess
from tests.support.watch import WatchClient, arm_at_rest

JUNK_TYPE = "x" * 15_000  # answered with an error frame of about 15 KB that names it


@pytest.fixture
def server(tmp_path):
    # A real process (its transports are what gets dropped); slow to start on a busy CI.
    process = ServerProcess(tmp_path / "data").start(timeout=120)
    yield process
    process.stop()


class NonReadingWatch(WatchClient):
    """A WatchClient that can stop reading its socket altogether."""

    async def __aenter__(self) -> NonReadingWatch:
        host, port = self.url.split("//", 1)[1].split("/", 1)[0].rsplit(":", 1)
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.setblocking(False)
        await asyncio.get_running_loop().sock_connect(sock, (host, int(port)))
        # No compression: the long answers must be long on the wire too.
        self.ws = await connect(self.url, sock=sock, max_size=None, ping_interval=None,
                                compression=None)
        await self.ws.send(json.dumps({"type": "hello", "protocol": 1, "token": self.token,
                                       "hand": self.hand, "device": "stuck watch"}))
        welcome = json.loads(await asyncio.wait_for(self.ws.recv(), 5))
        assert welcome.get("type") == "welcome", welcome
        self._reader = asyncio.create_task(self._read())
        return self

    async def __aexit__(self, *exc) -> None:
        self._reader.cancel()
        self.ws.transport.abort()

    def stop_reading(self) -> None:
        self._reader.cancel()
        # The library would go on reading into its own buffers: stop the transport.
        self.ws.transport.pause_reading()

    async def keep_driving_and_fill(self, seconds: float) -> None:
        """Go on sending samples (wrist rolled: drive) and frames the server answers at
        length, under the frame rate limit, for seconds or until the server drops us."""
        end = time.monotonic() + seconds
        rows = still_at(math.radians(30), 0.04)
        try:
            while time.monotonic() < end:
                await self.stream(rows, per_batch=2)
                await self.ws.send(json.dumps({"type": JUNK_TYPE}))
        except ConnectionClosed:
            pass


async def driving_watch(server) -> NonReadingWatch:  # noqa: ANN001
    watch = await NonReadingWatch(server.ws_url, server.pair()).__aenter__()
    await arm_at_rest(watch, server)
    await watch.stream(still_at(math.radians(30), 1.0))
    return watch


def test_a_watch_that_stops_reading_is_dropped_and_the_rig_goes_autonomous(server):
    async def scenario() -> tuple[dict, dict]:
        watch = await driving_watch(server)
        try:
            driving = await asyncio.to_thread(server.rig)
            watch.stop_reading()
            filler = asyncio.create_task(watch.keep_driving_and_fill(30.0))
            after = await asyncio.to_thread(
                server.wait_for, lambda s: not s["watch"]["connected"], 25.0)
            filler.cancel()
            return driving, after
        finally:
            await watch.__aexit__()

    driving, after = asyncio.run(scenario())
    assert driving["v"] > 0.0 and driving["mode"] == "teleoperated", driving
    # It went on sending samples of a rolled wrist: only being dropped stops the robot.
    assert not after["watch"]["connected"], after
    assert after["mode"] == "autonomous" and after["v"] == 0.0, after


def wait_until_stalled(server, timeout: float = 20.0) -> None:  # noqa: ANN001
    """Until the server stops taking the watch's batches (its reply to one is stuck, as
    the watch goes on sending) or has dropped the watch."""
    last, unchanged = -1.0, 0
    deadline = time.monotonic() + timeout
    with server.client(admin=True) as client:
        while time.monotonic() < deadline and unchanged < 2:
            batches = metric(client.get("/api/metrics").text, "wristpilot_messages_total",
                             socket="watch", type="imu")
            unchanged = unchanged + 1 if batches == last else 0
            last = batches
            if not client.get("/api/rigs/sim").json()["watch"]["connected"]:
                return
            time.sleep(0.2)


def stuck_then(server, request) -> tuple[httpx.Response, dict]:  # noqa: ANN001
    """A driving watch stops reading while the server has a lot to tell it; once the
    server's sends to it are stuck, the console's request (a function of an httpx
    client) is made: its answer, and the rig."""
    async def scenario() -> tuple[httpx.Response, dict]:
        watch = await driving_watch(server)
        try:
            watch.stop_reading()
            filler = asyncio.create_task(watch.keep_driving_and_fill(30.0))
            await asyncio.to_thread(wait_until_stalled, server)
            with httpx.Client(base_url=server.base_url, timeout=5.0,
                              headers={"Authorization": f"Bearer {ADMIN_TOKEN}"}) as client:
                response = await asyncio.to_thread(request, client)
            filler.cancel()
            rig = await asyncio.to_thread(server.wait_for,
                                          lambda s: not s["watch"]["connected"], 5.0)
            return response, rig
        finally:
            await watch.__aexit__()

    return asyncio.run(scenario())


def test_take_control_answers_while_the_watch_does_not_read(server):
    # With the dead-man time at its longest the stall lasts, so the request meets it.
    settings = server.client(admin=True).get("/api/rigs/sim/settings").json()
    assert server.client(admin=True).put(
        "/api/rigs/sim/settings", json={**settings, "dead_man_timeout": 2.0}).status_code == 200
    response, rig = stuck_then(server, lambda c: c.post("/api/rigs/sim/control"))
    assert response.status_code == 200, response.text
    assert not rig["watch"]["connected"] and rig["mode"] == "autonomous", rig
    assert rig["v"] == 0.0


def test_revoke_answers_while_the_watch_does_not_read(server):
    settings = server.client(admin=True).get("/api/rigs/sim/settings").json()
    assert server.client(admin=True).put(
        "/api/rigs/sim/settings", json={**settings, "dead_man_timeout": 2.0}).status_code == 200

    def revoke_the_connected(client: httpx.Client) -> httpx.Response:
        devices = client.get("/api/devices").json()["devices"]
        (device,) = [d for d in devices if d["connected"]] or devices[-1:]
        return client.post(f"/api/devices/{device['id']}/revoke")

    response, rig = stuck_then(server, revoke_the_connected)
    assert response.status_code == 200, response.text
    revoked = [d for d in response.json()["devices"] if d["revoked"]]
    assert len(revoked) == 1 and not revoked[0]["connected"], response.json()
    assert not rig["watch"]["connected"] and rig["mode"] == "autonomous", rig
