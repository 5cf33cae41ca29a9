"""The study over a real server: a participant's counterbalanced run sheet, the trial life
cycle (consent, start, pins, stop, abort, redo, reorder), questionnaires, telemetry
recorded while a watch drives, the report, CSV export and import, and bad input."""

from __future__ import annotations

import asyncio
import math
import threading
import time

import pytest

from tests.support.held_input import held_input
from tests.support.streams import drive_stream
from tests.support.watch import WatchClient

# Start to Stop: these trials are started and stopped without the robot leaving the
# course's start zone, which a `course` study's clock needs (tests/integration/
# test_trial_setup.py tests that rule).
MANUAL = {"timing": "manual"}


@pytest.fixture
def server(app_server):
    """These tests need no process of their own: the app served from this process."""
    return app_server


def make_study(api, name: str = "Pilot", **extra) -> dict:
    response = api.post("/api/study/studies", json={"name": name, **extra})
    assert response.status_code == 201, response.text
    return response.json()


def add_participant(api, study_id: int, consent: bool = True, **extra) -> dict:
    response = api.post(f"/api/study/studies/{study_id}/participants",
                        json={"consent": consent, **extra})
    assert response.status_code == 201, response.text
    return response.json()


def run_sheet(api, participant_id: int) -> dict:
    response = api.get(f"/api/study/participants/{participant_id}/run-sheet")
    assert response.status_code == 200, response.text
    return response.json()


def run_trial(api, server, trial_id: int, travel: float | None = None, pins: int = 0) -> dict:
    """Start (with the input its interface needs held on the rig) and stop a trial."""
    interface = api.get(f"/api/study/trials/{trial_id}").json()["interface"]
    with held_input(server, interface):
        started = api.post(f"/api/study/trials/{trial_id}/start", json={"rig": "sim"})
    assert started.status_code == 200, started.text
    body: dict = {"pins": pins}
    response = api.post(f"/api/study/trials/{trial_id}/stop", json=body)
    assert response.status_code == 200, response.text
    if travel is not None:
        response = api.patch(f"/api/study/trials/{trial_id}",
                             json={"travel_time_s": travel, "reason": "timed by hand"})
        assert response.status_code == 200, response.text
    return response.json()


def test_run_sheets_are_counterbalanced_by_participant(api):
    study = make_study(api)
    sheets = [run_sheet(api, add_participant(api, study["id"])["id"]) for _ in range(4)]
    codes = [sheet["participant"]["code"] for sheet in sheets]
    assert codes == ["P01", "P02", "P03", "P04"]
    orders = [[(t["interface"], t["course"]) for t in sheet["trials"]] for sheet in sheets]
    # Interfaces: AB for odd participant numbers, BA for even; each block has every course.
    for number, order in enumerate(orders, start=1):
        interfaces = [i for i, _ in order]
        first = "smartwatch" if number % 2 else "remote"
        assert interfaces[:3] == [first] * 3 and len(set(interfaces[3:])) == 1
        assert sorted(c for _, c in order[:3]) == ["building", "slalom", "targets"]
    # Courses: Latin square rows, so the first course differs across participants.
    assert len({order[0][1] for order in orders[:3]}) == 3
    assert all(t["state"] == "planned" for sheet in sheets for t in sheet["trials"])


