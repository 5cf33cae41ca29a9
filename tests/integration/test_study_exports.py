"""The study's exports over the API (GET /api/study/studies/{id}/export?format=...): the
long CSV with both clocks and the timing rule (and back through the import), the rounded
wide CSV (refused on import, nothing recorded), every questionnaire answer, the audit
trail and the codebook of every exported column; an unknown format is a 422 naming it."""

from __future__ import annotations

import csv
import io
import json

import pytest

from server.db.engine import make_engine, session_factory
from server.study.questionnaires import TLX_PAIRS, pair_key
from server.study.study_store import StudyStore

# Interfaces whose Start needs neither a watch nor the remote (trial_runner.input_of), on
# a study timed Start to Stop: trials run without any input held.
INTERFACES = ["gesture", "keyboard"]
RATINGS = {"mental": 50, "physical": 20, "temporal": 40, "performance": 30, "effort": 60,
           "frustration": 10}
FORMATS = ("long", "wide", "items", "audit", "codebook")


@pytest.fixture
def server(app_server):
    """These tests need no process of their own: the app served from this process."""
    return app_server


@pytest.fixture
def store(server):
    """The server's own database, read (and audited) beside it."""
    engine = make_engine(f"sqlite:///{server.database.resolve()}")
    yield StudyStore(session_factory(engine))
    engine.dispose()


def rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text, newline="")))


def export(api, study_id: int, format: str) -> str:
    response = api.get(f"/api/study/studies/{study_id}/export", params={"format": format})
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/csv")
    assert response.headers["content-disposition"].endswith(f'-{format}.csv"')
    return response.text


def small_study(api, name: str = "Exports", store: StudyStore | None = None
                ) -> tuple[dict, list[dict]]:
    """Two participants, each trial run Start to Stop and followed by its block's SUS
    and NASA-TLX (one course: a block is one trial), P01's first SUS answered twice;
    with `store`, P02 is shown the TLX pairs in their drawn order first."""
    response = api.post("/api/study/studies", json={
        "name": name, "interfaces": INTERFACES, "courses": ["slalom"], "timing": "manual"})
    assert response.status_code == 201, response.text
    study = response.json()
    trials: list[dict] = []
    for index in range(2):
        participant = api.post(f"/api/study/studies/{study['id']}/participants",
                               json={"consent": True}).json()
        url = f"/api/study/participants/{participant['id']}/questionnaires"
        if store is not None and index == 1:
            store.tlx_pair_order(participant["id"])  # as drawing P02's form does
        sheet = api.get(f"/api/study/participants/{participant['id']}/run-sheet").json()
        for number, trial in enumerate(sheet["trials"]):
            started = api.post(f"/api/study/trials/{trial['id']}/start", json={"rig": "sim"})
            assert started.status_code == 200, started.text
            stopped = api.post(f"/api/study/trials/{trial['id']}/stop",
                               json={"pins": index})
            assert stopped.status_code == 200, stopped.text
            trials.append(stopped.json())
            iface = trial["interface"]
            forms = [{"interface": iface, "instrument": "sus",
                      "answers": {"items": [4, 2, 4, 2, 4, 2, 4, 2, 4, 1 + index]}},
                     {"interface": iface, "instrument": "tlx",
                      "answers": {"ratings": RATINGS,
                                  "pairs": {pair_key(a, b): b if index else a
                                            for a, b in TLX_PAIRS}}}]
            if index == 0 and number == 0:
                forms.insert(0, {"interface": iface, "instrument": "sus",
                                 "answers": {"items": [3] * 10}})
            for form in forms:
                answered = api.post(url, json=form)
                assert answered.status_code == 201, answered.text
    return study, trials


def test_long_export_has_both_clocks_and_the_rule_and_imports_back(api, store):
    study, trials = small_study(api)
    exported = rows(export(api, study["id"], "long"))
    assert len(exported) == len(trials) == 4
    by_trial = {(t["participant"], t["number"]): t for t in trials}
    for row in exported:
        trial = by_trial[(row["participant"], int(row["trial"]))]
        assert row["timing"] == trial["timing"] == "manual"
        assert float(row["manual_time_s"]) == trial["manual_time_s"]
        assert float(row["travel_time_s"]) == trial["manual_time_s"]
        assert row["course_time_s"] == ("" if trial["course_time_s"] is None
                                        else repr(trial["course_time_s"]))
        assert row["study_timing"] == "manual"

    imported = api.post("/api/study/import", params={"study": "Exports copy"},
                        content=export(api, study["id"], "long").encode())
    assert imported.status_code == 201, imported.text
    copy = imported.json()["study"]
    assert copy["timing"] == "manual"  # the rule came with the file
    [entry] = [e for e in store.audit(copy["id"]) if e["action"] == "import"]
    assert (entry["account"], entry["target"]) == ("admin", f"study {copy['id']}")
    assert entry["after"] == {"added": 4, "skipped": 0, "participants_created": 2,
                              "created_study": True}
    again = rows(export(api, copy["id"], "long"))
    keep = ("participant", "trial", "interface", "course", "state", "travel_time_s", "pins",
            "total_time_s", "counted", "timing", "course_time_s", "manual_time_s",
            "study_timing")
    assert [{k: r[k] for k in keep} for r in again] == [{k: r[k] for k in keep}
                                                        for r in exported]
    report, copied = (api.get(f"/api/study/studies/{s}/report").json()
                      for s in (study["id"], copy["id"]))
    assert copied["courses"] == report["courses"] and copied["timing"] == "manual"


