"""The study's CSV formats: the long format (one row per trial, every trial including
aborted and repeated ones, with both clocks), read and written; and, written only, the
wide per-course table of a report (rounded, for reading), the item-level questionnaire
answers, the audit trail and the codebook. Every column is described in
:mod:`server.study.codebook`, where the writers take their headers from. Pure text in,
text out: no files, no database.

Conventions:

- Rows are numbered as records after the header: the first data row is **row 1**, the
  header is row 0. Error messages also give the spreadsheet row (``row + 1``, since a
  spreadsheet shows the header in row 1). Blank records count but are skipped.
- Column names are matched after stripping whitespace, case-insensitively. Unknown or
  duplicate columns are rejected (a misspelt optional column would otherwise be
  silently replaced by its default). Extra columns (by default the identity columns
  ``name`` and ``contact`` of an export with identities) can be written after
  :data:`LONG_COLUMNS` and are read back into :attr:`ImportedTrial.extra`.
- Delimiter: ``,``, or ``;`` when the header line has more ``;`` than ``,`` (as some
  spreadsheets write in locales with a decimal comma; with ``;`` a decimal comma in a
  number is accepted too). A UTF-8 BOM and CRLF line ends are accepted.
- Numbers are written as ``repr(float(x))``, the shortest text that reads back as the
  same float, so an export -> import round trip reproduces the same values and
  therefore the same report; only the wide table rounds (2 decimals, as its codebook
  entries say), and a wide file is refused on import. Times are in seconds.
  Timestamps are ISO 8601 in UTC with a ``Z`` suffix; naive timestamps on import are
  taken as UTC.
- Output uses CRLF line ends (RFC 4180); write it to a file opened with
  ``newline=""``.
- Text cells that a spreadsheet would take for a formula (beginning with =, +, -, @,
  tab or CR) are written with a leading ``'`` and read back without it
  (:mod:`server.csv_cells`); numbers are never prefixed.
- An import is bounded by what it costs, not only by its size: at most
  :data:`MAX_IMPORT_ROWS` rows, :data:`MAX_INTERFACES` interfaces and
  :data:`MAX_COURSES` courses (a study's own caps), :data:`MAX_PARTICIPANTS`
  participants and :data:`MAX_TRIALS_PER_PARTICIPANT` trials per participant; the
  error names the row where the limit was passed. Parsing takes linear time.
"""

from __future__ import annotations

import csv
import io
import json
import math
import numbers
import re
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from server.csv_cells import read_text, safe_text
from server.study import codebook
from server.study.questionnaires import SUS_ITEMS, TLX_PAIR_SEPARATOR, TLX_PAIRS, TLX_SUBSCALES
from server.study.statistics import TrialResult, participant_sort_key

__all__ = [
    "LONG_COLUMNS",
    "ITEM_COLUMNS",
    "AUDIT_COLUMNS",
    "CODEBOOK_COLUMNS",
    "TIMINGS",
    "WIDE_REFUSAL",
    "REQUIRED_COLUMNS",
    "IDENTITY_COLUMNS",
    "STUDY_COLUMNS",
    "MARK_COLUMNS",
    "STATES",
    "CsvImportError",
    "ImportedTrial",
    "parse_long_csv",
    "counted_results",
    "write_long_csv",
    "write_wide_csv",
    "write_items_csv",
    "write_audit_csv",
    "write_codebook_csv",
    "questionnaire_cells",
    "format_number",
    "format_rounded",
    "format_timestamp",
]

# The long file's columns, in order, from the codebook (which describes each one):
# the trial's own, the study's definition, and the identities (only when asked for).
LONG_COLUMNS: tuple[str, ...] = codebook.names("long", "trial")
REQUIRED_COLUMNS: tuple[str, ...] = ("participant", "interface", "course", "travel_time_s")
IDENTITY_COLUMNS: tuple[str, ...] = codebook.names("long", "identity")
# The study's own definition, the same on every row of an export: a new study imported
# from the file gets the interfaces and courses in the order the report compares them
# (first minus second), the penalty the totals were scored with, the scheme that plans
# its next participants and its timing rule. Interfaces and courses are separated by
# spaces.
STUDY_COLUMNS: tuple[str, ...] = codebook.names("long", "study")
# What the audit trail keeps of a trial (corrected, its original result, the reasons),
# written for reading and read back into `extra` only: an import makes no correction.
MARK_COLUMNS: tuple[str, ...] = codebook.names("long", "marks")
# Free text: kept exactly as written (leading spaces, line ends), never stripped.
TEXT_COLUMNS = frozenset({"abort_reason", "reorder_reason", "notes", "name", "contact",
                          "correction_reason", "redo_reason"})
