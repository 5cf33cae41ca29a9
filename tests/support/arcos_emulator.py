"""A Pioneer robot emulator for tests: the robot side of ARCOS over a pty or TCP.

It speaks real ARCOS bytes (its own framing and checksum code, written from
docs/p2os.md, independent of server/robots/arcos.py so the two check each other):
the SYNC0/1/2 echoes and the SYNC2 reply with name, class and subclass; OPEN, CLOSE,
ENABLE, the motion and limit commands; a standard SIP every 100 ms while open, with
positions in the subclass's units, wrapping 15-bit counters, wheel velocities, battery,
stall/bumper bits and flags; the firmware watchdog (stops after 2 s without a packet,
resumes the set-points when packets arrive again). Every packet received is recorded
with its receive time, so tests assert on what reached the robot.

Three handshake behaviours (`mode`), because real peers differ:
- "permissive" (the Pioneer firmware as the manual describes it): in the sync states
  anything but the expected SYNC is ignored (in SYNC1/SYNC2 it restarts at SYNC0).
- "strict" (MobileSim 0.9.8's open successor, AMRISim): every packet received during the
  handshake is taken as a sync number. One out of order is logged as "out of sequence
  SYNC packet: got 11, expecting 0. Will send 11", echoed as a packet of that number,
  and the sequence continues from it (expecting 12 next): a VEL 0 sent before SYNC0
  derails it, the echo never matches and no SIP ever comes, until a bare SYNC0 restarts
  the count.
- "open" (a real robot left open by an earlier client): every session starts open, with
  the motors on, the watchdog tripped and the set-points the earlier client left
  (`leftover`); SYNC0 is just a PULSE to it (it resumes those set-points), and it keeps
  sending SIPs until it receives CLOSE. `quiet_when_tripped` makes it send no SIPs while
  its watchdog is tripped, so that only the reply to SYNC0 shows it is open.

Faults for tests: inject raw bytes or garbage, corrupt SIPs, go silent (a cable
pulled), drop the TCP connection, hang up on new ones.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import socket
import struct
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass

SYNC_NAMES = {0: "SYNC0", 1: "SYNC1", 2: "SYNC2"}
OPEN_NAMES = {0: "PULSE", 1: "OPEN", 2: "CLOSE", 4: "ENABLE", 5: "SETA", 6: "SETV",
              10: "SETRV", 11: "VEL", 21: "RVEL", 23: "SETRA", 29: "STOP", 32: "VEL2",
              55: "E_STOP"}
DIST_CONV = {"p3at": 0.465, "p3at-sh": 1.0}  # mm per position unit
MODES = ("permissive", "strict", "open")
ANGLE_UNIT = 2.0 * math.pi / 4096.0


def ck(body: bytes) -> int:
    total = 0
    i = 0
    while i + 1 < len(body):
        total = (total + ((body[i] << 8) | body[i + 1])) & 0xFFFF
        i += 2
    if i < len(body):
        total ^= body[i]
    return total


def packet(body: bytes) -> bytes:
    return bytes([0xFA, 0xFB, len(body) + 2]) + body + bytes([ck(body) >> 8, ck(body) & 0xFF])


def int_arg(value: int) -> bytes:
    return bytes([0x1B if value < 0 else 0x3B]) + struct.pack("<H", abs(value))


@dataclass(frozen=True)
class Received:
    t: float  # monotonic receive time
    session: int  # TCP connection number (a pty has one)
    # robot state when it arrived: sync0, sync1, sync2, ready, open (strict: derailed)
    state: str
    name: str  # SYNC0.. in the sync states, OPEN/VEL/... once open
    number: int
    arg: int | None
    raw: bytes


class ArcosEmulator:
    def __init__(self, transport: str = "pty", name: str = "emu", robot_class: str = "Pioneer",
                 subclass: str = "p3at", sip_period: float = 0.1, watchdog: float = 2.0,
                 start_x: int = 0, start_y: int = 0, start_heading: int = 0,
                 track_mm: float = 400.0, mode: str = "permissive",
                 leftover: tuple[int, int] = (0, 0), quiet_when_tripped: bool = False) -> None:
        assert transport in ("pty", "tcp")
        assert mode in MODES, mode
        self.transport = transport
        self.mode = mode
        self.leftover = leftover  # "open": (VEL mm/s, RVEL deg/s) left by an earlier client
        self.quiet_when_tripped = quiet_when_tripped
        self.log: list[str] = []  # what the simulator would log (strict mode's complaints)
        self.sync_expected = 0  # strict: the sync number it expects next
        self.session_started = 0.0  # monotonic time the current session began
        self.identity = (name, robot_class, subclass)
        self.dist_conv = DIST_CONV.get(subclass, 1.0)
        self.sip_period = sip_period
        self.watchdog = watchdog
        self.track_mm = track_mm
        self.start_raw = (start_x, start_y, start_heading)
        self.lock = threading.RLock()
        self.received: list[Received] = []
        self.bad_packets = 0  # packets from the client that failed the checksum
        self.sips_sent = 0
        self.session = 0
        self.state = "sync0"
        # Motion: set-points and limits in mm/s and deg/s, pose in mm and rad.
        self.vel_sp = 0
        self.rvel_sp = 0
        self.max_vel = 1200
        self.max_rvel = 300
        self.motors = False
        self.watchdog_tripped = False
        self.x_mm = 0.0
        self.y_mm = 0.0
        self.theta = 0.0
        self.v_now = 0.0
        self.w_now = 0.0
        self.last_moving_at = 0.0  # monotonic time the robot last moved
        # What the SIPs report besides motion (tests change these).
        self.battery_dv = 128
        self.stall_bumpers = 0
        self.stop_button = False
        self.extra_flags = 0
        self.sonar: list[tuple[int, int]] = []
        self.corrupt: Callable[[bytes], bytes] | None = None  # applied to each framed SIP
        self.silent = False  # cable pulled: read and discard, send nothing
        self.noise: Callable[[], bytes] | None = None  # garbage sent before each SIP
        self.refuse = False  # TCP: hang up on every new connection (robot down)
        self.refused = 0
        self._inbuf = bytearray()
        self._outbuf = bytearray()
        self._last_rx = time.monotonic()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._client: socket.socket | None = None
        self._listener: socket.socket | None = None
        self._master = self._slave = -1
        self.url = ""

    # Life cycle ---------------------------------------------------------------------

    def start(self) -> ArcosEmulator:
        if self.transport == "pty":
            self._master, self._slave = os.openpty()
            tty.setraw(self._slave)
            os.set_blocking(self._master, False)
            self.url = os.ttyname(self._slave)
            self.session = 1
            with self.lock:
                self._new_session()
        else:
            self._listener = socket.socket()
            self._listener.bind(("127.0.0.1", 0))
            self._listener.listen(4)
            self.url = f"socket://127.0.0.1:{self._listener.getsockname()[1]}"
        self._thread = threading.Thread(target=self._run, name="arcos-emulator", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5)
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        for sock in (self._client, self._listener):
            if sock is not None:
                with contextlib.suppress(OSError):
                    sock.close()

    def __enter__(self) -> ArcosEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # Test controls ------------------------------------------------------------------

    def inject(self, data: bytes) -> None:
        """Send raw bytes to the client now (garbage, hand-made packets)."""
        with self.lock:
            self._outbuf += data

    def send_packet(self, body: bytes) -> None:
        self.inject(packet(body))

    def drop(self) -> None:
        """Close the TCP connection (the robot side hangs up)."""
        with self.lock:
            if self._client is not None:
                with contextlib.suppress(OSError):
                    self._client.shutdown(socket.SHUT_RDWR)
                self._client.close()
                self._client = None
                self._outbuf.clear()

    @property
    def connected(self) -> bool:
        return self.transport == "pty" or self._client is not None

    def commands(self, *names: str, session: int | None = None,
                 since: float | None = None) -> list[Received]:
        with self.lock:
            return [r for r in self.received
                    if (not names or r.name in names)
                    and (session is None or r.session == session)
                    and (since is None or r.t >= since)]

    def wait_for(self, predicate: Callable[[], object], timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                if predicate():
                    return True
            time.sleep(0.01)
        with self.lock:
            return bool(predicate())

    def travelled(self) -> tuple[float, float, float]:
        """(x, y, theta) in m and rad since the start, in the frame where the robot
        started at the origin heading along x (what the driver's odometry reports)."""
        with self.lock:
            c = math.cos(-self.start_raw[2] * ANGLE_UNIT)
            s = math.sin(-self.start_raw[2] * ANGLE_UNIT)
            x, y = self.x_mm / 1000.0, self.y_mm / 1000.0
            theta = math.atan2(math.sin(self.theta), math.cos(self.theta))
            return c * x - s * y, s * x + c * y, theta

    def raw_position(self) -> tuple[int, int, int]:
        """The counters a SIP would carry now."""
        sx, sy, sth = self.start_raw
        x = (sx + round(self.x_mm / self.dist_conv)) % 32768
        y = (sy + round(self.y_mm / self.dist_conv)) % 32768
        th = (sth + round(self.theta / ANGLE_UNIT) + 2048) % 4096 - 2048
        return x, y, th

    # The robot ----------------------------------------------------------------------

    def _run(self) -> None:
        next_sip = time.monotonic() + self.sip_period
        last_step = time.monotonic()
        was_silent = self.silent
        while not self._stop.is_set():
            if was_silent and not self.silent:
                # The cable is back: the robot's next SIP is the first thing on the line
                # (the soonest a real robot's next 100 ms SIP could come).
                next_sip = time.monotonic()
            was_silent = self.silent
            rfds: list = []
            wfds: list = []
            with self.lock:
                if self.transport == "pty":
                    rfds.append(self._master)
                    if self._outbuf:
                        wfds.append(self._master)
                else:
                    rfds.append(self._listener)
                    if self._client is not None:
                        rfds.append(self._client)
                        if self._outbuf:
                            wfds.append(self._client)
            timeout = max(0.0, min(0.02, next_sip - time.monotonic()))
            try:
                readable, writable, _ = select.select(rfds, wfds, [], timeout)
            except (OSError, ValueError):
                readable, writable = [], []
            for fd in readable:
                if fd is self._listener:
                    self._accept()
                else:
                    self._read(fd)
            for fd in writable:
                self._flush(fd)
            now = time.monotonic()
            with self.lock:
                self._step(now - last_step)
                last_step = now
                if now - self._last_rx > self.watchdog and self.state == "open":
                    self.watchdog_tripped = True
                if now >= next_sip:
                    next_sip = max(next_sip + self.sip_period, now)
                    quiet = self.quiet_when_tripped and self.watchdog_tripped
                    if (self.state == "open" and not self.silent and self.connected
                            and not quiet):
                        self._send_sip()

    def _accept(self) -> None:
        client, _ = self._listener.accept()
        if self.refuse:
            client.close()
            self.refused += 1
            return
        client.setblocking(False)
        with self.lock:
            if self._client is not None:
                self._client.close()
            self._client = client
            self.session += 1
            self._new_session()

    def _new_session(self) -> None:
        self.session_started = time.monotonic()
        self._inbuf.clear()
        self._outbuf.clear()
        self.sync_expected = 0
        if self.mode == "open":
            # Left open by an earlier client that vanished: motors on, stopped only by
            # the firmware watchdog, the old set-points waiting for any packet.
            self.state = "open"
            self.vel_sp, self.rvel_sp = self.leftover
            self.motors = True
            self.watchdog_tripped = True
            self._last_rx = time.monotonic() - self.watchdog
        else:
            self.state = "sync0"
            self.vel_sp = self.rvel_sp = 0
            self.motors = False
            self.watchdog_tripped = False

    def _read(self, fd) -> None:  # noqa: ANN001
        try:
            data = os.read(fd, 65536) if isinstance(fd, int) else fd.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            if not isinstance(fd, int):
                with self.lock:
                    if self._client is fd:
                        self._client.close()
                        self._client = None
            return
        now = time.monotonic()
        with self.lock:
            if self.silent:
                return
            self._inbuf += data
            self._parse(now)

    def _flush(self, fd) -> None:  # noqa: ANN001
        with self.lock:
            data = bytes(self._outbuf[:4096])
        try:
            n = os.write(fd, data) if isinstance(fd, int) else fd.send(data)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            return
        with self.lock:
            del self._outbuf[:n]

    def _parse(self, now: float) -> None:
        buf = self._inbuf
        while True:
            start = buf.find(b"\xfa\xfb")
            if start < 0:
                del buf[: max(0, len(buf) - 1)]
                return
            del buf[:start]
            if len(buf) < 3:
                return
            n = buf[2]
            if n < 3:
                del buf[:1]
                self.bad_packets += 1
                continue
            if len(buf) < 3 + n:
                return
            body = bytes(buf[3: 1 + n])
            if ck(body) != (buf[1 + n] << 8 | buf[2 + n]):
                self.bad_packets += 1
                del buf[:1]
                continue
            raw = bytes(buf[: 3 + n])
            del buf[: 3 + n]
            self._on_packet(body, raw, now)

    def _on_packet(self, body: bytes, raw: bytes, now: float) -> None:
        number = body[0]
        arg = None
        if len(body) >= 4 and body[1] in (0x3B, 0x1B):
            arg = struct.unpack_from("<H", body, 2)[0] * (-1 if body[1] == 0x1B else 1)
        state = self.state
        if state == "open" or (state == "ready" and number == 1):
            name = OPEN_NAMES.get(number, f"#{number}")
        else:
            name = SYNC_NAMES.get(number) or OPEN_NAMES.get(number, f"#{number}")
        self.received.append(Received(now, self.session, state, name, number, arg, raw))
        self._last_rx = now
        if state == "open":
            self.watchdog_tripped = False
            self._command(number, arg)
        elif self.mode == "strict" and state != "ready":
            self._strict_sync(number)
        elif state == "ready" and number == 1:
            self.state = "open"
            self.motors = False
        elif number == 0 and len(body) == 1:
            self._reply(b"\x00")
            self.state = "sync1"
        elif state == "sync1" and number == 1 and len(body) == 1:
            self._reply(b"\x01")
            self.state = "sync2"
        elif state == "sync2" and number == 2 and len(body) == 1:
            self._reply(self._sync2_reply())
            self.state = "ready"
        elif state in ("sync1", "sync2"):
            self.state = "sync0"

    def _strict_sync(self, number: int) -> None:
        """The simulator's handshake: whatever arrives is the next sync number."""
        if number != self.sync_expected:
            self.log.append(f"out of sequence SYNC packet: got {number}, expecting "
                            f"{self.sync_expected}. Will send {number}")
        if number == 2:
            self._reply(self._sync2_reply())
            self.state = "ready"
            self.sync_expected = 0
            return
        self._reply(bytes([number]))
        self.sync_expected = number + 1
        # Past 2 nothing the client sends completes the handshake but a fresh SYNC0.
        self.state = {1: "sync1", 2: "sync2"}.get(self.sync_expected, "derailed")

    def _sync2_reply(self) -> bytes:
        name_, cls, sub = self.identity
        return b"\x02" + b"".join(s.encode("latin-1") + b"\x00" for s in (name_, cls, sub))

    def _reply(self, body: bytes) -> None:
        if not self.silent:
            self._outbuf += packet(body)

    def _command(self, number: int, arg: int | None) -> None:
        if number == 2:  # CLOSE
            self.state = "sync0"
            self.sync_expected = 0
            self.vel_sp = self.rvel_sp = 0
            self.motors = False
        elif number == 4:
            self.motors = bool(arg) and not self.stop_button
        elif number == 6 and arg is not None:
            self.max_vel = abs(arg)
        elif number == 10 and arg is not None:
            self.max_rvel = abs(arg)
        elif number == 11 and arg is not None:
            self.vel_sp = arg
        elif number == 21 and arg is not None:
            self.rvel_sp = arg
        elif number in (29, 55):
            self.vel_sp = self.rvel_sp = 0

    def _step(self, dt: float) -> None:
        moving = (self.state == "open" and self.motors and not self.watchdog_tripped
                  and not self.stop_button)
        if moving:
            v = max(-self.max_vel, min(self.max_vel, self.vel_sp))
            w = math.radians(max(-self.max_rvel, min(self.max_rvel, self.rvel_sp)))
        else:
            v = w = 0.0
        if self.stop_button:
            self.motors = False
        self.v_now, self.w_now = v, w
        if dt <= 0 or (v == 0 and w == 0):
            return
        self.last_moving_at = time.monotonic()
        # Positions are in the counters' frame, where the robot started at start_heading.
        th = self.start_raw[2] * ANGLE_UNIT + self.theta
        if abs(w) < 1e-12:
            self.x_mm += v * dt * math.cos(th)
            self.y_mm += v * dt * math.sin(th)
        else:
            th2 = th + w * dt
            self.x_mm += v / w * (math.sin(th2) - math.sin(th))
            self.y_mm -= v / w * (math.cos(th2) - math.cos(th))
            self.theta += w * dt

    def _send_sip(self) -> None:
        x, y, th = self.raw_position()
        left = round(self.v_now - self.w_now * self.track_mm / 2)
        right = round(self.v_now + self.w_now * self.track_mm / 2)
        flags = (1 if self.motors else 0) | (0x20 if self.stop_button else 0) | self.extra_flags
        moving = self.v_now != 0 or self.w_now != 0
        body = bytes([0x33 if moving else 0x32])
        body += struct.pack("<HHhhhB", x, y, th, left, right, self.battery_dv)
        body += struct.pack("<HHH", self.stall_bumpers, 0, flags)
        body += bytes([0, len(self.sonar)])
        for number, rng in self.sonar:
            body += bytes([number]) + struct.pack("<H", rng)
        body += bytes(5)  # GRIP_STATE, ANPORT, ANALOG, DIGIN, DIGOUT
        framed = packet(body)
        if self.corrupt is not None:
            framed = self.corrupt(framed)
        if self.noise is not None:
            self._outbuf += self.noise()
        self._outbuf += framed
        if len(self._outbuf) > 1 << 20:  # nobody reads: drop the oldest
            del self._outbuf[: len(self._outbuf) - (1 << 20)]
        self.sips_sent += 1
