"""The Pioneer driver's figures, measured against the ARCOS emulator in strict
(MobileSim-family) mode: handshake time, zero-command latency and pose agreement.

    .venv/bin/python -m tests.support.p2os_figures [--runs 5]

- handshake: port open to the first SIP after OPEN (the driver's handshake_s: the quiet
  listen for an open robot included), each run on a fresh TCP connection;
- zero latency, driver: the rig's last send() to VEL 0 received by the robot (the driver's
  0.5 s watchdog);
- zero latency, end to end: the watch's last IMU sample to VEL 0 received by the robot,
  through a real `wristpilot serve --robot p2os:socket://...` (the 0.5 s dead man);
- pose agreement: the driver's odometry against the emulator's true pose after about a
  metre of driving and turning.

The emulator stops at once, so the robot's own deceleration (the SETA sent) is not in
these figures; on a Pioneer it adds v / decel to the standstill time. Figures on a loaded
machine include its scheduling delays: they are upper bounds, not the protocol's cost.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics
import tempfile
import time
from pathlib import Path

from server.robots.p2os import P2osDriver
from tests.support.arcos_emulator import ArcosEmulator


async def _until(predicate, timeout: float = 15.0) -> bool:  # noqa: ANN001
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        await asyncio.sleep(0.005)
    return bool(predicate())


async def _driver_run(emu: ArcosEmulator) -> tuple[float, float, float, float]:
    """(handshake s, zero latency s, position error m, heading error rad) of one run."""
    driver = P2osDriver(emu.url)
    await driver.start()
    try:
        if not await _until(lambda: driver.status.ready):
            raise RuntimeError(f"no connection: {driver.status}")
        handshake = driver.handshake_s or math.nan
        start_pose = emu.travelled()
        start_odom = driver.pose
        # About a metre: forward, a left arc, forward, at the control rate (50 Hz).
        last = 0.0
        for v, omega, seconds in ((0.4, 0.0, 1.0), (0.3, 0.8, 1.5), (0.4, 0.0, 1.0)):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                await driver.send(v, omega, stamp=time.monotonic())
                last = time.monotonic()
                await asyncio.sleep(0.02)
        if not await _until(lambda: any(r.arg == 0 for r in emu.commands("VEL", since=last))):
            raise RuntimeError("no zero reached the robot")
        zero = next(r for r in emu.commands("VEL", since=last) if r.arg == 0)
        sent = emu.sips_sent
        await _until(lambda: emu.sips_sent >= sent + 3)  # the stopped robot's SIPs read
        x, y, theta = emu.travelled()
        pose = driver.pose
        # A new driver's odometry starts at the origin, heading along x, where the robot
        # was at connection: the emulator's true motion in that frame.
        x0, y0, th0 = start_pose
        c, s = math.cos(-th0), math.sin(-th0)
        true_x, true_y = c * (x - x0) - s * (y - y0), s * (x - x0) + c * (y - y0)
        dx, dy = true_x - (pose.x - start_odom.x), true_y - (pose.y - start_odom.y)
        dth = math.remainder((theta - th0) - (pose.theta - start_odom.theta), math.tau)
        return handshake, zero.t - last, math.hypot(dx, dy), abs(dth)
    finally:
        await driver.close()


def _end_to_end(emu: ArcosEmulator) -> float:
    """The watch's last sample to VEL 0 on the wire, through a real server (s)."""
    from tests.support.server import ServerProcess
    from tests.support.streams import drive_stream
    from tests.support.watch import WatchClient

    with tempfile.TemporaryDirectory() as tmp:
        server = ServerProcess(Path(tmp) / "data",
                               extra_args=["--robot", f"p2os:{emu.url}"]).start()
        try:
            server.wait_for(lambda s: s["driver"]["status"] == "connected", 15.0,
                            rig="robot")
            token = server.pair("robot")
            samples, _ = drive_stream(hand="right", roll_angle=math.radians(30.0), hold=1.2)

            async def scenario() -> float:
                async with WatchClient(server.ws_url, token) as watch:
                    await watch.stream(samples)
                    last = watch.last_send_monotonic
                    ok = await asyncio.to_thread(emu.wait_for, lambda: any(
                        r.arg == 0 for r in emu.commands("VEL", since=last)), 10.0)
                    if not ok:
                        raise RuntimeError("no zero reached the robot")
                    zero = next(r for r in emu.commands("VEL", since=last) if r.arg == 0)
                    return zero.t - last

            return asyncio.run(scenario())
        finally:
            server.stop()


def _summary(name: str, values: list[float], unit: str, scale: float = 1.0) -> str:
    scaled = [v * scale for v in values]
    return (f"{name}: median {statistics.median(scaled):.3g} {unit}, "
            f"range {min(scaled):.3g} to {max(scaled):.3g} {unit} (n={len(values)})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--no-server", action="store_true",
                        help="skip the end-to-end figure (it starts a server)")
    args = parser.parse_args()
    handshakes, zeros, positions, headings, e2e = [], [], [], [], []
    with ArcosEmulator("tcp", mode="strict", subclass="p3at") as emu:
        for _ in range(args.runs):
            h, z, p, t = asyncio.run(_driver_run(emu))
            handshakes.append(h)
            zeros.append(z)
            positions.append(p)
            headings.append(t)
        if emu.log:
            raise RuntimeError(f"the strict emulator complained: {emu.log}")
        if not args.no_server:
            for _ in range(min(args.runs, 3)):
                e2e.append(_end_to_end(emu))
    print("against the ARCOS emulator in strict (MobileSim-family) mode, over TCP")
    print(_summary("handshake (port open to first SIP, 0.3 s listen included)",
                   handshakes, "s"))
    print(_summary("zero latency, last send() to VEL 0 on the wire", zeros, "s"))
    if e2e:
        print(_summary("zero latency, last watch sample to VEL 0 on the wire", e2e, "s"))
    print(_summary("pose agreement after about 1.3 m, position", positions, "mm", 1000.0))
    print(_summary("pose agreement, heading", headings, "deg", math.degrees(1.0)))


if __name__ == "__main__":
    main()