def test_trial_life_cycle_is_committed_step_by_step(api, server):
    study = make_study(api, penalty_per_pin_s=5.0, **MANUAL)
    participant = add_participant(api, study["id"], consent=False)
    first, second = run_sheet(api, participant["id"])["trials"][:2]

    refused = api.post(f"/api/study/trials/{first['id']}/start", json={"rig": "sim"})
    assert refused.status_code == 409 and "consent" in refused.json()["detail"]
    consented = api.patch(f"/api/study/participants/{participant['id']}", json={"consent": True})
    assert consented.json()["consent_at"] is not None

    with held_input(server, first["interface"]):
        started = api.post(f"/api/study/trials/{first['id']}/start", json={"rig": "sim"}
                           ).json()
    assert started["state"] == "running" and started["started_at"]
    running = api.get("/api/study/rigs/sim/running").json()["trial"]
    assert running["id"] == first["id"] and running["server_time"] >= running["started_at"]
    busy = api.post(f"/api/study/trials/{second['id']}/start", json={"rig": "sim"})
    assert busy.status_code == 409 and "running" in busy.json()["detail"]

    for pins in (1, 2):  # the +/- counter commits each change
        assert api.patch(f"/api/study/trials/{first['id']}", json={"pins": pins}
                         ).json()["pins"] == pins
    time.sleep(0.3)
    done = api.post(f"/api/study/trials/{first['id']}/stop", json={}).json()
    assert done["state"] == "completed" and done["counted"] is True
    assert 0.3 <= done["travel_time_s"] < 30
    assert done["pins"] == 2 and done["penalty_s"] == 10.0
    assert done["total_time_s"] == pytest.approx(done["travel_time_s"] + 10.0)
    assert api.get("/api/study/rigs/sim/running").json()["trial"] is None
    again = api.post(f"/api/study/trials/{first['id']}/stop", json={})
    assert again.status_code == 409

    # Abort needs a reason, is kept, and a redo is a new attempt right after it.
    with held_input(server, second["interface"]):
        api.post(f"/api/study/trials/{second['id']}/start", json={"rig": "sim"})
    no_reason = api.post(f"/api/study/trials/{second['id']}/abort", json={"reason": ""})
    assert no_reason.status_code == 422
    aborted = api.post(f"/api/study/trials/{second['id']}/abort",
                       json={"reason": "robot hit the wall"}).json()
    assert aborted["state"] == "aborted" and aborted["abort_reason"] == "robot hit the wall"
    redo = api.post(f"/api/study/trials/{second['id']}/redo").json()
    assert (redo["interface"], redo["course"], redo["attempt"], redo["state"]) == (
        second["interface"], second["course"], 2, "planned")
    sheet = run_sheet(api, participant["id"])["trials"]
    assert [t["id"] for t in sheet[:3]] == [first["id"], second["id"], redo["id"]]
    assert sheet[1]["state"] == "aborted"  # never overwritten

    # Redoing a completed trial moves "counted" to the new attempt once it completes.
    again_first = api.post(f"/api/study/trials/{first['id']}/redo",
                           json={"reason": "participant misheard the course"}).json()
    run_trial(api, server, again_first["id"], travel=12.0)
    trials = {t["id"]: t for t in run_sheet(api, participant["id"])["trials"]}
    assert trials[first["id"]]["counted"] is False
    assert trials[again_first["id"]]["counted"] is True
    assert trials[first["id"]]["state"] == "completed"


def test_reorder_needs_a_reason_and_moves_only_planned_trials(api, server):
    study = make_study(api, **MANUAL)
    participant = add_participant(api, study["id"])
    trials = run_sheet(api, participant["id"])["trials"]
    ids = [t["id"] for t in trials]
    swapped = [ids[0], ids[2], ids[1], *ids[3:]]
    no_reason = api.post(f"/api/study/participants/{participant['id']}/order",
                         json={"trial_ids": swapped, "reason": ""})
    assert no_reason.status_code == 422
    moved = api.post(f"/api/study/participants/{participant['id']}/order",
                     json={"trial_ids": swapped, "reason": "targets course being reset"})
    assert moved.status_code == 200, moved.text
    sheet = moved.json()["trials"]
    assert [t["id"] for t in sheet] == swapped
    assert sheet[1]["reorder_reason"] == "targets course being reset"
    assert sheet[0]["reorder_reason"] == ""
    run_trial(api, server, ids[0], travel=20.0)
    locked = api.post(f"/api/study/participants/{participant['id']}/order",
                      json={"trial_ids": [swapped[1], swapped[0], *swapped[2:]],
                            "reason": "try"})
    assert locked.status_code == 409 and "planned" in locked.json()["detail"]
    missing = api.post(f"/api/study/participants/{participant['id']}/order",
                       json={"trial_ids": ids[:-1], "reason": "drop one"})
    assert missing.status_code == 422