MAX_PINS = 1000
MAX_NUMBER = 1_000_000  # trial numbers and attempts
# A study's caps (create-study's too): the counterbalancing plans a Latin square of
# the courses per participant, so these bound the work of every participant added.
MAX_INTERFACES = 6
MAX_COURSES = 12
# What one import may hold: far beyond any real study (30 participants x 6 interfaces
# x 12 courses x a few attempts is some thousands of rows), small enough that an
# import takes seconds.
MAX_IMPORT_ROWS = 200_000
MAX_PARTICIPANTS = 5_000
MAX_TRIALS_PER_PARTICIPANT = 2_000
STATES: tuple[str, ...] = codebook.STATES_ALLOWED
TIMINGS: tuple[str, ...] = codebook.TIMING_ALLOWED

_TRUE = {"1", "true", "yes", "y"}
_FALSE = {"0", "false", "no", "n"}
_DECIMAL = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")


class CsvImportError(ValueError):
    """A CSV import problem at ``row`` (1-based data row; 0 = header) and ``column``."""

    def __init__(self, row: int, column: str, message: str) -> None:
        self.row = row
        self.column = column
        self.message = message
        if row == 0:
            where = "header (spreadsheet row 1)"
        else:
            where = f"row {row} (spreadsheet row {row + 1})"
        super().__init__(f"{where}, column {column or '-'}: {message}")

    def __reduce__(self) -> tuple:
        # Raised in the offload worker, unpickled in the server: rebuilt from its parts.
        return type(self), (self.row, self.column, self.message)


@dataclass(frozen=True)
class ImportedTrial:
    """One trial read from a long CSV; ``row`` is its data row number (1-based);
    ``extra`` holds the non-empty values of the extra columns (e.g. identities)."""

    row: int
    study: str | None
    participant: str
    trial: int
    interface: str
    course: str
    state: str
    attempt: int
    started_at: datetime | None
    ended_at: datetime | None
    travel_time_s: float | None
    pins: int
    penalty_s: float | None
    total_time_s: float | None
    counted: bool
    abort_reason: str | None
    reorder_reason: str | None
    notes: str | None
    extra: dict[str, str] = field(default_factory=dict)
    numbered: bool = True  # False: the file gave no trial number, it was counted here
    # Both clocks and the one that counted; None in a file without them (older exports).
    timing: str | None = None
    course_time_s: float | None = None
    manual_time_s: float | None = None

    def to_result(self) -> TrialResult:
        """The :class:`TrialResult` of a counted trial (ValueError if not counted)."""
        if not self.counted or self.travel_time_s is None or self.total_time_s is None:
            raise ValueError(f"row {self.row}: not a counted trial with times")
        return TrialResult(
            participant=self.participant,
            interface=self.interface,
            course=self.course,
            travel_time_s=self.travel_time_s,
            pins=self.pins,
            total_time_s=self.total_time_s,
        )


def counted_results(trials: Iterable[ImportedTrial]) -> list[TrialResult]:
    """The counted trials as :class:`TrialResult`, ready for ``study_report``."""
    return [t.to_result() for t in trials if t.counted]


# --- parsing -------------------------------------------------------------------------


def _parse_decimal(text: str, row: int, column: str, decimal_comma: bool) -> float:
    candidate = text.replace(",", ".") if decimal_comma else text
    if not _DECIMAL.fullmatch(candidate):
        raise CsvImportError(row, column, f"{text!r} is not a number")
    value = float(candidate)
    if not math.isfinite(value):
        raise CsvImportError(row, column, f"{text!r} is not a finite number")
    return value


def _parse_time(text: str, row: int, column: str, decimal_comma: bool) -> float:
    value = _parse_decimal(text, row, column, decimal_comma)
    if value < 0:
        raise CsvImportError(row, column, f"{text!r} is negative (seconds must be >= 0)")
    return value


