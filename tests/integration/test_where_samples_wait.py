"""What tells a false dead-man trip from a true one, over a real server and real
WebSockets: /api/metrics shows the gap between a watch's batches as the server took them,
how old each batch was by then, how late the web loop and the rig's control loop ran, and
when the last trip came; and the sockets share the web loop fairly: frames over the rate
limit are dropped without an answer each, and the server offers no compression.

No timed assertions: a pause made on purpose is at least as long as it was made, and the
rest are counts and orders.
"""

from __future__ import annotations

import asyncio
import json
import time

import pytest
from websockets.asyncio.client import connect

from tests.integration.test_limits_and_metrics import metric
from tests.support.server import ADMIN_TOKEN
from tests.support.streams import rest_stream
from tests.support.watch import WatchClient, arm_at_rest

PAUSE_S = 0.3  # a silence shorter than the dead-man time (0.5 s)


@pytest.fixture
def server(app_server):
    return app_server


def metrics_text(server) -> str:  # noqa: ANN001
    with server.client(admin=True) as client:
        response = client.get("/api/metrics")
        response.raise_for_status()
        return response.text


def test_a_watch_pause_shows_as_a_gap_and_the_trip_after_silence_is_stamped(server):
    token = server.pair()

    async def scenario() -> tuple[float, int]:
        async with WatchClient(server.ws_url, token) as watch:
            await arm_at_rest(watch, server)
            await watch.stream(rest_stream(0.4))
            await asyncio.sleep(PAUSE_S)  # short of the dead man: a gap, not a trip
            await watch.stream(rest_stream(0.4))
            last_sent = watch.last_send_monotonic
            stale = await asyncio.to_thread(server.wait_for, lambda s: s["stale"], 5.0)
            assert stale["stale"], stale
            return last_sent, watch.seq

    last_sent, batches = asyncio.run(scenario())
    body = metrics_text(server)
    gaps = metric(body, "wristpilot_watch_frame_gap_seconds_count", rig="sim")
    assert gaps == batches - 1  # every batch after the first is a gap
    under_pause = metric(body, "wristpilot_watch_frame_gap_seconds_bucket", rig="sim",
                         le="0.25")
    assert gaps - under_pause >= 1  # the pause, and only long gaps are above 0.25 s
    assert metric(body, "wristpilot_watch_frame_gap_max_seconds", rig="sim") >= PAUSE_S
    assert metric(body, "wristpilot_sample_age_seconds_count", rig="sim") == batches
    # The last trip came after the last batch (the same clock: the server runs in this
    # process), whatever a busy machine made of the pauses before it.
    assert metric(body, "wristpilot_dead_man_trips_total", rig="sim") >= 1
    assert metric(body, "wristpilot_dead_man_last_trip_seconds", rig="sim") > last_sent
    for loop in ("web", "rig-sim"):
        assert metric(body, "wristpilot_event_loop_lag_seconds_count", loop=loop) > 0, loop
        assert f'wristpilot_event_loop_lag_max_seconds{{loop="{loop}"}}' in body


def test_frames_over_the_rate_limit_are_dropped_without_an_answer_each(server):
    """A burst past the limit (but short of a flood) is told once, not frame by frame;
    the drops are counted, and the socket stays."""

    async def scenario() -> tuple[list[dict], dict | None]:
        received: list[dict] = []
        async with connect(f"{server.ws_url}/ws/console/sim", max_size=None) as ws:
            await ws.send(json.dumps({"type": "hello", "token": ADMIN_TOKEN}))

            async def read() -> None:
                async for raw in ws:
                    received.append(json.loads(raw))

            reader = asyncio.create_task(read())
            for _ in range(500):  # the burst of 200, then drops (a flood needs 400 more)
                await ws.send(json.dumps({"type": "junk"}))
            await asyncio.sleep(1.5)  # the bucket refills
            await ws.send(json.dumps({"type": "after the burst"}))
            deadline = time.monotonic() + 10
            answer = None
            while answer is None and time.monotonic() < deadline:
                answer = next((m for m in received if "after the burst" in
                               m.get("detail", "")), None)
                await asyncio.sleep(0.02)
            reader.cancel()
            return received, answer

    received, answer = asyncio.run(scenario())
    assert answer is not None and answer["code"] == "invalid_message"  # still connected
    told = [m for m in received if m.get("code") == "rate_limited"]
    dropped = metric(metrics_text(server), "wristpilot_frames_dropped_total",
                     socket="console")
    assert dropped >= 10, (dropped, len(told))  # the burst did go past the limit
    assert 1 <= len(told) <= 3, told  # told once a second, not once a frame
    assert all("disconnected" not in m["detail"] for m in told)


def test_the_server_offers_no_compression(server):
    """Compressed, a junk frame is a few bytes: thousands would come in one read, each
    to be inflated and parsed before the watch's next batch."""

    async def scenario() -> list:
        async with connect(f"{server.ws_url}/ws/console/sim") as ws:  # offers deflate
            return list(ws.protocol.extensions)

    assert asyncio.run(scenario()) == []
