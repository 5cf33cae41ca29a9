"""The ARCOS packet protocol of Pioneer robots (and of MobileSim / AMRISim): pure codec.

No I/O here: framing and checksums, command encoding, a resynchronising parser for the
byte stream from the robot, decoding of the standard SIP and of the SYNC2 reply, the
per-subclass conversion factors, and odometry that accumulates the robot's wrapping
position counters into a pose. Millimetres, degrees and device units appear only here;
everything that leaves this module is SI (m, rad, m/s, rad/s, V).

Facts from docs/p2os.md: packet = FA FB | N | cmd-or-type | args | ck_hi ck_lo, N
counts everything after itself; the checksum adds big-endian byte pairs (16-bit wrap)
and XORs a lone last byte into the low byte; integers are a type byte (0x3B positive,
0x1B negative) and the magnitude as uint16 little-endian.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from server.sim.kinematics import Pose

HEADER = b"\xfa\xfb"
MIN_N = 3  # type byte and two checksum bytes
MAX_N = 203  # at most 200 bytes of arguments/data, plus type and checksum
ARG_POSITIVE = 0x3B
ARG_NEGATIVE = 0x1B
ARG_STRING = 0x2B
INT_LIMIT = 32767

# Command numbers (client to robot).
PULSE = 0
SYNC0 = 0
SYNC1 = 1
SYNC2 = 2
OPEN = 1
CLOSE = 2
ENABLE = 4
SETA = 5
SETV = 6
SETRV = 10
VEL = 11
RVEL = 21
SETRA = 23
STOP = 29
VEL2 = 32
E_STOP = 55

COMMAND_NAMES = {0: "PULSE", 1: "OPEN", 2: "CLOSE", 4: "ENABLE", 5: "SETA", 6: "SETV",
                 10: "SETRV", 11: "VEL", 21: "RVEL", 23: "SETRA", 29: "STOP", 32: "VEL2",
                 55: "E_STOP"}

# Packet types (robot to client).
SIP_STOPPED = 0x32
SIP_MOVING = 0x33
SIP_TYPES = (SIP_STOPPED, SIP_MOVING)
SIP_MIN_BODY = 20  # type byte through the sonar count

POSITION_MODULUS = 1 << 15  # XPOS/YPOS: ARIA keeps the low 15 bits
HEADING_MODULUS = 4096  # THPOS units per revolution (AngleConvFactor = 2 pi / 4096)


class ArcosError(ValueError):
    """A packet from the robot that does not decode (it is dropped, never acted on)."""


# Framing ------------------------------------------------------------------------------


def checksum(body: bytes) -> int:
    """The ARCOS checksum of the bytes from the command/type byte to the last argument."""
    n = len(body)
    total = sum(struct.unpack(f">{n // 2}H", body[: n - n % 2])) & 0xFFFF
    if n % 2:
        total ^= body[-1]
    return total


def frame(body: bytes) -> bytes:
    """A complete packet for a body (command/type byte and arguments)."""
    if not 1 <= len(body) <= MAX_N - 2:
        raise ValueError(f"packet body of {len(body)} bytes")
    return HEADER + bytes([len(body) + 2]) + body + checksum(body).to_bytes(2, "big")


def encode_int(value: int) -> bytes:
    """An integer argument; clamped to +-32767 (the protocol's range)."""
    value = max(-INT_LIMIT, min(INT_LIMIT, int(value)))
    kind = ARG_NEGATIVE if value < 0 else ARG_POSITIVE
    return bytes([kind]) + abs(value).to_bytes(2, "little")


def command(number: int, argument: int | None = None) -> bytes:
    """A command packet, bare or with one integer argument."""
    body = bytes([number])
    if argument is not None:
        body += encode_int(argument)
    return frame(body)


def decode_command(body: bytes) -> tuple[int, int | bytes | None]:
    """(command number, argument) of a command body: the inverse of command()."""
    if not body:
        raise ArcosError("empty packet")
    number = body[0]
    if len(body) == 1:
        return number, None
    kind = body[1]
    if kind in (ARG_POSITIVE, ARG_NEGATIVE) and len(body) == 4:
        magnitude = int.from_bytes(body[2:4], "little")
        return number, -magnitude if kind == ARG_NEGATIVE else magnitude
    if kind == ARG_STRING and len(body) >= 3:
        return number, bytes(body[3: 3 + body[2]])
    raise ArcosError(f"command {number}: malformed argument")


SYNC0_PACKET = command(SYNC0)
SYNC1_PACKET = command(SYNC1)
SYNC2_PACKET = command(SYNC2)
PULSE_PACKET = command(PULSE)
OPEN_PACKET = command(OPEN)  # the manual's bare form; ARIA adds an argument 1
CLOSE_PACKET = command(CLOSE)
STOP_PACKET = command(STOP)
E_STOP_PACKET = command(E_STOP)


def enable(on: bool) -> bytes:
    return command(ENABLE, 1 if on else 0)


def vel(v: float) -> bytes:
    """VEL for a forward speed in m/s (sent as mm/s)."""
    return command(VEL, round(v * 1000.0))


def rvel(omega: float) -> bytes:
    """RVEL for a turning rate in rad/s (sent as deg/s, counter-clockwise positive)."""
    return command(RVEL, round(math.degrees(omega)))


def setv(max_v: float) -> bytes:
    return command(SETV, round(max_v * 1000.0))


def setrv(max_omega: float) -> bytes:
    return command(SETRV, round(math.degrees(max_omega)))


def seta(accel: float) -> bytes:
    """SETA: positive sets the acceleration, negative the deceleration (m/s^2)."""
    return command(SETA, round(accel * 1000.0))


def setra(accel: float) -> bytes:
    """SETRA: positive sets the rotational acceleration, negative the deceleration."""
    return command(SETRA, round(math.degrees(accel)))


# The byte stream from the robot ---------------------------------------------------------


@dataclass
class PacketParser:
    """Splits a byte stream into checksum-valid packet bodies, resynchronising after
    garbage: anything that is not a whole packet with a valid checksum is skipped one
    byte at a time, so a valid packet right after (or inside) garbage is still found."""

    buffer: bytearray = field(default_factory=bytearray)
    packets: int = 0
    bad_checksums: int = 0
    bad_lengths: int = 0
    skipped_bytes: int = 0

    def feed(self, data: bytes) -> list[bytes]:
        """The bodies (type byte + data, no checksum) of the packets completed by data."""
        buf = self.buffer
        buf += data
        out: list[bytes] = []
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # Keep a trailing FA: it may be the first half of the next header.
                keep = 1 if buf[-1:] == HEADER[:1] else 0
                self.skipped_bytes += len(buf) - keep
                del buf[: len(buf) - keep]
                break
            if start:
                self.skipped_bytes += start
                del buf[:start]
            if len(buf) < 3:
                break
            n = buf[2]
            if not MIN_N <= n <= MAX_N:
                self.bad_lengths += 1
                self.skipped_bytes += 1
                del buf[:1]
                continue
            if len(buf) < 3 + n:
                # A false header with a large N would hold everything behind it until N
                # bytes arrive: if a whole valid packet already follows, it was garbage.
                later = self._valid_packet_after(1)
                if later < 0:
                    break
                self.bad_lengths += 1
                self.skipped_bytes += later
                del buf[:later]
                continue
            body = bytes(buf[3: 1 + n])
            if checksum(body) == int.from_bytes(buf[1 + n: 3 + n], "big"):
                out.append(body)
                self.packets += 1
                del buf[: 3 + n]
            else:
                self.bad_checksums += 1
                self.skipped_bytes += 1
                del buf[:1]
        return out

    def _valid_packet_after(self, start: int) -> int:
        """Where the first complete, checksum-valid packet at or after start begins."""
        buf = self.buffer
        i = buf.find(HEADER, start)
        while i >= 0 and i + 3 <= len(buf):
            n = buf[i + 2]
            end = i + 3 + n
            if MIN_N <= n <= MAX_N and end <= len(buf) and checksum(
                    bytes(buf[i + 3: end - 2])) == int.from_bytes(buf[end - 2: end], "big"):
                return i
            i = buf.find(HEADER, i + 1)
        return -1


# Robot parameters -------------------------------------------------------------------


@dataclass(frozen=True)
class RobotParams:
    """Conversion factors and limits of one robot subclass (ARIA's parameter files)."""

    subclass: str
    dist_conv: float = 1.0  # SIP position units to mm
    angle_conv: float = math.tau / HEADING_MODULUS  # SIP heading units to rad
    vel_conv: float = 1.0  # SIP wheel velocity units to mm/s
    range_conv: float = 1.0  # sonar range units to mm
    vel2_divisor: float = 20.0
    width: float = 0.505  # m
    length: float = 0.626  # m
    max_velocity: float = 1.2  # m/s, the firmware's software limit
    max_rotational_velocity: float = math.radians(300.0)  # rad/s


PARAMS: dict[str, RobotParams] = {
    "p3at": RobotParams("p3at", dist_conv=0.465),
    "p3at-sh": RobotParams("p3at-sh", dist_conv=1.0),
}
DEFAULT_PARAMS = RobotParams("default")


def params_for(subclass: str) -> tuple[RobotParams, str | None]:
    """The parameters of a subclass, and a note when it is unknown and the defaults are
    used instead (distance, velocity and range factors 1.0, heading 2 pi / 4096)."""
    key = subclass.strip().lower()
    if key in PARAMS:
        return PARAMS[key], None
    shown = subclass if subclass.isprintable() else repr(subclass)
    return DEFAULT_PARAMS, (f"unknown robot subclass {shown!r}: using the default "
                            "conversion factors (distance 1.0, heading 2 pi/4096, "
                            "velocity 1.0)")


# Packets from the robot -------------------------------------------------------------


@dataclass(frozen=True)
class RobotIdentity:
    name: str
    robot_class: str
    subclass: str


def parse_sync2(body: bytes) -> RobotIdentity:
    """The reply to SYNC2: id 2, then name, class and subclass, each NUL-terminated.
    Missing strings or terminators are tolerated (empty); non-ASCII bytes are replaced."""
    if not body or body[0] != SYNC2:
        raise ArcosError("not a SYNC2 reply")
    parts = bytes(body[1:]).split(b"\x00")
    texts = [p.decode("ascii", "replace").strip() for p in parts[:3]]
    texts += [""] * (3 - len(texts))
    return RobotIdentity(*texts)


@dataclass(frozen=True)
class Sip:
    """A standard SIP as sent, in device units (decoding it into SI is Odometry's and
    the driver's job, with the subclass's factors)."""

    moving: bool
    x: int  # 15-bit wrapping position counters
    y: int
    heading: int  # signed, HEADING_MODULUS units per turn
    left_velocity: int  # wheel velocity units
    right_velocity: int
    battery_dv: int  # decivolts
    stall_bumpers: int
    control: int
    flags: int
    compass: int
    sonar: tuple[tuple[int, int], ...] = ()  # (sonar number, range units)
    extra: bytes = b""  # GRIP_STATE, ANPORT, ANALOG, DIGIN, DIGOUT and optional fields

    @property
    def battery(self) -> float:
        return self.battery_dv / 10.0

    @property
    def left_stalled(self) -> bool:
        return bool(self.stall_bumpers & 0x0001)

    @property
    def right_stalled(self) -> bool:
        return bool(self.stall_bumpers & 0x0100)

    @property
    def rear_bumpers(self) -> list[int]:
        """Numbers (1-7) of the rear bumper segments pressed."""
        return [k for k in range(1, 8) if self.stall_bumpers & (1 << k)]

    @property
    def front_bumpers(self) -> list[int]:
        return [k for k in range(1, 8) if self.stall_bumpers & (1 << (8 + k))]

    @property
    def motors_enabled(self) -> bool:
        return bool(self.flags & 0x0001)

    @property
    def stop_button(self) -> bool:
        return bool(self.flags & 0x0020)

    @property
    def estall(self) -> bool:
        return bool(self.flags & 0x0040)


def decode_sip(body: bytes) -> Sip:
    """A standard SIP from its body (type byte first); ArcosError if it is too short."""
    if not body or body[0] not in SIP_TYPES:
        raise ArcosError("not a standard SIP")
    if len(body) < SIP_MIN_BODY:
        raise ArcosError(f"standard SIP of {len(body)} bytes, expected at least "
                         f"{SIP_MIN_BODY}")
    x, y, heading, left, right = struct.unpack_from("<HHhhh", body, 1)
    battery = body[11]
    stall_bumpers, control, flags = struct.unpack_from("<HHH", body, 12)
    compass, count = body[18], body[19]
    end = SIP_MIN_BODY + 3 * count
    if len(body) < end:
        raise ArcosError(f"standard SIP announces {count} sonar readings but has room "
                         f"for {(len(body) - SIP_MIN_BODY) // 3}")
    sonar = tuple((body[i], int.from_bytes(body[i + 1: i + 3], "little"))
                  for i in range(SIP_MIN_BODY, end, 3))
    return Sip(body[0] == SIP_MOVING, x & (POSITION_MODULUS - 1), y & (POSITION_MODULUS - 1),
               heading, left, right, battery, stall_bumpers, control, flags, compass, sonar,
               bytes(body[end:]))


def wrapped_delta(new: int, old: int, modulus: int) -> int:
    """The step from old to new of a counter that wraps at modulus (shortest way)."""
    half = modulus // 2
    return (new - old + half) % modulus - half


SIP_PERIOD_S = 0.1  # a standard SIP every 100 ms once open (docs/p2os.md)


class Odometry:
    """The robot's pose from its SIPs, accumulating the wrapping counters, and its turn
    rate from the heading's change (the firmware's own calibrated heading: a skid steer's
    wheel speeds give a turn rate only through an effective track wider than the real
    one, which the protocol does not say).

    Each connection is a session: its first SIP is the reference (the robot's counters
    may start anywhere), and the session's motion is composed onto the pose reached
    before it, so the pose stays continuous across reconnections.
    """

    def __init__(self, params: RobotParams = DEFAULT_PARAMS) -> None:
        self.params = params
        self.origin = Pose()
        self._last: Sip | None = None
        self._first_heading = 0
        self._dx = 0  # accumulated position units since the session's first SIP
        self._dy = 0
        self._dth = 0  # accumulated heading units
        self._last_at: float | None = None
        self.pose = Pose()
        self.turn_rate = 0.0  # rad/s, over the last SIP interval

    def new_session(self, params: RobotParams | None = None) -> None:
        if params is not None:
            self.params = params
        self.origin = self.pose
        self._last = None
        self._last_at = None
        self._dx = self._dy = self._dth = 0
        self.turn_rate = 0.0

    def update(self, sip: Sip, at: float | None = None) -> Pose:
        """Fold in one SIP; at: its arrival (monotonic s), for the turn rate."""
        last = self._last
        if last is None:
            self._first_heading = sip.heading
        else:
            self._dx += wrapped_delta(sip.x, last.x, POSITION_MODULUS)
            self._dy += wrapped_delta(sip.y, last.y, POSITION_MODULUS)
            turned = wrapped_delta(sip.heading, last.heading, HEADING_MODULUS)
            self._dth += turned
            if at is not None and self._last_at is not None:
                # SIPs leave every SIP_PERIOD_S; arrival jitter, and a SIP lost to noise,
                # would skew a rate taken over the measured interval.
                periods = max(1, round((at - self._last_at) / SIP_PERIOD_S))
                self.turn_rate = turned * self.params.angle_conv / (periods * SIP_PERIOD_S)
        self._last = sip
        self._last_at = at
        p = self.params
        # Displacements are in the robot's frame at its first SIP's heading; turn them
        # into the session frame, where the robot started at the origin's heading.
        rotation = self.origin.theta - self._first_heading * p.angle_conv
        dx = self._dx * p.dist_conv / 1000.0
        dy = self._dy * p.dist_conv / 1000.0
        c, s = math.cos(rotation), math.sin(rotation)
        theta = self.origin.theta + self._dth * p.angle_conv
        self.pose = Pose(self.origin.x + c * dx - s * dy, self.origin.y + s * dx + c * dy,
                         math.atan2(math.sin(theta), math.cos(theta)))
        return self.pose


def wheel_velocities(sip: Sip, params: RobotParams) -> tuple[float, float]:
    """(left, right) wheel speeds in m/s."""
    return (sip.left_velocity * params.vel_conv / 1000.0,
            sip.right_velocity * params.vel_conv / 1000.0)