def _parse_count(text: str, row: int, column: str, decimal_comma: bool,
                 minimum: int, maximum: int) -> int:
    # Tools such as pandas write integer columns with gaps as "3.0": accept those.
    value = _parse_decimal(text, row, column, decimal_comma)
    if not value.is_integer():
        raise CsvImportError(row, column, f"{text!r} is not a whole number")
    if value < minimum:
        raise CsvImportError(row, column, f"{text!r} is less than {minimum}")
    if value > maximum:
        raise CsvImportError(row, column, f"{text!r} is more than {maximum}")
    return int(value)


def _parse_timestamp(text: str, row: int, column: str) -> datetime:
    try:
        value = datetime.fromisoformat(text)
    except ValueError:
        raise CsvImportError(
            row, column, f"{text!r} is not an ISO 8601 timestamp (e.g. 2024-05-01T10:00:00Z)"
        ) from None
    if value.tzinfo is None:
        return value.replace(tzinfo=UTC)
    return value.astimezone(UTC)


def _parse_flag(text: str, row: int, column: str) -> bool:
    lowered = text.lower()
    if lowered in _TRUE:
        return True
    if lowered in _FALSE:
        return False
    raise CsvImportError(row, column, f"{text!r} is not 1 or 0")


def _choose_delimiter(text: str) -> str:
    header = text.split("\n", 1)[0]
    return ";" if header.count(";") > header.count(",") else ","


def _read_records(text: str, delimiter: str) -> list[tuple[int, list[str]]]:
    records: list[tuple[int, list[str]]] = []
    reader = csv.reader(io.StringIO(text, newline=""), delimiter=delimiter, strict=True)
    index = 0
    while True:
        if index > MAX_IMPORT_ROWS:
            raise CsvImportError(index, "", f"the file has more than {MAX_IMPORT_ROWS} "
                                 "rows; import it in parts")
        try:
            record = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            # The record being read when the error struck is the next one.
            raise CsvImportError(index, "", f"malformed CSV: {exc}") from None
        records.append((index, record))
        index += 1
    return records


WIDE_REFUSAL = ("this is a wide CSV (the report's per-course tables, rounded), which "
                "cannot be imported: import the long CSV instead (one row per trial, "
                "format=long; the console's Long CSV download)")
_WIDE_CELL = re.compile(r".+ (travel_s|pins|total_s)")


def _is_wide(records: Sequence[tuple[int, list[str]]]) -> bool:
    """Whether the file is a wide export: it opens with a ``course,<name>`` row and a
    ``participant,<iface> travel_s,...`` header, or (its first row cut off) with the
    header itself."""
    first = [cell.strip().lower() for cell in records[0][1] if cell.strip()]
    if first[:1] == ["course"] and len(first) <= 2 and len(records) > 1:
        second = [cell.strip().lower() for cell in records[1][1]]
        return second[:1] == ["participant"]
    return (first[:1] == ["participant"] and len(first) > 1
            and all(_WIDE_CELL.fullmatch(cell) for cell in first[1:]))


def _header_columns(header: list[str], extra_columns: Collection[str]) -> dict[str, int]:
    known = set(LONG_COLUMNS) | set(extra_columns)
    columns: dict[str, int] = {}
    for position, raw in enumerate(header):
        name = raw.strip().lower()
        if not name:
            continue  # checked later: a nameless column must stay empty
        if name not in known:
            raise CsvImportError(
                0, name, f"unknown column {raw.strip()!r} (known: "
                f"{', '.join([*LONG_COLUMNS, *extra_columns])})"
            )
        if name in columns:
            raise CsvImportError(0, name, f"column {name!r} appears twice")
        columns[name] = position
    for name in REQUIRED_COLUMNS:
        if name not in columns:
            raise CsvImportError(0, name, f"required column {name!r} is missing")
    return columns


