"""The study's audit trail and corrections over the app served in process: an entry per
kind of change, naming the signed-in account (a user's session, or "admin" for the admin
token); no route or SQL statement changes or removes one; a completed trial corrected
only with a reason, rescored, its original kept; redo with a reason; reorders that keep
the blocked design's blocks together (any order in a `free` study), each one kept."""

from __future__ import annotations

import httpx
import pytest
from sqlalchemy import func, select, text
from sqlalchemy.exc import DBAPIError

from server.db.accounts import AccountStore
from server.db.engine import make_engine, session_factory
from server.db.models import AuditEntry
from server.study.study_store import StudyConflict, StudyError

PASSWORD = "correct horse battery"
# Interfaces that need neither the watch nor the remote page to start (trial_runner's
# input_of), and Start to Stop timing: trials start and stop at once, anywhere.
PLAIN = {"interfaces": ["keyboard", "joystick"], "courses": ["slalom", "targets"],
         "timing": "manual"}


@pytest.fixture
def server(app_server):
    return app_server


@pytest.fixture
def admin(server):
    with server.client(admin=True) as client:
        yield client


@pytest.fixture
def alice(server):
    """A client signed in as the experimenter alice (session cookie and CSRF header)."""
    engine = make_engine(f"sqlite:///{server.database.resolve()}")
    try:
        AccountStore(session_factory(engine)).add_user("alice", PASSWORD)
    finally:
        engine.dispose()
    client = httpx.Client(base_url=server.base_url, timeout=30)
    signed_in = client.post("/api/auth/login", json={"username": "alice",
                                                     "password": PASSWORD})
    assert signed_in.status_code == 200, signed_in.text
    client.headers["X-CSRF-Token"] = signed_in.json()["csrf_token"]
    yield client
    client.close()


def ok(response: httpx.Response, status: int = 200) -> dict:
    assert response.status_code == status, response.text
    return response.json()


def new_participant(client, name: str = "Audit", **study) -> tuple[dict, dict, list[dict]]:
    made = ok(client.post("/api/study/studies", json={"name": name, **PLAIN, **study}), 201)
    participant = ok(client.post(f"/api/study/studies/{made['id']}/participants",
                                 json={"consent": True}), 201)
    trials = ok(client.get(f"/api/study/participants/{participant['id']}/run-sheet")
                )["trials"]
    return made, participant, trials


def trail(client, study_id: int, participant_id: int | None = None) -> list[dict]:
    params = {} if participant_id is None else {"participant_id": participant_id}
    return ok(client.get(f"/api/study/studies/{study_id}/audit", params=params))["entries"]


def run(client, trial_id: int) -> dict:
    ok(client.post(f"/api/study/trials/{trial_id}/start", json={"rig": "sim"}))
    return ok(client.post(f"/api/study/trials/{trial_id}/stop", json={}))


def every_kind_of_change(client) -> tuple[dict, dict]:
    """One change of each kind, through the API; the study and the participant."""
    study, participant, trials = new_participant(client)
    pid, first, second = participant["id"], trials[0], trials[1]
    ok(client.patch(f"/api/study/participants/{pid}", json={"age_band": "25-34",
                                                           "name": "Ada"}))
    ok(client.patch(f"/api/study/participants/{pid}", json={"consent": False}))
    ok(client.patch(f"/api/study/participants/{pid}", json={"consent": True}))
    ok(client.put(f"/api/study/participants/{pid}/hand", json={"hand": "left"}))
    ok(client.patch(f"/api/study/studies/{study['id']}", json={"notes": "pilot week"}))
    ok(client.put(f"/api/study/studies/{study['id']}/timing", json={"timing": "course"}))
    ok(client.put(f"/api/study/studies/{study['id']}/timing", json={"timing": "manual"}))
    ok(client.post(f"/api/study/participants/{pid}/order",
                   json={"trial_ids": [second["id"], first["id"],
                                       *[t["id"] for t in trials[2:]]],
                         "reason": "targets course first today"}))
    ok(client.post(f"/api/study/trials/{second['id']}/start", json={"rig": "sim"}))
    ok(client.patch(f"/api/study/trials/{second['id']}", json={"add_pins": 1}))
    ok(client.patch(f"/api/study/trials/{second['id']}", json={"notes": "wobbly start"}))
    ok(client.post(f"/api/study/trials/{second['id']}/stop", json={}))
    ok(client.patch(f"/api/study/trials/{second['id']}",
                    json={"travel_time_s": 31.5, "pins": 2, "reason": "video review"}))
    ok(client.post(f"/api/study/trials/{second['id']}/redo",
                   json={"reason": "participant misread the course"}), 201)
    ok(client.post(f"/api/study/trials/{first['id']}/start", json={"rig": "sim"}))
    ok(client.post(f"/api/study/trials/{first['id']}/abort", json={"reason": "robot stuck"}))
    return study, participant


