"""From a recording to the rig's recognizer: build a template set with its report,
activate it for a participant, and the rig recognises with it."""

from __future__ import annotations

import asyncio
import threading

import numpy as np
import pytest

from server.recognition.synthetic import synth_gesture
from tests.support.prompts import perform_prompts
from tests.support.recordings import performances_csv
from tests.support.stored_sets import rewrite_stored_set
from tests.support.streams import rest_stream
from tests.support.watch import WatchClient


@pytest.fixture
def server(app_server):
    """These tests need no process of their own: the app served from this process."""
    return app_server


async def acks_of_an_up(server, token: str) -> list[dict]:
    """The acks a watch gets for one "up" performed between rests."""
    async with WatchClient(server.ws_url, token) as watch:
        await watch.stream(rest_stream(0.5))
        up = synth_gesture("up", 50.0, "right", np.random.default_rng(9), margin=0.3)
        await watch.stream(up)
        await watch.stream(rest_stream(0.8))
        return watch.of_type("ack")


def test_record_build_activate_and_the_rig_uses_the_new_set(server):
    token = server.pair()

    async def record() -> int:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(rest_stream(0.3))
            response = await asyncio.to_thread(server.post, "/api/rigs/sim/recording", {
                "participant": "P07", "gestures": ["up", "down"], "repetitions": 3,
                "period_s": 2.0})
            assert response.status_code == 201, response.text

            def finished() -> bool:
                return any(m.get("type") == "recording" and m.get("state") == "complete"
                           for m in watch.received)

            await asyncio.wait_for(perform_prompts(watch, finished, []), 40)
            return response.json()["recording"]

    recording_id = asyncio.run(record())
    with server.client(admin=True) as c:
        epochs = c.get(f"/api/recordings/{recording_id}?samples=false").json()["epochs"]
        assert len(epochs) == 6
        ups = [e for e in epochs if e["gesture"] == "up"]
        # Two accepted Ups are too few: refused, nothing saved.
        c.put(f"/api/recordings/{recording_id}/epochs", json={"epochs": [
            {"id": e["id"], "status": "rejected" if e is ups[0] else "accepted"}
            for e in epochs]})
        few = c.post("/api/template-sets", json={"recordings": [recording_id],
                                                 "participant": "P07"})
        assert few.status_code == 422 and "gesture up: 2 accepted epoch" in few.json()["detail"]
        assert c.get("/api/template-sets").json()["template_sets"] == []
        missing = c.post("/api/template-sets", json={"recordings": [4242]})
        assert missing.status_code == 404
        c.put(f"/api/recordings/{recording_id}/epochs", json={"epochs": [
            {"id": e["id"], "status": "accepted"} for e in epochs]})
        built = c.post("/api/template-sets", json={"recordings": [recording_id],
                                                   "participant": "P07"})
        assert built.status_code == 201, built.text
        template_set = built.json()
        report = template_set["report"]
        assert sorted(template_set["gestures"]) == ["down", "up"]
        assert report["loo_accuracy"] >= 5 / 6
        assert sorted(report["labels"]) == ["down", "up"]
        for gesture in ("up", "down"):
            g = report["gestures"][gesture]
            assert g["epochs"] == 3 and 0.5 <= g["threshold"] <= 0.9
        assert template_set["active"] is False
        activated = c.post(f"/api/template-sets/{template_set['id']}/activate").json()
        assert activated["active"] is True
        state = c.put("/api/rigs/sim/participant", json={"participant": "P07"}).json()
        assert state["templates"] == {"source": "participant", "participant": "P07",
                                      "problems": []}
        other = c.put("/api/rigs/sim/participant", json={"participant": "P99"}).json()
        assert other["templates"]["source"] == "starters"  # no set of P99, none shared
        c.put("/api/rigs/sim/participant", json={"participant": "P07"})

    acks = asyncio.run(acks_of_an_up(server, token))
    assert [a["gesture"] for a in acks] == ["up"]
    assert server.rig()["templates"]["source"] == "participant"


