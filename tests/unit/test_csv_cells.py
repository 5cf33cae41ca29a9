"""Formula-safe CSV cells: a text cell a spreadsheet would run as a formula (=, +, -, @,
tab, CR first) is exported with a leading apostrophe, numbers never are, and import
gives back exactly the text that was exported, for the study's long and wide CSVs and
the gesture recordings' CSV."""

from __future__ import annotations

import csv
import io

import pytest

from server.csv_cells import read_text, safe_text
from server.recognition.datasets import parse_recordings_csv
from server.study.csv_format import parse_long_csv, write_long_csv, write_wide_csv

RISKY = ["=HYPERLINK(\"http://x\",\"y\")", "+1", "-2+3", "@SUM(A1)", "\tx", "\rx", "'=x",
         "''+y", "'", "'plain", "plain", "", "a=b", " =x"]


@pytest.mark.parametrize("text", RISKY)
def test_text_round_trips_and_never_starts_a_formula(text: str) -> None:
    cell = safe_text(text)
    assert read_text(cell) == text
    assert cell[:1] not in set("=+-@\t\r")


def cells(text: str) -> list[list[str]]:
    return list(csv.reader(io.StringIO(text, newline="")))


def test_long_csv_prefixes_text_not_numbers_and_reads_back_exactly() -> None:
    rows = [{"participant": "P01", "trial": 1, "interface": "smartwatch",
             "course": "slalom", "state": "completed", "attempt": 1,
             "travel_time_s": 30.5, "pins": 0, "penalty_s": 0.0, "total_time_s": 30.5,
             "counted": True, "notes": text, "abort_reason": "", "reorder_reason": "-b"}
            for text in ["=1+1"]]
    rows.append({**rows[0], "trial": 2, "counted": False, "notes": "@cmd",
                 "reorder_reason": "", "interface": "remote"})
    text = write_long_csv(rows)
    header, first, second = cells(text)
    assert first[header.index("notes")] == "'=1+1"
    assert first[header.index("reorder_reason")] == "'-b"
    assert second[header.index("notes")] == "'@cmd"
    assert first[header.index("travel_time_s")] == "30.5"
    back = parse_long_csv(text, 5.0)
    assert [(t.notes, t.reorder_reason) for t in back] == [("=1+1", "-b"), ("@cmd", None)]


def test_a_negative_number_stays_a_number() -> None:
    report = {"courses": {"slalom": {"table": {
        "rows": [{"participant": "P01",
                  "interfaces": {"a": {"travel_time_s": -0.5, "pins": 0,
                                       "total_time_s": -0.5}}}],
        "mean": {"a": {"travel_time_s": -0.5, "pins": 0, "total_time_s": -0.5}}}}}}
    lines = cells(write_wide_csv(report, ["a"], ["slalom"]))
    assert lines[2] == ["P01", "-0.50", "0", "-0.50"]  # rounded, as the wide CSV is
    assert lines[3] == ["Mean", "-0.50", "0", "-0.50"]


def test_recording_labels_read_back_without_their_prefix() -> None:
    lines = ["example,label,t_ms,ax,ay,az,gx,gy,gz"]
    for k in range(3):
        lines.append(f"e1,{safe_text('=up')},{k * 20.0},-0.5,0,9.8,0,0,-0.25")
    [(example, label, rows)] = parse_recordings_csv("\n".join(lines))
    assert label == "=up" and rows[0][1] == -0.5 and rows[0][6] == -0.25
