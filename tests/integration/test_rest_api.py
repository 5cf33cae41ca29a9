"""The REST API over real HTTP: auth, pairing, mode, e-stop, settings, errors."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math

import pytest

from tests.support.server import ADMIN_TOKEN, FIRST_PAIRING_CODE
from tests.support.streams import circle_stream, drive_stream, rest_stream
from tests.support.watch import WatchClient


@pytest.fixture
def server(app_server):
    """These tests need no process of their own: the app served from this process."""
    return app_server


def test_health_needs_no_auth_and_rigs_do(server):
    with server.client() as c:
        assert c.get("/api/health").json()["status"] == "ok"
        response = c.get("/api/rigs")
        assert response.status_code == 401
        assert "admin token" in response.json()["detail"]
        assert c.get("/api/rigs", headers={"Authorization": "Bearer nope"}).status_code == 401
    with server.client(admin=True) as c:
        rigs = c.get("/api/rigs").json()["rigs"]
    assert [r["rig"] for r in rigs] == ["sim"]
    state = rigs[0]
    assert state["mode"] == "autonomous"
    assert state["pose"] == {"x": 0.0, "y": 0.0, "theta": 0.0}
    assert state["watch"]["connected"] is False
    assert state["driver"]["kind"] == "sim" and state["driver"]["status"] == "connected"
    assert state["stale"] is False and state["estop"] is False
    assert math.isclose(state["limits"]["v_max"], 0.7)


def test_pairing_code_is_single_use_and_rotates(server):
    with server.client() as c:
        first = c.post("/api/pair", json={"code": FIRST_PAIRING_CODE})
        assert first.status_code == 200
        assert first.json()["rig"] == "sim" and len(first.json()["token"]) >= 32
        again = c.post("/api/pair", json={"code": FIRST_PAIRING_CODE})
        assert again.status_code == 401
        assert again.json()["detail"] == "code: wrong or expired pairing code"
    assert server.pairing_code() != FIRST_PAIRING_CODE


def test_pairing_errors_name_the_field_and_guessing_is_rate_limited(server):
    with server.client() as c:
        malformed = c.post("/api/pair", json={"code": "12ab56"})
        assert malformed.status_code == 422
        assert malformed.json()["detail"].startswith("code:")
        missing = c.post("/api/pair", json={})
        assert missing.status_code == 422 and "code" in missing.json()["detail"]
        not_json = c.post("/api/pair", content=b"{oops", headers={"content-type":
                                                                  "application/json"})
        assert not_json.status_code == 422
        real = server.pairing_code()
        wrong = f"{(int(real) + 1) % 1000000:06d}"
        statuses = [c.post("/api/pair", json={"code": wrong}).status_code for _ in range(6)]
        assert statuses[:5] == [401] * 5 and statuses[5] == 429
        # Even the right code is refused while the client is locked out.
        assert c.post("/api/pair", json={"code": real}).status_code == 429


def test_mode_switch_needs_a_watch_and_estop_blocks_teleoperation(server):
    response = server.post("/api/rigs/sim/mode", {"mode": "teleoperated"})
    assert response.status_code == 409
    assert "no watch is connected" in response.json()["detail"]
    assert server.post("/api/rigs/sim/mode", {"mode": "flying"}).status_code == 422
    assert server.post("/api/rigs/nope/mode", {"mode": "autonomous"}).status_code == 404
    token = server.pair()
    samples, _ = drive_stream(hold=1.0)

    async def scenario() -> tuple[dict, dict, dict, dict]:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(samples)
            moving = await asyncio.to_thread(server.rig)
            engaged = (await asyncio.to_thread(server.post, "/api/rigs/sim/estop",
                                               {"engaged": True})).json()
            await watch.stream(rest_stream(0.3))
            refused = await asyncio.to_thread(server.post, "/api/rigs/sim/mode",
                                              {"mode": "teleoperated"})
            # A Circle while the e-stop is engaged is acknowledged but refused.
            await watch.stream(circle_stream())
            await watch.stream(rest_stream(0.5))
            after = await asyncio.to_thread(server.rig)
            acks = watch.of_type("ack")
            return moving, engaged, refused, after, acks

    moving, engaged, refused, after, acks = asyncio.run(scenario())
    assert moving["v"] > 0.1
    assert engaged["estop"] is True and engaged["mode"] == "autonomous"
    assert engaged["v"] == 0.0
    assert refused.status_code == 409 and "e-stop" in refused.json()["detail"]
    assert acks[-1]["refused"] == "estop" and acks[-1]["mode"] == "autonomous"
    assert acks[-1]["vibrate"] != [80]
    assert after["mode"] == "autonomous" and after["v"] == 0.0
    assert after["pose"] == engaged["pose"]
    released = server.post("/api/rigs/sim/estop", {"engaged": False}).json()
    assert released["estop"] is False and released["mode"] == "autonomous"


def test_settings_round_trip_and_validation(server):
    with server.client(admin=True) as c:
        settings = c.get("/api/rigs/sim/settings").json()
        assert math.isclose(settings["max_roll"], math.radians(50))
        assert settings["hand"] == "right"
        changed = {**settings, "max_roll": math.radians(40), "invert_pitch": True,
                   "max_linear": 0.4}
        response = c.put("/api/rigs/sim/settings", json=changed)
        assert response.status_code == 200
        assert response.json()["invert_pitch"] is True
        assert math.isclose(c.get("/api/rigs/sim").json()["limits"]["v_max"], 0.4)
        too_big = c.put("/api/rigs/sim/settings", json={**settings, "max_roll": 3.0})
        assert too_big.status_code == 422 and too_big.json()["detail"].startswith("max_roll")
        band = c.put("/api/rigs/sim/settings", json={**settings, "dead_band": 0.5})
        assert band.status_code == 422 and "dead_band" in band.json()["detail"]
        endless = c.put("/api/rigs/sim/settings", content=json.dumps(
            {**settings, "max_linear": math.inf}), headers={"Content-Type": "application/json"})
        assert endless.status_code == 422 and "max_linear" in endless.json()["detail"]
        bad_hand = c.put("/api/rigs/sim/settings", json={**settings, "hand": "both"})
        assert bad_hand.status_code == 422 and "hand" in bad_hand.json()["detail"]
        assert settings["gesture_actions"]["circle"] == "toggle_mode"
        remapped = c.put("/api/rigs/sim/settings", json={
            **settings, "gesture_actions": {"up": "teleoperate", "down": "autonomous"}})
        assert remapped.status_code == 200
        assert remapped.json()["gesture_actions"] == {
            "circle": "toggle_mode", "up": "teleoperate", "down": "autonomous",
            "left": "none", "right": "none"}
        unknown = c.put("/api/rigs/sim/settings", json={
            **settings, "gesture_actions": {"wave": "teleoperate"}})
        assert unknown.status_code == 422
        assert unknown.json()["detail"].startswith("gesture_actions.wave")
        bad_action = c.put("/api/rigs/sim/settings", json={
            **settings, "gesture_actions": {"up": "fly"}})
        assert bad_action.status_code == 422 and "gesture_actions" in bad_action.json()["detail"]


def test_openapi_schema_is_served(server):
    with server.client() as c:
        schema = c.get("/openapi.json").json()
    assert "/api/pair" in schema["paths"] and "/api/rigs/{rig}/estop" in schema["paths"]


def test_static_pages_are_served(server):
    with server.client(follow_redirects=True) as c:
        watch = c.get("/watch")
        console = c.get("/console")
    assert watch.status_code == 200 and "text/html" in watch.headers["content-type"]
    assert console.status_code == 200 and "text/html" in console.headers["content-type"]
    assert str(watch.url).endswith("/watch/") and str(console.url).endswith("/console/")


def test_console_socket_needs_the_admin_token_and_streams_state(server):
    import json

    from websockets.asyncio.client import connect

    async def scenario() -> tuple[dict, int, list[dict]]:
        async with connect(f"{server.ws_url}/ws/console/sim") as ws:
            await ws.send(json.dumps({"type": "hello", "token": "wrong"}))
            refused = json.loads(await ws.recv())
            with contextlib.suppress(Exception):
                await asyncio.wait_for(ws.recv(), 5)
            code = ws.close_code
        async with connect(f"{server.ws_url}/ws/console/sim") as ws:
            await ws.send(json.dumps({"type": "hello", "token": ADMIN_TOKEN}))
            frames = [json.loads(await asyncio.wait_for(ws.recv(), 3)) for _ in range(5)]
        return refused, code, frames

    refused, code, frames = asyncio.run(scenario())
    assert refused["code"] == "unauthorized" and code == 4401
    assert all(f["type"] == "state" and f["rig"] == "sim" for f in frames)
    assert frames[-1]["t"] > frames[0]["t"]
