"""GET /api/rigs/{rig}/recording, the question the Training page asks whenever it opens:
{"running": false} while no recording runs on the rig (an idle rig is the usual answer,
not a missing thing, so not a 404), the recording's progress with "running": true while
one runs, and {"running": false} again once it is stopped."""

from __future__ import annotations

import asyncio

import pytest

from tests.support.streams import rest_stream
from tests.support.watch import WatchClient


@pytest.fixture
def server(app_server):
    return app_server


def recording_status(server) -> dict:
    with server.client(admin=True) as api:
        response = api.get("/api/rigs/sim/recording")
    assert response.status_code == 200, response.text
    return response.json()


def test_the_rig_says_whether_a_recording_runs(server):
    assert recording_status(server) == {"running": False}
    token = server.pair()

    async def record() -> tuple[dict, dict, dict]:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(rest_stream(0.3))
            started = await asyncio.to_thread(server.post, "/api/rigs/sim/recording", {
                "gestures": ["up"], "repetitions": 3, "period_s": 3.0})
            assert started.status_code == 201, started.text
            running = await asyncio.to_thread(recording_status, server)
            with server.client(admin=True) as api:
                stopped = await asyncio.to_thread(api.delete, "/api/rigs/sim/recording")
            assert stopped.status_code == 200, stopped.text
            after = await asyncio.to_thread(recording_status, server)
            return started.json(), running, after

    started, running, after = asyncio.run(record())
    assert running["running"] is True
    assert running["recording"] == started["recording"]
    assert (running["state"], running["total"]) == ("running", 3)
    assert after == {"running": False}
    with server.client(admin=True) as api:
        missing = api.get("/api/rigs/nosuch/recording")
    assert missing.status_code == 404  # a rig that does not exist is still a 404
    assert "nosuch" in missing.json()["detail"]
