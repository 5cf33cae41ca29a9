"""End to end: a watch stream -> a real `wristpilot serve --robot p2os:socket://...` (or
the same app served from this process) -> the ARCOS robot emulator. Circle and a forward
roll put VEL > 0 on the wire; when the stream stops, VEL 0 follows within the dead-man
time; a dropped link puts the rig in Autonomous and says why on the watch and in the rig
state; reconnection commands zero first; shutting the server down sends E_STOP, ENABLE 0
and CLOSE. Against each of the emulator's handshakes: the firmware's, a MobileSim-family
simulator's (strict) and a robot left open by an earlier client."""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from tests.support.arcos_emulator import ArcosEmulator
from tests.support.server import InProcessServer, ServerApi, ServerProcess
from tests.support.streams import drive_stream
from tests.support.watch import WatchClient

RIG = "robot"


def wait_state(server: ServerApi, predicate, timeout: float = 10.0) -> dict:
    return server.wait_for(predicate, timeout, rig=RIG)


# The firmware's handshake against a real `wristpilot serve` process, stopped by Ctrl-C;
# the other handshakes against the same app served from this process (stopped the same
# way, without the signal): what they test is the driver's, not the process's.
@pytest.mark.parametrize(("mode", "served"), [("permissive", "process"),
                                              ("strict", "in-process"),
                                              ("open", "in-process")])
def test_watch_drives_the_pioneer_then_dead_man_link_fault_reconnect_and_shutdown(
        tmp_path, migrated_sqlite, mode, served):
    with ArcosEmulator("tcp", name="e2e", subclass="p3at", mode=mode) as emu:
        server: ServerProcess | InProcessServer
        if served == "process":
            server = ServerProcess(tmp_path / "data",
                                   extra_args=["--robot", f"p2os:{emu.url}"]).start()
        else:
            server = InProcessServer(tmp_path / "data", template=migrated_sqlite,
                                     robots=(f"p2os:{emu.url}",)).start()
        try:
            state = wait_state(server, lambda s: s["driver"]["status"] == "connected")
            assert state["driver"]["status"] == "connected", state
            assert state["driver"]["robot"]["subclass"] == "p3at"
            assert state["driver"]["speed_source"] == "measured"
            assert state["fault"] is None
            token = server.pair(RIG)
            samples, _ = drive_stream(hand="right", roll_angle=math.radians(30.0), hold=1.2)

            async def scenario() -> tuple:
                async with WatchClient(server.ws_url, token) as watch:
                    assert watch.welcome["rig"] == RIG
                    t0 = time.monotonic()
                    await watch.stream(samples)
                    last_sample = watch.last_send_monotonic
                    driving = emu.commands("VEL", since=t0)
                    moving = server.rig(RIG)
                    # The stream stops; the socket stays open: only the dead man stops it.
                    stopped = await asyncio.to_thread(
                        emu.wait_for, lambda: emu.vel_sp == 0 and emu.commands(
                            "VEL", since=last_sample), 5.0)
                    assert stopped
                    after = emu.commands("VEL", "RVEL", "STOP", since=last_sample)
                    # The link drops and the robot stays unreachable.
                    emu.refuse = True
                    emu.drop()
                    fault_frame = await watch.wait_for(
                        lambda m: m["type"] == "state" and "reason" in m, timeout=10.0)
                    faulted = await asyncio.to_thread(
                        wait_state, server, lambda s: s["fault"] is not None)
                    # Back: the driver reconnects, the rig stays Autonomous.
                    emu.refuse = False
                    back = await asyncio.to_thread(
                        wait_state, server,
                        lambda s: s["driver"]["status"] == "connected" and emu.session >= 2)
                    cleared = await watch.wait_for(
                        lambda m: m["type"] == "state" and "reason" not in m,
                        timeout=5.0, start=watch.received.index(fault_frame))
                    return (driving, moving, last_sample, after, fault_frame, faulted, back,
                            cleared)

            (driving, moving, last_sample, after, fault_frame, faulted, back,
             cleared) = asyncio.run(scenario())
            assert moving["mode"] == "teleoperated"
            assert max(r.arg for r in driving) > 150  # mm/s, forward
            assert moving["driver"]["last_command"]["v"] > 0.15
            # VEL 0 within the dead-man time (0.5 s) of the last sample, plus scheduling.
            # (Until then the rig keeps commanding from the last fresh attitude.)
            zero = next(r for r in after if r.name == "VEL" and r.arg == 0)
            assert zero.t - last_sample < 1.0, zero.t - last_sample
            assert all(r.arg in (0, None) for r in after[after.index(zero):])
            # The fault: Autonomous, with the reason on the watch and in the rig state.
            assert fault_frame["mode"] == "autonomous"
            assert fault_frame["v"] == 0.0
            assert "robot fault" in fault_frame["reason"]
            assert faulted["mode"] == "autonomous"
            assert "robot fault" in faulted["fault"]["reason"]
            assert faulted["driver"]["status"] == "fault"
            assert faulted["driver"]["detail"]
            # Reconnected: zero first, and nothing but zero while Autonomous.
            assert back["driver"]["status"] == "connected" and back["fault"] is None
            assert back["mode"] == "autonomous"
            assert cleared is not None and cleared["mode"] == "autonomous"
            session = emu.session
            new = emu.commands("VEL", "RVEL", session=session)
            assert [(r.name, r.arg) for r in new[:2]] == [("VEL", 0), ("RVEL", 0)]
            assert {r.arg for r in new} == {0}
        finally:
            stop_began = time.monotonic()
            server.stop()
        tail = emu.commands(since=stop_began)
        names = [r.name for r in tail]
        assert "E_STOP" in names
        assert [(r.name, r.arg) for r in tail[-2:]] == [("ENABLE", 0), ("CLOSE", None)]
        assert emu.state == "sync0" and emu.motors is False
        assert emu.log == []  # nothing ever out of sequence for a strict simulator
        assert "Traceback" not in server.log()