KINDS = ["create_study", "add_participant", "edit_participant", "consent", "consent",
         "hand", "edit_study", "timing", "timing", "reorder", "start", "pins", "notes",
         "finish", "correct", "redo", "start", "abort"]


@pytest.mark.parametrize("who", ["admin", "alice"])
def test_every_change_is_audited_under_the_account_that_made_it(request, server, who):
    client = request.getfixturevalue(who)
    study, participant = every_kind_of_change(client)
    entries = trail(client, study["id"])
    assert [e["action"] for e in entries] == KINDS
    assert {e["account"] for e in entries} == {who}
    assert all(e["at"] and e["target"] for e in entries)
    by_action = {e["action"]: e for e in entries}
    assert by_action["add_participant"]["target"] == "participant P01"
    edit = by_action["edit_participant"]
    assert edit["before"] == {"age_band": None, "identity": ""}
    assert edit["after"] == {"age_band": "25-34", "identity": "changed"}  # never the name
    assert "Ada" not in str(entries)
    assert by_action["hand"]["before"] == {"hand": None}
    assert by_action["hand"]["after"] == {"hand": "left"}
    reorder = by_action["reorder"]
    assert reorder["before"]["order"] == [1, 2, 3, 4]
    assert reorder["after"]["order"] == [2, 1, 3, 4]
    assert reorder["after"]["reason"] == "targets course first today"
    assert by_action["pins"]["target"] == "participant P01 trial 2"
    assert (by_action["pins"]["before"], by_action["pins"]["after"]) == (
        {"pins": 0}, {"pins": 1, "added": 1})
    finish = by_action["finish"]
    assert finish["before"]["state"] == "running" and finish["after"]["state"] == "completed"
    correct = by_action["correct"]
    assert correct["before"]["pins"] == 1 and correct["before"]["travel_time_s"] < 30
    assert correct["after"] == {"travel_time_s": 31.5, "pins": 2, "penalty_s": 10.0,
                                "total_time_s": 41.5, "reason": "video review"}
    redo = by_action["redo"]
    assert redo["target"] == "participant P01 trial 5"
    assert redo["after"]["redo_of"] == 2 and redo["after"]["reason"] == (
        "participant misread the course")
    assert by_action["abort"]["after"]["reason"] == "robot stuck"

    # A form saved unchanged is no change: no entry.
    ok(client.patch(f"/api/study/participants/{participant['id']}",
                    json={"age_band": "25-34", "consent": True}))
    assert len(trail(client, study["id"])) == len(KINDS)


def test_the_trail_cannot_be_changed_through_the_api(admin):
    study, participant = every_kind_of_change(admin)
    url = f"/api/study/studies/{study['id']}/audit"
    before = trail(admin, study["id"])
    entry = before[0]
    for method in ("PUT", "PATCH", "DELETE", "POST"):
        response = admin.request(method, url, json={"account": "someone else"})
        assert response.status_code == 405, (method, response.text)
        item = admin.request(method, f"{url}/{entry['id']}", json={"account": "x"})
        assert item.status_code in (404, 405), (method, item.text)
    assert trail(admin, study["id"]) == before
    assert admin.get("/api/study/studies/999/audit").status_code == 404


def test_a_participants_history_holds_its_own_entries_only(admin):
    study, participant, trials = new_participant(admin, "History")
    other = ok(admin.post(f"/api/study/studies/{study['id']}/participants",
                          json={"code": "P01b", "consent": True}), 201)
    run(admin, trials[0]["id"])
    history = trail(admin, study["id"], participant["id"])
    assert [e["action"] for e in history] == ["add_participant", "start", "finish"]
    assert all(e["target"].startswith("participant P01") for e in history)
    assert [e["action"] for e in trail(admin, study["id"], other["id"])] == [
        "add_participant"]
    elsewhere = ok(admin.post("/api/study/studies", json={"name": "Other", **PLAIN}), 201)
    wrong = admin.get(f"/api/study/studies/{elsewhere['id']}/audit",
                      params={"participant_id": participant["id"]})
    assert wrong.status_code == 404


