"""Hypothesis strategies for the frames of both WebSockets: invalid and edge-case
frames of every message type, each with the answer the protocol promises for it.

Frames are JSON text as a client could really send it, so beyond what json.dumps
makes from Python values they include NaN and Infinity literals, numbers beyond any
float, lone surrogates spelled as \\ud800 escapes, deep nesting, invalid JSON, binary
frames and frames over the size limit.

A `Frame` says what the server must answer: "error" (an error frame; the connection
stays), "pong" (for a valid ping) or nothing (a valid imu batch of a wrist at rest).
Valid imu batches are the still wrist of a watch lying face up: they keep the session's
seq and clock going, so that "not after the previous one" mutations can be made, and
cannot move the robot.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from hypothesis import strategies as st

from server.api.protocol import MAX_ACCEL, MAX_FRAME_BYTES, MAX_RATE, MAX_SAMPLES, MAX_T_MS

G = 9.80665
FIELD = ["type", "seq", "samples", "t", "token", "protocol", "hand", "device", "forward",
         "turn", "held"]


@dataclass(frozen=True)
class Frame:
    payload: str | bytes
    answer: str | None  # "error", "pong", "remote:true"/"remote:false" or None
    what: str  # for failure messages

    def __repr__(self) -> str:
        shown = self.payload if len(self.payload) < 300 else self.payload[:300] + "..."
        return f"Frame({self.what}: {shown!r} -> {self.answer})"


def dumps(value: object) -> str:
    """JSON text of value; NaN and infinities become the NaN/Infinity literals, lone
    surrogates \\ud800-style escapes."""
    return json.dumps(value, allow_nan=True)


# Values ---------------------------------------------------------------------------

LONE_SURROGATES = st.sampled_from(["\ud800", "\udbff", "\udc00", "\udfff", "a\ud834b"])
unicode_text = st.text(max_size=40) | st.builds(lambda a, s, b: a + s + b, st.text(max_size=5),
                                                LONE_SURROGATES, st.text(max_size=5))
huge_numbers = st.sampled_from([1e308, -1e308, 10**400, -(10**400), 2**63, 2**64 + 1,
                                1.7976931348623157e308])
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])
json_scalars = (st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True)
                | unicode_text)
json_values = st.recursive(json_scalars, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                           max_leaves=12)
not_a_list = st.none() | st.booleans() | unicode_text \
    | st.dictionaries(st.text(max_size=4), st.integers(), max_size=2)
not_a_number = not_a_list | st.lists(st.integers(), max_size=3)
not_an_int = not_a_number | st.floats(allow_nan=True) | st.sampled_from([1.0, 2.0, True])


def _is_json(text: str) -> bool:
    try:
        json.loads(text)
    except ValueError:
        return False
    return True


def deep(depth: int, opener: str) -> str:
    closer = {"[": "]", "{\"a\":": "}"}[opener]
    return opener * depth + "1" + closer * depth


# Frames for either socket --------------------------------------------------------

def garbage_frames(known_types: frozenset[str]) -> st.SearchStrategy[Frame]:
    """Frames that are not a message at all, or of no known type: always an error."""
    return st.one_of(
        st.binary(max_size=512).map(lambda b: Frame(b, "error", "binary frame")),
        st.text(max_size=60).filter(lambda t: not _is_json(t))
        .map(lambda t: Frame(t, "error", "not JSON")),
        (st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20)
         | st.lists(json_scalars, max_size=4))
        .map(lambda v: Frame(dumps(v), "error", "JSON, not an object")),
        st.integers(1001, 7000).map(lambda n: Frame(deep(n, "["), "error", "deep nesting")),
        st.integers(1001, 3000).map(lambda n: Frame(deep(n, "{\"a\":"), "error",
                                                      "deep object nesting")),
        st.integers(MAX_FRAME_BYTES, 4 * MAX_FRAME_BYTES).map(
            lambda n: Frame(dumps({"type": "ping", "t": 1, "pad": "x" * n}), "error",
                            "over the size limit")),
        # Fewer characters than the limit, more bytes in UTF-8 (5 bytes a pair).
        st.integers(3300, 8100).map(
            lambda n: Frame(json.dumps({"type": "ping", "t": 1, "pad": "\u00e9\u4e16" * n},
                                       ensure_ascii=False),
                            "error", "over the size limit in UTF-8 bytes")),
        st.dictionaries(st.sampled_from(FIELD[1:]), json_values, max_size=3)
        .map(lambda d: Frame(dumps(d), "error", "no type")),
        st.builds(lambda t, d: Frame(dumps({**d, "type": t}), "error", "type not a string"),
                  st.none() | st.integers() | st.booleans() | st.lists(st.text(max_size=3)),
                  st.dictionaries(st.sampled_from(FIELD[1:]), json_values, max_size=2)),
        st.builds(lambda t, d: Frame(dumps({**d, "type": t}), "error", "unknown type"),
                  unicode_text.filter(lambda t: t not in known_types),
                  st.dictionaries(st.sampled_from(FIELD[1:]), json_values, max_size=2)),
        st.builds(lambda t, s: Frame(dumps({"type": t, "device": s}), "error",
                                     "a lone surrogate"),
                  st.sampled_from(sorted(known_types)), LONE_SURROGATES),
    )


# The watch socket ----------------------------------------------------------------

DEFAULT = object()


class WatchStream:
    """The session state a fuzzed watch keeps: the last valid seq and sample time, as
    the server has them."""

    def __init__(self, start_ms: float) -> None:
        self.seq = 0
        self.t_ms = start_ms
        self.sent_valid = False

    def rest_rows(self, n: int, start: float | None = None) -> list[list[float]]:
        t0 = self.t_ms + 20.0 if start is None else start
        return [[round(t0 + 20.0 * k, 3), 0.0, 0.0, G, 0.0, 0.0, 0.0] for k in range(n)]

    def valid(self, n: int) -> Frame:
        return self.valid_rows(self.rest_rows(n), "valid batch at rest")

    def valid_rows(self, rows: list[list[float]], what: str) -> Frame:
        """The next batch, of these rows (which must be valid after the last batch)."""
        self.seq += 1
        self.t_ms = rows[-1][0]
        self.sent_valid = True
        return Frame(dumps({"type": "imu", "seq": self.seq, "samples": rows}), None, what)

    def imu(self, what: str, seq: object = DEFAULT, samples: object = DEFAULT,
            drop: str | None = None, raw: str | None = None) -> Frame:
        """An imu frame, valid but for what is given (the default seq and samples are
        the next valid ones)."""
        message = {"type": "imu", "seq": self.seq + 1 if seq is DEFAULT else seq,
                   "samples": self.rest_rows(2) if samples is DEFAULT else samples}
        if drop is not None:
            del message[drop]
        return Frame(raw if raw is not None else dumps(message), "error", what)


@st.composite
def watch_step(draw: st.DrawFn, stream: WatchStream) -> Frame:
    """One frame of a watch's session after hello (the stream's state advances only
    on valid batches, as the server's does)."""
    kind = draw(st.sampled_from([
        "valid", "seq_type", "seq_negative", "seq_not_after", "no_seq", "samples_type",
        "no_samples", "count", "row_shape", "value_type", "non_finite", "huge", "accel",
        "rate", "t_negative", "t_negative_zero", "t_before", "t_backwards", "t_beyond",
        "ping", "ping_bad", "hello_again", "garbage"]))
    rows = stream.rest_rows(draw(st.integers(1, 3)))
    if kind == "valid":
        return stream.valid(draw(st.integers(1, MAX_SAMPLES)))
    if kind == "seq_type":
        return stream.imu("seq not an integer", seq=draw(not_an_int))
    if kind == "seq_negative":
        return stream.imu("seq negative", seq=draw(st.integers(max_value=-1)))
    if kind == "seq_not_after":
        return stream.imu("seq not after the last", seq=draw(st.integers(0, stream.seq)))
    if kind == "no_seq":
        return stream.imu("no seq", drop="seq")
    if kind == "samples_type":
        return stream.imu("samples not a list", samples=draw(
            st.none() | st.booleans() | st.integers() | unicode_text
            | st.dictionaries(st.text(max_size=3), st.integers(), max_size=2)))
    if kind == "no_samples":
        return stream.imu("no samples", drop="samples")
    if kind == "count":
        n = draw(st.sampled_from([0, MAX_SAMPLES + 1, MAX_SAMPLES + 20]))
        return stream.imu(f"{n} samples", samples=stream.rest_rows(n))
    if kind == "row_shape":
        bad = draw(st.lists(st.floats(-1, 1), max_size=12).filter(lambda r: len(r) != 7)
                   | not_a_list)
        rows[draw(st.integers(0, len(rows) - 1))] = bad
        return stream.imu("a row of the wrong shape", samples=rows)
    i, j = draw(st.integers(0, len(rows) - 1)), draw(st.integers(0, 6))
    if kind == "value_type":
        rows[i][j] = draw(not_a_number)
        return stream.imu(f"samples[{i}][{j}] not a number", samples=rows)
    if kind == "non_finite":
        rows[i][j] = draw(non_finite)
        return stream.imu(f"samples[{i}][{j}] not finite", samples=rows)
    if kind == "huge":
        rows[i][j] = draw(huge_numbers)
        raw = None
        if draw(st.booleans()):  # spelled as a literal beyond any float
            raw = dumps({"type": "imu", "seq": stream.seq + 1, "samples": rows}).replace(
                dumps(rows[i][j]), "1e400", 1)
        return stream.imu(f"samples[{i}][{j}] huge", samples=rows, raw=raw)
    if kind == "accel":
        rows[i][draw(st.integers(1, 3))] = draw(st.floats(MAX_ACCEL * 1.0001, 1e300)) * \
            draw(st.sampled_from([1, -1]))
        return stream.imu("acceleration beyond 16 g", samples=rows)
    if kind == "rate":
        rows[i][draw(st.integers(4, 6))] = draw(st.floats(MAX_RATE * 1.0001, 1e300)) * \
            draw(st.sampled_from([1, -1]))
        return stream.imu("angular rate beyond the limit", samples=rows)
    if kind == "t_negative":
        # At most -0.001: rest_rows rounds times to 3 decimals, and a smaller start
        # rounds to -0.0, which is time zero, not a negative time.
        rows = stream.rest_rows(len(rows), start=draw(st.floats(-1e12, -0.001)))
        assert rows[0][0] < 0, rows
        return stream.imu("negative time", samples=rows)
    if kind == "t_negative_zero":
        # -0.0 == 0: the protocol's clock starts there, so a first batch from -0.0 is
        # valid (as the server has it), and so is one after a batch that ended at time
        # zero (a batch may start at the previous one's last time, not before it).
        rows = stream.rest_rows(len(rows), start=0.0)
        rows[0][0] = -0.0  # 0.0 + -0.0 is 0.0: set, not computed
        if stream.sent_valid and stream.t_ms > 0:
            return stream.imu("time -0.0, before the previous batch", samples=rows)
        return stream.valid_rows(rows, "valid batch from time -0.0")
    if kind == "t_before" and stream.sent_valid and stream.t_ms > 0:
        before = draw(st.floats(0.0, stream.t_ms, exclude_max=True))
        return stream.imu("time before the previous batch",
                          samples=[[before, 0.0, 0.0, G, 0.0, 0.0, 0.0]])
    if kind == "t_backwards":
        rows = stream.rest_rows(3)
        rows[2][0] = rows[1][0] - draw(st.floats(0.01, 20.0))
        return stream.imu("time going backwards in a batch", samples=rows)
    if kind == "t_beyond":
        beyond = draw(st.floats(MAX_T_MS * 1.0001, 1e300)
                      | st.sampled_from([5e17, 2.0**60, 1e19]))
        return stream.imu("time beyond any monotonic clock",
                          samples=[[beyond, 0.0, 0.0, G, 0.0, 0.0, 0.0]])
    if kind == "ping":
        t = draw(st.floats(allow_nan=False, allow_infinity=False) | st.integers(-2**53, 2**53))
        return Frame(dumps({"type": "ping", "t": t}), "pong", "valid ping")
    if kind == "ping_bad":
        t = draw(not_a_number | non_finite | huge_numbers.filter(lambda v: isinstance(v, int)
                                                                 and abs(v) > 2**1024))
        message = {"type": "ping", "t": t}
        if draw(st.booleans()):
            del message["t"]
        return Frame(dumps(message), "error", "ping without a finite t")
    if kind == "hello_again":
        return Frame(dumps({"type": "hello", "protocol": 1, "token": "x"}), "error",
                     "a second hello")
    return draw(garbage_frames(frozenset({"imu", "ping", "hello"})))


