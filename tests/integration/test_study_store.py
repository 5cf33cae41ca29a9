"""The study store on both database backends (SQLite and a real PostgreSQL server):
the same operations give the same results, and a failed import saves nothing."""

from __future__ import annotations

import pytest
from sqlalchemy import func, select

from server.study.csv_format import CsvImportError
from server.study.db import make_engine, session_factory, upgrade
from server.study.models import Participant, Trial
from server.study.study_store import StudyConflict, StudyError, StudyStore


@pytest.fixture
def store(database_url):
    upgrade(database_url)
    engine = make_engine(database_url)
    yield StudyStore(session_factory(engine))
    engine.dispose()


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
    with pytest.raises(StudyError, match="row 3.*course"):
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
