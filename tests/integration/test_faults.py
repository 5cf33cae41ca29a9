"""Faults while driving a Pioneer (the ARCOS emulator over TCP), each with a defined
behaviour that never moves the robot unexpectedly: a wheel that stays stalled puts the
rig in Autonomous with the reason; a server killed mid-drive leaves the robot to its
firmware watchdog, which stops it; batches repeated or out of order are never acted on."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import time
from typing import TypeVar

from tests.support.arcos_emulator import ArcosEmulator
from tests.support.server import InProcessServer, ServerProcess
from tests.support.streams import drive_stream
from tests.support.watch import WatchClient

RIG = "robot"


Served = TypeVar("Served", ServerProcess, InProcessServer)


def pioneer_server(server: Served) -> Served:
    """server (ServerProcess or InProcessServer, of a p2os rig) started, its robot on."""
    server.start()
    state = server.wait_for(lambda s: s["driver"]["status"] == "connected", 10.0, rig=RIG)
    assert state["driver"]["status"] == "connected", state
    return server


def test_a_wheel_stalled_for_a_second_stops_teleoperation_with_the_reason(tmp_path,
                                                                         migrated_sqlite):
    with ArcosEmulator("tcp", name="stall", subclass="p3at") as emu:
        server = pioneer_server(InProcessServer(tmp_path / "data", template=migrated_sqlite,
                                                robots=(f"p2os:{emu.url}",)))
        try:
            token = server.pair(RIG)
            samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=4.0)

            async def scenario() -> dict:
                async with WatchClient(server.ws_url, token) as watch:
                    async def on_batch(sent: int) -> None:
                        if sent >= len(samples) - 150:  # the last 3 s: against a wall
                            emu.stall_bumpers = 0x0001
                    await watch.stream(samples, on_batch=on_batch)
                    frame = await watch.wait_for(
                        lambda m: m["type"] == "state" and "stalled" in m.get("reason", ""),
                        timeout=5.0)
                    assert frame is not None
                    return server.rig(RIG)

            state = asyncio.run(scenario())
            assert state["mode"] == "autonomous"
            assert emu.vel_sp == 0
        finally:
            server.stop()


def test_a_server_killed_while_driving_leaves_the_robot_stopped_by_its_watchdog(tmp_path):
    with ArcosEmulator("tcp", name="kill", subclass="p3at") as emu:
        # A process, to kill -9: nothing of the server is left to stop the robot.
        server = pioneer_server(ServerProcess(tmp_path / "data",
                                              extra_args=["--robot", f"p2os:{emu.url}"]))
        token = server.pair(RIG)
        samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=2.0)

        async def drive() -> None:
            async with WatchClient(server.ws_url, token) as watch:
                async def on_batch(sent: int) -> None:
                    if sent >= len(samples) - 10 and server.process.poll() is None:
                        server.kill()  # mid-drive, no chance to send anything
                await watch.stream(samples[: len(samples) - 8], on_batch=on_batch)

        with contextlib.suppress(Exception):  # the socket dies with the server
            asyncio.run(drive())
        killed_at = time.monotonic()
        assert emu.vel_sp > 0  # the last command was to drive
        # The firmware's watchdog (ARCOS: 2 s without a packet) stops the robot.
        assert emu.wait_for(lambda: emu.v_now == 0 and emu.w_now == 0, 5.0)
        assert time.monotonic() - killed_at < 4.0


def test_repeated_and_out_of_order_batches_are_dropped_and_the_stream_goes_on(
        tmp_path, migrated_sqlite):
    server = InProcessServer(tmp_path / "data", template=migrated_sqlite).start()
    try:
        token = server.pair()
        samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=1.0)

        async def scenario() -> tuple[list[dict], dict]:
            async with WatchClient(server.ws_url, token) as watch:
                await watch.stream(samples)
                moving = server.rig()
                seq = watch.seq
                old = [[time.monotonic() * 1000.0 - 5000.0, 0.0, 0.0, 9.8, 0.0, 0.0, 0.0]]
                for repeat in (seq, seq - 3, 1):  # a duplicate, a late one, a very old one
                    await watch.send_raw(json.dumps({"type": "imu", "seq": repeat,
                                                     "samples": old}))
                await asyncio.sleep(0.3)
                errors = [m for m in watch.received if m.get("type") == "error"]
                return errors, moving

        errors, moving = asyncio.run(scenario())
        assert moving["v"] > 0.2
        assert len(errors) == 3 and all("seq" in e["detail"] for e in errors)
        assert "Traceback" not in server.log()
    finally:
        server.stop()
