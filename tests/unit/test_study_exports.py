"""The study's exports beside the long one (server/study/csv_format.py and codebook.py):
both clocks in the long CSV and back, the rounded wide CSV refused on import, the
item-level questionnaire CSV, the audit CSV, and the codebook that describes every
column of every export."""

from __future__ import annotations

import csv
import io
import json
from datetime import UTC, datetime

import pytest

from server.study import codebook
from server.study.counterbalance import SCHEMES
from server.study.csv_format import (
    AUDIT_COLUMNS,
    CODEBOOK_COLUMNS,
    IDENTITY_COLUMNS,
    ITEM_COLUMNS,
    LONG_COLUMNS,
    MARK_COLUMNS,
    STATES,
    STUDY_COLUMNS,
    WIDE_REFUSAL,
    CsvImportError,
    format_rounded,
    parse_long_csv,
    questionnaire_cells,
    write_audit_csv,
    write_codebook_csv,
    write_items_csv,
    write_long_csv,
    write_wide_csv,
)
from server.study.questionnaires import TLX_PAIRS, TLX_SUBSCALES, pair_key
from server.study.statistics import TrialResult, study_report
from server.study.store_base import TIMING_RULES

IFACES = ["smartwatch", "remote"]
COURSES = ["slalom", "targets"]
T0 = datetime(2024, 5, 2, 9, 30, tzinfo=UTC)
RATINGS = {"mental": 50, "physical": 20, "temporal": 40, "performance": 30, "effort": 60,
           "frustration": 10}


def records(text: str) -> list[list[str]]:
    return list(csv.reader(io.StringIO(text, newline="")))


def dicts(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text, newline="")))


def trial_row(**values: object) -> dict[str, object]:
    return {"study": "Pilot", "participant": "P01", "trial": 1, "interface": "smartwatch",
            "course": "slalom", "state": "completed", "attempt": 1, "started_at": T0,
            "ended_at": T0, "travel_time_s": 31.25, "pins": 1, "penalty_s": 5.0,
            "total_time_s": 36.25, "counted": True, "timing": "course",
            "course_time_s": 31.25, "manual_time_s": 36.5, **values}


def winners() -> dict[str, str]:
    """A choice for every pair: the subscale earlier in TLX order wins."""
    return {pair_key(a, b): a for a, b in TLX_PAIRS}


# --- long: both clocks and the timing rule -------------------------------------------------


def test_long_has_both_clocks_the_counted_one_and_the_study_rule():
    assert LONG_COLUMNS[-3:] == ("timing", "course_time_s", "manual_time_s")
    assert "study_timing" in STUDY_COLUMNS
    rows = [trial_row(study_timing="course"),
            trial_row(trial=2, interface="remote", timing="manual", course_time_s=None,
                      manual_time_s=40.0, travel_time_s=40.0, total_time_s=45.0,
                      study_timing="course"),
            trial_row(trial=3, state="aborted", counted=False, timing=None,
                      course_time_s=None, manual_time_s=None, travel_time_s=None,
                      penalty_s=None, total_time_s=None, abort_reason="fell",
                      study_timing="course")]
    text = write_long_csv(rows, STUDY_COLUMNS)
    header, *lines = records(text)
    assert header == [*LONG_COLUMNS, *STUDY_COLUMNS]
    cell = {name: [line[header.index(name)] for line in lines]
            for name in ("timing", "course_time_s", "manual_time_s", "study_timing")}
    assert cell == {"timing": ["course", "manual", ""], "course_time_s": ["31.25", "", ""],
                    "manual_time_s": ["36.5", "40.0", ""],
                    "study_timing": ["course"] * 3}
    back = parse_long_csv(text, 5.0)
    assert [(t.timing, t.course_time_s, t.manual_time_s) for t in back] == [
        ("course", 31.25, 36.5), ("manual", None, 40.0), (None, None, None)]
    assert back[0].extra["study_timing"] == "course"


def test_an_old_export_without_the_clocks_still_reads():
    old_header = [c for c in LONG_COLUMNS if c not in ("timing", "course_time_s",
                                                       "manual_time_s")]
    old = ",".join(old_header) + "\r\n" + ",".join(
        {"participant": "P01", "trial": "1", "interface": "smartwatch", "course": "slalom",
         "state": "completed", "attempt": "1", "travel_time_s": "30.5", "pins": "0",
         "counted": "1"}.get(c, "") for c in old_header) + "\r\n"
    [trial] = parse_long_csv(old, 5.0)
    assert (trial.timing, trial.course_time_s, trial.manual_time_s) == (None, None, None)
    assert trial.travel_time_s == 30.5 and trial.total_time_s == 30.5


