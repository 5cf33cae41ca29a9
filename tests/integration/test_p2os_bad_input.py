"""Bad input from the robot side: truncated packets, wrong lengths, an unknown subclass in
the SYNC2 reply, a flood of garbage. The driver neither crashes nor blocks the event
loop, never acts on a bad packet, and keeps commanding the robot."""

from __future__ import annotations

import asyncio
import itertools
import random
import struct
import time

import pytest

from tests.integration.test_p2os_driver import connect, run, stream, until
from tests.support.arcos_emulator import ArcosEmulator, packet


class LoopWatch:
    """Measures how late the event loop wakes a 10 ms sleeper: a blocked loop shows."""

    def __init__(self) -> None:
        self.worst = 0.0
        self._task: asyncio.Task | None = None

    async def _run(self) -> None:
        while True:
            t = time.monotonic()
            await asyncio.sleep(0.01)
            self.worst = max(self.worst, time.monotonic() - t - 0.01)

    def __enter__(self) -> LoopWatch:
        self._task = asyncio.get_running_loop().create_task(self._run())
        return self

    def __exit__(self, *exc) -> None:
        self._task.cancel()


def sip(x: int = 0, sonar_count: int = 0, readings: int = 0) -> bytes:
    body = bytes([0x32]) + struct.pack("<HHhhhB", x, 0, 0, 0, 0, 120)
    body += struct.pack("<HHH", 0, 0, 1) + bytes([0, sonar_count])
    return body + bytes(3 * readings) + bytes(5)


def test_truncated_packets_and_wrong_lengths_are_dropped():
    bad = [
        packet(sip(x=20000))[:15],  # truncated, a wild position inside
        packet(sip(x=20000)[:10]),  # a checksum-valid SIP that is too short
        packet(sip(x=20000, sonar_count=9)),  # announces sonar readings it lacks
        b"\xfa\xfb\x01", b"\xfa\xfb\x02\x00",  # lengths below the minimum
        b"\xfa\xfb\xfe" + bytes(20),  # beyond the maximum
        b"\xfa\xfb\xc8" + bytes(40),  # announces 200 bytes, stops short
    ]

    kinds = itertools.cycle(bad)

    def noise() -> bytes:
        return next(kinds)

    async def scenario() -> None:
        with ArcosEmulator("pty", subclass="p3at-sh") as emu:
            driver = await connect(emu)
            statuses: set[str] = set()
            try:
                emu.noise = noise
                with LoopWatch() as watch:
                    end = time.monotonic() + 2.0
                    while time.monotonic() < end:
                        await driver.send(0.3, 0.0, stamp=time.monotonic())
                        statuses.add(driver.status.status)
                        await asyncio.sleep(0.02)
                await driver.stop()
                sent = emu.sips_sent
                assert await until(lambda: emu.sips_sent >= sent + 3)
                x, _, _ = emu.travelled()
                pose = driver.pose
                stats = driver.parser_stats
            finally:
                await driver.close()
            assert statuses == {"connected"}
            assert emu.vel_sp == 0 and x > 0.4
            assert pose.x == pytest.approx(x, abs=0.005)  # no wild position was taken
            assert stats["bad_sips"] >= 2
            assert stats["bad_lengths"] >= 2
            assert watch.worst < 1.0

    run(scenario())


@pytest.mark.parametrize("subclass", ["p3zz-custom", ""])
def test_an_unknown_subclass_falls_back_to_the_defaults_and_says_so(subclass):
    async def scenario() -> None:
        with ArcosEmulator("tcp", subclass=subclass) as emu:
            driver = await connect(emu)
            try:
                status = driver.status
                assert status.status == "connected"
                assert f"unknown robot subclass {subclass!r}" in status.detail
                assert "default conversion factors" in status.detail
                assert status.robot["params"] == "default"
                await stream(driver, 0.4, 0.0, 1.0)
                await driver.stop()
                sent = emu.sips_sent
                assert await until(lambda: emu.sips_sent >= sent + 3)
                x, _, _ = emu.travelled()
                assert driver.pose.x == pytest.approx(x, abs=0.005)  # factor 1.0
            finally:
                await driver.close()

    run(scenario())


def test_a_flood_of_garbage_neither_blocks_the_loop_nor_stops_the_driving():
    rng = random.Random(9)
    chunk = bytearray(rng.getrandbits(8) for _ in range(60_000))
    for _ in range(300):  # plenty of false headers, each with a random length
        i = rng.randrange(0, len(chunk) - 3)
        chunk[i: i + 3] = bytes([0xFA, 0xFB, rng.randrange(256)])
    chunk = bytes(chunk)

    async def scenario() -> None:
        with ArcosEmulator("pty", subclass="p3at-sh") as emu:
            driver = await connect(emu)
            statuses: set[str] = set()
            try:
                emu.noise = lambda: chunk  # 600 KB/s of garbage between the SIPs
                with LoopWatch() as watch:
                    end = time.monotonic() + 3.0
                    while time.monotonic() < end:
                        await driver.send(0.3, 0.0, stamp=time.monotonic())
                        statuses.add(driver.status.status)
                        await asyncio.sleep(0.02)
                    assert emu.vel_sp == 300  # commands still get through
                emu.noise = None
                await driver.stop()
                sent = emu.sips_sent
                assert await until(lambda: emu.sips_sent >= sent + 3)
                x, _, _ = emu.travelled()
                pose = driver.pose
                stats = driver.parser_stats
            finally:
                await driver.close()
            assert statuses == {"connected"}
            assert stats["skipped_bytes"] > 1_000_000
            assert x > 0.5
            assert pose.x == pytest.approx(x, abs=0.005)
            assert emu.bad_packets == 0
            assert watch.worst < 1.0

    run(scenario())