def parse_long_csv(
    text: str, penalty_per_pin_s: float, *,
    extra_columns: Collection[str] = (*MARK_COLUMNS, *STUDY_COLUMNS, *IDENTITY_COLUMNS),
) -> list[ImportedTrial]:
    """All trials of a long-format CSV, or :class:`CsvImportError` for the first bad row.

    Required columns: participant, interface, course, travel_time_s. Defaults for empty
    or absent cells: ``state`` completed; ``counted`` 1 for completed trials, else 0;
    ``trial`` one more than the highest trial number so far for the participant in
    this file; ``attempt`` one more than the highest attempt so far of the same
    participant, interface and course; ``pins`` 0. For completed trials only (other
    states keep these empty cells as None): ``penalty_s`` penalty_per_pin_s x pins;
    ``total_time_s`` travel + penalty_s. A given total is kept as it is (it may include
    other penalties); it must be >= 0 like every time.

    Cells are read without their surrounding spaces, except the free text of
    :data:`TEXT_COLUMNS`, which is kept exactly.

    Optional ``timing`` (course or manual), ``course_time_s`` and ``manual_time_s``
    (both clocks of the trial) are read back as they are; a file without them (an
    older export) gives None.

    Checks: times finite and >= 0; pins whole, 0 to 1000; a completed or counted trial has
    a travel time; a counted trial is completed; (study, participant, trial) unique;
    at most one counted trial per (study, participant, interface, course); ended_at not
    before started_at. A wide CSV (the report's per-course tables) is refused with a
    message saying to import the long one.
    """
    if isinstance(penalty_per_pin_s, bool) or not isinstance(penalty_per_pin_s,
                                                                numbers.Real):
        raise ValueError(f"penalty_per_pin_s must be a number, got {penalty_per_pin_s!r}")
    if not math.isfinite(penalty_per_pin_s) or penalty_per_pin_s < 0:
        raise ValueError(f"penalty_per_pin_s must be finite and >= 0, got {penalty_per_pin_s}")
    if text.startswith("\ufeff"):
        text = text[1:]
    delimiter = _choose_delimiter(text)
    decimal_comma = delimiter == ";"
    records = _read_records(text, delimiter)
    if not records or not any(cell.strip() for cell in records[0][1]):
        raise CsvImportError(0, "", "the file has no header row")
    if _is_wide(records):
        raise CsvImportError(0, "", WIDE_REFUSAL)
    header = records[0][1]
    extra_names = [c.strip().lower() for c in extra_columns]
    if set(extra_names) & set(LONG_COLUMNS):
        raise ValueError(f"extra_columns {extra_names!r} overlap LONG_COLUMNS")
    columns = _header_columns(header, extra_names)
    width = len(header)

    trials: list[ImportedTrial] = []
    trial_numbers: dict[tuple[str | None, str], set[int]] = {}
    highest_trial: dict[tuple[str | None, str], int] = {}
    interfaces: dict[str, None] = {}
    courses: dict[str, None] = {}
    attempts: dict[tuple[str | None, str, str, str], int] = {}
    counted_rows: dict[tuple[str | None, str, str, str], int] = {}

    for row, record in records[1:]:
        raw = record
        cells = [c.strip() for c in record]
        if not any(cells):
            continue
        if len(cells) > width and any(cells[width:]):
            raise CsvImportError(
                row, "", f"the row has {len(cells)} fields, the header {width}"
            )
        for position, cell in enumerate(cells[:width]):
            if cell and not header[position].strip():
                raise CsvImportError(row, "", f"a value {cell!r} under a nameless column")

        # Each cell once, here: the checks below read some of them several times.
        found = {name: read_text(raw[position] if name in TEXT_COLUMNS else cells[position])
                 for name, position in columns.items() if position < len(cells)}

        def get(name: str, _found: dict[str, str] = found) -> str:
            return _found.get(name, "")

        participant = get("participant")
        if not participant:
            raise CsvImportError(row, "participant", "participant code is empty")
        interface = get("interface")
        if not interface:
            raise CsvImportError(row, "interface", "interface is empty")
        course = get("course")
        if not course:
            raise CsvImportError(row, "course", "course is empty")
        study = get("study") or None
        for kind, value, seen, limit in (("interface", interface, interfaces, MAX_INTERFACES),
                                         ("course", course, courses, MAX_COURSES)):
            seen.setdefault(value)
            if len(seen) > limit:
                raise CsvImportError(row, kind, f"{len(seen)} {kind}s; a study has at most "
                                     f"{limit}")

        state = get("state").lower() or "completed"
        if state not in STATES:
            raise CsvImportError(
                row, "state", f"unknown state {get('state')!r} (expected one of "
                f"{', '.join(STATES)})"
            )

        travel = (_parse_time(get("travel_time_s"), row, "travel_time_s", decimal_comma)
                  if get("travel_time_s") else None)
        # Computed defaults fill in completed trials only: the empty times of a planned
        # or aborted trial mean "no value" and must come back empty from a round trip.
        complete = state == "completed"
        pins = (_parse_count(get("pins"), row, "pins", decimal_comma, 0, MAX_PINS)
                if get("pins") else 0)
        if get("penalty_s"):
            penalty: float | None = _parse_time(get("penalty_s"), row, "penalty_s",
                                                decimal_comma)
        else:
            penalty = penalty_per_pin_s * pins if complete else None
        if get("total_time_s"):
            total: float | None = _parse_time(get("total_time_s"), row, "total_time_s",
                                              decimal_comma)
        elif complete and travel is not None:
            total = travel + (penalty or 0.0)
        else:
            total = None

        if get("counted"):
            counted = _parse_flag(get("counted"), row, "counted")
        else:
            counted = state == "completed"
        if counted and state != "completed":
            raise CsvImportError(row, "counted", f"a {state} trial cannot be counted")
        if (state == "completed" or counted) and travel is None:
            raise CsvImportError(row, "travel_time_s",
                                 "a completed trial needs a travel time")

        person = (study, participant)
        used = trial_numbers.get(person)
        if used is None:
            if len(trial_numbers) >= MAX_PARTICIPANTS:
                raise CsvImportError(row, "participant", f"{len(trial_numbers) + 1} "
                                     f"participants; an import has at most "
                                     f"{MAX_PARTICIPANTS}")
            used = trial_numbers[person] = set()
        if len(used) >= MAX_TRIALS_PER_PARTICIPANT:
            raise CsvImportError(row, "trial", f"participant {participant!r} has more than "
                                 f"{MAX_TRIALS_PER_PARTICIPANT} trials; a participant has "
                                 f"at most {MAX_TRIALS_PER_PARTICIPANT}")
        if get("trial"):
            trial = _parse_count(get("trial"), row, "trial", decimal_comma, 1, MAX_NUMBER)
        else:
            trial = highest_trial.get(person, 0) + 1
        if trial in used:
            raise CsvImportError(
                row, "trial", f"trial {trial} of participant {participant!r} appears twice"
            )
        used.add(trial)
        highest_trial[person] = max(highest_trial.get(person, 0), trial)

        condition = (study, participant, interface, course)
        if get("attempt"):
            attempt = _parse_count(get("attempt"), row, "attempt", decimal_comma, 1,
                                   MAX_NUMBER)
        else:
            attempt = attempts.get(condition, 0) + 1
        attempts[condition] = max(attempts.get(condition, 0), attempt)

        if counted:
            if condition in counted_rows:
                raise CsvImportError(
                    row, "counted",
                    f"participant {participant!r} already has a counted trial with "
                    f"{interface!r} on {course!r} (row {counted_rows[condition]})",
                )
            counted_rows[condition] = row

        timing = get("timing").lower() or None
        if timing is not None and timing not in TIMINGS:
            raise CsvImportError(row, "timing", f"unknown timing {get('timing')!r} (expected "
                                 f"one of {', '.join(TIMINGS)})")
        course_time = (_parse_time(get("course_time_s"), row, "course_time_s",
                                   decimal_comma) if get("course_time_s") else None)
        manual_time = (_parse_time(get("manual_time_s"), row, "manual_time_s",
                                   decimal_comma) if get("manual_time_s") else None)

        started = (_parse_timestamp(get("started_at"), row, "started_at")
                   if get("started_at") else None)
        ended = (_parse_timestamp(get("ended_at"), row, "ended_at")
                 if get("ended_at") else None)
        if started is not None and ended is not None and ended < started:
            raise CsvImportError(row, "ended_at", "ended_at is before started_at")

        trials.append(ImportedTrial(
            row=row, study=study, participant=participant, trial=trial,
            interface=interface, course=course, state=state, attempt=attempt,
            started_at=started, ended_at=ended, travel_time_s=travel, pins=pins,
            penalty_s=penalty, total_time_s=total, counted=counted,
            abort_reason=get("abort_reason") or None,
            reorder_reason=get("reorder_reason") or None,
            notes=get("notes") or None,
            extra={name: get(name) for name in extra_names if get(name)},
            numbered=bool(get("trial")),
            timing=timing, course_time_s=course_time, manual_time_s=manual_time,
        ))
    return trials


