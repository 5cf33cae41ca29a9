"""Long and wide CSV formats (server/study/csv_format.py)."""

import csv
import dataclasses
import io
import json
from datetime import UTC, datetime, timedelta, timezone

import numpy as np
import pytest

from server.study.csv_format import (
    LONG_COLUMNS,
    CsvImportError,
    ImportedTrial,
    counted_results,
    format_number,
    parse_long_csv,
    write_long_csv,
    write_wide_csv,
)
from server.study.statistics import TrialResult, study_report

IFACES = ["watch", "remote"]
COURSES = ["slalom", "targets", "building"]
PENALTY = 5.0
T0 = datetime(2024, 5, 2, 9, 30, 0, 123456, tzinfo=UTC)


def csv_text(*lines):
    return "\n".join(lines) + "\n"


def records(text):
    return list(csv.reader(io.StringIO(text, newline="")))


def make_rows(seed=0, participants=6):
    """Export rows as the store might produce them: every trial, with repeats."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(1, participants + 1):
        code = f"P{k:02d}"
        number = 0
        start = T0 + timedelta(hours=k)
        for iface in IFACES:
            for course in COURSES:
                attempts = 2 if rng.random() < 0.2 else 1
                for attempt in range(1, attempts + 1):
                    number += 1
                    last = attempt == attempts
                    travel = float(rng.uniform(15, 120))  # full double precision
                    pins = int(rng.integers(0, 4))
                    state = "completed" if last else "aborted"
                    rows.append({
                        "study": "villani-2017",
                        "participant": code,
                        "trial": number,
                        "interface": iface,
                        "course": course,
                        "state": state,
                        "attempt": attempt,
                        "started_at": start,
                        "ended_at": start + timedelta(seconds=travel),
                        "travel_time_s": travel if last else travel / 3,
                        "pins": pins,
                        "penalty_s": PENALTY * pins,
                        "total_time_s": (travel + PENALTY * pins) if last else None,
                        "counted": last,
                        "abort_reason": None if last else "robot hit the wall, \"hard\"",
                        "reorder_reason": None,
                        "notes": "line one\nline two, with comma" if k == 2 else None,
                        # Both clocks of a completed trial, and the one that counted.
                        "timing": (("course" if k % 2 else "manual") if last else None),
                        "course_time_s": travel if last and k % 2 else None,
                        "manual_time_s": travel + 5.125 if last else None,
                    })
                    start += timedelta(minutes=5)
    return rows


def results_of(rows):
    return [TrialResult(r["participant"], r["interface"], r["course"], r["travel_time_s"],
                        r["pins"], r["total_time_s"]) for r in rows if r["counted"]]


# --- round trips -------------------------------------------------------------------------


def test_long_header_is_the_documented_column_order():
    text = write_long_csv([])
    assert records(text) == [list(LONG_COLUMNS)]
    for name in ("study", "participant", "trial", "interface", "course", "state",
                 "attempt", "started_at", "ended_at", "travel_time_s", "pins",
                 "penalty_s", "total_time_s", "counted", "abort_reason",
                 "reorder_reason", "notes", "timing", "course_time_s", "manual_time_s"):
        assert name in LONG_COLUMNS


def test_round_trip_reproduces_trial_results_and_report():
    rows = make_rows()
    text = write_long_csv(rows)
    imported = parse_long_csv(text, PENALTY)
    assert len(imported) == len(rows)
    original = results_of(rows)
    again = counted_results(imported)
    assert again == original  # exact float equality, not approx
    questionnaire_free = study_report(IFACES, COURSES, original)
    assert study_report(IFACES, COURSES, again) == questionnaire_free
    assert json.dumps(study_report(IFACES, COURSES, again), allow_nan=False) == json.dumps(
        questionnaire_free, allow_nan=False)


def test_round_trip_keeps_every_field():
    rows = make_rows(seed=3, participants=3)
    imported = parse_long_csv(write_long_csv(rows), PENALTY)
    for row, t in zip(rows, imported, strict=True):
        for column in LONG_COLUMNS:
            assert getattr(t, column) == row[column], column
    # ImportedTrial rows can be written back unchanged (the extra "row" key is ignored).
    again = parse_long_csv(write_long_csv(dataclasses.asdict(t) for t in imported), PENALTY)
    assert again == imported


def test_numbers_are_written_losslessly():
    for x in (0.1, 1 / 3, 12345.678901234567, 1e-7, 2.0**-40, 123456789012345.67, 0.0):
        assert float(format_number(x)) == x
    assert format_number(3) == "3"
    assert format_number(np.float64(1 / 3)) == repr(1 / 3)
    assert format_number(np.int64(4)) == "4"
    assert format_number(None) == ""
    with pytest.raises(ValueError):
        format_number(float("nan"))
    with pytest.raises(ValueError):
        format_number(float("inf"))


def test_timestamps_written_in_utc_with_z():
    paris = timezone(timedelta(hours=2))
    row = {"participant": "P01", "interface": "watch", "course": "slalom",
           "travel_time_s": 10.0, "started_at": datetime(2024, 5, 2, 11, 0, tzinfo=paris)}
    rec = records(write_long_csv([row]))[1]
    assert rec[LONG_COLUMNS.index("started_at")] == "2024-05-02T09:00:00Z"
    # A missing value is an empty cell, which the importer fills with its default.
    assert rec[LONG_COLUMNS.index("counted")] == ""
    back = parse_long_csv(write_long_csv([row]), PENALTY)[0]
    assert back.started_at == datetime(2024, 5, 2, 9, 0, tzinfo=UTC)
    assert back.counted is True


def test_write_long_rejects_non_finite_numbers():
    with pytest.raises(ValueError):
        write_long_csv([{"participant": "P01", "travel_time_s": float("nan")}])


# --- parsing: defaults and tolerance -------------------------------------------------------


def test_minimal_file_gets_defaults():
    text = csv_text(
        "participant,interface,course,travel_time_s,pins",
        "P01,watch,slalom,40.5,2",
        "P01,remote,slalom,50,",
        "P02,watch,slalom,33.25,0",
    )
    trials = parse_long_csv(text, PENALTY)
    assert [t.trial for t in trials] == [1, 2, 1]
    assert [t.row for t in trials] == [1, 2, 3]
    first = trials[0]
    assert first.state == "completed"
    assert first.counted is True
    assert first.attempt == 1
    assert first.penalty_s == 10.0
    assert first.total_time_s == 50.5
    assert first.study is None
    assert first.started_at is None
    assert first.notes is None
    assert trials[1].pins == 0
    assert trials[1].total_time_s == 50.0
    assert counted_results(trials)[0] == TrialResult("P01", "watch", "slalom", 40.5, 2, 50.5)


def test_given_total_is_kept_even_with_other_penalties():
    text = csv_text("participant,interface,course,travel_time_s,pins,total_time_s",
                    "P01,watch,slalom,40,1,60")
    assert parse_long_csv(text, PENALTY)[0].total_time_s == 60.0


def test_penalty_follows_the_argument():
    text = csv_text("participant,interface,course,travel_time_s,pins", "P01,watch,slalom,40,3")
    assert parse_long_csv(text, 2.5)[0].total_time_s == 47.5
    assert parse_long_csv(text, 0.0)[0].total_time_s == 40.0


def test_default_counted_attempt_and_trial_numbers_for_repeats():
    text = csv_text(
        "participant,interface,course,state,travel_time_s,trial",
        "P01,watch,slalom,aborted,12,",
        "P01,watch,slalom,completed,40,",
        "P01,remote,slalom,planned,,7",
        "P01,remote,targets,interrupted,,",
    )
    trials = parse_long_csv(text, PENALTY)
    assert [t.trial for t in trials] == [1, 2, 7, 8]
    assert [t.attempt for t in trials] == [1, 2, 1, 1]
    assert [t.counted for t in trials] == [False, True, False, False]
    assert trials[2].travel_time_s is None
    assert trials[2].pins == 0
    assert trials[2].total_time_s is None
    # An aborted trial keeps its partial travel time, but gets no computed defaults.
    assert trials[0].travel_time_s == 12.0
    assert trials[0].total_time_s is None
    assert trials[0].penalty_s is None
    assert trials[1].total_time_s == 40.0
    assert len(counted_results(trials)) == 1


def test_bom_crlf_whitespace_and_header_case():
    text = ("\ufeff Participant , INTERFACE,course ,travel_time_s, Pins ,State\r\n"
            " P01 , watch , slalom , 40.5 , 1 , Completed \r\n"
            "\r\n"
            "P02,remote,slalom,41,0,completed\r\n")
    trials = parse_long_csv(text, PENALTY)
    assert [(t.participant, t.interface, t.course) for t in trials] == [
        ("P01", "watch", "slalom"), ("P02", "remote", "slalom")]
    assert trials[0].state == "completed"
    assert trials[0].total_time_s == 45.5
    # The blank record counts as a row: P02 is data row 3 (spreadsheet row 4).
    assert trials[1].row == 3


def test_semicolon_delimiter_with_decimal_comma():
    text = csv_text("participant;interface;course;travel_time_s;pins;notes",
                    "P01;watch;slalom;40,25;1;\"a, b\"")
    t = parse_long_csv(text, PENALTY)[0]
    assert t.travel_time_s == 40.25
    assert t.total_time_s == 45.25
    assert t.notes == "a, b"


def test_quoted_fields_and_integral_floats():
    text = csv_text("participant,interface,course,travel_time_s,pins,notes",
                    'P01,watch,slalom,4.05e1,2.0,"said ""ok""\nthen left"')
    t = parse_long_csv(text, PENALTY)[0]
    assert t.travel_time_s == 40.5
    assert t.pins == 2
    assert t.notes == 'said "ok"\nthen left'


def test_trailing_empty_fields_and_short_rows_are_accepted():
    text = csv_text("participant,interface,course,travel_time_s,pins,notes",
                    "P01,watch,slalom,40,,,,",
                    "P02,watch,slalom,41")
    trials = parse_long_csv(text, PENALTY)
    assert [t.travel_time_s for t in trials] == [40.0, 41.0]


def test_timestamps_parse_to_utc():
    text = csv_text(
        "participant,interface,course,travel_time_s,started_at,ended_at",
        "P01,watch,slalom,40,2024-05-02T11:00:00+02:00,2024-05-02T09:00:40Z",
        "P02,watch,slalom,40,2024-05-02T09:00:00,",
    )
    a, b = parse_long_csv(text, PENALTY)
    assert a.started_at == datetime(2024, 5, 2, 9, 0, tzinfo=UTC)
    assert a.ended_at == datetime(2024, 5, 2, 9, 0, 40, tzinfo=UTC)
    assert b.started_at == datetime(2024, 5, 2, 9, 0, tzinfo=UTC)
    assert b.ended_at is None


def test_same_participant_code_in_two_studies_is_not_a_duplicate():
    text = csv_text("study,participant,trial,interface,course,travel_time_s",
                    "s1,P01,1,watch,slalom,40", "s2,P01,1,watch,slalom,41")
    assert len(parse_long_csv(text, PENALTY)) == 2


def test_bad_penalty_argument():
    text = csv_text("participant,interface,course,travel_time_s", "P01,watch,slalom,40")
    for bad in (-1.0, float("nan"), "5"):
        with pytest.raises(ValueError):
            parse_long_csv(text, bad)


# --- parsing: errors -----------------------------------------------------------------------

HEADER = "participant,trial,interface,course,state,travel_time_s,pins,total_time_s,counted"
GOOD = "P01,1,watch,slalom,completed,40,1,45,1"


@pytest.mark.parametrize(
    ("row", "expected_row", "column", "fragment"),
    [
        ("P01,2,watch,targets,completed,abc,0,,", 2, "travel_time_s", "not a number"),
        ("P01,2,watch,targets,completed,-1,0,,", 2, "travel_time_s", "negative"),
        ("P01,2,watch,targets,completed,nan,0,,", 2, "travel_time_s", "not a number"),
        ("P01,2,watch,targets,completed,inf,0,,", 2, "travel_time_s", "not a number"),
        ("P01,2,watch,targets,completed,1e999,0,,", 2, "travel_time_s", "not a finite"),
        ("P01,2,watch,targets,completed,1_000,0,,", 2, "travel_time_s", "not a number"),
        ("P01,2,watch,targets,completed,40,-1,,", 2, "pins", "less than 0"),
        ("P01,2,watch,targets,completed,40,1.5,,", 2, "pins", "not a whole number"),
        ("P01,2,watch,targets,completed,40,two,,", 2, "pins", "not a number"),
        ("P01,2,watch,targets,completed,40,0,-3,", 2, "total_time_s", "negative"),
        ("P01,2,watch,targets,done,40,0,,", 2, "state", "unknown state"),
        ("P01,1,watch,targets,completed,40,0,,", 2, "trial", "appears twice"),
        ("P01,0,watch,targets,completed,40,0,,", 2, "trial", "less than 1"),
        (",2,watch,targets,completed,40,0,,", 2, "participant", "empty"),
        ("P01,2,,targets,completed,40,0,,", 2, "interface", "empty"),
        ("P01,2,watch,,completed,40,0,,", 2, "course", "empty"),
        ("P01,2,watch,targets,completed,,0,,", 2, "travel_time_s", "needs a travel time"),
        ("P01,2,watch,targets,aborted,10,0,,1", 2, "counted", "cannot be counted"),
        ("P01,2,watch,slalom,completed,41,0,,1", 2, "counted", "already has a counted"),
        ("P01,2,watch,targets,completed,40,0,,maybe", 2, "counted", "not 1 or 0"),
        ("P01,2,watch,targets,completed,40,0,,1,extra", 2, "", "fields"),
    ],
)
def test_bad_rows_name_row_and_column(row, expected_row, column, fragment):
    text = csv_text(HEADER, GOOD, row, "P02,1,watch,slalom,completed,40,0,,")
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, PENALTY)
    err = info.value
    assert err.row == expected_row
    assert err.column == column
    assert fragment in err.message
    assert f"row {expected_row} (spreadsheet row {expected_row + 1})" in str(err)
    if column:
        assert f"column {column}" in str(err)


@pytest.mark.parametrize(
    ("extra_header", "value", "column", "fragment"),
    [
        ("started_at", "yesterday", "started_at", "ISO 8601"),
        ("ended_at", "2024-13-01T00:00:00Z", "ended_at", "ISO 8601"),
        ("attempt", "0", "attempt", "less than 1"),
    ],
)
def test_bad_optional_fields(extra_header, value, column, fragment):
    text = csv_text(f"participant,interface,course,travel_time_s,{extra_header}",
                    f"P01,watch,slalom,40,{value}")
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, PENALTY)
    assert (info.value.row, info.value.column) == (1, column)
    assert fragment in info.value.message


def test_end_before_start_is_rejected():
    text = csv_text("participant,interface,course,travel_time_s,started_at,ended_at",
                    "P01,watch,slalom,40,2024-05-02T09:00:00Z,2024-05-02T08:59:00Z")
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, PENALTY)
    assert (info.value.row, info.value.column) == (1, "ended_at")


@pytest.mark.parametrize(
    ("header", "column", "fragment"),
    [
        ("participant,interface,course", "travel_time_s", "required column"),
        ("interface,course,travel_time_s", "participant", "required column"),
        ("participant,interface,course,travel_time_s,pin", "pin", "unknown column"),
        ("participant,interface,course,travel_time_s,Pins,pins", "pins", "appears twice"),
    ],
)
def test_bad_headers_are_row_zero(header, column, fragment):
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(csv_text(header, "P01,watch,slalom,40"), PENALTY)
    assert (info.value.row, info.value.column) == (0, column)
    assert fragment in info.value.message
    assert "header" in str(info.value)


@pytest.mark.parametrize("text", ["", "\n\n", "\ufeff"])
def test_empty_file_is_a_header_error(text):
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, PENALTY)
    assert info.value.row == 0


def test_malformed_csv_names_the_row():
    text = csv_text("participant,interface,course,travel_time_s",
                    "P01,watch,slalom,40",
                    'P02,"watch"x,slalom,41')
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, PENALTY)
    assert info.value.row == 2
    assert "malformed" in info.value.message


def test_unterminated_quote_is_malformed():
    text = 'participant,interface,course,travel_time_s\nP01,watch,slalom,40\nP02,"watch,sl\n'
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, PENALTY)
    assert info.value.row == 2
    assert "malformed" in info.value.message


def test_value_under_a_nameless_column_is_rejected():
    text = csv_text("participant,interface,course,travel_time_s,", "P01,watch,slalom,40,oops")
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, PENALTY)
    assert info.value.row == 1


def test_import_is_all_or_nothing():
    rows = make_rows(seed=1, participants=3)
    text = write_long_csv(rows)
    assert len(parse_long_csv(text, PENALTY)) == len(rows)
    bad = {"participant": "P09", "interface": "watch", "course": "slalom",
           "travel_time_s": -5.0}
    broken = write_long_csv([*rows, bad])
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(broken, PENALTY)
    assert info.value.row == len(rows) + 1


# --- wide ----------------------------------------------------------------------------------


def test_wide_layout_follows_the_paper():
    trials = [
        TrialResult("P10", "watch", "slalom", 40.0, 1, 45.0),
        TrialResult("P10", "remote", "slalom", 50.0, 0, 50.0),
        TrialResult("P2", "watch", "slalom", 1 / 3, 0, 1 / 3),
        TrialResult("P2", "watch", "targets", 30.0, 0, 30.0),
    ]
    report = study_report(IFACES, ["slalom", "targets"], trials)
    recs = records(write_wide_csv(report, IFACES, ["slalom", "targets"]))
    header = ["participant", "watch travel_s", "watch pins", "watch total_s",
              "remote travel_s", "remote pins", "remote total_s"]
    assert recs[0] == ["course", "slalom"]
    assert recs[1] == header
    # Rounded for reading: seconds and mean pins to 2 decimals, a participant's pins whole.
    assert recs[2] == ["P2", "0.33", "0", "0.33", "", "", ""]
    assert recs[3] == ["P10", "40.00", "1", "45.00", "50.00", "0", "50.00"]
    mean = report["courses"]["slalom"]["table"]["mean"]
    assert mean["watch"]["travel_time_s"] == pytest.approx(20.1666, abs=1e-3)
    assert recs[4] == ["Mean", "20.17", "0.50", "22.67", "50.00", "0.00", "50.00"]
    assert recs[5] == []
    assert recs[6] == ["course", "targets"]
    assert recs[7] == header
    assert recs[8] == ["P2", "30.00", "0", "30.00", "", "", ""]
    assert recs[9] == ["Mean", "30.00", "0.00", "30.00", "", "", ""]
    assert len(recs) == 10


def test_wide_rejects_a_course_not_in_the_report():
    report = study_report(IFACES, ["slalom"], [])
    with pytest.raises(ValueError):
        write_wide_csv(report, IFACES, ["maze"])


def test_imported_trial_to_result_needs_a_counted_trial():
    t = parse_long_csv(csv_text("participant,interface,course,state,travel_time_s",
                                "P01,watch,slalom,aborted,3"), PENALTY)[0]
    assert isinstance(t, ImportedTrial)
    with pytest.raises(ValueError):
        t.to_result()
    assert counted_results([t]) == []


# --- extra (identity) columns and timestamp strings ------------------------------------------


def test_identity_columns_round_trip_into_extra():
    from server.study.csv_format import IDENTITY_COLUMNS

    rows = make_rows(seed=4, participants=2)
    for r in rows:
        r["name"] = f"Name of {r['participant']}"
        r["contact"] = "" if r["participant"] == "P01" else "p2@example.org"
    plain = write_long_csv(rows)
    assert records(plain)[0] == list(LONG_COLUMNS)  # identities only when asked for
    text = write_long_csv(rows, extra_columns=IDENTITY_COLUMNS)
    assert records(text)[0] == [*LONG_COLUMNS, "name", "contact"]
    imported = parse_long_csv(text, PENALTY)
    assert imported[0].extra == {"name": "Name of P01"}
    assert imported[-1].extra == {"name": "Name of P02", "contact": "p2@example.org"}
    assert counted_results(imported) == results_of(rows)
    with pytest.raises(CsvImportError) as info:
        parse_long_csv(text, PENALTY, extra_columns=())
    assert (info.value.row, info.value.column) == (0, "name")
    with pytest.raises(ValueError):
        write_long_csv(rows, extra_columns=["notes"])


def test_timestamp_strings_are_normalised_to_utc_z():
    row = {"participant": "P01", "interface": "watch", "course": "slalom",
           "travel_time_s": 10.0, "started_at": "2024-05-02T09:00:00.5+00:00",
           "ended_at": "2024-05-02T11:00:10+02:00"}
    rec = records(write_long_csv([row]))[1]
    assert rec[LONG_COLUMNS.index("started_at")] == "2024-05-02T09:00:00.500000Z"
    assert rec[LONG_COLUMNS.index("ended_at")] == "2024-05-02T09:00:10Z"
    with pytest.raises(ValueError):
        write_long_csv([{**row, "started_at": "noon"}])