@pytest.mark.parametrize(("column", "value", "fragment"), [
    ("timing", "stopwatch", "unknown timing"),
    ("course_time_s", "-1", "negative"),
    ("manual_time_s", "soon", "not a number"),
    ("course_time_s", "inf", "not a number"),
])
def test_bad_clock_cells_name_row_and_column(column, value, fragment):
    text = f"participant,interface,course,travel_time_s,{column}\r\nP01,watch,slalom,30,{value}\r\n"
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, 5.0)
    assert (info.value.row, info.value.column) == (1, column)
    assert fragment in info.value.message


def test_timing_cells_are_read_case_insensitively():
    text = "participant,interface,course,travel_time_s,timing\r\nP01,w,s,30, Manual \r\n"
    assert parse_long_csv(text, 5.0)[0].timing == "manual"


# --- wide: rounded, and refused on import ----------------------------------------------------


def test_rounding_of_printed_figures():
    assert format_rounded(1 / 3, 2) == "0.33"
    assert format_rounded(33.875, 2) == "33.88"
    assert format_rounded(2.675, 2) == "2.67"  # the float is 2.67499..., rounded as it is
    assert format_rounded(40.0, 2) == "40.00"
    assert format_rounded(97.55, 1) == "97.5"  # 97.549999...
    assert format_rounded(-0.001, 2) == "0.00"  # never "-0.00"
    assert format_rounded(-0.5, 2) == "-0.50"
    assert format_rounded(3, 2) == "3"  # counts stay whole
    assert format_rounded(None, 2) == ""
    for bad in (float("nan"), float("inf"), True, "1"):
        with pytest.raises(ValueError):
            format_rounded(bad, 2)


def test_wide_rounds_as_its_codebook_says():
    for name in codebook.names("wide", "table"):
        assert codebook.lookup("wide", name).decimals == 2
    report = study_report(IFACES, ["slalom"], [
        TrialResult("P01", "smartwatch", "slalom", 31.123456, 1, 36.123456),
        TrialResult("P02", "smartwatch", "slalom", 30.0, 0, 30.0)])
    recs = records(write_wide_csv(report, IFACES, ["slalom"]))
    assert recs[2] == ["P01", "31.12", "1", "36.12", "", "", ""]
    assert recs[4] == ["Mean", "30.56", "0.50", "33.06", "", "", ""]


def wide_text() -> str:
    report = study_report(IFACES, COURSES, [
        TrialResult("P01", "smartwatch", "slalom", 30.0, 0, 30.0),
        TrialResult("P01", "remote", "slalom", 35.0, 1, 40.0)])
    return write_wide_csv(report, IFACES, COURSES)


@pytest.mark.parametrize("variant", ["as exported", "semicolons", "first row cut off", "bom"])
def test_a_wide_csv_is_refused_with_a_message_naming_the_long_one(variant):
    text = wide_text()
    if variant == "semicolons":
        text = text.replace(",", ";")
    elif variant == "first row cut off":
        text = text.split("\r\n", 1)[1]
    elif variant == "bom":
        text = "\ufeff" + text
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, 5.0)
    assert info.value.row == 0 and info.value.message == WIDE_REFUSAL
    assert "wide CSV" in str(info.value) and "import the long CSV" in str(info.value)


def test_a_long_csv_with_a_course_column_first_is_not_taken_for_wide():
    text = "course,participant,interface,travel_time_s\r\nslalom,P01,watch,30\r\n"
    assert parse_long_csv(text, 5.0)[0].course == "slalom"


# --- questionnaire items ---------------------------------------------------------------------


def item_rows() -> list[dict[str, object]]:
    order = [[b, a] if k % 2 else [a, b] for k, (a, b) in enumerate(reversed(TLX_PAIRS))]
    return [
        {"study": "Pilot", "participant": "P01", "interface": "smartwatch",
         "instrument": "sus", "response": 1, "answered_at": T0, "latest": True,
         "answers": {"items": [5, 1, 5, 1, 5, 1, 5, 1, 5, 2]}, "score": 97.5,
         "weighted_score": None},
        {"study": "Pilot", "participant": "P01", "interface": "smartwatch",
         "instrument": "tlx", "response": 2, "answered_at": T0, "latest": False,
         "answers": {"ratings": RATINGS, "pairs": winners(), "tallies": None,
                     "pair_order": order, "pair_seed": 1234},
         "score": 35.0, "weighted_score": 37.0},
        # An older row: tallies typed in, no pairs, no order.
        {"study": "Pilot", "participant": "P01", "interface": "smartwatch",
         "instrument": "tlx", "response": 3, "answered_at": T0, "latest": True,
         "answers": {"ratings": RATINGS, "tallies": {"mental": 4, "physical": 0,
                                                     "temporal": 3, "performance": 2,
                                                     "effort": 5, "frustration": 1}},
         "score": 35.0, "weighted_score": 1 / 3},
    ]


