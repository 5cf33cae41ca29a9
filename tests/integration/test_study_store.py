"""The study store on both database backends (SQLite and a real PostgreSQL server):
the same operations give the same results, and a failed import saves nothing."""

from __future__ import annotations

import threading

import pytest
from sqlalchemy import func, select

from server.db.engine import TextError
from server.db.models import Participant, Trial
from server.study.csv_format import CsvImportError
from server.study.study_store import StudyConflict, StudyError, StudyStore

TRAVEL = {"smartwatch": [30.5, 41.25, 28.0, 35.125, 44.0],
          "remote": [36.0, 44.5, 35.25, 33.0, 51.75]}


def run_study(store: StudyStore, name: str = "Backends") -> dict:
    study = store.create_study(name, ["smartwatch", "remote"], ["slalom", "targets"])
    for index in range(5):
        participant = store.add_participant(study["id"], consent=True,
                                            name=f"person {index}")
        for trial in store.run_sheet(participant["id"])["trials"]:
            store.start_trial(trial["id"], "sim")
            extra = 9.5 if trial["course"] == "targets" else 0.0
            store.stop_trial(trial["id"], pins=index % 2,
                             travel_time_s=TRAVEL[trial["interface"]][index] + extra)
        store.answer_questionnaire(participant["id"], "smartwatch", "sus",
                                   {"items": [4, 2, 4, 2, 4, 2, 4, 1, 5, 2]})
        store.answer_questionnaire(participant["id"], "remote", "sus", {"items": [3] * 10})
    return study


def test_a_whole_study_reports_the_same_on_each_backend(store):
    study = run_study(store)
    report = store.report(study["id"])
    slalom = report["courses"]["slalom"]
    assert slalom["n_pairs"] == 5
    assert slalom["interfaces"]["smartwatch"]["mean_travel_s"] == pytest.approx(35.775)
    assert slalom["interfaces"]["remote"]["mean_total_s"] == pytest.approx(40.1 + 2 * 5 / 5)
    assert report["overall"]["share_faster"] == {"smartwatch": 0.8, "remote": 0.2}
    assert report["questionnaires"]["sus"]["interfaces"]["smartwatch"]["mean"] == 80.0
    assert report["questionnaires"]["sus"]["interfaces"]["remote"]["mean"] == 50.0


def test_export_import_round_trip_and_no_duplicates(store):
    study = run_study(store)
    text = store.export_long(study["id"])
    assert "person" not in text
    result = store.import_long(text, "Imported")
    assert (result["added"], result["skipped"], result["participants_created"]) == (20, 0, 5)
    copy = store.find_study("Imported")
    assert copy["interfaces"] == ["smartwatch", "remote"]
    assert copy["courses"] == ["slalom", "targets"]
    original, imported = store.report(study["id"]), store.report(copy["id"])
    assert imported["courses"] == original["courses"]
    assert imported["overall"] == original["overall"]
    again = store.import_long(text, "Imported")
    assert (again["added"], again["skipped"]) == (0, 20)


def test_a_bad_row_saves_nothing_of_the_file(store):
    store.create_study("Target", ["smartwatch", "remote"], ["slalom"])
    text = ("participant,interface,course,travel_time_s,pins\n"
            "P01,smartwatch,slalom,30,0\n"
            "P02,smartwatch,slalom,31,0\n"
            "P02,remote,building,28,1\n")
    with pytest.raises(CsvImportError, match=r"row 3 \(spreadsheet row 4\), column course"):
        store.import_long(text, "Target")
    with pytest.raises(CsvImportError):
        store.import_long(text.replace("28,1", "28,-1"), "Target")
    with pytest.raises(CsvImportError):
        store.import_long(text.replace("28,1", "28,-1"), "Brand new")
    with store.sessions.begin() as session:
        assert session.scalar(select(func.count(Participant.id))) == 0
        assert session.scalar(select(func.count(Trial.id))) == 0
    assert store.find_study("Brand new") is None