def test_questionnaires_are_scored_and_incomplete_forms_are_refused(api):
    study = make_study(api)
    participant = add_participant(api, study["id"])
    url = f"/api/study/participants/{participant['id']}/questionnaires"
    incomplete = api.post(url, json={"interface": "smartwatch", "instrument": "sus",
                                     "answers": {"items": [4, 2, 4, 2, 4, 2, 4, 2, 4]}})
    assert incomplete.status_code == 422 and "10" in incomplete.json()["detail"]
    out_of_range = api.post(url, json={"interface": "smartwatch", "instrument": "sus",
                                       "answers": {"items": [4, 2, 4, 7, 4, 2, 4, 2, 4, 2]}})
    assert out_of_range.status_code == 422 and "item 4" in out_of_range.json()["detail"]
    wrong_interface = api.post(url, json={"interface": "joystick", "instrument": "sus",
                                          "answers": {"items": [3] * 10}})
    assert wrong_interface.status_code == 422
    sus = api.post(url, json={"interface": "smartwatch", "instrument": "sus",
                              "answers": {"items": [5, 1, 5, 1, 5, 1, 5, 1, 5, 2]}})
    assert sus.status_code == 201 and sus.json()["score"] == 97.5
    ratings = {"mental": 50, "physical": 20, "temporal": 40, "performance": 30,
               "effort": 60, "frustration": 10}
    tallies = {"mental": 4, "physical": 0, "temporal": 3, "performance": 2, "effort": 5,
               "frustration": 1}
    tlx = api.post(url, json={"interface": "smartwatch", "instrument": "tlx",
                              "answers": {"ratings": ratings, "tallies": tallies}})
    assert tlx.status_code == 201, tlx.text
    assert tlx.json()["score"] == pytest.approx(35.0)
    assert tlx.json()["weighted_score"] == pytest.approx(
        (50 * 4 + 40 * 3 + 30 * 2 + 60 * 5 + 10 * 1) / 15)
    bad_tally = api.post(url, json={"interface": "remote", "instrument": "tlx",
                                    "answers": {"ratings": ratings,
                                                "tallies": {**tallies, "effort": 4}}})
    assert bad_tally.status_code == 422
    saved = api.get(url).json()["responses"]
    assert [(r["instrument"], r["interface"]) for r in saved] == [("sus", "smartwatch"),
                                                                   ("tlx", "smartwatch")]


def test_report_export_and_import_round_trip(api, server):
    study = make_study(api, "Round trip", **MANUAL)
    times = {"smartwatch": [31.5, 40.25, 28.0, 35.75], "remote": [38.0, 44.5, 35.25, 33.0]}
    for index in range(4):
        participant = add_participant(api, study["id"])
        # The runner holds the second block until the first block's forms are in.
        for interface in ("smartwatch", "remote"):
            for instrument in ("sus", "tlx"):
                api.post(f"/api/study/participants/{participant['id']}/questionnaires/skips",
                         json={"interface": interface, "instrument": instrument,
                               "reason": "not part of this test"}).raise_for_status()
        for trial in run_sheet(api, participant["id"])["trials"]:
            base = times[trial["interface"]][index]
            offset = {"slalom": 0.0, "targets": 7.5, "building": 21.0}[trial["course"]]
            run_trial(api, server, trial["id"], travel=base + offset, pins=index % 3)
    report = api.get(f"/api/study/studies/{study['id']}/report").json()
    slalom = report["courses"]["slalom"]
    assert slalom["n_pairs"] == 4
    assert slalom["interfaces"]["smartwatch"]["mean_travel_s"] == pytest.approx(33.875)
    assert set(slalom["paired_t"]) >= {"t", "p"} and 0 < slalom["paired_t"]["p"] <= 1
    assert report["overall"]["share_faster"]["smartwatch"] == pytest.approx(0.75)

    long_csv = api.get(f"/api/study/studies/{study['id']}/export",
                       params={"format": "long"})
    assert long_csv.status_code == 200
    assert long_csv.headers["content-type"].startswith("text/csv")
    assert long_csv.text.splitlines()[0].startswith("study,participant,trial,interface")
    imported = api.post("/api/study/import", params={"study": "Copy"},
                        content=long_csv.content)
    assert imported.status_code == 201, imported.text
    assert imported.json()["added"] == 24
    copy_id = imported.json()["study"]["id"]
    copy = api.get(f"/api/study/studies/{copy_id}/report").json()
    for key in ("courses", "overall"):
        assert copy[key] == report[key]
    again = api.post("/api/study/import", params={"study": "Copy"}, content=long_csv.content)
    assert again.json()["added"] == 0 and again.json()["skipped"] == 24

    wide = api.get(f"/api/study/studies/{study['id']}/export", params={"format": "wide"})
    assert "Mean" in wide.text and "P04" in wide.text


