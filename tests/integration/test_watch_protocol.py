"""Bad input on the watch socket: each kind gets the documented error and never moves
the robot; handshake errors close the socket with the documented codes."""

from __future__ import annotations

import asyncio
import json
import math
import time

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from tests.support.streams import rest_stream
from tests.support.watch import WatchClient, arm_at_rest


@pytest.fixture
def server(app_server):
    """These tests need no process of their own (no signal, no kill, no memory
    measured): the app served from this process, over a copy of a migrated database."""
    return app_server

G = 9.80665
ROLLED = [0.0, G * math.sin(0.7), G * math.cos(0.7), 0.0, 0.0, 0.0]  # 40 degrees of roll


def rolled_batch(seq: int, t_ms: float, bad: tuple[int, int, object] | None = None) -> dict:
    """A batch that would drive forward if it were accepted, with one bad value in it."""
    rows = [[t_ms + 20.0 * k, *ROLLED] for k in range(3)]
    if bad is not None:
        i, j, value = bad
        rows[i][j] = value
    return {"type": "imu", "seq": seq, "samples": rows}


def nan_frame(seq: int, t_ms: float) -> str:
    return json.dumps(rolled_batch(seq, t_ms)).replace(str(ROLLED[1]), "NaN", 1)


def inf_frame(seq: int, t_ms: float) -> str:
    return json.dumps(rolled_batch(seq, t_ms)).replace(str(ROLLED[1]), "-Infinity", 1)


BAD_FRAMES = {
    "malformed JSON": (lambda seq, t: '{"type": "imu", "seq": ' + str(seq) + ', "samples": [',
                       "invalid_message", "not valid JSON"),
    "not an object": (lambda seq, t: "[1, 2, 3]", "invalid_message", "JSON object"),
    "unknown type": (lambda seq, t: json.dumps({"type": "drive", "v": 1.0}),
                     "invalid_message", "type: unknown message type"),
    "string in a sample": (lambda seq, t: json.dumps(rolled_batch(seq, t, (1, 2, "9.8"))),
                           "invalid_message", "samples[1][2]: not a number"),
    "boolean in a sample": (lambda seq, t: json.dumps(rolled_batch(seq, t, (2, 5, True))),
                            "invalid_message", "samples[2][5]: not a number"),
    "seq not an integer": (lambda seq, t: json.dumps({**rolled_batch(seq, t), "seq": "7"}),
                           "invalid_message", "seq:"),
    "NaN": (nan_frame, "invalid_message", "samples[0][2]: not a finite number"),
    "-Infinity": (inf_frame, "invalid_message", "samples[0][2]: not a finite number"),
    "number overflowing to infinity": (
        lambda seq, t: json.dumps(rolled_batch(seq, t)).replace(str(ROLLED[2]), "1e999", 1),
        "invalid_message", "samples[0][3]: not a finite number"),
    "acceleration beyond 16 g": (lambda seq, t: json.dumps(rolled_batch(seq, t, (1, 3, 170.0))),
                                 "invalid_message", "samples[1][3]: acceleration"),
    "angular rate beyond 35 rad/s": (
        lambda seq, t: json.dumps(rolled_batch(seq, t, (0, 6, -36.0))),
        "invalid_message", "samples[0][6]: angular rate"),
    "short sample row": (lambda seq, t: json.dumps({"type": "imu", "seq": seq,
                                                    "samples": [[t, 0.0, 0.0]]}),
                         "invalid_message", "samples[0]: must be"),
    "empty batch": (lambda seq, t: json.dumps({"type": "imu", "seq": seq, "samples": []}),
                    "invalid_message", "samples: 0 samples"),
    "time going backwards": (lambda seq, t: json.dumps(rolled_batch(seq, t, (2, 0, t - 500))),
                             "invalid_message", "samples[2][0]: time goes backwards"),
    "oversized frame": (lambda seq, t: json.dumps({**rolled_batch(seq, t),
                                                   "padding": "x" * 40000}),
                        "too_large", "limit"),
    "binary frame": (lambda seq, t: b"\x00\x01imu", "invalid_message", "binary"),
}


@pytest.mark.parametrize("name", list(BAD_FRAMES))
def test_bad_frame_gets_documented_error_and_never_moves_the_robot(server, name):
    make, code, detail = BAD_FRAMES[name]
    token = server.pair()

    async def scenario() -> tuple[dict, dict, dict]:
        async with WatchClient(server.ws_url, token) as watch:
            await arm_at_rest(watch, server)
            before = await asyncio.to_thread(server.rig)
            errors = []
            for _ in range(5):  # for 0.5 s, bad frames between fresh neutral ones
                t_ms = watch.last_send_monotonic * 1000.0 + 20.0
                seen = len(watch.received)
                await watch.send_raw(make(watch.seq + 1, t_ms))
                # The watch streams on while the answer comes, as the real one does: a
                # watch silent for the dead-man time, waiting, would disarm the rig.
                error, deadline = None, time.monotonic() + 2.0
                while error is None and time.monotonic() < deadline:
                    await watch.stream(rest_stream(0.1))
                    error = next((m for m in watch.received[seen:] if m["type"] == "error"),
                                 None)
                errors.append(error)
            # The connection stays: it still answers a ping (streaming on meanwhile).
            seen = len(watch.received)
            await watch.send_raw(json.dumps({"type": "ping", "t": 12.5}))
            pong, deadline = None, time.monotonic() + 2.0
            while pong is None and time.monotonic() < deadline:
                await watch.stream(rest_stream(0.1))
                pong = next((m for m in watch.received[seen:] if m["type"] == "pong"), None)
            after = await asyncio.to_thread(server.rig)
            return errors, pong, before, after

    errors, pong, before, after = asyncio.run(scenario())
    assert None not in errors, "a bad frame got no error frame"
    for error in errors:
        assert error["code"] == code, error
        assert detail in error["detail"], error
    assert pong == {"type": "pong", "t": 12.5}
    assert after["mode"] == "teleoperated" and after["armed"] is True
    assert after["v"] == 0.0 and after["omega"] == 0.0
    assert after["pose"] == before["pose"]


