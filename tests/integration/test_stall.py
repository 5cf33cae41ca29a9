"""A server held up while the robot drives (SIGSTOP for 2 s, then SIGCONT): the sim robot
must not drive through the stall. It catches the whole gap up at once when the process
runs again, and a real Pioneer's firmware would have stopped it after its watchdog: so
must the sim, never moving more than the watchdog allows after its last command."""

from __future__ import annotations

import asyncio
import math
import os
import signal
import time

from tests.support.streams import drive_stream
from tests.support.watch import WatchClient

WATCHDOG_S = 0.5  # SimDriver's default watchdog, the one `--robot sim` gets


def test_a_stalled_server_does_not_carry_the_sim_robot_on(server):
    token = server.pair()
    samples, _ = drive_stream(hand="right", roll_angle=math.radians(35.0), hold=2.0)

    async def scenario() -> tuple[dict, dict]:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(samples)
            moving = server.rig()
            os.kill(server.process.pid, signal.SIGSTOP)
            try:
                time.sleep(2.0)
            finally:
                os.kill(server.process.pid, signal.SIGCONT)
            stopped = await asyncio.to_thread(
                server.wait_for, lambda s: s["v"] == 0.0 and s["stale"], 10.0)
            return moving, stopped

    moving, stopped = asyncio.run(scenario())
    assert moving["mode"] == "teleoperated" and moving["v"] > 0.2, moving
    travelled = math.hypot(stopped["pose"]["x"] - moving["pose"]["x"],
                           stopped["pose"]["y"] - moving["pose"]["y"])
    # At most the watchdog's worth at the speed it had (and a step's slack), where
    # driving through the 2 s stall would have covered about four times that.
    bound = moving["v"] * WATCHDOG_S + 0.05
    assert travelled <= bound, (travelled, bound, moving["v"])
    later = server.rig()
    assert later["pose"] == stopped["pose"]  # and it stays stopped
