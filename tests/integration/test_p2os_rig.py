"""The rig with a robot it cannot reach (server/control/rig.py, driver fault handling):
a Circle is refused with the reason instead of switching to Teleoperated, and the
watch's state frames say why; with a robot it can reach, whichever handshake the robot
has (the firmware's, a MobileSim-family simulator's, one left open), the Circle switches
to Teleoperated and the robot drives. In process, with the real pipeline and starters."""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from server.control.rig import Rig
from server.robots.p2os import P2osDriver
from tests.integration.test_p2os_driver import run, until
from tests.support.arcos_emulator import ArcosEmulator
from tests.support.streams import circle_stream, drive_stream


async def play(rig: Rig, session, samples, start: float) -> None:  # noqa: ANN001
    """Feed samples to the rig at 50 Hz, two per frame, as the watch sends them."""
    for i in range(0, len(samples), 2):
        due = start + i / 50.0
        await asyncio.sleep(max(0.0, due - time.monotonic()))
        rows = [[(start + (i + k) / 50.0) * 1000.0, *map(float, row)]
                for k, row in enumerate(samples[i: i + 2])]
        await rig.handle_imu(session, i // 2 + 1, rows)


def test_a_circle_is_refused_while_the_robot_cannot_be_reached():
    frames: list[dict] = []

    async def send(frame: dict) -> None:
        frames.append(frame)

    async def scenario() -> dict:
        rig = Rig("robot", P2osDriver("/dev/wristpilot-no-such-port", backoff=(0.2, 0.5)))
        await rig.start()
        try:
            assert await until(lambda: rig.state()["fault"] is not None)
            session = rig.attach_watch(send, "right", "test watch", None)
            samples = circle_stream()
            start = time.monotonic()
            for i in range(0, len(samples), 2):
                due = start + i / 50.0
                await asyncio.sleep(max(0.0, due - time.monotonic()))
                rows = [[(start + (i + k) / 50.0) * 1000.0, *map(float, row)]
                        for k, row in enumerate(samples[i: i + 2])]
                await rig.handle_imu(session, i // 2 + 1, rows)
            assert await until(lambda: any(f["type"] == "ack" for f in frames), 3.0)
            await asyncio.sleep(0.3)
            return rig.state()
        finally:
            await rig.close()

    state = run(scenario())
    acks = [f for f in frames if f["type"] == "ack"]
    assert acks[0]["gesture"] == "circle"
    assert acks[0]["mode"] == "autonomous" and acks[0]["refused"] == "robot_fault"
    assert state["mode"] == "autonomous"
    assert "cannot open /dev/wristpilot-no-such-port" in state["fault"]["reason"]
    assert state["driver"]["status"] == "fault"
    states = [f for f in frames if f["type"] == "state"]
    assert states and all(f["mode"] == "autonomous" for f in states)
    assert all("robot fault: cannot open" in f["reason"] for f in states)


@pytest.mark.parametrize("mode", ["permissive", "strict", "open"])
def test_a_circle_drives_the_pioneer_whatever_its_handshake(mode):
    frames: list[dict] = []

    async def send(frame: dict) -> None:
        frames.append(frame)

    with ArcosEmulator("tcp", mode=mode) as emu:
        async def scenario() -> dict:
            rig = Rig("robot", P2osDriver(emu.url))
            await rig.start()
            try:
                assert await until(lambda: rig.driver.status.ready, timeout=15.0)
                session = rig.attach_watch(send, "right", "test watch", None)
                samples, _ = drive_stream(hand="right", roll_angle=math.radians(30.0),
                                          hold=1.0)
                await play(rig, session, samples, time.monotonic())
                return rig.state()
            finally:
                await rig.close()

        state = asyncio.run(asyncio.wait_for(scenario(), 60.0))
        driven = [r.arg for r in emu.commands("VEL") if r.arg]
        log = list(emu.log)
    acks = [f for f in frames if f["type"] == "ack"]
    assert acks and acks[0]["gesture"] == "circle" and acks[0]["mode"] == "teleoperated"
    assert "refused" not in acks[0]
    assert state["fault"] is None
    assert driven and max(driven) > 150  # mm/s forward on the wire
    assert log == []