def test_build_with_the_verified_method_activate_and_the_rig_recognises(server):
    with server.client(admin=True) as c:
        imported = c.post("/api/recordings/import", params={"participant": "P08"},
                          content=performances_csv(31),
                          headers={"Content-Type": "text/csv"})
        assert imported.status_code == 201, imported.text
        recording_id = imported.json()["id"]
        unknown = c.post("/api/template-sets", json={"recordings": [recording_id],
                                                     "method": "magic"})
        assert unknown.status_code == 422 and "method" in unknown.text
        built = c.post("/api/template-sets", json={"recordings": [recording_id],
                                                   "participant": "P08",
                                                   "method": "verified"})
        assert built.status_code == 201, built.text
        template_set = built.json()
        assert template_set["method"] == "verified"
        assert template_set["gestures"] == ["up", "down", "circle"]
        assert template_set["templates"] >= 3
        report = template_set["report"]
        assert list(report["methods"]) == ["paper", "verified"]  # the baseline first
        for figures in report["methods"].values():
            assert figures["labels"] == ["up", "down", "circle"]
            assert sum(map(sum, figures["confusion"])) + sum(figures["rejected"]) == 18
            assert figures["replay"]["gestures"] == 18
        fetched = c.get(f"/api/template-sets/{template_set['id']}").json()
        assert fetched["report"] == report and fetched["method"] == "verified"

        picture = c.get(f"/api/template-sets/{template_set['id']}/confusion.svg",
                        params={"method": "paper"})
        assert picture.status_code == 200
        assert picture.headers["content-type"].startswith("image/svg+xml")
        assert "attachment" in picture.headers["content-disposition"]
        assert picture.text.lstrip().startswith("<svg") and "paper method" in picture.text
        own = c.get(f"/api/template-sets/{template_set['id']}/confusion.svg")
        assert "verified method" in own.text
        assert c.get(f"/api/template-sets/{template_set['id']}/confusion.svg",
                     params={"method": "best"}).status_code == 422
        assert c.get("/api/template-sets/4242/confusion.svg").status_code == 404

        assert c.post(f"/api/template-sets/{template_set['id']}/activate").json()["active"]
        state = c.put("/api/rigs/sim/participant", json={"participant": "P08"}).json()
        assert state["templates"] == {"source": "participant", "participant": "P08",
                                      "problems": []}

    token = server.pair()

    async def perform() -> list[dict]:
        async with WatchClient(server.ws_url, token) as watch:
            await watch.stream(rest_stream(0.5))
            for name, seed in (("circle", 41), ("up", 42)):
                await watch.stream(synth_gesture(name, 50.0, "right",
                                                 np.random.default_rng(seed), margin=0.3))
                await watch.stream(rest_stream(1.2))
            return watch.of_type("ack")

    acks = asyncio.run(perform())
    assert [a["gesture"] for a in acks] == ["circle", "up"]


def _as_another_version_stored_it(server, set_id: int) -> None:
    """A verified set as a version comparing 16-point shapes would have stored it."""
    rewrite_stored_set(server.data_dir, set_id,
                       lambda template: template["meta"].update(points=16))