def test_items_have_every_answer_and_the_scores_one_row_per_response():
    header, *_ = records(write_items_csv([]))
    assert header == list(ITEM_COLUMNS)
    sus, tlx, typed = dicts(write_items_csv(item_rows()))
    assert [sus[f"sus_{n}"] for n in range(1, 11)] == ["5", "1"] * 4 + ["5", "2"]
    assert (sus["sus_score"], sus["tlx_raw"], sus["tlx_mental"]) == ("97.5", "", "")
    assert (sus["latest"], tlx["latest"], typed["latest"]) == ("1", "0", "1")
    assert sus["answered_at"] == "2024-05-02T09:30:00Z"
    assert [tlx[f"tlx_{k}"] for k in TLX_SUBSCALES] == [str(RATINGS[k]) for k in TLX_SUBSCALES]
    assert (tlx["tlx_raw"], tlx["tlx_weighted"], tlx["sus_1"]) == ("35.0", "37.0", "")
    assert typed["tlx_weighted"] == repr(1 / 3)  # lossless, like the long CSV
    for position, (a, b) in enumerate(reversed(TLX_PAIRS), start=1):
        column = codebook.pair_column(a, b)
        assert tlx[column] == a
        assert tlx[f"{column}_position"] == str(position)
        assert tlx[f"{column}_first"] == (b if (position - 1) % 2 else a)
        assert typed[column] == typed[f"{column}_position"] == typed[f"{column}_first"] == ""
    assert [typed[f"tlx_tally_{k}"] for k in TLX_SUBSCALES] == ["4", "0", "3", "2", "5", "1"]
    assert tlx["tlx_tally_mental"] == ""  # not stored on that row: not made up
    assert (tlx["tlx_pair_seed"], typed["tlx_pair_seed"]) == ("1234", "")


@pytest.mark.parametrize("shown", [
    "keys",  # ["physical/mental", ...]: the first named shown first
    "objects",  # [{"key": ..., "first": ..., "second": ...}], as the form spec has them
    "list of pairs",  # "pairs" itself an ordered list of objects with their winner
])
def test_stored_pair_orders_of_other_shapes_are_read(shown):
    order = [(b, a) for a, b in TLX_PAIRS]  # canonical order, every side swapped
    answers: dict[str, object] = {"ratings": RATINGS, "pairs": winners()}
    if shown == "keys":
        answers["order"] = [f"{left}/{right}" for left, right in order]
    elif shown == "objects":
        answers["pair_order"] = [{"position": k + 1, "key": pair_key(left, right),
                                  "first": left, "second": right}
                                 for k, (left, right) in enumerate(order)]
    else:
        answers["pairs"] = [{"pair": [left, right], "winner": right} for left, right in order]
    cells = questionnaire_cells("tlx", answers)
    for position, (a, b) in enumerate(TLX_PAIRS, start=1):
        column = codebook.pair_column(a, b)
        assert cells[column] == a
        assert cells[f"{column}_position"] == position
        assert cells[f"{column}_first"] == b


@pytest.mark.parametrize("answers", [
    None, [], "x", {}, {"items": "5,1,5"}, {"items": [5, None, {"odd": 1}]},
    {"ratings": [1, 2]}, {"ratings": RATINGS, "pairs": {"mental/nothing": "mental",
                                                        "bad": 1, "mental/physical": "x"}},
    {"ratings": RATINGS, "pair_order": [None, ["mental"], {"pair": 3}, "a/b"]},
])
def test_odd_stored_answers_leave_cells_empty_and_never_fail(answers):
    for instrument in ("sus", "tlx", "other"):
        cells = questionnaire_cells(instrument, answers)
        assert set(cells) <= set(ITEM_COLUMNS)
        write_items_csv([{"instrument": instrument, "answers": answers, "score": 1.0}])


# --- audit ------------------------------------------------------------------------------------