def test_items_export_has_every_answer_of_every_response(api, store):
    study, _ = small_study(api, store=store)
    items = rows(export(api, study["id"], "items"))
    assert len(items) == 9  # 2 x (2 SUS + 2 TLX), and P01's SUS answered again
    assert [(r["participant"], r["interface"], r["instrument"]) for r in items[:5]] == [
        ("P01", "gesture", "sus"), ("P01", "gesture", "sus"), ("P01", "gesture", "tlx"),
        ("P01", "keyboard", "sus"), ("P01", "keyboard", "tlx")]
    first, second = items[0], items[1]
    assert [first[f"sus_{n}"] for n in range(1, 11)] == ["3"] * 10
    assert (first["latest"], second["latest"]) == ("0", "1")
    assert (first["sus_score"], second["sus_score"]) == ("50.0", "77.5")
    p02_tlx = next(r for r in items if r["participant"] == "P02" and r["instrument"] == "tlx")
    for a, b in TLX_PAIRS:
        assert p02_tlx[f"tlx_pair_{a}_{b}"] == b  # P02 picked the second of every pair
    assert p02_tlx["tlx_mental"] == "50" and p02_tlx["tlx_raw"] == repr(35.0)
    assert p02_tlx["tlx_tally_frustration"] == "5" and p02_tlx["tlx_tally_mental"] == "0"
    # P02 was shown the pairs in a drawn order, kept with the response; P01 in none.
    p02 = next(p for p in api.get(f"/api/study/studies/{study['id']}/participants"
                                  ).json()["participants"] if p["code"] == "P02")
    order = store.tlx_pair_order(p02["id"])
    assert p02_tlx["tlx_pair_seed"] == str(order["seed"])
    for position, (left, right) in enumerate(order["pairs"], start=1):
        a, b = next(pair for pair in TLX_PAIRS if set(pair) == {left, right})
        assert p02_tlx[f"tlx_pair_{a}_{b}_position"] == str(position)
        assert p02_tlx[f"tlx_pair_{a}_{b}_first"] == left
    p01_tlx = next(r for r in items if r["participant"] == "P01" and r["instrument"] == "tlx")
    assert p01_tlx["tlx_pair_seed"] == p01_tlx["tlx_pair_mental_physical_position"] == ""
    responses = {r["id"]: r for p in api.get(f"/api/study/studies/{study['id']}/participants"
                                             ).json()["participants"]
                 for r in api.get(f"/api/study/participants/{p['id']}/questionnaires"
                                  ).json()["responses"]}
    for row in items:
        response = responses[int(row["response"])]
        score = row["sus_score"] if row["instrument"] == "sus" else row["tlx_raw"]
        assert float(score) == response["score"]
        if row["instrument"] == "tlx":
            assert float(row["tlx_weighted"]) == response["weighted_score"]


def test_audit_export_is_the_studys_trail(api, store):
    study, _ = small_study(api)
    with store.sessions.begin() as session:  # one entry of known content beside the app's
        store._audit(session, study["id"], "ana", "notes", "trial 1", {"notes": ""},
                     {"notes": "=looked \"fine\"\nsecond line"})
    trail = store.audit(study["id"])
    exported = rows(export(api, study["id"], "audit"))
    assert [int(r["id"]) for r in exported] == [e["id"] for e in trail]
    for row, entry in zip(exported, trail, strict=True):
        assert (row["study"], row["account"], row["action"], row["target"]) == (
            "Exports", entry["account"], entry["action"], entry["target"])
        assert row["at"].endswith("Z")
        for side in ("before", "after"):
            assert (json.loads(row[side]) if row[side] else None) == entry[side]
    assert exported[-1]["account"] == "ana"
    assert json.loads(exported[-1]["after"]) == {"notes": "=looked \"fine\"\nsecond line"}


