"""End to end over a real server: pair, Circle, roll forward, the sim robot drives; the
stream stops, the robot stops."""

from __future__ import annotations

import asyncio
import math

import pytest

from tests.support.streams import drive_stream, rest_stream
from tests.support.watch import WatchClient


@pytest.fixture
def server(app_server):
    """These tests need no process of their own (no signal, no kill, no memory
    measured): the app served from this process, over a copy of a migrated database."""
    return app_server


def test_pair_circle_and_roll_drive_the_sim_robot_forward_then_stream_stop_stops_it(server):
    token = server.pair()
    samples, phases = drive_stream(hand="right", roll_angle=math.radians(30.0), hold=2.0)

    async def scenario() -> tuple[dict, dict, float]:
        async with WatchClient(server.ws_url, token) as watch:
            assert watch.welcome == {"type": "welcome", "protocol": 1, "rig": "sim",
                                     "mode": "autonomous"}
            await watch.stream(samples)
            last_sample_sent = watch.last_send_monotonic
            moving = server.rig()
            ack = await watch.wait_for(lambda m: m["type"] == "ack", timeout=1.0)
            # The stream stops but the socket stays open: only the dead man can stop it.
            stopped = await asyncio.to_thread(
                server.wait_for, lambda s: s["v"] == 0.0 and s["stale"], 3.0)
            return ack, moving, stopped, last_sample_sent

    ack, moving, stopped, last_sample_sent = asyncio.run(scenario())
    assert ack == {"type": "ack", "gesture": "circle", "mode": "teleoperated",
                   "vibrate": [80]}
    assert moving["mode"] == "teleoperated"
    assert moving["v"] > 0.2, moving
    assert moving["pose"]["x"] > 0.3, moving
    assert abs(moving["pose"]["y"]) < 0.1 * moving["pose"]["x"]
    assert stopped["v"] == 0.0 and stopped["omega"] == 0.0
    assert stopped["stale"] is True
    # Server-side stop time against the client's last send, on the same monotonic clock.
    stop_delay = stopped["driver"]["stopped_at"] - last_sample_sent
    assert 0.0 < stop_delay <= 0.6, stop_delay
    # Stopped means stopped: the pose no longer changes.
    later = server.rig()
    assert later["pose"] == stopped["pose"]


def test_pitch_turns_the_robot_left(server):
    token = server.pair()
    # Held for 1 s: about 1.5 rad of turn, well short of the wrap of theta at pi.
    samples, _ = drive_stream(roll_angle=0.0, pitch_angle=math.radians(30.0), hold=1.0)

    async def scenario() -> dict:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(samples)
            return server.rig()

    state = asyncio.run(scenario())
    assert state["mode"] == "teleoperated"
    assert state["omega"] > 0.5
    assert state["pose"]["theta"] > 0.5
    assert math.hypot(state["pose"]["x"], state["pose"]["y"]) < 0.05


def test_left_wrist_drives_forward_with_the_same_motion(server):
    token = server.pair()
    samples, _ = drive_stream(hand="left", roll_angle=math.radians(30.0), hold=1.5)

    async def scenario() -> dict:
        async with WatchClient(server.ws_url, token, hand="left") as watch:
            await watch.stream(samples)
            return server.rig()

    state = asyncio.run(scenario())
    assert state["watch"]["hand"] == "left"
    assert state["mode"] == "teleoperated"
    assert state["pose"]["x"] > 0.2


def test_watch_disconnect_switches_to_autonomous_and_stops(server):
    token = server.pair()
    samples, _ = drive_stream(hold=1.0)

    async def scenario() -> dict:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(samples)
            assert server.rig()["v"] > 0.1
        return await asyncio.to_thread(
            server.wait_for, lambda s: s["mode"] == "autonomous" and s["v"] == 0.0, 2.0)

    state = asyncio.run(scenario())
    assert state["mode"] == "autonomous"
    assert state["v"] == 0.0
    assert state["watch"]["connected"] is False


def test_second_circle_returns_to_autonomous_and_stops(server):
    token = server.pair()
    samples, _ = drive_stream(hold=1.0)
    from tests.support.streams import circle_stream

    async def scenario() -> tuple[dict, list[dict]]:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(samples)
            await watch.stream(circle_stream())
            await watch.stream(rest_stream(0.5))
            return server.rig(), watch.of_type("ack")

    state, acks = asyncio.run(scenario())
    assert [a["mode"] for a in acks] == ["teleoperated", "autonomous"]
    assert state["mode"] == "autonomous"
    assert state["v"] == 0.0


def test_gestures_are_logged_and_pairing_survives_a_restart(server):
    token = server.pair()
    samples, _ = drive_stream(hold=0.2)

    async def drive() -> None:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(samples)

    asyncio.run(drive())
    with server.client(admin=True) as c:
        log = c.get("/api/rigs/sim/gestures").json()["gestures"]
    assert [g["gesture"] for g in log] == ["circle"]
    assert log[0]["mode"] == "teleoperated"
    server.stop()
    server.start()
    with server.client(admin=True) as c:
        assert [g["gesture"] for g in c.get("/api/rigs/sim/gestures").json()["gestures"]] == [
            "circle"]

    async def reconnect() -> dict:
        async with WatchClient(server.ws_url, token) as watch:
            return watch.welcome

    assert asyncio.run(reconnect())["type"] == "welcome"