def test_audit_csv_writes_before_and_after_as_json_text():
    entries = [
        {"id": 1, "at": "2024-05-02T09:30:00+00:00", "account": "admin",
         "action": "add_participant", "target": "participant P01", "before": None,
         "after": {"code": "P01", "notes": "=cmd", "consent": True}},
        {"id": 2, "at": "2024-05-02T09:31:00.5+00:00", "account": "ana",
         "action": "correct", "target": "trial 3", "before": {"travel_time_s": 31.25},
         "after": {"travel_time_s": 30.0, "reason": "timer, \"late\"\nstop"}},
    ]
    text = write_audit_csv("Pilot", entries)
    header, *lines = records(text)
    assert header == list(AUDIT_COLUMNS) == ["study", "id", "at", "account", "action",
                                             "target", "before", "after"]
    first, second = dicts(text)
    assert (first["study"], first["id"], first["at"]) == ("Pilot", "1",
                                                          "2024-05-02T09:30:00Z")
    assert first["before"] == "" and json.loads(first["after"]) == entries[0]["after"]
    assert second["at"] == "2024-05-02T09:31:00.500000Z"
    assert json.loads(second["before"]) == {"travel_time_s": 31.25}
    assert json.loads(second["after"]) == entries[1]["after"]
    assert write_audit_csv("Pilot", []) == ",".join(AUDIT_COLUMNS) + "\r\n"


# --- the codebook -----------------------------------------------------------------------------


def headers_of_every_export() -> dict[str, list[str]]:
    """Each export's header cells, as written for a small study."""
    wide = records(wide_text())
    return {
        "long": records(write_long_csv([trial_row()], (*MARK_COLUMNS, *STUDY_COLUMNS,
                                                       *IDENTITY_COLUMNS)))[0],
        "wide": [cell for line in wide if line and line[0] in ("course", "participant")
                 for cell in (line[:1] if line[0] == "course" else line)],
        "items": records(write_items_csv(item_rows()))[0],
        "audit": records(write_audit_csv("Pilot", []))[0],
        "codebook": records(write_codebook_csv(IFACES, COURSES))[0],
    }


def test_every_exported_column_is_in_the_codebook_and_every_described_one_exported():
    described = dicts(write_codebook_csv(IFACES, COURSES))
    by_file: dict[str, list[str]] = {}
    for entry in described:
        by_file.setdefault(entry["file"], []).append(entry["column"])
        assert entry["meaning"], entry
    headers = headers_of_every_export()
    assert set(headers) == set(by_file) == set(codebook.FILES)
    for file, header in headers.items():
        missing = [column for column in header if column not in by_file[file]]
        assert not missing, (file, missing)
        assert sorted(set(header)) == sorted(by_file[file]), file
    assert "smartwatch travel_s" in by_file["wide"] and "remote total_s" in by_file["wide"]


def test_the_writers_take_their_columns_from_the_codebook():
    assert codebook.names("long", "trial") == LONG_COLUMNS
    assert codebook.names("long", "study") == STUDY_COLUMNS
    assert IDENTITY_COLUMNS == ("name", "contact") == codebook.names("long", "identity")
    assert codebook.names("items") == ITEM_COLUMNS
    assert codebook.names("audit") == AUDIT_COLUMNS
    assert codebook.names("codebook") == CODEBOOK_COLUMNS
    with pytest.raises(ValueError, match="codebook"):
        write_long_csv([trial_row()], ["undescribed"])


def test_codebook_entries_say_unit_allowed_values_and_precision():
    entries = {(e["file"], e["column"]): e for e in dicts(write_codebook_csv(IFACES, COURSES))}
    travel = entries[("long", "travel_time_s")]
    assert (travel["unit"], travel["precision"]) == ("s", "lossless")
    assert entries[("long", "interface")]["allowed_values"] == "smartwatch, remote"
    assert entries[("long", "course")]["allowed_values"] == "slalom, targets"
    assert entries[("long", "state")]["allowed_values"] == ", ".join(STATES)
    assert entries[("long", "timing")]["allowed_values"].startswith("course, manual")
    assert entries[("wide", "remote travel_s")]["precision"] == "2 decimals"
    assert entries[("items", "sus_4")]["meaning"].startswith("SUS item 4: I think that I")
    assert entries[("items", "sus_4")]["allowed_values"].startswith("1 (strongly disagree)")
    pair = entries[("items", "tlx_pair_mental_physical")]
    assert pair["allowed_values"].startswith("mental, physical")
    assert entries[("items", "tlx_pair_mental_physical_position")]["allowed_values"] \
        .startswith("1 to 15")
    # The codebook's allowed lists are the code's own.
    assert codebook.STATES_ALLOWED == STATES
    assert codebook.TIMING_ALLOWED == TIMING_RULES
    assert codebook.COUNTERBALANCING_ALLOWED == SCHEMES


def test_the_codebook_refuses_a_column_described_twice_or_not_at_all():
    column = codebook.Column("long", "x", "an x")
    with pytest.raises(ValueError, match="twice"):
        codebook._check([column, column])
    with pytest.raises(ValueError, match="no meaning"):
        codebook._check([codebook.Column("long", "y", "")])
    with pytest.raises(ValueError, match="unknown export"):
        codebook.names("pdf")