def test_every_column_of_every_export_is_in_the_codebook(api):
    study, _ = small_study(api)
    api.get(f"/api/study/studies/{study['id']}/export",
            params={"format": "long", "identities": "true"})
    codebook = rows(export(api, study["id"], "codebook"))
    described: dict[str, set[str]] = {}
    for entry in codebook:
        described.setdefault(entry["file"], set()).add(entry["column"])
        assert entry["meaning"], entry
    assert set(described) == set(FORMATS)
    for format in FORMATS:
        lines = list(csv.reader(io.StringIO(export(api, study["id"], format), newline="")))
        if format == "wide":
            header = ["course", *(cell for line in lines if line[:1] == ["participant"]
                                  for cell in line)]
        else:
            header = lines[0]
        missing = [column for column in header if column not in described[format]]
        assert not missing, (format, missing)
    with_ids = api.get(f"/api/study/studies/{study['id']}/export",
                       params={"format": "long", "identities": "true"}).text
    assert {"name", "contact"} <= set(with_ids.splitlines()[0].split(",")) <= described["long"]
    assert "gesture travel_s" in described["wide"]
    interface = next(e for e in codebook if (e["file"], e["column"]) == ("long", "interface"))
    assert interface["allowed_values"] == "gesture, keyboard"


def test_wide_export_is_rounded_and_its_import_is_refused_recording_nothing(api, store):
    study, _ = small_study(api)
    wide = export(api, study["id"], "wide")
    lines = list(csv.reader(io.StringIO(wide, newline="")))
    assert lines[0] == ["course", "slalom"]
    assert lines[1] == ["participant", "gesture travel_s", "gesture pins", "gesture total_s",
                        "keyboard travel_s", "keyboard pins", "keyboard total_s"]
    for line in lines[2:]:
        for position in (1, 3, 4, 6):
            assert len(line[position].split(".")[1]) == 2, line  # seconds: 2 decimals
    trail = store.audit(study["id"])
    studies = api.get("/api/study/studies").json()["studies"]
    for target in ("Exports", "A new one"):
        refused = api.post("/api/study/import", params={"study": target},
                           content=wide.encode())
        assert refused.status_code == 422, refused.text
        detail = refused.json()["detail"]
        assert "wide CSV" in detail and "import the long CSV" in detail
    assert api.get("/api/study/studies").json()["studies"] == studies
    assert store.audit(study["id"]) == trail
    assert len(rows(export(api, study["id"], "long"))) == 4


def test_an_unknown_export_format_is_a_422_naming_it(api):
    study, _ = small_study(api)
    for bad in ("pdf", "LONG", ""):
        response = api.get(f"/api/study/studies/{study['id']}/export",
                           params={"format": bad})
        assert response.status_code == 422, (bad, response.text)
        assert "format" in response.json()["detail"]
    for format in FORMATS[1:]:
        response = api.get(f"/api/study/studies/{study['id']}/export",
                           params={"format": format, "identities": "true"})
        assert response.status_code == 422 and "identities" in response.json()["detail"]
    assert api.get("/api/study/studies/999/export", params={"format": "items"}
                   ).status_code == 404


def test_a_bad_timing_in_an_import_is_refused_naming_its_column(api):
    header = "participant,interface,course,travel_time_s,timing,study_timing\n"
    for line, column in (("P01,gesture,slalom,30,course,stopwatch", "study_timing"),
                         ("P01,gesture,slalom,30,sundial,manual", "timing"),
                         ("P01,gesture,slalom,30,manual,manual\n"
                          "P01,keyboard,slalom,31,manual,course", "study_timing")):
        refused = api.post("/api/study/import", params={"study": "Timed"},
                           content=(header + line + "\n").encode())
        assert refused.status_code == 422, refused.text
        assert refused.json()["column"] == column, refused.json()
    assert api.get("/api/study/studies").json()["studies"] == []


def test_long_export_says_which_trials_were_corrected_or_redone_and_why(api):
    study, trials = small_study(api, "Corrected")
    first, second = trials[0], trials[1]
    corrected = api.patch(f"/api/study/trials/{first['id']}",
                          json={"travel_time_s": 42.5, "pins": 3,
                                "reason": "video shows two more pins"})
    assert corrected.status_code == 200, corrected.text
    redo = api.post(f"/api/study/trials/{second['id']}/redo",
                    json={"reason": "participant misread the course"})
    assert redo.status_code == 201, redo.text
    exported = {(r["participant"], int(r["trial"])): r
                for r in rows(export(api, study["id"], "long"))}
    row = exported[(first["participant"], first["number"])]
    assert row["corrected"] == "1" and row["correction_reason"] == "video shows two more pins"
    assert float(row["original_travel_time_s"]) == first["travel_time_s"]
    assert int(row["original_pins"]) == first["pins"] == 0
    assert float(row["travel_time_s"]) == 42.5 and row["pins"] == "3"
    again = exported[(second["participant"], redo.json()["number"])]
    assert again["redo_reason"] == "participant misread the course"
    assert again["corrected"] == "0" and again["original_pins"] == ""
    untouched = exported[(second["participant"], second["number"])]
    assert (untouched["corrected"], untouched["redo_reason"]) == ("0", "")
    # Read for reading, not made into corrections: the file imports into a new study.
    imported = api.post("/api/study/import", params={"study": "Corrected copy"},
                        content=export(api, study["id"], "long").encode())
    assert imported.status_code == 201, imported.text