@st.composite
def hellos(draw: st.DrawFn, token: str) -> tuple[Frame, bool]:
    """A first frame for the watch socket, and whether it is a valid hello (with the
    module's device token) that must be welcomed. Most are a good hello with one field
    made odd (or left out), so that each check is reached."""
    odd = draw(st.sampled_from(["none", "type", "protocol", "token", "hand", "device",
                                "device", "all", "garbage"]))
    if odd == "garbage":
        return draw(garbage_frames(frozenset({"hello"}))), False
    message: dict = {"type": "hello", "protocol": 1, "token": token}
    if draw(st.booleans()):
        message["hand"] = draw(st.sampled_from(["right", "left"]))
    if draw(st.booleans()):
        message["device"] = draw(st.text(max_size=60))
    if odd in ("type", "all"):
        message["type"] = draw(unicode_text | st.none() | st.integers())
    if odd in ("protocol", "all"):
        message["protocol"] = draw(st.sampled_from([0, 2, -1, 1.0, "1", True, None, 2**70])
                                   | st.integers())
    if odd in ("token", "all"):
        message["token"] = draw(unicode_text.filter(lambda t: t and t != token)
                                | st.just("") | not_a_number)
    if odd in ("hand", "all"):
        message["hand"] = draw(json_values)
    if odd in ("device", "all"):
        message["device"] = draw(unicode_text | json_values | st.text(min_size=200, max_size=400)
                                 | st.integers(MAX_FRAME_BYTES - 80, 3 * MAX_FRAME_BYTES)
                                 .map(lambda n: "d" * n))
    for name in ("protocol", "token", "hand", "device"):
        if odd != "none" and draw(st.integers(0, 9)) == 0:
            message.pop(name, None)  # a field left out
    text = dumps(message)
    device = message.get("device", "")
    valid = (message["type"] == "hello" and type(message.get("protocol")) is int
             and message.get("protocol") == 1 and message.get("token") == token
             and message.get("hand", "right") in ("right", "left")
             and isinstance(device, str) and _encodable(device)
             and len(text.encode()) <= MAX_FRAME_BYTES)
    return Frame(text, "welcome" if valid else "error", f"hello ({odd})"), valid


