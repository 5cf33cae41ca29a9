"""The Pioneer driver (server/robots/p2os.py) against the ARCOS robot emulator, over a
real pty and a real TCP socket: the connection sequence, the bytes on the wire, SIP
decoding, keep-alive, link loss and reconnection, the shutdown sequence. The connection
tests run against the emulator's three handshakes: the firmware's permissive one, a
MobileSim-family simulator's strict one (any packet in the handshake is a sync number)
and a robot left open by an earlier client.

Each test runs its own event loop; waits have generous deadlines and the assertions
are on what the robot received (with the emulator's receive times), never on how fast
the machine is."""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from server.robots.p2os import P2osDriver, P2osOptions
from tests.support.arcos_emulator import ArcosEmulator, Received

CONNECT_SEQUENCE = ["SYNC0", "SYNC1", "SYNC2", "OPEN", "SETV", "SETRV", "SETA", "SETA",
                    "SETRA", "SETRA", "VEL", "RVEL", "ENABLE"]
# A robot found open is stopped and closed first: zero, CLOSE.
CLOSE_FIRST = ["VEL", "RVEL", "CLOSE"]
MODES = ["permissive", "strict", "open"]


def connect_sequence(mode: str) -> list[str]:
    """The packets a session starts with, by the emulator's handshake mode."""
    return (CLOSE_FIRST if mode == "open" else []) + CONNECT_SEQUENCE


def run(coro, timeout: float = 40.0):
    return asyncio.run(asyncio.wait_for(coro, timeout))


