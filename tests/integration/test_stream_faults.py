"""What a watch's stream can do, short of a bad frame, that must never move the robot,
over a real server and a real WebSocket: samples that resume after a pause with the
wrist moved meanwhile, Teleoperated entered just then, a one-sample gyroscope glitch, a
watch clock that runs fast (so that old samples would look fresh), and a flood of frames
far beyond the rate limit (which would starve the loop that runs the dead man)."""

from __future__ import annotations

import asyncio
import json
import math
import time

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed

from tests.support.streams import rest_stream
from tests.support.watch import WatchClient, arm_at_rest


@pytest.fixture
def server(app_server):
    """These tests need no process of their own (no signal, no kill, no memory
    measured): the app served from this process, over a copy of a migrated database."""
    return app_server

G = 9.80665


def still_at(roll: float, seconds: float, rate_hz: float = 50.0) -> np.ndarray:
    """The wrist held still, rolled by roll (rad) about the watch's x axis."""
    row = [0.0, G * math.sin(roll), G * math.cos(roll), 0.0, 0.0, 0.0]
    return np.tile(row, (int(round(seconds * rate_hz)), 1))


async def stream_watching(watch: WatchClient, server, samples: np.ndarray) -> list[dict]:
    """Stream the samples in real time; the rig's state after every fifth batch."""
    states: list[dict] = []

    async def look(sent: int) -> None:
        if sent % 10 == 0:
            states.append(await asyncio.to_thread(server.rig))

    await watch.stream(samples, on_batch=look)
    states.append(await asyncio.to_thread(server.rig))
    return states


def test_samples_resuming_after_a_pause_with_the_wrist_rolled_never_move_the_robot(server):
    token = server.pair()

    async def scenario() -> tuple[dict, list[dict]]:
        async with WatchClient(server.ws_url, token) as watch:
            await arm_at_rest(watch, server)
            before = await asyncio.to_thread(server.rig)
            await asyncio.sleep(1.0)  # the page slept; the wrist rolled 20 degrees meanwhile
            return before, await stream_watching(watch, server,
                                                 still_at(math.radians(20), 2.0))

    before, states = asyncio.run(scenario())
    assert all(s["v"] == 0.0 and s["omega"] == 0.0 for s in states), states
    assert states[-1]["armed"] is False  # waiting for the wrist to come back to neutral
    assert states[-1]["pose"] == before["pose"]


def test_teleoperated_entered_just_after_a_pause_takes_the_wrist_as_it_is_for_neutral(server):
    token = server.pair()

    async def scenario() -> tuple[dict, list[dict]]:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(rest_stream(0.5))
            await asyncio.sleep(2.0)  # paused while the wrist rolled 30 degrees
            await watch.stream(still_at(math.radians(30), 0.1))
            response = await asyncio.to_thread(server.post, "/api/rigs/sim/mode",
                                               {"mode": "teleoperated"})
            assert response.status_code == 200, response.text
            before = await asyncio.to_thread(server.rig)
            return before, await stream_watching(watch, server,
                                                 still_at(math.radians(30), 3.0))

    before, states = asyncio.run(scenario())
    assert states[-1]["armed"] is True  # the still, rolled wrist is the neutral
    assert all(s["v"] == 0.0 and s["omega"] == 0.0 for s in states), states
    assert states[-1]["pose"] == before["pose"]


def test_one_gyroscope_glitch_never_turns_the_robot(server):
    token = server.pair()

    async def scenario() -> tuple[dict, list[dict]]:
        async with WatchClient(server.ws_url, token) as watch:
            await arm_at_rest(watch, server)
            before = await asyncio.to_thread(server.rig)
            glitch = still_at(0.0, 1.5)
            glitch[10, 4] = 35.0  # one sample at the protocol's limit, the wrist still
            return before, await stream_watching(watch, server, glitch)

    before, states = asyncio.run(scenario())
    assert all(s["omega"] == 0.0 and s["v"] == 0.0 for s in states), states
    assert states[-1]["armed"] is True
    assert states[-1]["pose"] == before["pose"]


def test_a_watch_clock_that_runs_fast_is_refused_and_its_samples_never_drive(server):
    """Microseconds sent as milliseconds: each sample after a stall would look fresh."""
    token = server.pair()

    async def scenario() -> tuple[dict | None, list[dict], dict]:
        async with WatchClient(server.ws_url, token) as watch:
            start = time.monotonic()

            async def send_for(seconds: float, row: list[float]) -> list[dict]:
                states = []
                until = time.monotonic() + seconds
                while time.monotonic() < until:
                    t_us = (time.monotonic() - start) * 1e6
                    await watch.send_samples([[t_us, *row], [t_us + 20_000.0, *row]])
                    await asyncio.sleep(0.04)
                    if len(states) < 40:
                        states.append(await asyncio.to_thread(server.rig))
                return states

            flat = [0.0, 0.0, G, 0.0, 0.0, 0.0]
            await send_for(3.0, flat)
            refused = await watch.wait_for(lambda m: m.get("code") == "clock_fast", 2)
            mode = await asyncio.to_thread(server.post, "/api/rigs/sim/mode",
                                           {"mode": "teleoperated"})
            before = await asyncio.to_thread(server.rig)
            rolled = [0.0, G * math.sin(0.7), G * math.cos(0.7), 0.0, 0.0, 0.0]
            states = await send_for(1.5, rolled)
            return refused, [before, *states], mode.json()

    refused, states, mode = asyncio.run(scenario())
    assert refused is not None and "milliseconds expected" in refused["detail"]
    assert all(s["v"] == 0.0 and s["omega"] == 0.0 for s in states), states
    assert states[-1]["stale"] is True or states[-1]["mode"] == "autonomous", mode
    assert states[-1]["pose"] == states[0]["pose"]


def test_a_flood_far_beyond_the_rate_limit_ends_the_connection_and_stops_the_robot(server):
    token = server.pair()

    async def scenario() -> tuple[int | None, dict, dict]:
        async with WatchClient(server.ws_url, token) as watch:
            await arm_at_rest(watch, server)
            await watch.stream(still_at(math.radians(30), 1.0))
            driving = await asyncio.to_thread(server.rig)
            try:
                for k in range(5000):
                    await watch.send_raw(json.dumps({"type": "ping", "t": k}))
                    if k % 500 == 0:
                        await asyncio.sleep(0)
            except ConnectionClosed:
                pass
            closed = await watch.wait_for(
                lambda m: m.get("code") == "rate_limited" and "disconnected" in m["detail"], 5)
            assert closed is not None
            await asyncio.sleep(0.5)
            code = watch.ws.close_code
            after = await asyncio.to_thread(server.wait_for,
                                            lambda s: s["mode"] == "autonomous", 5.0)
            return code, driving, after

    code, driving, after = asyncio.run(scenario())
    assert driving["v"] > 0.0  # it was driving: the flood is what stopped it
    assert code == 1008
    assert after["mode"] == "autonomous" and after["v"] == 0.0