def test_interrupted_trials_are_recovered_and_state_rules_hold(store):
    study = store.create_study("Rules", ["smartwatch", "remote"], ["slalom"])
    participant = store.add_participant(study["id"], consent=True)
    first, second = store.run_sheet(participant["id"])["trials"]
    store.start_trial(first["id"], "sim")
    store.append_telemetry(first["id"], 0, [[0.02 * i, 1, 0.3, 0, 0, 0, 0, 0.4, 0]
                                            for i in range(50)], [{"gesture": "circle"}])
    with pytest.raises(StudyConflict):
        store.start_trial(second["id"], "sim")
    assert store.recover_interrupted() == [first["id"]]
    recovered = store.get_trial(first["id"])
    assert recovered["state"] == "interrupted" and "chunk 0" in recovered["abort_reason"]
    telemetry = store.telemetry(first["id"])
    assert telemetry["rows"] == 50 and telemetry["events"] == [{"gesture": "circle"}]
    assert telemetry["data"]["v"][0] == pytest.approx(0.3)
    store.start_trial(second["id"], "sim")  # the rig is free again
    with pytest.raises(StudyConflict):
        store.stop_trial(first["id"])
    with pytest.raises(StudyError, match="pins"):
        store.update_trial(second["id"], pins=-1)


def test_a_results_file_without_trial_numbers_fills_in_planned_run_sheets(store):
    study = store.create_study("Fill", ["smartwatch", "remote"], ["slalom"])
    participant = store.add_participant(study["id"], consent=True)
    text = ("participant,interface,course,travel_time_s,pins\n"
            f"{participant['code']},remote,slalom,40.5,1\n"
            f"{participant['code']},smartwatch,slalom,31.25,0\n"
            "P02,smartwatch,slalom,29.0,0\n")
    result = store.import_long(text, "Fill")
    assert (result["added"], result["skipped"], result["participants_created"]) == (3, 0, 1)
    sheet = store.run_sheet(participant["id"])["trials"]
    assert len(sheet) == 2  # filled in, not added beside
    done = {t["interface"]: t for t in sheet}
    assert done["remote"]["state"] == "completed" and done["remote"]["total_time_s"] == 45.5
    assert done["smartwatch"]["travel_time_s"] == 31.25 and done["smartwatch"]["counted"]
    again = store.import_long(text, "Fill")
    assert (again["added"], again["skipped"]) == (0, 3)
    third = store.add_participant(study["id"], consent=True)
    first = store.run_sheet(third["id"])["trials"][0]
    store.start_trial(first["id"], "sim")
    store.stop_trial(first["id"], travel_time_s=20.0)
    exported = store.export_long(study["id"])
    assert "Z," in exported and "+00:00" not in exported  # timestamps in UTC, as documented


def at_the_same_moment(*calls) -> list:
    """Run the calls in threads released together; each one's result or exception."""
    barrier = threading.Barrier(len(calls))
    outcomes: list = [None] * len(calls)

    def run(index: int) -> None:
        barrier.wait()
        try:
            outcomes[index] = calls[index]()
        except Exception as exc:  # noqa: BLE001 - the outcome under test
            outcomes[index] = exc

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(calls))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return outcomes


def test_participants_added_at_the_same_moment_each_get_their_own_number(store):
    study = store.create_study("Crowd", ["smartwatch", "remote"], ["slalom"])
    for _ in range(3):
        outcomes = at_the_same_moment(*[lambda: store.add_participant(study["id"])] * 4)
        assert [o for o in outcomes if isinstance(o, Exception)] == []
    numbers = [p["number"] for p in store.list_participants(study["id"])]
    assert numbers == list(range(1, 13))
    trial = store.run_sheet(store.list_participants(study["id"])[0]["id"])["trials"][0]
    store.abort_trial(trial["id"], "not run")
    redos = at_the_same_moment(*[lambda: store.redo_trial(trial["id"])] * 2)
    assert [o for o in redos if isinstance(o, Exception)] == []
    assert sorted(r["attempt"] for r in redos) == [2, 3]


