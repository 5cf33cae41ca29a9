"""The Pioneer driver: ARCOS over a serial port (a real P3-AT / P3-DX) or TCP (MobileSim,
AMRISim), both opened with pyserial's serial_for_url.

pyserial blocks, so no I/O happens on the event loop. Per driver a link thread opens the
port, runs the connection sequence (a bare SYNC0, SYNC1, SYNC2, OPEN, limits, zero,
ENABLE; a robot found still open is first stopped and closed), then writes:
the newest set-point only (never a queue of old ones), STOP / E_STOP, a PULSE whenever
nothing else went out for `keepalive`, and a zero of its own when commands stop coming
(`watchdog`). A reader thread decodes what the robot sends (SIPs: odometry, battery,
stall, bumpers, flags). When the link fails the link thread reports a fault, closes the
port and reconnects with backoff, commanding zero before any motion. The loop side
(send, stop, status) only swaps small values under a lock.

If the server dies, the Pioneer's own watchdog (2 s without a packet) stops the robot.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass

import serial

from server.robots import arcos
from server.robots.base import DriverStatus, LimitsFromOptions, RobotDriver
from server.sim.kinematics import P3AT, DiffDriveGeometry, Pose, limit_velocity

log = logging.getLogger(__name__)

BACKLOG_LIMIT = 36  # bytes waiting in the output queue: two VEL/RVEL pairs


class LinkError(Exception):
    """The link to the robot failed; the message says how."""


@dataclass(frozen=True)
class P2osOptions:
    """Limits sent at connect (SETV, SETRV, SETA, SETRA), in SI units, and the baud rate."""

    baud: int = 9600
    max_linear: float = P3AT.max_linear_speed  # m/s
    max_angular: float = P3AT.max_angular_speed  # rad/s
    accel: float = 1.0  # m/s^2
    decel: float = 2.0  # m/s^2: stopping may be harder than starting
    rot_accel: float = 3.0  # rad/s^2
    rot_decel: float = 6.0  # rad/s^2

    def validate(self) -> None:
        if self.baud <= 0:
            raise ValueError("baud must be positive")
        for name in ("max_linear", "max_angular", "accel", "decel", "rot_accel", "rot_decel"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"{name} must be positive, got {value}")


@dataclass(frozen=True)
class _Velocity:
    v: float
    omega: float
    stamp: float


class P2osDriver(LimitsFromOptions, RobotDriver):
    kind = "p2os"

    def __init__(self, target: str, options: P2osOptions | None = None, *,
                 command_timeout: float = 0.5, watchdog: float = 0.5,
                 keepalive: float = 0.25, link_timeout: float = 1.0,
                 reply_timeout: float = 0.5, sync_tries: int = 3, listen: float = 0.3,
                 backoff: tuple[float, float] = (0.5, 5.0), motors_grace: float = 1.0,
                 geometry: DiffDriveGeometry = P3AT) -> None:
        super().__init__(command_timeout)
        self.target = target
        self.options = options or P2osOptions()
        self.options.validate()
        self.watchdog = watchdog
        self.keepalive = keepalive
        self.link_timeout = link_timeout
        self.reply_timeout = reply_timeout
        self.sync_tries = sync_tries
        # Quiet time before SYNC0, long enough for an open robot's SIPs (every 100 ms).
        self.listen = listen
        self.backoff = backoff
        self.motors_grace = motors_grace
        # Commands keep the curvature when a wheel would exceed the limit, as the sim does.
        # The wheels' limit is the robot's (or a faster max_v's): a lower max_v caps speed,
        # not the turn rate, which max_omega caps.
        self.limits = DiffDriveGeometry(geometry.wheel_radius, geometry.wheel_separation,
                                        max(geometry.max_wheel_speed, self.options.max_linear))
        self._geometry = geometry

        self._cond = threading.Condition()
        self._closing = threading.Event()
        self._thread: threading.Thread | None = None
        # Requests from the loop, taken by the link thread (guarded by _cond).
        self._pending_vel: _Velocity | None = None
        self._pending_stop: str | None = None  # "stop" | "estop"
        self._last_request = 0.0  # monotonic time of the last send() from the rig

        # Written by the I/O threads, read by the loop (single assignments).
        self._state = "disconnected"
        self._detail = ""
        self._note: str | None = None
        self._identity: arcos.RobotIdentity | None = None
        self._params = arcos.DEFAULT_PARAMS
        self._odometry = arcos.Odometry()
        self._sip: arcos.Sip | None = None
        self._last_rx = 0.0
        self._last_write = 0.0
        self._link_error: str | None = None
        self._enabled_at = 0.0
        self._last_command: dict | None = None
        self.stopped_at: float | None = None
        self._wire_moving = False  # the robot's set-points are not zero
        self._stop_sent = True  # a stop went out since the last motion command
        self._parser = arcos.PacketParser()
        self.bad_sips = 0
        # Port open to the first SIP of the last connection, s (the listen included).
        self.handshake_s: float | None = None

    @property
    def parser_stats(self) -> dict[str, int]:
        """What the current connection's parser dropped: for diagnosis and the tests."""
        p = self._parser
        return {"packets": p.packets, "bad_checksums": p.bad_checksums,
                "bad_lengths": p.bad_lengths, "skipped_bytes": p.skipped_bytes,
                "bad_sips": self.bad_sips}

    # RobotDriver ------------------------------------------------------------------

    async def start(self) -> None:
        if self._thread is not None:
            return
        self._closing.clear()
        self._state, self._detail = "connecting", f"connecting to {self.target}"
        self._thread = threading.Thread(target=self._link_main, name="p2os-link", daemon=True)
        self._thread.start()

    async def close(self) -> None:
        """Stop, ENABLE 0, CLOSE (when connected), then release the port."""
        thread = self._thread
        with self._cond:
            self._closing.set()
            self._cond.notify_all()
        if thread is not None:
            await asyncio.to_thread(thread.join, 5.0)
        self._thread = None
        self._state, self._detail = "disconnected", "closed"

    async def _send(self, v: float, omega: float) -> None:
        v, omega = limit_velocity(v, omega, self.limits, self.options.max_linear,
                                  self.options.max_angular)
        now = time.monotonic()
        with self._cond:
            self._pending_vel = _Velocity(v, omega, now)
            self._last_request = now
            self._cond.notify_all()

    async def stop(self) -> None:
        self._request_stop("stop")

    async def emergency_stop(self) -> None:
        self._request_stop("estop")

    def _request_stop(self, kind: str) -> None:
        with self._cond:
            self._pending_vel = None
            if self._pending_stop != "estop":
                self._pending_stop = kind
            self._cond.notify_all()

    @property
    def pose(self) -> Pose:
        return self._odometry.pose

    @property
    def velocity(self) -> tuple[float, float]:
        sip = self._sip
        if sip is None or self._state != "connected":
            return 0.0, 0.0
        left, right = arcos.wheel_velocities(sip, self._params)
        return (right + left) / 2.0, self._odometry.turn_rate

    @property
    def status(self) -> DriverStatus:
        state, detail = self._state, self._detail
        sip = self._sip if state == "connected" else None
        if sip is not None:
            condition = self._robot_condition(sip)
            if condition:
                state, detail = "fault", condition
        if state == "connected" and self._note:
            detail = self._note
        identity = self._identity
        pose = self._odometry.pose
        return DriverStatus(
            self.kind, state, detail, stopped_at=self.stopped_at, target=self.target,
            robot=None if identity is None else {
                "name": identity.name, "class": identity.robot_class,
                "subclass": identity.subclass, "params": self._params.subclass,
                "handshake_s": None if self.handshake_s is None
                else round(self.handshake_s, 3)},
            speed_source="measured",  # the wheel speeds and heading in the SIPs
            battery=None if sip is None else sip.battery,
            stall=None if sip is None else {"left": sip.left_stalled,
                                            "right": sip.right_stalled},
            bumpers=None if sip is None else {"front": sip.front_bumpers,
                                              "rear": sip.rear_bumpers},
            motors_enabled=None if sip is None else sip.motors_enabled,
            stop_button=None if sip is None else sip.stop_button,
            last_command=self._last_command,
            odometry=None if self._identity is None else {
                "x": round(pose.x, 4), "y": round(pose.y, 4), "theta": round(pose.theta, 5)})

    def _robot_condition(self, sip: arcos.Sip) -> str | None:
        """A condition reported by the robot under which it cannot be driven."""
        if sip.stop_button:
            return "the robot's STOP button is pressed"
        if not sip.motors_enabled and time.monotonic() - self._enabled_at > self.motors_grace:
            return "the robot reports its motors disabled (motors button or STOP)"
        return None

    # The link thread ----------------------------------------------------------------

    def _link_main(self) -> None:
        attempt = 0
        while not self._closing.is_set():
            attempt += 1
            reason = None
            port = None
            try:
                port = serial.serial_for_url(self.target, baudrate=self.options.baud,
                                             timeout=0.05, write_timeout=1.0)
            except Exception as exc:  # pyserial raises several kinds for a bad target
                reason = f"cannot open {self.target}: {exc}"
            if port is not None:
                reason, ran = self._session(port)
                if ran:
                    attempt = 1  # it worked a moment ago: retry soon
            if self._closing.is_set():
                break
            delay = min(self.backoff[1], self.backoff[0] * 2 ** min(attempt - 1, 10))
            log.warning("p2os %s: %s; retrying in %.1f s", self.target, reason, delay)
            self._state, self._detail = "fault", f"{reason}; reconnecting"
            self._closing.wait(delay)
        self._state, self._detail = "disconnected", "closed"

    def _session(self, port: serial.SerialBase) -> tuple[str, bool]:
        """One connection: handshake, then the writer loop until it fails or the driver
        closes. (Why it ended, whether it got connected.)"""
        reader: threading.Thread | None = None
        stop_reader = threading.Event()
        parser = self._parser = arcos.PacketParser()
        self._link_error = None
        ran = False
        try:
            first = self._handshake(port, parser)
            self._configure(port)
            self._odometry.new_session(self._params)
            self._on_sip(first)
            reader = threading.Thread(target=self._reader_main,
                                      args=(port, parser, stop_reader),
                                      name="p2os-reader", daemon=True)
            reader.start()
            self._state, self._detail = "connected", ""
            ran = True
            log.info("p2os %s: connected to %s (%s %s) in %.2f s", self.target,
                     self._identity.name if self._identity else "?",
                     self._identity.robot_class if self._identity else "?",
                     self._identity.subclass if self._identity else "?",
                     self.handshake_s or 0.0)
            self._write_loop(port)
            return "closed", ran
        except Exception as exc:  # a port error: the link is gone, whatever its kind
            if isinstance(exc, LinkError):
                reason = str(exc)
            else:
                reason = f"link lost: {exc}" if ran else f"connection failed: {exc}"
            if not self._closing.is_set():
                # Say so now: closing the port and the reader can take a moment.
                self._state, self._detail = "fault", reason
            return reason, ran
        finally:
            if ran and not self._closing.is_set():
                # The robot may still hear us when we no longer hear it (a broken receive
                # wire, noise on the line): stop it now, not at the reconnect's first SYNC.
                with contextlib.suppress(Exception):
                    self._write(port, arcos.STOP_PACKET + arcos.vel(0.0) + arcos.rvel(0.0))
                    self._record("STOP", 0.0, 0.0)
            self._sip = None
            self._wire_moving = False
            stop_reader.set()
            with contextlib.suppress(Exception):
                port.close()
            if reader is not None:
                reader.join(2.0)

    def _write(self, port: serial.SerialBase, data: bytes) -> None:
        port.write(data)
        self._last_write = time.monotonic()

    def _await_packet(self, port: serial.SerialBase, parser: arcos.PacketParser,
                      queue: deque, timeout: float) -> bytes | None:
        deadline = time.monotonic() + timeout
        while not queue:
            if self._closing.is_set():
                raise LinkError("closing")
            if time.monotonic() > deadline:
                return None
            data = port.read(max(1, port.in_waiting))
            if data:
                queue.extend(parser.feed(data))
        return queue.popleft()

    def _drain(self, port: serial.SerialBase, parser: arcos.PacketParser, queue: deque,
               duration: float) -> bool:
        """Read and drop whatever the robot sends for a moment; whether a SIP was among
        it (the robot is open)."""
        deadline = time.monotonic() + duration
        sip = any(body[0] in arcos.SIP_TYPES for body in queue)
        while time.monotonic() < deadline and not self._closing.is_set():
            bodies = parser.feed(port.read(max(1, port.in_waiting)))
            sip = sip or any(body[0] in arcos.SIP_TYPES for body in bodies)
        queue.clear()
        return sip

    def _close_open_robot(self, port: serial.SerialBase, parser: arcos.PacketParser,
                          queue: deque) -> None:
        """Zero (an open robot resumes its last set-points on any packet) and CLOSE, then
        let the SIPs already under way go by."""
        log.warning("p2os %s: the robot is still open from an earlier client: stopping "
                    "and closing it", self.target)
        self._write(port, arcos.vel(0.0) + arcos.rvel(0.0) + arcos.CLOSE_PACKET)
        self._drain(port, parser, queue, 2 * arcos.SIP_PERIOD_S)

    def _handshake(self, port: serial.SerialBase, parser: arcos.PacketParser) -> arcos.Sip:
        """A bare SYNC0, SYNC1, SYNC2 (each answered), then OPEN; the first SIP after it.

        Nothing goes out before SYNC0: a MobileSim-family simulator takes any packet
        received during the handshake as a sync number (a VEL 0 first is "out of sequence
        SYNC packet: got 11, expecting 0" and the handshake never completes). A robot
        still open from an earlier client shows itself by its SIPs, which it sends every
        100 ms: it is listened for before anything is sent (a SYNC0 is a PULSE to it, on
        which it would resume its old set-points), and its SIPs may also come in reply
        to SYNC0. Only then it gets zero and CLOSE, and the sync starts again.
        """
        queue: deque = deque()
        reason = "no reply"
        started = time.monotonic()
        with contextlib.suppress(Exception):
            port.reset_input_buffer()  # what the robot sent before this connection
        if self._drain(port, parser, queue, self.listen):
            self._close_open_robot(port, parser, queue)
        for _ in range(self.sync_tries):
            identity = None
            for number, packet in enumerate((arcos.SYNC0_PACKET, arcos.SYNC1_PACKET,
                                             arcos.SYNC2_PACKET)):
                self._write(port, packet)
                reply = self._await_packet(port, parser, queue, self.reply_timeout)
                if reply is None:
                    reason = f"no reply to SYNC{number}"
                    break
                if reply[0] in arcos.SIP_TYPES:
                    reason = "the robot was still open from an earlier client"
                    queue.appendleft(reply)  # for the drain below
                    break
                if reply[0] != number:
                    reason = f"unexpected reply to SYNC{number} (packet type {reply[0]})"
                    break
                if number == 2:
                    identity = arcos.parse_sync2(reply)
            if identity is not None:
                break
            if self._drain(port, parser, queue, self.reply_timeout):
                self._close_open_robot(port, parser, queue)
        else:
            raise LinkError(f"{reason} from {self.target}")
        self._identity = identity
        self._params, self._note = arcos.params_for(identity.subclass)
        if self._note:
            log.warning("p2os %s: %s", self.target, self._note)
        self._write(port, arcos.OPEN_PACKET)
        deadline = time.monotonic() + self.link_timeout
        while True:
            body = self._await_packet(port, parser, queue, deadline - time.monotonic())
            if body is None:
                raise LinkError(f"no SIP from {self.target} after OPEN")
            if body[0] in arcos.SIP_TYPES:
                try:
                    sip = arcos.decode_sip(body)
                except arcos.ArcosError:
                    self.bad_sips += 1
                    continue
                self.handshake_s = time.monotonic() - started
                return sip

    def _configure(self, port: serial.SerialBase) -> None:
        """Limits from the options, zero set-points, then the motors on."""
        o = self.options
        with self._cond:
            # Anything asked for while the link was down is obsolete: start from zero.
            self._pending_vel = None
            self._pending_stop = None
        self._write(port, b"".join((
            arcos.setv(min(o.max_linear, self._params.max_velocity)),
            arcos.setrv(min(o.max_angular, self._params.max_rotational_velocity)),
            arcos.seta(o.accel), arcos.seta(-o.decel),
            arcos.setra(o.rot_accel), arcos.setra(-o.rot_decel),
            arcos.vel(0.0), arcos.rvel(0.0))))
        self._record("VEL/RVEL", 0.0, 0.0)
        self._wire_moving, self._stop_sent = False, True
        self._write(port, arcos.enable(True))
        self._enabled_at = time.monotonic()
        self._last_rx = time.monotonic()

    def _record(self, name: str, v: float, omega: float) -> None:
        now = time.monotonic()
        moving = abs(v) > 1e-9 or abs(omega) > 1e-9
        if self._wire_moving and not moving:
            self.stopped_at = now
        self._wire_moving = moving
        self._last_command = {"name": name, "v": round(v, 4), "omega": round(omega, 4),
                              "at": round(now, 4)}

    def _backlog(self, port: serial.SerialBase) -> int:
        try:
            return int(port.out_waiting)
        except Exception:  # sockets and some adapters cannot tell
            return 0

    def _write_loop(self, port: serial.SerialBase) -> None:
        zero = arcos.vel(0.0) + arcos.rvel(0.0)
        while True:
            backlog_ok = self._backlog(port) <= BACKLOG_LIMIT
            with self._cond:
                if (self._pending_vel is None and self._pending_stop is None
                        and not self._closing.is_set() and self._link_error is None):
                    self._cond.wait(0.02)
                stop, self._pending_stop = self._pending_stop, None
                velocity = self._pending_vel
                # At 9600 baud the link carries about 50 VEL/RVEL pairs a second: when
                # bytes pile up, keep only the newest set-point and send it later.
                if velocity is not None and backlog_ok:
                    self._pending_vel = None
                else:
                    velocity = None
                last_request = self._last_request
            if self._link_error is not None:
                raise LinkError(self._link_error)
            now = time.monotonic()
            if now - self._last_rx > self.link_timeout:
                raise LinkError(f"no data from the robot for {now - self._last_rx:.1f} s")
            out: list[bytes] = []
            if self._closing.is_set():
                self._write(port, b"".join((
                    arcos.E_STOP_PACKET if stop == "estop" else arcos.STOP_PACKET, zero,
                    arcos.enable(False), arcos.CLOSE_PACKET)))
                self._record("E_STOP" if stop == "estop" else "STOP", 0.0, 0.0)
                return
            if stop == "estop":
                out += [arcos.E_STOP_PACKET, zero]
                self._record("E_STOP", 0.0, 0.0)
                self._stop_sent = True
            elif stop == "stop" and (self._wire_moving or not self._stop_sent):
                out += [arcos.STOP_PACKET, zero]
                self._record("STOP", 0.0, 0.0)
                self._stop_sent = True
            if velocity is not None and now - velocity.stamp <= self.command_timeout:
                out += [arcos.vel(velocity.v), arcos.rvel(velocity.omega)]
                self._record("VEL/RVEL", velocity.v, velocity.omega)
                self._stop_sent = False
            elif self._wire_moving and now - last_request > self.watchdog:
                out.append(zero)  # commands stopped coming: the driver's own watchdog
                self._record("VEL/RVEL", 0.0, 0.0)
            if not out and now - self._last_write >= self.keepalive:
                out.append(arcos.PULSE_PACKET)
            if out:
                self._write(port, b"".join(out))

    # The reader thread --------------------------------------------------------------

    def _reader_main(self, port: serial.SerialBase, parser: arcos.PacketParser,
                     stop: threading.Event) -> None:
        while not stop.is_set():
            try:
                data = port.read(max(1, port.in_waiting))
            except Exception as exc:  # the port failed or was closed under us
                if not stop.is_set():
                    self._fail(f"link lost: {exc}")
                return
            if not data:
                continue
            for body in parser.feed(data):
                self._last_rx = time.monotonic()
                if body[0] in arcos.SIP_TYPES:
                    try:
                        self._on_sip(arcos.decode_sip(body))
                    except arcos.ArcosError:
                        self.bad_sips += 1

    def _fail(self, reason: str) -> None:
        with self._cond:
            self._link_error = reason
            self._cond.notify_all()

    def _on_sip(self, sip: arcos.Sip) -> None:
        self._odometry.update(sip, time.monotonic())
        self._sip = sip