def test_bad_imports_are_refused_whole_and_save_nothing(api):
    study = make_study(api, "Existing")
    header = "participant,interface,course,travel_time_s,pins\n"
    cases = {
        "negative time": (header + "P01,smartwatch,slalom,30.5,0\n"
                          "P01,remote,slalom,-2,0\n", "travel_time_s"),
        "unknown course": (header + "P01,smartwatch,slalom,30.5,0\n"
                           "P01,remote,maze,22,0\n", "course"),
        "unknown interface": (header + "P01,joystick,slalom,30.5,0\n", "interface"),
        "missing column": ("participant,interface,course\nP01,remote,slalom\n",
                           "travel_time_s"),
        "not a number": (header + "P01,remote,slalom,fast,0\n", "travel_time_s"),
        "duplicate trial": ("participant,trial,interface,course,travel_time_s\n"
                            "P01,1,remote,slalom,20\nP01,1,smartwatch,slalom,21\n", "trial"),
    }
    for name, (text, column) in cases.items():
        response = api.post("/api/study/import", params={"study": "Existing"},
                            content=text.encode())
        assert response.status_code == 422, (name, response.text)
        assert column in response.json()["detail"], (name, response.json())
    assert api.get(f"/api/study/studies/{study['id']}/participants"
                   ).json()["participants"] == []
    malformed = api.post("/api/study/import", params={"study": "Fresh"},
                         content=b"participant,interface\n\"P01,remote\n")
    assert malformed.status_code == 422
    names = [s["name"] for s in api.get("/api/study/studies").json()["studies"]]
    assert names == ["Existing"]  # the failed import into a new study created nothing
    binary = api.post("/api/study/import", params={"study": "Fresh"},
                      content=b"\xff\xfe\x00garbage")
    assert binary.status_code == 422


def test_study_input_errors_name_the_problem(api):
    make_study(api)
    duplicate = api.post("/api/study/studies", json={"name": "Pilot"})
    assert duplicate.status_code == 409
    one_interface = api.post("/api/study/studies", json={"name": "X", "interfaces": ["remote"]})
    assert one_interface.status_code == 422 and "interfaces" in one_interface.json()["detail"]
    repeated = api.post("/api/study/studies", json={"name": "Y", "courses": ["slalom", "slalom"]})
    assert repeated.status_code == 422 and "courses" in repeated.json()["detail"]
    negative = api.post("/api/study/studies", json={"name": "Z", "penalty_per_pin_s": -1})
    assert negative.status_code == 422
    assert api.get("/api/study/studies/999/report").status_code == 404
    assert api.post("/api/study/trials/999/start", json={"rig": "sim"}).status_code == 404
    assert api.post("/api/study/trials/1/start", json={"rig": "nope"}).status_code == 404
    unauthorised = api.get("/api/study/studies", headers={"Authorization": "Bearer wrong"})
    assert unauthorised.status_code == 401
    nul = api.post(f"/api/study/studies/{make_study(api, 'Nul')['id']}/participants",
                   json={"consent": True, "notes": "a\u0000b"})
    assert nul.status_code == 422 and "notes" in nul.json()["detail"]
    wide = api.get("/api/study/studies/1/export", params={"format": "wide",
                                                           "identities": "true"})
    assert wide.status_code == 422 and "identities" in wide.json()["detail"]


