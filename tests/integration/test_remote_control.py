"""The remote control over the console's real WebSocket: claiming takes the rig from
its watch, holding the button drives the sim robot through the same limits, releasing
stops it, frames that stop trip the dead man, and bad frames move nothing."""

from __future__ import annotations

import asyncio
import json
import time

import pytest
from websockets.asyncio.client import connect

from tests.support.server import ADMIN_TOKEN
from tests.support.watch import WatchClient


@pytest.fixture
def server(app_server):
    """These tests need no process of their own (no signal, no kill, no memory
    measured): the app served from this process, over a copy of a migrated database."""
    return app_server


class Console:
    def __init__(self, server) -> None:
        self.url = f"{server.ws_url}/ws/console/sim"
        self.received: list[dict] = []

    async def __aenter__(self) -> Console:
        self.ws = await connect(self.url)
        await self.ws.send(json.dumps({"type": "hello", "token": ADMIN_TOKEN}))
        self.reader = asyncio.create_task(self._read())
        return self

    async def __aexit__(self, *exc) -> None:
        self.reader.cancel()
        await self.ws.close()

    async def _read(self) -> None:
        async for raw in self.ws:
            self.received.append(json.loads(raw))

    async def send(self, frame: dict) -> None:
        await self.ws.send(json.dumps(frame))

    async def reply(self, kind: str, timeout: float = 5.0) -> dict:
        start = len(self.received)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for message in self.received[start:]:
                if message.get("type") == kind:
                    return message
            await asyncio.sleep(0.01)
        raise AssertionError(f"no {kind} frame; got {self.received[start:]}")

    async def drive(self, seconds: float, forward: float = 0.0, turn: float = 0.0,
                    held: bool = True) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            await self.send({"type": "remote", "forward": forward, "turn": turn,
                             "held": held})
            await asyncio.sleep(0.04)


def test_remote_drives_releases_and_gives_the_rig_back(server):
    token = server.pair()

    async def scenario() -> None:
        async with WatchClient(server.ws_url, token) as watch, Console(server) as console:
            await console.send({"type": "remote", "forward": 1.0, "turn": 0.0, "held": True})
            refused = await console.reply("error")
            assert "claim the rig first" in refused["detail"]
            await console.send({"type": "remote_claim"})
            assert (await console.reply("remote"))["claimed"] is True
            await asyncio.wait_for(watch.ws.wait_closed(), 5)
            assert watch.ws.close_code == 4410  # the console took the rig
            state = server.rig()
            assert state["input"] == "remote" and state["mode"] == "teleoperated"
            await console.drive(0.3)  # pressed with the stick centred
            await console.drive(1.5, forward=1.0)
            moving = server.rig()
            assert moving["v"] > 0.5 and moving["pose"]["x"] > 0.3
            assert moving["v"] <= moving["limits"]["v_max"] + 1e-9
            await console.drive(0.1, forward=1.0, held=False)
            stopped = await asyncio.to_thread(server.wait_for, lambda s: s["v"] == 0.0, 2.0)
            assert stopped["v"] == 0.0
            await asyncio.sleep(0.3)
            assert server.rig()["pose"] == stopped["pose"]  # released means stopped

            await console.drive(0.3)
            await console.drive(1.0, forward=1.0)
            assert server.rig()["v"] > 0.3
            # Frames stop with the button held (a frozen tablet): the dead man stops it.
            tripped = await asyncio.to_thread(server.wait_for, lambda s: s["v"] == 0.0, 2.0)
            assert tripped["v"] == 0.0
        # The console went away: the rig is Autonomous and the watch may come back.
        state = await asyncio.to_thread(server.wait_for,
                                        lambda s: s["input"] == "watch", 3.0)
        assert state["mode"] == "autonomous"
        async with WatchClient(server.ws_url, token) as again:
            assert again.welcome["type"] == "welcome"

    asyncio.run(scenario())


def test_bad_remote_frames_move_nothing_and_one_console_drives_at_a_time(server):
    async def scenario() -> None:
        async with Console(server) as console, Console(server) as other:
            await console.send({"type": "remote_claim"})
            await console.reply("remote")
            await other.send({"type": "remote_claim"})
            assert (await other.reply("error"))["code"] == "rig_busy"
            await console.drive(0.3)
            bad = [{"forward": 5.0, "turn": 0.0, "held": True},
                   {"forward": "1", "turn": 0.0, "held": True},
                   {"forward": 1.0, "turn": 0.0, "held": "yes"},
                   {"forward": 1.0, "held": True}]
            for frame in bad:
                await console.send({"type": "remote", **frame})
                error = await console.reply("error")
                assert error["code"] == "invalid_message"
            await console.ws.send('{"type": "remote", "forward": NaN, "turn": 0, "held": true}')
            await console.reply("error")
            await asyncio.sleep(0.2)
            state = server.rig()
            assert state["v"] == 0.0 and state["pose"]["x"] == 0.0
            await console.send({"type": "remote_release"})
            assert (await console.reply("remote"))["claimed"] is False
            assert server.rig()["mode"] == "autonomous"

    asyncio.run(scenario())