async def until(predicate, timeout: float = 10.0, interval: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        await asyncio.sleep(interval)
    return bool(predicate())


async def connect(emulator: ArcosEmulator, **kwargs) -> P2osDriver:
    driver = P2osDriver(emulator.url, **kwargs)
    await driver.start()
    assert await until(lambda: driver.status.status == "connected"), driver.status
    return driver


async def stream(driver: P2osDriver, v: float, omega: float, seconds: float,
                 rate: float = 50.0) -> None:
    """Command (v, omega) at the control rate, as the rig does while teleoperated."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        await driver.send(v, omega, stamp=time.monotonic())
        await asyncio.sleep(1.0 / rate)


def motion(received: list[Received]) -> list[tuple[str, int | None]]:
    return [(r.name, r.arg) for r in received if r.name in ("VEL", "RVEL", "STOP", "E_STOP")]


def from_first(name: str, commands: list[tuple[str, int | None]]) -> list:
    """The commands from the first `name` on (earlier ones may still have been in flight
    when the test noted the time)."""
    names = [c[0] for c in commands]
    return commands[names.index(name):] if name in names else []


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("transport", ["pty", "tcp"])
def test_connects_with_the_documented_sequence(transport, mode):
    async def scenario() -> None:
        # "open": an earlier client left the robot driving at 0.3 m/s and 20 deg/s, held
        # only by the firmware's watchdog: any packet but a zero would set it off.
        with ArcosEmulator(transport, name="wp-test", subclass="p3at", mode=mode,
                           leftover=(300, 20)) as emu:
            driver = await connect(emu, options=P2osOptions(max_linear=0.5, accel=0.8))
            try:
                status = driver.status
                expected = connect_sequence(mode)
                assert await until(lambda: len(emu.commands(session=1)) >= len(expected))
                first = emu.commands(session=1)[: len(expected)]
                assert [r.name for r in first] == expected
                by_name = {}
                for r in first:
                    by_name.setdefault(r.name, []).append(r)
                if mode == "open":
                    # Stopped and closed before anything else, so it never moved.
                    assert [r.arg for r in first[:2]] == [0, 0]
                    assert first[2].raw == bytes.fromhex("FAFB03020002")
                    assert emu.last_moving_at == 0.0
                else:
                    # A bare SYNC0 is the very first packet: nothing for a simulator to
                    # take as an out-of-sequence sync number.
                    assert first[0].raw == bytes.fromhex("FAFB03000000")
                assert emu.log == []
                # Limits from the options, zero, motors on.
                assert by_name["SYNC0"][0].raw == bytes.fromhex("FAFB03000000")
                assert by_name["SETV"][0].arg == 500
                assert [r.arg for r in by_name["SETA"]] == [800, -2000]
                assert [r.arg for r in by_name["SETRA"]] == [172, -344]
                assert by_name["SETRV"][0].arg == round(math.degrees(P2osOptions().max_angular))
                assert by_name["ENABLE"][0].raw == bytes.fromhex("FA FB 06 04 3B 01 00 05 3B")
                handshake = status.robot.pop("handshake_s")
                assert status.robot == {"name": "wp-test", "class": "Pioneer",
                                        "subclass": "p3at", "params": "p3at"}
                assert 0.0 < handshake < 10.0
                assert status.speed_source == "measured"
                assert status.to_json()["speed_source"] == "measured"
                assert status.target == emu.url
                assert await until(lambda: driver.status.motors_enabled is True)
                assert driver.status.battery == pytest.approx(12.8)
                assert emu.motors is True
                assert emu.bad_packets == 0
            finally:
                await driver.close()

    run(scenario())


def test_a_lower_top_speed_caps_speed_and_not_the_turn_rate():
    async def scenario() -> None:
        with ArcosEmulator("pty") as emu:
            driver = await connect(emu, options=P2osOptions(max_linear=0.3))
            try:
                assert driver.max_angular == pytest.approx(P2osOptions().max_angular)
                since = time.monotonic()
                await stream(driver, 0.0, 3.5, 0.2)  # full pitch: a spin at max_omega
                assert ("RVEL", round(math.degrees(3.5))) in motion(emu.commands(since=since))
                since = time.monotonic()
                await stream(driver, 0.3, 1.0, 0.2)  # full roll and a turn
                sent = motion(emu.commands(since=since))
                assert ("VEL", 300) in sent and ("RVEL", round(math.degrees(1.0))) in sent
                since = time.monotonic()
                await stream(driver, 0.6, 1.0, 0.2)  # beyond max_v: both scaled, same arc
                sent = motion(emu.commands(since=since))
                assert ("VEL", 300) in sent and ("RVEL", round(math.degrees(0.5))) in sent
            finally:
                await driver.close()

    run(scenario())


def test_the_turn_rate_read_back_is_the_robots_whatever_its_effective_track():
    """A skid steer turns slower than its wheel speeds say over the real track (a P3-AT's
    effective track is about 0.59 m, not 0.4): the rate comes from the heading."""
    async def scenario() -> tuple[float, float]:
        with ArcosEmulator("pty", track_mm=588) as emu:
            driver = await connect(emu)
            try:
                await stream(driver, 0.0, 1.0, 1.0)
                turning = driver.velocity
                await stream(driver, 0.2, 0.0, 1.0)
                return turning, driver.velocity
            finally:
                await driver.close()

    (v_turning, omega), (v_straight, omega_straight) = run(scenario())
    assert omega == pytest.approx(1.0, abs=0.08)
    assert v_turning == pytest.approx(0.0, abs=0.02)
    assert v_straight == pytest.approx(0.2, abs=0.02) and abs(omega_straight) < 0.05


def test_keep_alive_spacing_stays_below_500_ms_while_idle():
    async def scenario() -> list[Received]:
        with ArcosEmulator("pty") as emu:
            driver = await connect(emu)
            try:
                await asyncio.sleep(0.3)  # past the connection sequence
                start = time.monotonic()
                await asyncio.sleep(1.8)
                idle = emu.commands(since=start)
                tripped = emu.watchdog_tripped
            finally:
                await driver.close()
        assert not tripped
        return idle

    idle = run(scenario())
    assert len(idle) >= 5 and {r.name for r in idle} == {"PULSE"}
    gaps = [b.t - a.t for a, b in zip(idle, idle[1:], strict=False)]
    assert max(gaps) < 0.5, gaps


@pytest.mark.parametrize("mode", MODES)
def test_velocities_on_the_wire_in_mm_per_s_and_deg_per_s_with_signs(mode):
    async def phase(emu: ArcosEmulator, driver: P2osDriver, v: float, omega: float,
                    vel: int, rvel: int) -> list[Received]:
        """Stream (v, omega) for a while; the robot's set-points become (vel, rvel)
        and every command streamed says so. The window's VEL/RVEL packets."""
        t = time.monotonic()
        await stream(driver, v, omega, 0.3)
        assert await until(lambda: (emu.vel_sp, emu.rvel_sp) == (vel, rvel))
        await asyncio.sleep(0.05)
        window = emu.commands("VEL", "RVEL", since=t)
        streamed = [(r.name, r.arg) for r in window if (r.name, r.arg) in
                    (("VEL", vel), ("RVEL", rvel))]
        assert len(streamed) >= 10  # at the control rate, not once
        assert [(r.name, r.arg) for r in window[-2:]] == [("VEL", vel), ("RVEL", rvel)]
        return window

    async def scenario() -> None:
        with ArcosEmulator("tcp", mode=mode) as emu:
            driver = await connect(emu)
            try:
                forward = await phase(emu, driver, 0.3, math.radians(20.0), 300, 20)
                assert forward[-2].raw == bytes.fromhex("FA FB 06 0B 3B 2C 01 37 3C")
                assert forward[-1].raw == bytes.fromhex("FA FB 06 15 3B 14 00 29 3B")
                # Backwards and turning right are negative (0x1B and the magnitude).
                back = await phase(emu, driver, -0.25, -0.5, -250, -29)
                assert back[-2].raw[3:7] == bytes.fromhex("0B 1B FA 00")
                assert await until(lambda: emu.v_now < 0 and emu.w_now < 0)
                assert await until(lambda: driver.velocity[0] < -0.2)
                # Beyond the limit: scaled down, keeping the curvature.
                await phase(emu, driver, 5.0, 0.0, 700, 0)
                # Stop: STOP and zero set-points; e-stop: E_STOP and zero set-points.
                t3 = time.monotonic()
                await driver.stop()
                assert await until(lambda: emu.vel_sp == 0)
                await asyncio.sleep(0.1)
                assert from_first("STOP", motion(emu.commands(since=t3))) == [
                    ("STOP", None), ("VEL", 0), ("RVEL", 0)]
                await stream(driver, 0.2, 0.0, 0.1)
                assert await until(lambda: emu.vel_sp == 200)
                t4 = time.monotonic()
                await driver.emergency_stop()
                assert await until(lambda: emu.vel_sp == 0)
                await asyncio.sleep(0.1)
                assert from_first("E_STOP", motion(emu.commands(since=t4))) == [
                    ("E_STOP", None), ("VEL", 0), ("RVEL", 0)]
                assert emu.commands("E_STOP")[-1].raw == bytes.fromhex("FAFB03370037")
                assert driver.status.stopped_at is not None
                # Repeated stops while stopped (the rig's stale ticks) are not re-sent.
                t5 = time.monotonic()
                for _ in range(10):
                    await driver.stop()
                    await asyncio.sleep(0.02)
                await asyncio.sleep(0.1)
                assert motion(emu.commands(since=t5)) == []
            finally:
                await driver.close()
            assert emu.bad_packets == 0

    run(scenario())


def test_a_stale_command_never_reaches_the_robot():
    async def scenario() -> None:
        with ArcosEmulator("pty") as emu:
            driver = await connect(emu)
            try:
                t0 = time.monotonic()
                assert await driver.send(0.5, 0.0, stamp=time.monotonic() - 1.0) is False
                await asyncio.sleep(0.3)
                assert motion(emu.commands(since=t0)) == []
            finally:
                await driver.close()

    run(scenario())


def test_the_drivers_own_watchdog_zeroes_when_commands_stop():
    async def scenario() -> tuple[Received, Received]:
        with ArcosEmulator("pty") as emu:
            driver = await connect(emu)
            try:
                await driver.send(0.4, 0.0)
                assert await until(lambda: emu.vel_sp == 400)
                assert await until(lambda: emu.vel_sp == 0, timeout=5.0)
                last_command = emu.commands("VEL")[-2]
                zero = emu.commands("VEL")[-1]
            finally:
                await driver.close()
            return last_command, zero

    last_command, zero = run(scenario())
    assert (last_command.arg, zero.arg) == (400, 0)
    assert zero.t - last_command.t >= 0.3  # it waited for the watchdog time (0.5 s)


@pytest.mark.parametrize("subclass", ["p3at", "p3at-sh"])
def test_odometry_follows_the_robot_across_counter_wrap_around(subclass):
    async def scenario() -> None:
        # Counters start near both wraps: x near 0 and the heading near +180 degrees, so
        # driving forward runs x below 0 (to 32767) and turning left crosses +-2048.
        with ArcosEmulator("pty", subclass=subclass, start_x=300, start_y=32700,
                           start_heading=2040) as emu:
            driver = await connect(emu)
            try:
                await stream(driver, 0.5, 0.3, 2.0)
                await driver.stop()
                sent = emu.sips_sent
                assert await until(lambda: emu.sips_sent >= sent + 3)
                x, y, theta = emu.travelled()
                pose = driver.pose
                raw_x, _, raw_th = emu.raw_position()
            finally:
                await driver.close()
        assert raw_x > 30000 and raw_th < 0  # both counters did wrap
        assert x > 0.8  # about 1 m driven
        tolerance = 0.01
        assert pose.x == pytest.approx(x, abs=tolerance)
        assert pose.y == pytest.approx(y, abs=tolerance)
        assert pose.theta == pytest.approx(theta, abs=0.01)

    run(scenario())


def test_status_reports_battery_stall_bumpers_and_the_robots_own_stop():
    async def scenario() -> None:
        with ArcosEmulator("tcp") as emu:
            driver = await connect(emu)
            try:
                assert await until(lambda: driver.status.motors_enabled is True)
                with emu.lock:
                    emu.battery_dv = 117
                    emu.stall_bumpers = 0x0001 | (1 << (8 + 3)) | (1 << 2)
                assert await until(lambda: driver.status.battery == pytest.approx(11.7))
                status = driver.status
                assert status.stall == {"left": True, "right": False}
                assert status.bumpers == {"front": [3], "rear": [2]}
                assert status.status == "connected"
                json = status.to_json()
                assert json["kind"] == "p2os" and json["battery"] == pytest.approx(11.7)
                # The robot's STOP button: a fault, and the motors go off with it.
                with emu.lock:
                    emu.stop_button = True
                assert await until(lambda: driver.status.status == "fault")
                assert "STOP button" in driver.status.detail
                with emu.lock:
                    emu.stop_button = False
                assert await until(lambda: "motors disabled" in driver.status.detail)
                assert driver.status.status == "fault"
                assert driver.status.stop_button is False
            finally:
                await driver.close()

    run(scenario())


def test_corrupted_bytes_and_bad_checksums_are_ignored():
    count = 0

    def corrupt(framed: bytes) -> bytes:
        nonlocal count
        count += 1
        if count % 2:
            return framed
        wild = bytearray(framed)
        wild[4] ^= 0x55  # a jump in XPOS, so the checksum no longer matches
        return b"\x00\xfa\xfb\x05\x13garbage\xfa" + bytes(wild) + b"\xfb\xfa"

    async def scenario() -> None:
        with ArcosEmulator("pty", subclass="p3at-sh") as emu:
            driver = await connect(emu)
            try:
                emu.corrupt = corrupt
                await stream(driver, 0.4, 0.0, 1.5)
                await driver.stop()
                sent = emu.sips_sent
                assert await until(lambda: emu.sips_sent >= sent + 4)
                x, y, _ = emu.travelled()
                pose = driver.pose
                assert driver.status.status == "connected"
                stats = driver.parser_stats
            finally:
                await driver.close()
        assert stats["bad_checksums"] >= 5 and stats["skipped_bytes"] > 50
        assert x > 0.4
        assert pose.x == pytest.approx(x, abs=0.005)
        assert pose.y == pytest.approx(y, abs=0.005)

    run(scenario())


@pytest.mark.parametrize("mode", MODES)
def test_a_dropped_tcp_link_is_reported_and_reconnected_with_zero_first(mode):
    async def scenario() -> None:
        # "open": behind a serial-to-TCP bridge the robot stays open when the TCP link
        # drops, with the set-point it had (0.3 m/s) waiting for any packet.
        with ArcosEmulator("tcp", mode=mode, leftover=(300, 0)) as emu:
            driver = await connect(emu)
            try:
                await stream(driver, 0.3, 0.0, 0.5)
                pose_before = driver.pose
                emu.drop()
                assert await until(lambda: driver.status.status == "fault", timeout=5.0)
                assert "link lost" in driver.status.detail
                assert driver.velocity == (0.0, 0.0)
                assert await until(lambda: emu.session == 2 and
                                   driver.status.status == "connected", timeout=10.0)
                expected = connect_sequence(mode)
                # The driver says connected once ENABLE is written, not received.
                assert await until(lambda: len(emu.commands(session=2)) >= len(expected))
                second = emu.commands(session=2)
                assert [r.name for r in second[: len(expected)]] == expected
                assert emu.log == []
                if mode == "open":  # the reconnection never set it off again
                    assert emu.last_moving_at < emu.session_started
                # Nothing but zeros reaches the robot until a new command is sent.
                await asyncio.sleep(0.5)
                assert {arg for name, arg in motion(emu.commands(session=2))} == {0}
                assert driver.pose.x == pytest.approx(pose_before.x, abs=0.05)
                await stream(driver, 0.2, 0.0, 0.2)
                assert ("VEL", 200) in motion(emu.commands(session=2))
            finally:
                await driver.close()

    run(scenario())


def test_a_robot_that_still_hears_us_when_we_no_longer_hear_it_is_stopped_at_once():
    """A broken receive wire: the robot obeys, but every status packet arrives corrupt.
    When the link is given up, the robot gets STOP and zero then, not at the reconnect's
    first SYNC half a second later."""
    async def scenario() -> None:
        with ArcosEmulator("pty") as emu:
            driver = await connect(emu)
            try:
                await stream(driver, 0.3, 0.0, 0.3)
                assert await until(lambda: emu.vel_sp == 300)
                emu.corrupt = lambda framed: framed[:-1] + bytes([framed[-1] ^ 0xFF])
                cut = time.monotonic()
                assert await until(lambda: driver.status.status == "fault", timeout=5.0)
                assert await until(lambda: emu.vel_sp == 0, timeout=5.0)
                # The fault shows before the STOP goes out (and the driver's own watchdog
                # may have zeroed the set-point already): wait for the STOP itself.
                assert await until(lambda: emu.commands("STOP", since=cut), timeout=5.0)
                after = [(r.name, r.arg) for r in emu.commands(since=cut)
                         if r.name not in ("PULSE", "VEL", "RVEL") or r.arg == 0]
                names = [name for name, _ in after]
                assert "STOP" in names
                if "SYNC0" in names:  # the reconnect came after the stop, not before
                    assert names.index("STOP") < names.index("SYNC0")
            finally:
                await driver.close()

    run(scenario())


def test_a_silent_serial_link_is_detected_and_the_robot_resynced_after_it_returns():
    async def scenario() -> None:
        with ArcosEmulator("pty") as emu:
            driver = await connect(emu)
            try:
                await stream(driver, 0.3, 0.0, 0.3)
                emu.silent = True  # cable pulled: the robot still thinks it is open
                assert await until(lambda: driver.status.status == "fault", timeout=5.0)
                assert "no data from the robot" in driver.status.detail
                # The firmware's own watchdog stops the robot meanwhile.
                assert await until(lambda: emu.watchdog_tripped, timeout=5.0)
                back = time.monotonic()
                emu.silent = False
                assert await until(lambda: driver.status.status == "connected",
                                   timeout=15.0)
                after = emu.commands(since=back)
                # Zero before anything (the open robot resumes set-points on any packet),
                # then CLOSE because it is still open, then a fresh handshake.
                assert [(r.name, r.arg) for r in after[:2]] == [("VEL", 0), ("RVEL", 0)]
                names = [r.name for r in after]
                assert "CLOSE" in names
                tail = names[names.index("CLOSE"):]
                for name in ("SYNC0", "SYNC1", "SYNC2", "OPEN", "ENABLE"):
                    assert name in tail
                assert {arg for name, arg in motion(after)} == {0}
                assert emu.vel_sp == 0 and emu.motors is True
                assert emu.last_moving_at < back  # it never moved again
            finally:
                await driver.close()

    run(scenario())


@pytest.mark.parametrize(("transport", "mode"), [("pty", "permissive"), ("tcp", "permissive"),
                                               ("tcp", "strict"), ("pty", "open")])
def test_close_stops_disables_the_motors_and_closes(transport, mode):
    async def scenario() -> None:
        with ArcosEmulator(transport, mode=mode) as emu:
            driver = await connect(emu)
            await stream(driver, 0.3, 0.1, 0.3)
            await driver.close()
            assert await until(lambda: emu.state == "sync0")
            tail = [(r.name, r.arg) for r in emu.commands()[-5:]]
            assert tail == [("STOP", None), ("VEL", 0), ("RVEL", 0), ("ENABLE", 0),
                            ("CLOSE", None)]
            assert emu.motors is False and emu.vel_sp == 0
            assert driver.status.status == "disconnected"

    run(scenario())


def test_an_open_robot_that_only_answers_sync0_with_sips_is_closed_and_resynced():
    """A robot that stays quiet until it hears something: the listen before SYNC0 sees
    nothing, its SIPs come in reply to SYNC0. Zero and CLOSE follow at once, before any
    SYNC1, and the handshake starts again with a bare SYNC0."""
    async def scenario() -> None:
        with ArcosEmulator("pty", mode="open", quiet_when_tripped=True) as emu:
            driver = await connect(emu)
            try:
                count = 4 + len(CONNECT_SEQUENCE)
                assert await until(lambda: len(emu.commands(session=1)) >= count)
                received = emu.commands(session=1)
                names = [r.name for r in received]
                # The SYNC0 bytes are a PULSE to an open robot (it names them so).
                assert names[:4] == ["PULSE", "VEL", "RVEL", "CLOSE"]
                assert received[0].raw == bytes.fromhex("FAFB03000000")
                assert names[4: count] == CONNECT_SEQUENCE
                zero = emu.commands("VEL")[0]
                assert (zero.arg, zero.state) == (0, "open")
                assert emu.commands("CLOSE")[0].state == "open"
                assert driver.status.status == "connected"
            finally:
                await driver.close()

    run(scenario())


def test_a_simulator_derailed_by_a_stray_packet_is_not_what_the_driver_meets():
    """The strict emulator really derails on the sequence the driver used to send (VEL 0
    and RVEL 0 before SYNC0): the check that the connection tests above prove something."""
    async def scenario() -> None:
        with ArcosEmulator("tcp", mode="strict") as emu:
            import serial

            port = serial.serial_for_url(emu.url, timeout=0.05)
            try:
                from server.robots import arcos
                parser = arcos.PacketParser()
                port.write(arcos.vel(0.0) + arcos.rvel(0.0) + arcos.SYNC0_PACKET)
                replies: list[bytes] = []
                deadline = time.monotonic() + 5.0
                while len(replies) < 3 and time.monotonic() < deadline:
                    replies += parser.feed(port.read(64))
                assert replies[0] == bytes([11])  # the echo the old driver refused
                assert emu.log[0] == ("out of sequence SYNC packet: got 11, expecting 0. "
                                      "Will send 11")
            finally:
                port.close()
        driver_emu = ArcosEmulator("tcp", mode="strict")
        with driver_emu as emu:
            driver = await connect(emu)
            try:
                assert emu.log == [] and emu.state == "open"
            finally:
                await driver.close()

    run(scenario())


def test_a_port_that_cannot_be_opened_is_a_fault_that_keeps_retrying():
    async def scenario() -> None:
        driver = P2osDriver("/dev/wristpilot-no-such-port", backoff=(0.1, 0.2))
        await driver.start()
        try:
            assert await until(lambda: driver.status.status == "fault")
            assert "cannot open /dev/wristpilot-no-such-port" in driver.status.detail
            assert driver.pose.x == 0.0 and driver.velocity == (0.0, 0.0)
        finally:
            t0 = time.monotonic()
            await driver.close()
        assert time.monotonic() - t0 < 5.0
        assert driver.status.status == "disconnected"

    run(scenario())
