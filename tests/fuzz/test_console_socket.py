"""Fuzzing /ws/console/{rig} over a real WebSocket to one real server: generated first
frames (hello with or without the admin token, garbage) and rig names, and sessions of
remote-control frames with bad values, claims, releases and garbage.

After every example: each frame got the promised answer, in order (an error frame for
each bad frame, the claim and release answers, nothing for a valid frame that moves
nothing); a refused hello closed with its documented code; the robot has not moved
(GET /api/rigs/sim: same pose, v and omega zero, and the remote released when the
console went), the server is up and has logged no traceback.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from dataclasses import dataclass
from urllib.parse import quote

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from tests.fuzz.conftest import FuzzedServer, examples
from tests.fuzz.frames import Frame, console_hellos, console_step, dumps
from tests.support.server import ADMIN_TOKEN

SENTINEL = "fuzz-sentinel"
CLOSE_NO_SUCH_RIG = 4404
ERROR_CODES = {"invalid_message", "too_large"}


@dataclass
class ConsoleTarget:
    server: FuzzedServer
    pose: dict

    def connect(self, rig: str = "sim") -> ClientConnection:
        return connect(f"{self.server.process.ws_url}/ws/console/{quote(rig, safe='')}",
                       max_size=None, open_timeout=5)


@pytest.fixture(scope="module")
def target(fuzzed: FuzzedServer) -> Iterator[ConsoleTarget]:
    yield ConsoleTarget(fuzzed, fuzzed.at_rest()["pose"])


def receive(ws: ClientConnection, timeout: float = 5.0) -> dict:
    """The next frame that is not a state frame or a live event."""
    deadline = time.monotonic() + timeout
    while True:
        message = json.loads(ws.recv(timeout=max(0.01, deadline - time.monotonic())))
        if message.get("type") not in ("state", "gesture"):
            return message


def refused_with(ws: ClientConnection) -> tuple[dict, int | None]:
    reply = receive(ws)
    with pytest.raises(ConnectionClosed) as closed:
        receive(ws)
    return reply, closed.value.rcvd.code if closed.value.rcvd else None


@settings(max_examples=examples(80))
@given(data=st.data())
def test_a_first_frame_authenticates_or_is_refused_with_its_close_code(
        target: ConsoleTarget, data: st.DataObject) -> None:
    frame, valid = data.draw(console_hellos(ADMIN_TOKEN), label="hello")
    with target.connect() as ws:
        ws.send(frame.payload)
        if valid:
            state = json.loads(ws.recv(timeout=5))
            assert state["type"] == "state" and state["rig"] == "sim", (frame, state)
        else:
            reply, code = refused_with(ws)
            assert reply["type"] == "error" and reply["detail"], (frame, reply)
            assert code == (4401 if reply["code"] == "unauthorized" else 4400), \
                (frame, reply, code)
    target.server.assert_unmoved(target.pose)
    target.server.check_healthy()


@settings(max_examples=examples(25))
@given(rig=st.text(min_size=1, max_size=30).filter(lambda r: r != "sim" and "/" not in r
                                                  and r not in (".", "..")))
def test_a_console_for_no_such_rig_is_refused(target: ConsoleTarget, rig: str) -> None:
    with target.connect(rig) as ws:
        reply, code = refused_with(ws)
    assert reply["type"] == "error" and code == CLOSE_NO_SUCH_RIG, (rig, reply, code)
    target.server.check_healthy()


@settings(max_examples=examples(150))
@given(data=st.data())
def test_bad_remote_frames_are_answered_and_move_nothing(target: ConsoleTarget,
                                                         data: st.DataObject) -> None:
    claimed = [False]
    count = data.draw(st.integers(1, 10), label="frames")
    frames: list[Frame] = [data.draw(console_step(claimed), label=f"frame {k}")
                           for k in range(count)]
    expected = [f for f in frames if f.answer is not None]
    with target.connect() as ws:
        ws.send(dumps({"type": "hello", "token": ADMIN_TOKEN}))
        assert json.loads(ws.recv(timeout=5))["type"] == "state"
        for frame in frames:
            ws.send(frame.payload)
        ws.send(dumps({"type": SENTINEL}))
        replies = [receive(ws) for _ in range(len(expected) + 1)]
        # While the console is on, the robot is still where it was and commanded zero.
        state = target.server.rig()
        assert state["pose"] == target.pose and state["v"] == 0.0 \
            and state["omega"] == 0.0, state
    sentinel = replies[-1]
    assert sentinel["type"] == "error" and SENTINEL in sentinel["detail"], (frames, replies)
    for frame, reply in zip(expected, replies, strict=False):
        if frame.answer == "error":
            assert reply["type"] == "error" and reply["code"] in ERROR_CODES, (frame, reply)
            assert isinstance(reply["detail"], str) and reply["detail"], reply
        else:
            claimed_now = frame.answer == "remote:true"
            assert reply == {"type": "remote", "claimed": claimed_now}, (frame, reply)
    target.server.assert_unmoved(target.pose)
    target.server.check_healthy()
