"""The watch wire protocol (version 1): parsing and validation of frames.

Pure functions: each turns a text frame into a message or raises ProtocolError with the
documented error code and a detail that names the offending field, e.g.
`samples[3][2]: not a finite number`. A rejected imu frame is dropped whole, so bad
input can never move the robot.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import TypeGuard

import numpy as np

from server.sensing.ranges import MAX_ACCEL, MAX_RATE

PROTOCOL_VERSION = 1
MAX_FRAME_BYTES = 16 * 1024  # a full batch of 50 samples is about 5 KB
MAX_SAMPLES = 50
MAX_DEVICE_TEXT = 200
# t_ms is a monotonic clock (performance.now(): ms since the page loaded; epoch ms pass
# too). Far larger times (near 1e17 ms a float's spacing reaches the 20 ms sample period)
# would stall the resampler's grid, which could then no longer advance.
MAX_T_MS = 1e13
# A \uD800-\uDFFF escape: JSON can spell a lone surrogate, which is no Unicode text (it
# cannot be encoded, logged or sent back); frames that have one are checked.
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F]")

# Close codes for errors that end the connection.
CLOSE_PROTOCOL = 4400
CLOSE_UNAUTHORIZED = 4401
CLOSE_HELLO_TIMEOUT = 4408
CLOSE_RIG_BUSY = 4409
CLOSE_CONTROL_TAKEN = 4410  # the console took control; the watch must not reconnect


class ProtocolError(Exception):
    def __init__(self, code: str, detail: str) -> None:
        super().__init__(detail)
        self.code = code
        self.detail = detail

    def frame(self) -> dict:
        return {"type": "error", "code": self.code, "detail": self.detail}


@dataclass(frozen=True)
class Hello:
    token: str
    hand: str
    device: str


@dataclass(frozen=True)
class Imu:
    seq: int
    rows: list[list[float]]  # as validated: t_ms, ax, ay, az, gx, gy, gz

    @property
    def samples(self) -> np.ndarray:
        """The rows as an (n, 7) array."""
        return np.array(self.rows, dtype=float)


@dataclass(frozen=True)
class Ping:
    t: float


def _reject_constant(name: str) -> float:
    # JSON has no NaN or Infinity; parse them so the field check can name the field.
    return float(name)


def parse_frame(text: str | bytes) -> dict:
    if isinstance(text, bytes):
        raise ProtocolError("invalid_message", "frames must be JSON text, not binary")
    size = len(text) if text.isascii() else len(text.encode())
    if size > MAX_FRAME_BYTES:
        raise ProtocolError("too_large", f"frame of {size} bytes; the limit is "
                                         f"{MAX_FRAME_BYTES}")
    try:
        message = json.loads(text, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:
        # ValueError covers JSONDecodeError and integers too long for int().
        raise ProtocolError("invalid_message", f"not valid JSON: {exc}") from None
    if _SURROGATE_ESCAPE.search(text) and not _is_unicode(message):
        raise ProtocolError("invalid_message", "not valid Unicode: a string holds a lone "
                                               "surrogate (\\ud800-\\udfff)")
    if not isinstance(message, dict):
        raise ProtocolError("invalid_message", "a frame must be a JSON object")
    kind = message.get("type")
    if not isinstance(kind, str):
        raise ProtocolError("invalid_message", "type: missing or not a string")
    return message


def _is_unicode(message: object) -> bool:
    """Whether every string (keys too) of a parsed frame is encodable text."""
    try:
        json.dumps(message, ensure_ascii=False).encode()
    except (UnicodeEncodeError, RecursionError):
        return False
    return True


def _is_number(value: object) -> TypeGuard[int | float]:
    """An int or a float (not a bool, nor a subclass)."""
    return type(value) in (int, float)


def _is_finite(value: int | float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond any float
        return False


def parse_hello(message: dict) -> Hello:
    if message.get("type") != "hello":
        raise ProtocolError("invalid_message", "the first frame must be hello, "
                                               f"not {message.get('type')!r}")
    protocol = message.get("protocol")
    if type(protocol) is not int:
        raise ProtocolError("invalid_message", "protocol: missing or not an integer")
    if protocol != PROTOCOL_VERSION:
        raise ProtocolError("protocol_version", f"protocol: this server speaks version "
                                                f"{PROTOCOL_VERSION}, not {protocol}")
    token = message.get("token")
    if not isinstance(token, str) or not token:
        raise ProtocolError("unauthorized", "token: missing")
    hand = message.get("hand", "right")
    if hand not in ("right", "left"):
        raise ProtocolError("invalid_message", f"hand: must be 'right' or 'left', not {hand!r}")
    device = message.get("device", "")
    if not isinstance(device, str):
        raise ProtocolError("invalid_message", "device: not a string")
    return Hello(token, hand, device[:MAX_DEVICE_TEXT])


def parse_imu(message: dict, last_seq: int, last_t_ms: float) -> Imu:
    seq = message.get("seq")
    if type(seq) is not int or seq < 0:
        raise ProtocolError("invalid_message", "seq: missing or not a non-negative integer")
    if seq <= last_seq:
        raise ProtocolError("invalid_message", f"seq: {seq} is not after {last_seq}")
    samples = message.get("samples")
    if not isinstance(samples, list):
        raise ProtocolError("invalid_message", "samples: missing or not a list")
    if not 1 <= len(samples) <= MAX_SAMPLES:
        raise ProtocolError("invalid_message",
                            f"samples: {len(samples)} samples; a batch holds 1 to {MAX_SAMPLES}")
    for i, row in enumerate(samples):
        if not isinstance(row, list) or len(row) != 7:
            raise ProtocolError("invalid_message",
                                f"samples[{i}]: must be [t_ms, ax, ay, az, gx, gy, gz]")
        for j, value in enumerate(row):
            if not _is_number(value):
                raise ProtocolError("invalid_message", f"samples[{i}][{j}]: not a number")
            if not _is_finite(value):
                raise ProtocolError("invalid_message", f"samples[{i}][{j}]: not a finite number")
            if 1 <= j <= 3 and abs(value) > MAX_ACCEL:
                raise ProtocolError("invalid_message", f"samples[{i}][{j}]: acceleration "
                                                       f"{value} m/s^2 is beyond 16 g")
            if j >= 4 and abs(value) > MAX_RATE:
                raise ProtocolError("invalid_message", f"samples[{i}][{j}]: angular rate "
                                                       f"{value} rad/s is beyond {MAX_RATE}")
    first = samples[0][0]
    if first < 0:
        raise ProtocolError("invalid_message", "samples[0][0]: time must not be negative")
    if samples[-1][0] > MAX_T_MS:
        raise ProtocolError("invalid_message", f"samples[{len(samples) - 1}][0]: time "
                                               f"beyond {MAX_T_MS:.0e} ms is no monotonic "
                                               "clock")
    if first < last_t_ms:
        raise ProtocolError("invalid_message",
                            f"samples[0][0]: time {first} ms is before the previous batch")
    for i in range(1, len(samples)):
        if samples[i][0] < samples[i - 1][0]:
            raise ProtocolError("invalid_message", f"samples[{i}][0]: time goes backwards")
    # The rig works on plain floats; ints become floats here, once.
    return Imu(seq, [[float(v) for v in row] for row in samples])


def parse_ping(message: dict) -> Ping:
    t = message.get("t")
    if not _is_number(t) or not _is_finite(t):
        raise ProtocolError("invalid_message", "t: missing or not a finite number")
    return Ping(float(t))


@dataclass(frozen=True)
class RemoteInput:
    forward: float  # -1..1
    turn: float  # -1..1, +1 to the left
    held: bool  # the dead-man button


def parse_remote(message: dict) -> RemoteInput:
    """A console's remote-control frame: {"type": "remote", "forward", "turn", "held"}."""
    values = {}
    for name in ("forward", "turn"):
        value = message.get(name)
        if not _is_number(value) or not _is_finite(value) or not -1.0 <= value <= 1.0:
            raise ProtocolError("invalid_message", f"{name}: missing or not a number in "
                                                   "-1..1")
        values[name] = float(value)
    held = message.get("held")
    if not isinstance(held, bool):
        raise ProtocolError("invalid_message", "held: missing or not true/false")
    return RemoteInput(values["forward"], values["turn"], held)