def test_two_trials_started_on_one_rig_at_the_same_moment_one_runs(store):
    study = store.create_study("Race", ["smartwatch", "remote"],
                               ["slalom", "targets", "building"])
    sheets = [store.run_sheet(store.add_participant(study["id"], consent=True)["id"])
              for _ in range(2)]
    for first, second in zip(sheets[0]["trials"], sheets[1]["trials"], strict=True):
        outcomes = at_the_same_moment(lambda a=first: store.start_trial(a["id"], "sim"),
                                      lambda b=second: store.start_trial(b["id"], "sim"))
        started = [o for o in outcomes if isinstance(o, dict)]
        refused = [o for o in outcomes if isinstance(o, StudyConflict)]
        assert (len(started), len(refused)) == (1, 1), outcomes
        assert "is running on it" in str(refused[0])
        with store.sessions.begin() as session:
            assert session.scalar(select(func.count(Trial.id)).where(
                Trial.rig == "sim", Trial.state == "running")) == 1
        assert store.running_trial("sim")["id"] == started[0]["id"]
        store.abort_trial(started[0]["id"], "next round")


def test_a_copy_is_the_study_it_came_from_when_its_first_participant_ran_b_first(store):
    study = store.create_study("Even", ["smartwatch", "remote"], ["slalom", "targets"],
                               penalty_per_pin_s=10.0, counterbalancing="abba")
    for index, code in enumerate(("P02", "P04", "P06")):  # even: remote first
        participant = store.add_participant(study["id"], code, consent=True)
        for trial in store.run_sheet(participant["id"])["trials"]:
            base = 30.0 if trial["interface"] == "smartwatch" else 38.0
            store.start_trial(trial["id"], "sim")
            store.stop_trial(trial["id"], pins=index, travel_time_s=base + index)
    text = store.export_long(study["id"])
    assert text.splitlines()[1].split(",")[3] == "remote"  # the file starts with B
    store.import_long(text, "Even copy")
    copy = store.find_study("Even copy")
    for key in ("interfaces", "courses", "penalty_per_pin_s", "counterbalancing"):
        assert copy[key] == study[key]
    original, imported = store.report(study["id"]), store.report(copy["id"])
    assert imported["comparison"] == original["comparison"]
    assert imported["courses"] == original["courses"]
    assert original["courses"]["slalom"]["mean_difference_s"] < 0  # smartwatch faster

    # Editing a copied trial's notes leaves its score; correcting its pins rescores it
    # with the penalty it was scored with.
    trial = next(t for p in store.list_participants(copy["id"])
                 for t in store.run_sheet(p["id"])["trials"] if t["pins"] == 2)
    edited = store.update_trial(trial["id"], notes="checked against the video")
    assert (edited["penalty_s"], edited["total_time_s"]) == (trial["penalty_s"],
                                                            trial["total_time_s"])
    corrected = store.update_trial(trial["id"], pins=1, reason="video shows one pin")
    assert corrected["penalty_s"] == 10.0
    assert corrected["total_time_s"] == corrected["travel_time_s"] + 10.0


def test_notes_alone_never_rescore_an_imported_total(store):
    text = ("participant,interface,course,travel_time_s,pins,penalty_s,total_time_s\n"
            "P01,smartwatch,slalom,30,1,10,52\n"  # a total with penalties of its own
            "P01,remote,slalom,35,0,0,35\n")
    store.import_long(text, "Scored elsewhere")
    study = store.find_study("Scored elsewhere")
    trial = store.run_sheet(store.list_participants(study["id"])[0]["id"])["trials"][0]
    assert trial["total_time_s"] == 52.0
    edited = store.update_trial(trial["id"], notes="from the paper forms")
    assert (edited["penalty_s"], edited["total_time_s"]) == (10.0, 52.0)
    edited = store.update_trial(trial["id"], pins=1)  # the same pins: no change either
    assert edited["total_time_s"] == 52.0


def test_a_trial_exported_while_it_ran_comes_in_interrupted(store):
    study = store.create_study("Live", ["smartwatch", "remote"], ["slalom"])
    participant = store.add_participant(study["id"], consent=True)
    trial = store.run_sheet(participant["id"])["trials"][0]
    store.start_trial(trial["id"], "sim")
    store.import_long(store.export_long(study["id"]), "Live copy")
    copy = store.find_study("Live copy")
    copied = store.run_sheet(store.list_participants(copy["id"])[0]["id"])["trials"]
    assert copied[0]["state"] == "interrupted"
    assert "running when exported" in copied[0]["abort_reason"]
    assert store.running_trial("sim")["id"] == trial["id"]  # the original runs on
    with pytest.raises(StudyConflict, match="not running"):
        store.stop_trial(copied[0]["id"])
    assert store.redo_trial(copied[0]["id"])["attempt"] == 2