def test_a_correction_needs_a_reason_rescores_and_keeps_the_original(admin):
    study, participant, trials = new_participant(admin, "Corrections")
    trial = trials[0]
    url = f"/api/study/trials/{trial['id']}"
    running_early = admin.patch(url, json={"travel_time_s": 30.0, "reason": "x"})
    assert running_early.status_code == 409  # planned: nothing to correct yet
    done = run(admin, trial["id"])
    count = len(trail(admin, study["id"]))
    for body in ({"travel_time_s": 30.0}, {"pins": 3}, {"add_pins": 1},
                 {"travel_time_s": 30.0, "reason": "   "}):
        refused = admin.patch(url, json=body)
        assert refused.status_code == 422, (body, refused.text)
        assert "reason" in refused.json()["detail"], body
    current = ok(admin.get(url))
    del current["server_time"]
    assert current == done
    assert len(trail(admin, study["id"])) == count  # nothing recorded

    notes = ok(admin.patch(url, json={"notes": "checked the video"}))  # no reason needed
    assert notes["corrected"] is False and notes["total_time_s"] == done["total_time_s"]
    first = ok(admin.patch(url, json={"travel_time_s": 30.0, "pins": 1,
                                      "reason": "stopwatch time"}))
    assert (first["travel_time_s"], first["pins"], first["total_time_s"]) == (30.0, 1, 35.0)
    assert first["corrected"] is True and first["correction_reason"] == "stopwatch time"
    assert first["original"] == {"travel_time_s": done["travel_time_s"], "pins": 0}
    second = ok(admin.patch(url, json={"pins": 2, "reason": "one more on the video"}))
    assert second["total_time_s"] == 40.0 and second["counted"] is True
    assert second["original"] == first["original"]  # the original, not the last one
    sheet = ok(admin.get(f"/api/study/participants/{participant['id']}/run-sheet"))
    assert sheet["trials"][0]["original"] == first["original"]
    corrections = [e for e in trail(admin, study["id"]) if e["action"] == "correct"]
    assert [(e["before"]["pins"], e["after"]["pins"]) for e in corrections] == [(0, 1), (1, 2)]


def test_redo_asks_why_a_completed_trial_is_run_again(admin):
    study, participant, trials = new_participant(admin, "Redo")
    done = run(admin, trials[0]["id"])
    count = len(trail(admin, study["id"]))
    for body in (None, {}, {"reason": " "}):
        refused = admin.post(f"/api/study/trials/{done['id']}/redo", json=body)
        assert refused.status_code == 422 and "reason" in refused.json()["detail"]
    assert len(trail(admin, study["id"])) == count
    redo = ok(admin.post(f"/api/study/trials/{done['id']}/redo",
                         json={"reason": "the robot slipped"}), 201)
    assert redo["attempt"] == 2 and redo["redo_reason"] == "the robot slipped"
    sheet = ok(admin.get(f"/api/study/participants/{participant['id']}/run-sheet"))
    assert next(t for t in sheet["trials"] if t["id"] == redo["id"])["redo_reason"] == (
        "the robot slipped")
    # An aborted trial's redo takes its abort reason unless given another.
    ok(admin.post(f"/api/study/trials/{trials[1]['id']}/abort", json={"reason": "pin fell"}))
    again = ok(admin.post(f"/api/study/trials/{trials[1]['id']}/redo"), 201)
    assert again["redo_reason"] == "pin fell"


def test_a_reorder_across_blocks_is_refused_and_every_reorder_is_kept(admin):
    study, participant, trials = new_participant(admin, "Blocks")
    pid, ids = participant["id"], [t["id"] for t in trials]
    assert [t["interface"] for t in trials] == ["keyboard"] * 2 + ["joystick"] * 2
    count = len(trail(admin, study["id"]))
    across = admin.post(f"/api/study/participants/{pid}/order",
                        json={"trial_ids": [ids[0], ids[2], ids[1], ids[3]],
                              "reason": "joystick course ready first"})
    assert across.status_code == 409, across.text
    assert "keyboard block" in across.json()["detail"]
    assert "free" in across.json()["detail"]
    assert [t["id"] for t in ok(admin.get(f"/api/study/participants/{pid}/run-sheet")
                                )["trials"]] == ids
    assert len(trail(admin, study["id"])) == count  # nothing recorded

    # Within a block, and whole blocks swapped: the design holds.
    orders = [([ids[1], ids[0], ids[2], ids[3]], "slalom being rebuilt"),
              ([ids[2], ids[3], ids[1], ids[0]], "joystick first, by mistake last time"),
              (ids, "back to the plan")]
    for order, reason in orders:
        sheet = ok(admin.post(f"/api/study/participants/{pid}/order",
                              json={"trial_ids": order, "reason": reason}))
        assert [t["id"] for t in sheet["trials"]] == order
    history = [e for e in trail(admin, study["id"], pid) if e["action"] == "reorder"]
    assert [e["after"]["reason"] for e in history] == [reason for _, reason in orders]
    assert history[0]["before"]["order"] == [1, 2, 3, 4]
    assert history[1]["after"]["order"] == [3, 4, 2, 1]
    assert history[2]["after"]["order"] == [1, 2, 3, 4]
    assert all(e["account"] == "admin" for e in history)


