"""End to end: a watch stream -> a real `wristpilot serve --robot rosbridge:ws://...` ->
the rosbridge stand-in. Circle and a forward roll publish linear.x > 0 on /cmd_vel and
the odometry moves the rig's pose; when the stream stops one zero follows within the
dead-man time; rosbridge going away puts the rig in Autonomous with the reason on the
watch; shutting the server down publishes a zero and unadvertises."""

from __future__ import annotations

import asyncio
import math
import time

from tests.integration.test_p2os_end_to_end import RIG, wait_state
from tests.support.rosbridge_peer import RosbridgePeer
from tests.support.server import ServerProcess
from tests.support.streams import drive_stream
from tests.support.watch import WatchClient


def test_watch_drives_a_ros_robot_then_dead_man_fault_and_shutdown(tmp_path):
    with RosbridgePeer() as peer:
        server = ServerProcess(tmp_path / "data",
                               extra_args=["--robot", f"rosbridge:{peer.url}"]).start()
        try:
            state = wait_state(server, lambda s: s["driver"]["status"] == "connected")
            assert state["driver"]["status"] == "connected", state
            token = server.pair(RIG)
            samples, _ = drive_stream(hand="right", roll_angle=math.radians(30.0), hold=1.2)

            async def scenario() -> tuple:
                async with WatchClient(server.ws_url, token) as watch:
                    t0 = time.monotonic()
                    await watch.stream(samples)
                    last_sample = watch.last_send_monotonic
                    moving = server.rig(RIG)
                    stopped = await asyncio.to_thread(
                        peer.wait_for, lambda: peer.commands()[-1][1:] == (0.0, 0.0), 5.0)
                    assert stopped
                    await asyncio.sleep(0.3)
                    commands = [c for c in peer.commands() if c[0] >= t0]
                    peer.refuse = True
                    peer.drop()
                    fault_frame = await watch.wait_for(
                        lambda m: m["type"] == "state" and "reason" in m, timeout=10.0)
                    faulted = await asyncio.to_thread(
                        wait_state, server, lambda s: s["fault"] is not None)
                    peer.refuse = False
                    back = await asyncio.to_thread(
                        wait_state, server, lambda s: s["driver"]["status"] == "connected")
                    return moving, last_sample, commands, fault_frame, faulted, back

            moving, last_sample, commands, fault_frame, faulted, back = asyncio.run(scenario())
            assert moving["mode"] == "teleoperated"
            assert max(c[1] for c in commands) > 0.15  # m/s forward
            assert moving["pose"]["x"] > 0.2  # from the robot's odometry
            # One zero within the dead-man time (0.5 s) of the last sample, plus
            # scheduling; nothing after it (no stream of idle zeros).
            first_zero = next(i for i, c in enumerate(commands) if c[1:] == (0.0, 0.0)
                              and c[0] > last_sample)
            assert commands[first_zero][0] - last_sample < 1.0
            assert commands[first_zero:] == [commands[first_zero]]
            assert fault_frame["mode"] == "autonomous"
            assert "robot fault" in fault_frame["reason"]
            assert faulted["mode"] == "autonomous" and faulted["driver"]["status"] == "fault"
            assert back["mode"] == "autonomous" and back["fault"] is None
            last = peer.connections
            assert [c[1:] for c in peer.commands(connection=last)] == [(0.0, 0.0)]
        finally:
            server.stop()
        tail = [o.message for o in peer.messages(connection=peer.connections)][-3:]
        assert tail[0]["op"] == "publish" and tail[0]["msg"]["linear"]["x"] == 0.0
        assert [m["op"] for m in tail[1:]] == ["unadvertise", "unsubscribe"]
        assert peer.violations == []
        assert "Traceback" not in server.log()
