"""The rig with a robot it cannot reach (server/control/rig.py, driver fault handling):
a Circle is refused with the reason instead of switching to Teleoperated, and the
watch's state frames say why. In process, with the real pipeline and starters."""

from __future__ import annotations

import asyncio
import time

from server.control.rig import Rig
from server.robots.p2os import P2osDriver
from tests.integration.test_p2os_driver import run, until
from tests.support.streams import circle_stream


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