def _encodable(text: str) -> bool:
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


# The console socket --------------------------------------------------------------

CONSOLE_TYPES = frozenset({"hello", "remote", "remote_claim", "remote_release"})


def _bad_axis() -> st.SearchStrategy[object]:
    return (not_a_number | non_finite | huge_numbers
            | st.floats(1.0, 1e300, exclude_min=True) | st.floats(-1e300, -1.0, exclude_max=True))


@st.composite
def console_step(draw: st.DrawFn, claimed: list[bool]) -> Frame:
    """One frame of a signed-in console: remote control frames with bad values, claims
    and releases, valid frames that cannot move the robot, and garbage. `claimed`
    (one bool, updated) tracks whether this console holds the remote."""
    kind = draw(st.sampled_from(["claim", "release", "bad_axis", "bad_held", "missing",
                                 "still", "released_stick", "garbage"]))
    if kind == "claim":
        claimed[0] = True
        return Frame(dumps({"type": "remote_claim"}), "remote:true", "claim")
    if kind == "release":
        claimed[0] = False
        return Frame(dumps({"type": "remote_release"}), "remote:false", "release")
    if kind == "garbage":
        return draw(garbage_frames(CONSOLE_TYPES - {"hello"}))
    forward, turn = draw(st.floats(-1, 1)), draw(st.floats(-1, 1))
    message: dict = {"type": "remote", "forward": forward, "turn": turn, "held": True}
    if kind == "bad_axis":
        message[draw(st.sampled_from(["forward", "turn"]))] = draw(_bad_axis())
    elif kind == "bad_held":
        message["held"] = draw(st.none() | unicode_text | st.lists(st.booleans(), max_size=2)
                               | st.sampled_from([0, 1, 0.0, "true", {}]))
    elif kind == "missing":
        del message[draw(st.sampled_from(["forward", "turn", "held"]))]
    elif kind == "still":  # valid: the dead-man button held with the stick centred
        message.update(forward=0.0, turn=0.0)
    else:  # valid: the stick anywhere, the dead-man button released
        message["held"] = False
    valid = kind in ("still", "released_stick")
    # Without a claim every remote frame is refused.
    answer = None if valid and claimed[0] else "error"
    return Frame(dumps(message), answer, f"remote ({kind}, claimed={claimed[0]})")


@st.composite
def console_hellos(draw: st.DrawFn, admin_token: str) -> tuple[Frame, bool]:
    """A first frame for the console socket, and whether it authenticates."""
    if draw(st.integers(0, 4)) == 0:
        return draw(garbage_frames(frozenset({"hello"}))), False
    kind = draw(st.just("hello") | unicode_text)
    message: dict = {"type": kind}
    token_kind = draw(st.sampled_from(["good", "good", "wrong", "type", "none"]))
    if token_kind == "good":
        message["token"] = admin_token
    elif token_kind == "wrong":
        message["token"] = draw(unicode_text.filter(lambda t: t != admin_token))
    elif token_kind == "type":
        message["token"] = draw(not_a_number)
    extra = draw(st.dictionaries(st.sampled_from(["device", "hand", "protocol"]),
                                 json_scalars, max_size=2))
    message.update(extra)
    text = dumps(message)
    valid = (kind == "hello" and token_kind == "good" and len(text.encode()) <= MAX_FRAME_BYTES
             and all(_encodable(v) for v in extra.values() if isinstance(v, str)))
    return Frame(text, "state" if valid else "error", "console hello"), valid
