"""Prompted gesture recordings over a real server: the watch is prompted, the stream is
saved, epochs are proposed, edited, exported and imported as CSV."""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from server.recognition.datasets import parse_recordings_csv
from server.recognition.synthetic import gesture_duration
from tests.support.prompts import perform_prompts
from tests.support.streams import rest_stream
from tests.support.watch import WatchClient


@pytest.fixture
def server(app_server):
    """These tests need no process of their own: the app served from this process."""
    return app_server


def test_prompted_recording_is_saved_with_proposed_epochs_and_round_trips_as_csv(server):
    token = server.pair()

    async def record() -> tuple[dict, list, list, int]:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(rest_stream(0.3))  # samples flowing before the recording
            response = await asyncio.to_thread(server.post, "/api/rigs/sim/recording", {
                "participant": "P01", "gestures": ["up", "circle"], "repetitions": 2,
                "period_s": 2.0})
            assert response.status_code == 201, response.text
            started = response.json()
            busy = await asyncio.to_thread(server.post, "/api/rigs/sim/recording", {
                "gestures": ["up"]})
            assert busy.status_code == 409 and "already running" in busy.json()["detail"]
            teleop = await asyncio.to_thread(server.post, "/api/rigs/sim/mode",
                                             {"mode": "teleoperated"})
            assert teleop.status_code == 409
            assert "recording is running" in teleop.json()["detail"]  # not "no watch"
            performed: list = []

            def finished() -> bool:
                return any(m.get("type") == "recording" and m.get("state") == "complete"
                           for m in watch.received)

            await asyncio.wait_for(perform_prompts(watch, finished, performed), 30)
            prompts = watch.of_type("prompt")
            mode = (await asyncio.to_thread(server.rig))["mode"]
            return started, performed, prompts, mode

    started, performed, prompts, mode = asyncio.run(record())
    assert started["total"] == 4 and started["participant"] == "P01"
    assert [p["vibrate"] for p in prompts] == [[200]] * 4
    assert sorted(p["gesture"] for p in prompts) == ["circle", "circle", "up", "up"]
    assert mode == "autonomous"  # the Circles performed were not commands
    recording_id = started["recording"]
    with server.client(admin=True) as c:
        recording = c.get(f"/api/recordings/{recording_id}").json()
        assert recording["status"] == "complete" and recording["participant"] == "P01"
        assert len(recording["data"]) > 200 and len(recording["data"][0]) == 7
        epochs = recording["epochs"]
        assert [e["gesture"] for e in epochs] == [p["gesture"] for p in prompts]
        for epoch, (name, start_ms) in zip(epochs, performed, strict=True):
            assert epoch["found"] and epoch["status"] == "proposed"
            assert epoch["start_ms"] <= start_ms + 100.0
            assert epoch["end_ms"] >= start_ms + gesture_duration(name) * 1000.0 - 200.0
        # Accept all, one of them adjusted; bad changes are refused whole.
        changes = [{"id": e["id"], "status": "accepted"} for e in epochs]
        changes[0]["end_ms"] = epochs[0]["end_ms"] + 40.0
        bad = c.put(f"/api/recordings/{recording_id}/epochs", json={"epochs": changes + [
            {"id": epochs[1]["id"], "start_ms": 5.0, "end_ms": 1.0}]})
        assert bad.status_code == 422 and "epochs[4]" in bad.json()["detail"]
        assert all(e["status"] == "proposed" for e in
                   c.get(f"/api/recordings/{recording_id}?samples=false").json()["epochs"])
        unknown = c.put(f"/api/recordings/{recording_id}/epochs",
                        json={"epochs": [{"id": 99999, "status": "accepted"}]})
        assert unknown.status_code == 422 and "no epoch 99999" in unknown.json()["detail"]
        edited = c.put(f"/api/recordings/{recording_id}/epochs", json={"epochs": changes})
        assert edited.status_code == 200
        assert edited.json()["epochs"][0]["end_ms"] == epochs[0]["end_ms"] + 40.0
        exported = c.get(f"/api/recordings/{recording_id}/export")
        assert exported.headers["content-type"].startswith("text/csv")
        examples = parse_recordings_csv(exported.text)
        assert [label for _, label, _ in examples] == [e["gesture"] for e in epochs]
        before = len(c.get("/api/recordings").json()["recordings"])
        broken = exported.text.replace("ax", "accel_x", 1)
        refused = c.post("/api/recordings/import", content=broken.encode())
        assert refused.status_code == 422 and "missing column(s) ax" in refused.json()["detail"]
        nan = exported.text.splitlines()
        nan[3] = ",".join(nan[3].split(",")[:5] + ["nan"] + nan[3].split(",")[6:])
        refused = c.post("/api/recordings/import", content="\n".join(nan).encode())
        assert refused.status_code == 422 and ":4: NaN" in refused.json()["detail"]
        lines = exported.text.splitlines()
        label = f",{epochs[0]['gesture']},"
        long_label = [lines[0]] + [line.replace(label, "," + "x" * 40 + ",", 1)
                                   for line in lines[1:]]
        refused = c.post("/api/recordings/import", content="\n".join(long_label).encode())
        assert refused.status_code == 422 and "longer than 32" in refused.json()["detail"]
        assert len(c.get("/api/recordings").json()["recordings"]) == before  # nothing saved
        imported = c.post("/api/recordings/import?participant=P02",
                          content=exported.text.encode())
        assert imported.status_code == 201, imported.text
        copy = imported.json()
        assert copy["status"] == "imported" and copy["participant"] == "P02"
        assert [(e["gesture"], e["status"]) for e in copy["epochs"]] == [
            (e["gesture"], "accepted") for e in epochs]
        again = c.get(f"/api/recordings/{copy['id']}/export").text
        assert [(label, len(rows)) for _, label, rows in parse_recordings_csv(again)] == [
            (label, len(rows)) for _, label, rows in examples]