def test_free_text_comes_back_from_a_round_trip_exactly(store):
    study = store.create_study("Text", ["smartwatch", "remote"], ["slalom"])
    participant = store.add_participant(study["id"], consent=True, name="  Ana María  ",
                                        contact="ana@example.org\n")
    trial = store.run_sheet(participant["id"])["trials"][0]
    store.start_trial(trial["id"], "sim")
    notes = "  lead and trail  \r\nsecond line, \"quoted\"\n"
    store.stop_trial(trial["id"], travel_time_s=30.0, notes=notes)
    store.import_long(store.export_long(study["id"], include_identities=True), "Text copy")
    copy = store.find_study("Text copy")
    copied = store.list_participants(copy["id"])[0]
    assert store.run_sheet(copied["id"])["trials"][0]["notes"] == notes
    assert store.identity(copied["id"]) == {"participant": "P01", "name": "  Ana María  ",
                                            "contact": "ana@example.org\n"}


def test_text_with_a_nul_character_is_refused_on_every_backend(store):
    study = store.create_study("Nul", ["smartwatch", "remote"], ["slalom"])
    with pytest.raises(TextError, match="notes: .*NUL"):
        store.add_participant(study["id"], consent=True, notes="a\x00b")
    assert store.list_participants(study["id"]) == []
    participant = store.add_participant(study["id"], consent=True)
    trial = store.run_sheet(participant["id"])["trials"][0]
    store.start_trial(trial["id"], "sim")
    with pytest.raises(TextError, match="notes"):
        store.stop_trial(trial["id"], travel_time_s=30.0, notes="\x00")
    assert store.get_trial(trial["id"])["state"] == "running"  # not half stopped
    assert store.stop_trial(trial["id"], travel_time_s=30.0)["state"] == "completed"
    with pytest.raises(TextError, match="notes"):
        store.import_long("participant,interface,course,travel_time_s,notes\n"
                          "P01,remote,slalom,31,\n"
                          "P01,smartwatch,slalom,30,\"x\x00\"\n", "Nul copy")
    assert store.find_study("Nul copy") is None


@pytest.mark.parametrize(("cells", "column", "message"), [
    ("P01,smartwatch,slalom,30,1e30", "pins", "more than 1000"),
    ("P 01,smartwatch,slalom,30,0", "participant", "not a valid participant code"),
])
def test_import_errors_name_their_row_and_column(store, cells, column, message):
    text = "participant,interface,course,travel_time_s,pins\nP09,remote,slalom,31,0\n" + cells
    with pytest.raises(CsvImportError, match=message) as caught:
        store.import_long(text + "\n", "Bad rows")
    assert (caught.value.row, caught.value.column) == (2, column)
    assert store.find_study("Bad rows") is None


def test_pins_counted_by_the_course_and_by_the_experimenter_add_up(store):
    study = store.create_study("Pins", ["smartwatch", "remote"], ["slalom"])
    participant = store.add_participant(study["id"], consent=True)
    trial = store.run_sheet(participant["id"])["trials"][0]
    store.start_trial(trial["id"], "sim")
    # The course's touches and the experimenter's taps, all at the same moment.
    outcomes = at_the_same_moment(*[lambda: store.update_trial(trial["id"], add_pins=1)] * 6)
    assert [o for o in outcomes if isinstance(o, Exception)] == []
    assert store.get_trial(trial["id"])["pins"] == 6
    assert store.update_trial(trial["id"], add_pins=-1)["pins"] == 5  # one taken back
    assert store.update_trial(trial["id"], add_pins=-50)["pins"] == 0  # never below zero
    store.update_trial(trial["id"], add_pins=2)
    stopped = store.stop_trial(trial["id"], travel_time_s=30.0)  # Stop sends no pins
    assert (stopped["pins"], stopped["penalty_s"], stopped["total_time_s"]) == (2, 10.0, 40.0)
    with pytest.raises(StudyError, match="add_pins"):
        store.update_trial(trial["id"], pins=1, add_pins=1)
    corrected = store.update_trial(trial["id"], add_pins=1,  # after the end: rescored
                                   reason="a touch the course missed")
    assert (corrected["pins"], corrected["penalty_s"], corrected["total_time_s"]) == (
        3, 15.0, 45.0)
