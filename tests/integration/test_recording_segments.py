"""GET /api/recordings/{id}/segments over a real server: the motion segmenter's cuts on a
recording made from a known synthetic stream agree with its labelled epochs, an epoch
with no gesture in it is shown unfound and why, a segmented set's own thresholds can be
asked for, and bad requests get a clear 4xx."""

from __future__ import annotations

import pytest

from tests.support.recordings import store_synthetic_recording

TOLERANCE_S = 0.1


@pytest.fixture
def server(app_server):
    """These tests need no process of their own: the app served from this process."""
    return app_server


def _pairs(cuts: dict) -> dict[int, dict]:
    """Each epoch's index -> the segment the segmenter cut for it."""
    return {e["index"]: cuts["segments"][e["segment"]] for e in cuts["epochs"]
            if e["segment"] is not None}


def test_the_cuts_agree_with_the_labelled_epochs(server):
    recording = store_synthetic_recording(server.database)
    with server.client(admin=True) as c:
        response = c.get(f"/api/recordings/{recording.id}/segments")
        assert response.status_code == 200, response.text
        cuts = response.json()
    assert cuts["recording"] == recording.id
    assert cuts["source"] == f"fitted from recording {recording.id}"
    assert cuts["labelled"] == 16 and cuts["found"] == 15 and cuts["matched"] == 15
    pairs = _pairs(cuts)
    for index, (gesture, start, end) in enumerate(recording.performed):
        segment = pairs[index]
        assert segment["gesture"] == gesture and segment["epoch"] == index
        assert abs(segment["start_s"] - start) <= TOLERANCE_S, (gesture, segment, start)
        assert abs(segment["end_s"] - end) <= TOLERANCE_S, (gesture, segment, end)
    unfound = cuts["epochs"][15]
    assert (unfound["gesture"], unfound["segment"], unfound["why"]) == ("up", None, "none")
    assert abs(unfound["start_s"] - recording.empty[1]) < 1e-6
    assert all(e["id"] for e in cuts["epochs"])

    # A rejected epoch is no longer labelled, and thresholds follow what is.
    with server.client(admin=True) as c:
        c.put(f"/api/recordings/{recording.id}/epochs", json={"epochs": [
            {"id": unfound["id"], "status": "rejected"}]}).raise_for_status()
        again = c.get(f"/api/recordings/{recording.id}/segments").json()
    assert again["labelled"] == 15 and again["matched"] == 15
    assert unfound["id"] not in {e["id"] for e in again["epochs"]}


def test_a_segmented_sets_own_thresholds_and_bad_requests(server):
    recording = store_synthetic_recording(server.database)
    with server.client(admin=True) as c:
        epochs = c.get(f"/api/recordings/{recording.id}", params={"samples": False}
                       ).json()["epochs"]
        c.put(f"/api/recordings/{recording.id}/epochs", json={"epochs": [
            {"id": e["id"], "status": "rejected" if e["index"] == 15 else "accepted"}
            for e in epochs]}).raise_for_status()
        built = c.post("/api/template-sets", json={
            "recordings": [recording.id], "participant": None, "hand": "right",
            "method": "segmented"}, timeout=300)
        assert built.status_code in (200, 201), built.text
        made = built.json()
        cuts = c.get(f"/api/recordings/{recording.id}/segments",
                     params={"set": made["id"]}).json()
        assert cuts["source"] == f"template set {made['id']}"
        assert cuts["settings"] == made["report"]["segmented"]["segmenter"]
        assert cuts["matched"] == 15 and cuts["labelled"] == 15

        missing = c.get("/api/recordings/424242/segments")
        assert missing.status_code == 404
        assert missing.json()["detail"] == "recording 424242: not found"
        no_set = c.get(f"/api/recordings/{recording.id}/segments", params={"set": 424242})
        assert no_set.status_code == 404
        assert "template set 424242 not found" in no_set.json()["detail"]
        bad = c.get(f"/api/recordings/{recording.id}/segments", params={"set": "first"})
        assert bad.status_code == 422 and "set" in bad.json()["detail"]
        c.put(f"/api/recordings/{recording.id}/epochs", json={"epochs": [
            {"id": e["id"], "status": "rejected"} for e in epochs]}).raise_for_status()
        nothing = c.get(f"/api/recordings/{recording.id}/segments")
        assert nothing.status_code == 422
        assert "no labelled epoch" in nothing.json()["detail"]
        # The set's thresholds need no labelled epoch: every cut is then a null one.
        blind = c.get(f"/api/recordings/{recording.id}/segments",
                      params={"set": made["id"]}).json()
        assert blind["labelled"] == 0 and blind["found"] >= 15
        assert all(s["epoch"] is None for s in blind["segments"])
    with server.client() as anonymous:
        assert anonymous.get(f"/api/recordings/{recording.id}/segments").status_code == 401
