"""Fuzzing /ws/watch over a real WebSocket to one real server: generated hellos, and
sessions of invalid and edge-case frames of every message type (imu, ping, a second
hello, unknown types, garbage).

After every example: each frame got the promised answer, in order (an error frame for
each bad frame and the connection stays; a pong for a valid ping; nothing for a valid
batch), a refused hello closed the socket with its documented code, the robot has not
moved (GET /api/rigs/sim: same pose, v and omega zero), the server is up and has logged
no traceback.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from tests.fuzz.conftest import FuzzedServer, examples
from tests.fuzz.frames import Frame, WatchStream, dumps, hellos, watch_step
from tests.support.server import ServerProcess

SENTINEL_T = -7777.125
ERROR_CODES = {"invalid_message", "too_large"}
HELLO_ERROR_CODES = {"invalid_message", "protocol_version", "unauthorized", "too_large"}


@dataclass
class WatchTarget:
    server: FuzzedServer
    token: str
    pose: dict

    @property
    def process(self) -> ServerProcess:
        return self.server.process

    def connect(self) -> ClientConnection:
        return connect(f"{self.process.ws_url}/ws/watch", max_size=None, open_timeout=5)


@pytest.fixture(scope="module")
def target(fuzzed: FuzzedServer) -> Iterator[WatchTarget]:
    token = fuzzed.process.pair()
    yield WatchTarget(fuzzed, token, fuzzed.at_rest()["pose"])


def receive(ws: ClientConnection, timeout: float = 5.0) -> dict:
    """The next frame that is not a periodic state frame."""
    deadline = time.monotonic() + timeout
    while True:
        message = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
        if message.get("type") != "state":
            return message


def hello(ws: ClientConnection, token: str) -> None:
    ws.send(dumps({"type": "hello", "protocol": 1, "token": token, "hand": "right",
                   "device": "fuzz"}))
    assert receive(ws)["type"] == "welcome"


@settings(max_examples=examples(150))
@given(data=st.data())
def test_a_hello_is_welcomed_or_refused_with_its_close_code(target: WatchTarget,
                                                            data: st.DataObject) -> None:
    frame, valid = data.draw(hellos(target.token), label="hello")
    with target.connect() as ws:
        ws.send(frame.payload)
        reply = receive(ws)
        if valid:
            assert reply["type"] == "welcome", (frame, reply)
            # The rig's state (which shows the device text) still renders.
            state = target.server.rig()
            assert state["watch"]["connected"]
        else:
            assert reply["type"] == "error", (frame, reply)
            assert reply["code"] in HELLO_ERROR_CODES and reply["detail"], reply
            with pytest.raises(ConnectionClosed) as closed:
                receive(ws)
            expected = 4401 if reply["code"] == "unauthorized" else 4400
            assert closed.value.rcvd is not None and closed.value.rcvd.code == expected, \
                (frame, reply, closed.value.rcvd)
    target.server.assert_unmoved(target.pose)
    target.server.check_healthy()


@settings(max_examples=examples(200))
@given(data=st.data())
def test_bad_frames_are_answered_and_move_nothing(target: WatchTarget,
                                                  data: st.DataObject) -> None:
    # The watch's clock: ms since its page loaded, or ms since the epoch (both valid).
    stream = WatchStream(start_ms=data.draw(st.sampled_from([0.0, 20.0, 86_400_000.5,
                                                             1.7e12]), label="clock"))
    count = data.draw(st.integers(1, 8), label="frames")
    frames: list[Frame] = [data.draw(watch_step(stream), label=f"frame {k}")
                           for k in range(count)]
    expected = [f for f in frames if f.answer is not None]
    with target.connect() as ws:
        hello(ws, target.token)
        for frame in frames:
            ws.send(frame.payload)
        ws.send(dumps({"type": "ping", "t": SENTINEL_T}))
        replies = [receive(ws) for _ in range(len(expected) + 1)]
    assert replies[-1] == {"type": "pong", "t": SENTINEL_T}, (frames, replies)
    for frame, reply in zip(expected, replies, strict=False):
        if frame.answer == "error":
            assert reply["type"] == "error" and reply["code"] in ERROR_CODES, (frame, reply)
            assert isinstance(reply["detail"], str) and reply["detail"], reply
        else:
            assert reply["type"] == "pong", (frame, reply)
            assert reply["t"] == float(json.loads(frame.payload)["t"]), (frame, reply)
    target.server.assert_unmoved(target.pose)
    target.server.check_healthy()


# Regressions: what the fuzzing found, pinned down ------------------------------------

def test_times_beyond_any_clock_are_refused_and_the_server_keeps_serving(
        target: WatchTarget) -> None:
    """Two batches one float spacing apart near 5e17 ms used to be valid, and stalled
    the resampler's grid for good: the server's event loop hung."""
    t = 5e17
    with target.connect() as ws:
        hello(ws, target.token)
        for seq, when in ((1, t), (2, math.nextafter(t, math.inf))):
            ws.send(dumps({"type": "imu", "seq": seq,
                           "samples": [[when, 0.0, 0.0, 9.80665, 0.0, 0.0, 0.0]]}))
            reply = receive(ws)
            assert reply["type"] == "error" and "clock" in reply["detail"], reply
        ws.send(dumps({"type": "ping", "t": SENTINEL_T}))
        assert receive(ws) == {"type": "pong", "t": SENTINEL_T}
    target.server.assert_unmoved(target.pose)
    target.server.check_healthy()


def test_a_first_batch_at_minus_zero_is_time_zero_and_a_negative_time_is_refused(
        target: WatchTarget) -> None:
    """What a clean-clone run found: a batch from -0.0 ms, which the test's model called
    a negative time. -0.0 == 0, and the watch's clock starts at 0 (performance.now()),
    so the server accepts it as the first batch; -0.001 ms is refused. And the next find:
    a batch may start at the previous one's last time, -0.0 after -0.0 too."""
    with target.connect() as ws:
        hello(ws, target.token)
        ws.send('{"type": "imu", "seq": 1, "samples": [[-0.001, 0, 0, 9.80665, 0, 0, 0]]}')
        reply = receive(ws)
        assert reply["type"] == "error" and "negative" in reply["detail"], reply
        ws.send('{"type": "imu", "seq": 1, "samples": [[-0.0, 0, 0, 9.80665, 0, 0, 0], '
                '[20.0, 0, 0, 9.80665, 0, 0, 0]]}')
        ws.send(dumps({"type": "ping", "t": SENTINEL_T}))
        assert receive(ws) == {"type": "pong", "t": SENTINEL_T}  # no error before it
        ws.send('{"type": "imu", "seq": 2, "samples": [[-0.0, 0, 0, 9.80665, 0, 0, 0]]}')
        reply = receive(ws)
        assert reply["type"] == "error" and "before the previous" in reply["detail"], reply
    with target.connect() as ws:
        hello(ws, target.token)
        for seq in (1, 2):
            ws.send(f'{{"type": "imu", "seq": {seq}, '
                    '"samples": [[-0.0, 0, 0, 9.80665, 0, 0, 0]]}')
        ws.send(dumps({"type": "ping", "t": SENTINEL_T}))
        assert receive(ws) == {"type": "pong", "t": SENTINEL_T}  # no error before it
    target.server.assert_unmoved(target.pose)
    target.server.check_healthy()