# --- writing -------------------------------------------------------------------------


def format_number(value: object) -> str:
    """Lossless text of a number: ``repr(float)`` (shortest round-trip form) for reals,
    plain digits for integers, empty for None."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        f = float(value)
        if not math.isfinite(f):
            raise ValueError(f"cannot write the non-finite number {value!r}")
        return repr(f)
    raise ValueError(f"{value!r} is not a number")


def format_timestamp(value: datetime | str | None) -> str:
    """ISO 8601 in UTC with a ``Z`` suffix (naive datetimes, and strings without an
    offset, are taken as UTC); strings are parsed and rewritten the same way."""
    if value is None or value == "":
        return ""
    if isinstance(value, str):
        try:
            value = datetime.fromisoformat(value)
        except ValueError:
            raise ValueError(f"{value!r} is not an ISO 8601 timestamp") from None
    if value.tzinfo is None:
        value = value.replace(tzinfo=UTC)
    return value.astimezone(UTC).isoformat().replace("+00:00", "Z")


# Cells written as timestamps and as 1/0 flags, in whichever file they are.
TIMESTAMP_COLUMNS = frozenset({"started_at", "ended_at", "answered_at", "at"})
FLAG_COLUMNS = frozenset({"counted", "latest"})


def _format_cell(column: str, value: object) -> str:
    if value is None:
        return ""
    if column in TIMESTAMP_COLUMNS:
        if not isinstance(value, datetime | str):
            raise ValueError(f"{column}: {value!r} is not a datetime")
        return format_timestamp(value)
    if column in FLAG_COLUMNS:
        return "1" if value else "0"
    if isinstance(value, str):
        return safe_text(value)
    if isinstance(value, numbers.Real):
        return format_number(value)
    return safe_text(str(value))


def format_rounded(value: object, decimals: int) -> str:
    """A figure for reading, not for reading back: reals with ``decimals`` fixed
    decimals (rounded half to even, as Python rounds; never ``-0.00``), integers as
    they are, empty for None."""
    if value is None:
        return ""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{value!r} is not a number")
    if isinstance(value, numbers.Integral):
        return str(int(value))
    f = float(value)
    if not math.isfinite(f):
        raise ValueError(f"cannot write the non-finite number {value!r}")
    text = f"{f:.{decimals}f}"
    # a small negative rounds to "-0.00": the same figure as 0
    return text[1:] if text.startswith("-") and not text.strip("-0.") else text


def _to_text(rows: Iterable[Sequence[str]]) -> str:
    buffer = io.StringIO(newline="")
    writer = csv.writer(buffer, lineterminator="\r\n")
    writer.writerows(rows)
    return buffer.getvalue()


def _write_rows(columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> str:
    lines: list[list[str]] = [list(columns)]
    for row in rows:
        lines.append([_format_cell(c, row.get(c)) for c in columns])
    return _to_text(lines)


def write_long_csv(
    rows: Iterable[Mapping[str, Any]], extra_columns: Sequence[str] = ()
) -> str:
    """The long CSV (header :data:`LONG_COLUMNS` then ``extra_columns``, one line per
    trial) of ``rows``.

    Each row maps column names to values; missing keys and None give empty cells, keys
    that are not columns are ignored (so ``dataclasses.asdict(ImportedTrial)`` works).
    Pass ``extra_columns=IDENTITY_COLUMNS`` to export the identities in the rows.
    """
    extra = list(extra_columns)
    if set(extra) & set(LONG_COLUMNS) or len(set(extra)) != len(extra):
        raise ValueError(f"extra_columns {extra!r} repeat a column")
    undescribed = [c for c in extra if c not in codebook.names("long")]
    if undescribed:
        raise ValueError(f"extra_columns {undescribed!r} are not in the codebook")
    return _write_rows([*LONG_COLUMNS, *extra], rows)


# The wide table's cells: the codebook's column (its name, and the decimals it is
# rounded to) and the report's value under it.
_WIDE_VALUES = {"{interface} travel_s": "travel_time_s", "{interface} pins": "pins",
                "{interface} total_s": "total_time_s"}
WIDE_FIELDS: tuple[tuple[codebook.Column, str], ...] = tuple(
    (codebook.lookup("wide", name), _WIDE_VALUES[name])
    for name in codebook.names("wide", "table"))


def write_wide_csv(report: Mapping[str, Any], interfaces: Sequence[str],
                   courses: Sequence[str]) -> str:
    """The per-course tables of a ``study_report`` laid out as in the paper, its figures
    rounded as the codebook says (seconds and mean pins to 2 decimals; pins of one
    participant are whole numbers).

    For each course, one block: a row ``course,<name>``; a header row ``participant``
    then ``<iface> travel_s``, ``<iface> pins``, ``<iface> total_s`` per interface; one
    row per participant (the report's order); a ``Mean`` row. Blocks are separated by
    one blank line. Missing values are empty cells. For reading, not for importing
    (:func:`parse_long_csv` refuses it): the long CSV holds the exact figures.
    """
    lines: list[list[str]] = []
    for k, course in enumerate(courses):
        if course not in report["courses"]:
            raise ValueError(f"course {course!r} is not in the report")
        table = report["courses"][course]["table"]
        if k:
            lines.append([])
        lines.append(["course", safe_text(course)])
        lines.append(["participant"] + [safe_text(column.name.format(interface=i))
                                        for i in interfaces for column, _ in WIDE_FIELDS])
        rows = sorted(table["rows"], key=lambda r: participant_sort_key(r["participant"]))
        for entry in rows:
            cells = [safe_text(entry["participant"])]
            for iface in interfaces:
                values = entry["interfaces"].get(iface) or {}
                cells += [format_rounded(values.get(key), column.decimals or 0)
                          for column, key in WIDE_FIELDS]
            lines.append(cells)
        mean_cells = ["Mean"]
        for iface in interfaces:
            values = table["mean"].get(iface) or {}
            mean_cells += [format_rounded(values.get(key), column.decimals or 0)
                           for column, key in WIDE_FIELDS]
        lines.append(mean_cells)
    return _to_text(lines)


# --- questionnaire items ------------------------------------------------------------------

ITEM_COLUMNS: tuple[str, ...] = codebook.names("items")
AUDIT_COLUMNS: tuple[str, ...] = codebook.names("audit")
CODEBOOK_COLUMNS: tuple[str, ...] = codebook.names("codebook")
# Where a stored NASA-TLX response may keep the order and sides the 15 pairs were shown
# in: a list, in the order shown, of [first, second] pairs (``pair_order``, as
# questionnaire_records stores it beside ``pair_seed``), "first/second" keys or objects
# {"pair" (or "key"), "first" (or "left"), "winner" (or "choice", "pick")}. Older rows
# have none of these.
PAIR_ORDER_KEYS: tuple[str, ...] = ("pair_order", "pairs_order", "order", "pairs_shown",
                                    "shown")
_CANONICAL = {frozenset((a, b)): (a, b) for a, b in TLX_PAIRS}


def _pair_of(value: object) -> tuple[str, str] | None:
    """The two subscales of a stored pair ("a/b" or [a, b]) in the order written, or
    None if it is not a pair of subscales."""
    if isinstance(value, str):
        parts: list[object] = list(value.split(TLX_PAIR_SEPARATOR))
    elif isinstance(value, list | tuple):
        parts = list(value)
    else:
        return None
    if len(parts) != 2 or not all(isinstance(p, str) for p in parts):
        return None
    a, b = (str(p).strip() for p in parts)
    return (a, b) if frozenset((a, b)) in _CANONICAL and a != b else None


def _first_of(entry: Mapping[str, Any], key: str) -> object:
    for name in key.split("|"):
        if name in entry:
            return entry[name]
    return None


def _tlx_pair_cells(answers: Mapping[str, Any]) -> dict[str, object]:
    """The pair columns of a stored NASA-TLX response: each pair's winner, and where it
    was shown and which side came first when the response stored that. Anything else
    (older rows, other shapes) leaves the cells empty: an export never fails on what
    was stored."""
    cells: dict[str, object] = {}

    def put(pair: tuple[str, str], suffix: str, value: object) -> None:
        name = codebook.pair_column(*_CANONICAL[frozenset(pair)]) + suffix
        if value is not None and name not in cells:
            cells[name] = value

    def winner(pair: tuple[str, str], pick: object) -> None:
        if isinstance(pick, str) and pick.strip() in pair:
            put(pair, "", pick.strip())

    pairs = answers.get("pairs")
    if isinstance(pairs, Mapping):
        for key, pick in pairs.items():
            pair = _pair_of(key)
            if pair is not None:
                winner(pair, pick)
    shown: object = pairs if isinstance(pairs, list) else None
    for key in PAIR_ORDER_KEYS:
        if shown is None and isinstance(answers.get(key), list):
            shown = answers[key]
    if isinstance(shown, list):
        for position, entry in enumerate(shown, start=1):
            first: object = None
            if isinstance(entry, Mapping):
                pair = _pair_of(_first_of(entry, "pair|key"))
                first = _first_of(entry, "first|left")
                if pair is not None:
                    winner(pair, _first_of(entry, "winner|choice|pick"))
                    if first is None:
                        first = pair[0]
            else:
                pair = _pair_of(entry)
                if pair is not None:
                    first = pair[0]
            if pair is None:
                continue
            put(pair, "_position", position)
            if isinstance(first, str) and first.strip() in pair:
                put(pair, "_first", first.strip())
    return cells


def questionnaire_cells(instrument: str, answers: object) -> dict[str, object]:
    """The item columns of a stored response (QuestionnaireResponse.answers): SUS
    ``{"items": [10 answers]}``; NASA-TLX ``{"ratings": {subscale: 0..100}, "pairs":
    {"a/b": winner} | None, "tallies": {subscale: n} | None}`` and the pair order and
    its seed when stored (see :data:`PAIR_ORDER_KEYS`). What is not there stays empty."""
    cells: dict[str, object] = {}
    if not isinstance(answers, Mapping):
        return cells
    if instrument == "sus":
        items = answers.get("items")
        if isinstance(items, list):
            for n, answer in enumerate(items[:len(SUS_ITEMS)], start=1):
                cells[f"sus_{n}"] = answer
    elif instrument == "tlx":
        for group, prefix in (("ratings", "tlx_"), ("tallies", "tlx_tally_")):
            values = answers.get(group)
            if isinstance(values, Mapping):
                for key in TLX_SUBSCALES:
                    cells[f"{prefix}{key}"] = values.get(key)
        cells.update(_tlx_pair_cells(answers))
        seed = answers.get("pair_seed")
        if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            cells["tlx_pair_seed"] = int(seed)
    return {name: value for name, value in cells.items()
            if value is None or isinstance(value, str | numbers.Real)}


def write_items_csv(rows: Iterable[Mapping[str, Any]]) -> str:
    """The item-level questionnaire CSV (:data:`ITEM_COLUMNS`): one line per response.
    Each row holds study, participant, interface, instrument, response (its id),
    answered_at, latest, answers (as stored), score and weighted_score; the SUS or TLX
    columns of the other instrument stay empty."""
    out = []
    for row in rows:
        instrument = row.get("instrument")
        record: dict[str, object] = {name: row.get(name) for name in (
            "study", "participant", "interface", "instrument", "response", "answered_at",
            "latest")}
        record.update(questionnaire_cells(str(instrument), row.get("answers")))
        if instrument == "sus":
            record["sus_score"] = row.get("score")
        elif instrument == "tlx":
            record["tlx_raw"] = row.get("score")
            record["tlx_weighted"] = row.get("weighted_score")
        out.append(record)
    return _write_rows(ITEM_COLUMNS, out)


# --- audit and codebook ----------------------------------------------------------------


def _json_cell(value: object) -> str | None:
    if value is None:
        return None
    return json.dumps(value, sort_keys=True, ensure_ascii=False, separators=(",", ":"),
                      default=str)


def write_audit_csv(study: str, entries: Iterable[Mapping[str, Any]]) -> str:
    """The audit trail (:data:`AUDIT_COLUMNS`), oldest first as given: entries are the
    store's ``audit(study_id)`` dicts (id, at, account, action, target, before, after);
    before and after as JSON text, empty for none."""
    return _write_rows(AUDIT_COLUMNS, (
        {"study": study, "id": e.get("id"), "at": e.get("at"), "account": e.get("account"),
         "action": e.get("action"), "target": e.get("target"),
         "before": _json_cell(e.get("before")), "after": _json_cell(e.get("after"))}
        for e in entries))


def write_codebook_csv(interfaces: Sequence[str], courses: Sequence[str]) -> str:
    """The codebook (:data:`CODEBOOK_COLUMNS`) of a study with these interfaces and
    courses: one line per column of every export."""
    return _write_rows(CODEBOOK_COLUMNS, (
        {"file": c.file, "column": c.name, "meaning": c.meaning, "unit": c.unit,
         "allowed_values": c.allowed, "precision": c.precision}
        for c in codebook.entries(interfaces, courses)))