def test_a_set_this_version_cannot_use_is_refused_at_activation_and_passed_over(server):
    """Activation refuses a set the server cannot recognise with and leaves the active
    one; an active set that became unusable (another version stored it) is passed over
    for the shared set, the rig's state says why, and the watch still connects and
    drives."""
    token = server.pair()
    with server.client(admin=True) as c:
        recording_id = c.post("/api/recordings/import", params={"participant": "P09"},
                              content=performances_csv(32),
                              headers={"Content-Type": "text/csv"}).json()["id"]

        def build(participant: str | None, method: str) -> int:
            built = c.post("/api/template-sets", json={
                "recordings": [recording_id], "participant": participant, "method": method})
            assert built.status_code == 201, built.text
            return built.json()["id"]

        own, newer, shared = build("P09", "verified"), build("P09", "verified"), \
            build(None, "paper")
        for set_id in (own, shared):
            assert c.post(f"/api/template-sets/{set_id}/activate").status_code == 200
        _as_another_version_stored_it(server, newer)
        refused = c.post(f"/api/template-sets/{newer}/activate")
        assert refused.status_code == 422
        assert f"template set {newer}" in refused.json()["detail"]
        assert "16 points" in refused.json()["detail"]
        assert c.get(f"/api/template-sets/{newer}").json()["active"] is False
        assert c.get(f"/api/template-sets/{own}").json()["active"] is True
        state = c.put("/api/rigs/sim/participant", json={"participant": "P09"}).json()
        assert state["templates"] == {"source": "participant", "participant": "P09",
                                      "problems": []}

        _as_another_version_stored_it(server, own)
        state = c.put("/api/rigs/sim/participant", json={"participant": "P09"}).json()
        assert state["templates"]["source"] == "shared"
        [problem] = state["templates"]["problems"]
        assert f"template set {own} (participant) cannot be used" in problem
        assert "16 points" in problem

    assert [a["gesture"] for a in asyncio.run(acks_of_an_up(server, token))] == ["up"]
    templates = server.rig()["templates"]
    assert templates["source"] == "shared" and len(templates["problems"]) == 1


def test_builds_refuse_what_would_give_a_wrong_set_and_name_it(server):
    with server.client(admin=True) as c:
        text = performances_csv(5)
        right = c.post("/api/recordings/import", params={"participant": "P02"},
                       content=text).json()["id"]
        left = c.post("/api/recordings/import", params={"participant": "P02", "hand": "left"},
                      content=text).json()
        assert left["hand"] == "left"
        twice = c.post("/api/template-sets", json={"recordings": [right, right],
                                                   "participant": "P02"})
        assert twice.status_code == 422 and "listed more than once" in twice.json()["detail"]
        mixed = c.post("/api/template-sets", json={"recordings": [right, left["id"]],
                                                   "participant": "P02"})
        assert mixed.status_code == 422 and "left wrist" in mixed.json()["detail"]
        # An accepted epoch narrowed to almost nothing is named, not silently dropped.
        epoch = c.get(f"/api/recordings/{right}").json()["epochs"][0]
        narrowed = c.put(f"/api/recordings/{right}/epochs", json={"epochs": [
            {"id": epoch["id"], "start_ms": epoch["start_ms"],
             "end_ms": epoch["start_ms"] + 10.0}]})
        assert narrowed.status_code == 200, narrowed.text
        short = c.post("/api/template-sets", json={"recordings": [right], "participant": "P02"})
        assert short.status_code == 422
        assert "epoch 1 (up): only 1 sample(s)" in short.json()["detail"]
        assert c.get("/api/template-sets").json()["template_sets"] == []  # none saved


def test_two_activations_at_once_leave_one_set_active(server):
    with server.client(admin=True) as c:
        recording = c.post("/api/recordings/import", params={"participant": "P03"},
                           content=performances_csv(6)).json()["id"]
        sets = [c.post("/api/template-sets", json={"recordings": [recording],
                                                   "participant": "P03"}).json()["id"]
                for _ in range(4)]
    for k in range(24):
        barrier = threading.Barrier(2)
        pair = (sets[k % 4], sets[(k + 1) % 4])

        def activate(set_id: int, together: threading.Barrier) -> None:
            with server.client(admin=True) as client:
                together.wait()
                client.post(f"/api/template-sets/{set_id}/activate")

        threads = [threading.Thread(target=activate, args=(s, barrier)) for s in pair]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        with server.client(admin=True) as c:
            active = [s["id"] for s in c.get("/api/template-sets").json()["template_sets"]
                      if s["active"]]
        assert len(active) == 1, active