@pytest.mark.parametrize("field", ["device", "token", "hand", "type"])
def test_a_lone_surrogate_is_refused_not_crashed_on(target: WatchTarget, field: str) -> None:
    """A lone surrogate (valid JSON, no Unicode text) in the device text used to be
    welcomed, and then every GET /api/rigs/sim was a 500; in the token it crashed the
    socket's handler."""
    message = {"type": "hello", "protocol": 1, "token": target.token, "device": "watch",
               field: "w\ud800"}
    with target.connect() as ws:
        ws.send(dumps(message))
        reply = receive(ws)
        assert reply["type"] == "error" and reply["code"] == "invalid_message", reply
        with pytest.raises(ConnectionClosed) as closed:
            receive(ws)
        assert closed.value.rcvd is not None and closed.value.rcvd.code == 4400
    assert target.server.rig()["watch"]["connected"] is False
    target.server.check_healthy()


def test_no_dead_man_trip_or_traceback_after_the_fuzzing(target: WatchTarget) -> None:
    metrics = target.server.client.get("/api/metrics").text
    trips = [line for line in metrics.splitlines()
             if line.startswith("wristpilot_dead_man_trips_total")]
    assert all(line.endswith(" 0.0") for line in trips), trips
    target.server.assert_unmoved(target.pose)
    target.server.check_healthy()