def test_two_starts_on_one_rig_at_once_run_one_trial_and_record_one(api, server):
    study = make_study(api, "Race", **MANUAL)
    # Both participants' first smartwatch trial, the watch on for both starts.
    trials = [next(t for t in run_sheet(api, add_participant(api, study["id"])["id"])["trials"]
                   if t["interface"] == "smartwatch") for _ in range(2)]
    barrier = threading.Barrier(2)
    codes: dict[int, int] = {}

    def start(trial_id: int) -> None:
        with server.client(admin=True) as client:
            barrier.wait()
            codes[trial_id] = client.post(f"/api/study/trials/{trial_id}/start",
                                          json={"rig": "sim"}).status_code

    threads = [threading.Thread(target=start, args=(t["id"],)) for t in trials]
    with held_input(server, "smartwatch"):
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    assert sorted(codes.values()) == [200, 409]
    running = next(t for t, code in codes.items() if code == 200)
    refused = next(t for t, code in codes.items() if code == 409)
    assert api.get(f"/api/study/trials/{refused}").json()["state"] == "planned"
    time.sleep(1.0)
    assert api.post(f"/api/study/trials/{running}/stop", json={}).status_code == 200
    # Stopped means recorded no more: no recorder of a second trial left writing.
    after_stop = api.get(f"/api/study/trials/{running}/telemetry").json()["rows"]
    time.sleep(1.5)
    assert api.get(f"/api/study/trials/{running}/telemetry").json()["rows"] == after_stop
    assert api.get(f"/api/study/trials/{refused}/telemetry").json()["rows"] == 0


def test_identities_stay_out_of_exports_unless_asked_for(api, server):
    study = make_study(api, **MANUAL)
    participant = add_participant(api, study["id"], name="Ada Lovelace",
                                  contact="ada@example.org", handedness="right")
    run_trial(api, server, run_sheet(api, participant["id"])["trials"][0]["id"], travel=20.0)
    plain = api.get(f"/api/study/studies/{study['id']}/export").text
    assert "Ada" not in plain and "example.org" not in plain
    listed = api.get(f"/api/study/studies/{study['id']}/participants").text
    assert "Ada" not in listed
    identity = api.get(f"/api/study/participants/{participant['id']}/identity").json()
    assert identity["name"] == "Ada Lovelace"
    with_ids = api.get(f"/api/study/studies/{study['id']}/export",
                       params={"identities": "true"}).text
    assert "Ada Lovelace" in with_ids and "ada@example.org" in with_ids


def test_a_trial_records_telemetry_while_the_watch_drives(api, server):
    study = make_study(api)
    participant = add_participant(api, study["id"])
    trial = run_sheet(api, participant["id"])["trials"][0]
    token = server.pair()
    samples, _ = drive_stream(roll_angle=math.radians(30.0), hold=1.5)

    async def drive() -> None:
        async with WatchClient(server.ws_url, token) as watch:
            # A smartwatch trial starts with its watch on.
            started = await asyncio.to_thread(
                api.post, f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"})
            assert started.status_code == 200, started.text
            await watch.stream(samples)

    asyncio.run(drive())
    stopped = api.post(f"/api/study/trials/{trial['id']}/stop", json={}).json()
    data = api.get(f"/api/study/trials/{trial['id']}/telemetry").json()
    assert data["columns"] == ["t", "mode", "v", "omega", "x", "y", "theta", "roll", "pitch"]
    # Sampled at the control rate (50 Hz) for the whole trial.
    assert data["rows"] >= 0.7 * 50 * stopped["travel_time_s"]
    columns = data["data"]
    assert max(columns["mode"]) == 1.0 and max(columns["v"]) > 0.2
    assert max(columns["x"]) > 0.2 and max(columns["roll"]) > math.radians(20)
    assert all(b >= a for a, b in zip(columns["t"], columns["t"][1:], strict=False))
    # Start put the rig on the trial's course: its events are there too, beside the
    # gestures.
    assert [e["gesture"] for e in data["events"] if "gesture" in e] == ["circle"]
    assert "left_start" in [e.get("course_event") for e in data["events"]]