def test_recording_needs_a_watch_and_known_gestures_and_survives_a_disconnect(server):
    no_watch = server.post("/api/rigs/sim/recording", {"gestures": ["up"]})
    assert no_watch.status_code == 409 and "no watch" in no_watch.json()["detail"]
    unknown = server.post("/api/rigs/sim/recording", {"gestures": ["wave"]})
    assert unknown.status_code == 422 and "unknown gesture 'wave'" in unknown.json()["detail"]
    too_many = server.post("/api/rigs/sim/recording", {"gestures": ["up"], "repetitions": 61})
    assert too_many.status_code == 422 and "repetitions" in too_many.json()["detail"]
    token = server.pair()

    async def record_then_vanish() -> int:
        async with WatchClient(server.ws_url, token) as watch:
            silent = await asyncio.to_thread(server.post, "/api/rigs/sim/recording", {
                "gestures": ["up"]})
            assert silent.status_code == 409 and "press Start" in silent.json()["detail"]
            await watch.stream(rest_stream(0.3))
            response = await asyncio.to_thread(server.post, "/api/rigs/sim/recording", {
                "gestures": ["up", "down"], "repetitions": 10, "period_s": 1.5})
            assert response.status_code == 201
            await watch.stream(rest_stream(4.0))
            return response.json()["recording"]

    recording_id = asyncio.run(record_then_vanish())
    with server.client(admin=True) as c:
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            recording = c.get(f"/api/recordings/{recording_id}").json()
            if recording["status"] != "recording":
                break
            time.sleep(0.1)
    assert recording["status"] == "aborted"
    assert len(recording["data"]) > 100  # what was streamed is kept
    assert 1 <= len(recording["prompts"]) < 20


def test_an_export_keeps_a_live_clocks_timing_and_labels_are_gesture_names(server):
    """performance.now() is 8e7 ms after a day's session: six digits would keep the
    samples' time only to 100 ms."""
    base = 82_404_600.0
    lines = ["example,label,t_ms,ax,ay,az,gx,gy,gz"]
    for example, label in ((1, "Circle "), (2, "UP")):
        for i in range(40):
            lines.append(f"{example},{label},{base + 1000.0 * example + 20.0 * i + 0.125},"
                         f"0.1,0.2,9.7,{0.01 * i},0,0")
    with server.client(admin=True) as c:
        imported = c.post("/api/recordings/import", content="\n".join(lines) + "\n").json()
        assert imported["gestures"] == ["circle", "up"]
        exported = c.get(f"/api/recordings/{imported['id']}/export").text
    rows = [line.split(",") for line in exported.strip().splitlines()[1:]]
    times = [float(row[2]) for row in rows if row[1] == "circle"]
    assert len(times) == 40 and len(set(times)) == 40
    assert np.diff(times) == pytest.approx(np.full(39, 20.0))
    assert [float(row[6]) for row in rows[:40]] == pytest.approx([0.01 * i for i in range(40)])