def test_accepted_rolled_frames_do_move_the_robot(server):
    """The counterpart of the bad-frame test: the same frames, valid, drive forward."""
    token = server.pair()

    async def scenario() -> dict:
        async with WatchClient(server.ws_url, token) as watch:
            await arm_at_rest(watch, server)
            for _ in range(40):
                t_ms = watch.last_send_monotonic * 1000.0 + 20.0
                watch.seq += 1
                await watch.send_raw(json.dumps(rolled_batch(watch.seq, t_ms)))
                watch.last_send_monotonic = t_ms / 1000.0 + 0.04
                await asyncio.sleep(0.06)
            return await asyncio.to_thread(server.rig)

    state = asyncio.run(scenario())
    assert state["v"] > 0.2, state
    assert state["pose"]["x"] > 0.1


async def _handshake(server, first: str) -> tuple[dict, int]:
    async with connect(f"{server.ws_url}/ws/watch") as ws:
        await ws.send(first)
        error = json.loads(await asyncio.wait_for(ws.recv(), 5))
        with pytest.raises(ConnectionClosed):
            await asyncio.wait_for(ws.recv(), 5)
        return error, ws.close_code


def test_first_frame_not_hello_is_refused(server):
    error, close_code = asyncio.run(_handshake(
        server, json.dumps({"type": "imu", "seq": 1, "samples": [[0, 0, 0, 9.8, 0, 0, 0]]})))
    assert error["code"] == "invalid_message"
    assert "first frame must be hello" in error["detail"]
    assert close_code == 4400


def test_bad_token_is_refused_with_4401(server):
    error, close_code = asyncio.run(_handshake(
        server, json.dumps({"type": "hello", "protocol": 1, "token": "not-a-token"})))
    assert error == {"type": "error", "code": "unauthorized",
                     "detail": "token: unknown or revoked; pair again"}
    assert close_code == 4401


def test_wrong_protocol_version_is_refused_with_4400(server):
    token = server.pair()
    error, close_code = asyncio.run(_handshake(
        server, json.dumps({"type": "hello", "protocol": 2, "token": token})))
    assert error["code"] == "protocol_version"
    assert close_code == 4400


def test_a_second_watch_gets_rig_busy(server):
    first, second = server.pair(), server.pair()

    async def scenario() -> tuple[dict, int, bool]:
        async with WatchClient(server.ws_url, first):
            error, code = await _handshake(
                server, json.dumps({"type": "hello", "protocol": 1, "token": second}))
            still = (await asyncio.to_thread(server.rig))["watch"]["connected"]
            return error, code, still

    error, code, still_connected = asyncio.run(scenario())
    assert error["code"] == "rig_busy"
    assert code == 4409
    assert still_connected


def test_a_flood_of_frames_is_rate_limited_and_the_socket_survives(server):
    token = server.pair()

    async def scenario() -> tuple[list[dict], dict]:
        async with WatchClient(server.ws_url, token) as watch:
            for _ in range(400):
                await watch.send_raw(json.dumps({"type": "ping", "t": 1}))
            limited = await watch.wait_for(lambda m: m.get("code") == "rate_limited", 5)
            await asyncio.sleep(1.5)
            await watch.send_raw(json.dumps({"type": "ping", "t": 2}))
            pong = await watch.wait_for(lambda m: m.get("type") == "pong" and m["t"] == 2, 5)
            return limited, pong

    limited, pong = asyncio.run(scenario())
    assert limited is not None and "frames per second" in limited["detail"]
    assert pong is not None


def test_samples_queued_behind_a_network_stall_never_move_the_robot(server):
    """A stalled network delivers a second of rolled samples at once: the old ones are
    not acted on, the dead man tripped meanwhile, and motion waits for neutral."""
    token = server.pair()

    async def scenario() -> tuple[dict, dict, dict]:
        async with WatchClient(server.ws_url, token) as watch:
            await arm_at_rest(watch, server)
            before = await asyncio.to_thread(server.rig)
            start = time.monotonic()
            queued = []
            while time.monotonic() - start < 1.2:  # the watch keeps sampling, nothing arrives
                t_ms = time.monotonic() * 1000.0
                queued.append([[t_ms, *ROLLED], [t_ms + 10.0, *ROLLED]])
                await asyncio.sleep(0.04)
            during = await asyncio.to_thread(server.rig)
            for rows in queued:  # the burst, in order, with the original stamps
                await watch.send_samples(rows)
            await asyncio.sleep(0.3)
            after = await asyncio.to_thread(server.rig)
            return before, during, after

    before, during, after = asyncio.run(scenario())
    assert during["stale"] is True and during["v"] == 0.0
    assert after["v"] == 0.0 and after["omega"] == 0.0
    assert after["armed"] is False  # waiting for the wrist to come back to neutral
    assert after["pose"] == before["pose"]