def test_a_free_order_study_moves_trials_across_blocks(admin):
    study, participant, trials = new_participant(admin, "Free", counterbalancing="free")
    assert study["counterbalancing"] == "free"
    # Planned as the blocked design is; only the reorders are free.
    assert [t["interface"] for t in trials] == ["keyboard"] * 2 + ["joystick"] * 2
    ids = [t["id"] for t in trials]
    mixed = [ids[0], ids[2], ids[1], ids[3]]
    sheet = ok(admin.post(f"/api/study/participants/{participant['id']}/order",
                          json={"trial_ids": mixed, "reason": "alternate interfaces"}))
    assert [t["interface"] for t in sheet["trials"]] == ["keyboard", "joystick"] * 2
    unknown = admin.post("/api/study/studies", json={"name": "Odd", **PLAIN,
                                                     "counterbalancing": "random"})
    assert unknown.status_code == 422 and "counterbalancing" in unknown.json()["detail"]


# The store on both backends ---------------------------------------------------------

def test_the_database_refuses_to_change_or_remove_an_entry(store):
    study = store.create_study("Raw", ["smartwatch", "remote"], ["slalom"], account="ana")
    participant = store.add_participant(study["id"], consent=True, account="ana")
    entries = store.audit(study["id"])
    assert [e["account"] for e in entries] == ["ana", "ana"]
    for statement in ("UPDATE audit_entries SET account = 'mallory'",
                      "DELETE FROM audit_entries"):
        with pytest.raises(DBAPIError, match="append-only"), \
                store.sessions.begin() as session:
            session.execute(text(statement))
    with pytest.raises(DBAPIError, match="append-only"), store.sessions.begin() as session:
        entry = session.get(AuditEntry, entries[0]["id"])
        assert entry is not None
        entry.after = {"forged": True}
    assert store.audit(study["id"]) == entries
    assert store.audit(study["id"], participant["id"]) == entries[1:]


def test_calls_without_an_account_are_the_course_or_the_server(store):
    study = store.create_study("Internal", ["smartwatch", "remote"], ["slalom"])
    participant = store.add_participant(study["id"], consent=True)
    first, second = store.run_sheet(participant["id"])["trials"]
    store.start_trial(first["id"], "sim", account="bea")
    store.update_trial(first["id"], add_pins=1)  # the course's own count
    store.update_trial(first["id"], pins=2)
    assert store.recover_interrupted() == [first["id"]]
    store.start_trial(second["id"], "sim", account="carl")
    assert store.interrupt_running("sim", "server shut down") == second["id"]
    accounts = [(e["action"], e["account"]) for e in store.audit(study["id"])]
    assert accounts == [("create_study", "server"), ("add_participant", "server"),
                        ("start", "bea"), ("pins", "course"), ("pins", "server"),
                        ("interrupt", "server"), ("start", "carl"), ("interrupt", "server")]


def test_refused_changes_record_nothing(store):
    study = store.create_study("Refused", ["a", "b"], ["slalom", "targets"])
    participant = store.add_participant(study["id"], consent=True)
    trials = store.run_sheet(participant["id"])["trials"]
    store.start_trial(trials[0]["id"], "sim")
    store.stop_trial(trials[0]["id"], travel_time_s=20.0)

    def count() -> int:
        with store.sessions.begin() as session:
            return session.scalar(select(func.count(AuditEntry.id)))

    before = count()
    with pytest.raises(StudyError, match="reason"):
        store.update_trial(trials[0]["id"], travel_time_s=25.0, notes="changed too")
    with pytest.raises(StudyConflict, match="a block"):
        store.reorder(participant["id"], [trials[0]["id"], trials[2]["id"],
                                          trials[1]["id"], trials[3]["id"]], "mix")
    with pytest.raises(StudyError, match="reason"):
        store.redo_trial(trials[0]["id"], "")
    assert count() == before
    assert store.get_trial(trials[0]["id"])["notes"] == ""  # the whole change refused
