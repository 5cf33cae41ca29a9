"""The codebook of the study's CSV exports: every column of every export, with its
meaning, unit, allowed values and how its numbers are written, in one table.

The writers in :mod:`server.study.csv_format` take their headers (and the wide table's
rounding) from this table, so a column cannot be exported without being described; the
codebook export (``format=codebook``) is this table, expanded for one study.

A column's name may hold ``{interface}`` (one column per interface of the study, in the
study's order); its allowed values may hold ``{interfaces}`` and ``{courses}`` (the
study's own lists). Pure data and functions, no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

from server.study.questionnaires import (
    SUS_ITEMS,
    SUS_MAX,
    SUS_MIN,
    TLX_INFO,
    TLX_PAIRS,
    TLX_RATING_MAX,
    TLX_RATING_MIN,
    TLX_RATING_STEP,
    TLX_SUBSCALES,
)

# The files a study exports (GET /api/study/studies/{id}/export?format=..., `wristpilot
# study export --format`): the codebook describes the columns of each.
EXPORT_FORMATS: tuple[str, ...] = ("long", "wide", "items", "audit", "codebook")

__all__ = [
    "Column",
    "FILES",
    "CODEBOOK",
    "LOSSLESS",
    "STATES_ALLOWED",
    "TIMING_ALLOWED",
    "names",
    "entries",
    "lookup",
    "pair_column",
]

FILES: tuple[str, ...] = ("long", "wide", "items", "audit", "codebook")

# How a number without fixed decimals is written: repr(float), the shortest text that
# reads back as the same float.
LOSSLESS = "lossless"

# Kept equal to csv_format.STATES and store_base.TIMING_RULES by the tests: those modules
# import this one, so it cannot import them.
STATES_ALLOWED: tuple[str, ...] = ("planned", "running", "completed", "aborted",
                                   "interrupted")
TIMING_ALLOWED: tuple[str, ...] = ("course", "manual")
COUNTERBALANCING_ALLOWED: tuple[str, ...] = ("blocked", "abba")


@dataclass(frozen=True)
class Column:
    """One exported column. ``part`` groups a file's columns (the long file's trial,
    study and identity columns; the wide file's layout cells); ``decimals`` is the
    fixed number of decimals a writer rounds to (None: written lossless, or not a
    number); ``precision`` says so in words for the codebook."""

    file: str
    name: str
    meaning: str
    unit: str = ""
    allowed: str = ""
    decimals: int | None = None
    part: str = ""
    precision: str = ""


def _join(values: Sequence[object]) -> str:
    return ", ".join(str(v) for v in values)


def pair_column(first: str, second: str) -> str:
    """The items file's column of a NASA-TLX pair (subscales in TLX order)."""
    return f"tlx_pair_{first}_{second}"


_WHOLE = "whole number"
_TEXT = "free text"
_TIMESTAMP = "ISO 8601 timestamp in UTC, e.g. 2024-05-02T09:30:00.123456Z"
_FLAG = "1 or 0"

_LONG: tuple[Column, ...] = (
    Column("long", "study", "the study's name", part="trial", allowed=_TEXT),
    Column("long", "participant", "the participant's pseudonymous code (P01, P02, ...)",
           part="trial", allowed="letters, digits, - and _, up to 32 characters"),
    Column("long", "trial", "the trial's number for this participant, 1-based",
           part="trial", allowed="1 to 1000000", precision=_WHOLE),
    Column("long", "interface", "the interface driven in this trial", part="trial",
           allowed="{interfaces}"),
    Column("long", "course", "the course driven in this trial", part="trial",
           allowed="{courses}"),
    Column("long", "state", "where the trial is: planned (not run yet), running, "
           "completed, aborted (stopped with a reason), interrupted (the server or "
           "browser stopped during it)", part="trial", allowed=_join(STATES_ALLOWED)),
    Column("long", "attempt", "the attempt of this interface and course; a redo adds one",
           part="trial", allowed="1 to 1000000", precision=_WHOLE),
    Column("long", "started_at", "when the trial was started", unit="UTC",
           part="trial", allowed=_TIMESTAMP + "; empty: not started"),
    Column("long", "ended_at", "when the trial ended", unit="UTC", part="trial",
           allowed=_TIMESTAMP + "; empty: not ended"),
    Column("long", "travel_time_s", "the trial's travel time: the clock named in "
           "`timing` (or a correction of it)", unit="s", part="trial",
           allowed=">= 0; empty: no time (a planned or aborted trial)", precision=LOSSLESS),
    Column("long", "pins", "pins touched (or, on Targets, not knocked down)", unit="pins",
           part="trial", allowed="0 to 1000", precision=_WHOLE),
    Column("long", "penalty_s", "the time added for touched pins: the study's penalty per "
           "pin times pins", unit="s", part="trial", allowed=">= 0; empty: no result",
           precision=LOSSLESS),
    Column("long", "total_time_s", "the score: travel_time_s plus penalty_s", unit="s",
           part="trial", allowed=">= 0; empty: no result", precision=LOSSLESS),
    Column("long", "counted", "1: the attempt the analysis uses (the latest completed one "
           "of this participant, interface and course); 0: not used", part="trial",
           allowed=_FLAG),
    Column("long", "abort_reason", "why the trial was aborted or interrupted",
           part="trial", allowed=_TEXT),
    Column("long", "reorder_reason", "why the run sheet's order was changed",
           part="trial", allowed=_TEXT),
    Column("long", "notes", "the experimenter's notes on the trial", part="trial",
           allowed=_TEXT),
    Column("long", "timing", "which clock counted as travel_time_s: course (from leaving "
           "the start zone to the goal or last target, scored by the course) or manual "
           "(Start to Stop)", part="trial",
           allowed=_join(TIMING_ALLOWED) + "; empty: not ended by the trial runner "
           "(planned, aborted, or from a file without it)"),
    Column("long", "course_time_s", "the course's clock: from leaving the start zone to "
           "the goal (or the last target), scored by the simulated course", unit="s",
           part="trial", allowed=">= 0; empty: not measured (a real robot, the robot never "
           "left the start zone, or a trial without a result)", precision=LOSSLESS),
    Column("long", "manual_time_s", "the manual clock: from Start to Stop", unit="s",
           part="trial", allowed=">= 0; empty: not measured", precision=LOSSLESS),
    # What the audit trail keeps of a trial, for reading: an import does not make a
    # corrected trial of it (the importing study's own trail records the import).
    Column("long", "corrected", "1: the trial's travel time or pins were corrected after "
           "it ended (its audit trail has the corrections)", part="marks", allowed=_FLAG),
    Column("long", "original_travel_time_s", "a corrected trial's travel time before its "
           "first correction", unit="s", part="marks",
           allowed=">= 0; empty: not corrected, or no time then", precision=LOSSLESS),
    Column("long", "original_pins", "a corrected trial's pins before its first correction",
           unit="pins", part="marks", allowed="0 to 1000; empty: not corrected",
           precision=_WHOLE),
    Column("long", "correction_reason", "why the trial was corrected (the latest "
           "correction's reason)", part="marks", allowed=_TEXT),
    Column("long", "redo_reason", "why this trial was run again (asked when it was redone)",
           part="marks", allowed=_TEXT),
    Column("long", "study_interfaces", "the study's interfaces, space-separated, in the "
           "order compared (first minus second); the same on every row", part="study",
           allowed="{interfaces}"),
    Column("long", "study_courses", "the study's courses, space-separated; the same on "
           "every row", part="study", allowed="{courses}"),
    Column("long", "study_penalty_per_pin_s", "the study's penalty per touched pin; the "
           "same on every row", unit="s", part="study", allowed="0 to 600",
           precision=LOSSLESS),
    Column("long", "study_counterbalancing", "the study's trial scheme: blocked (all "
           "courses with one interface, then the other) or abba (course by course, the "
           "interface order reversing); the same on every row", part="study",
           allowed=_join(COUNTERBALANCING_ALLOWED)),
    Column("long", "study_timing", "the study's timing rule, the clock its trials count: "
           "course or manual; the same on every row", part="study",
           allowed=_join(TIMING_ALLOWED)),
    Column("long", "name", "the participant's name (only in an export with identities)",
           part="identity", allowed=_TEXT),
    Column("long", "contact", "the participant's contact (only in an export with "
           "identities)", part="identity", allowed=_TEXT),
)

_WIDE: tuple[Column, ...] = (
    Column("wide", "course", "first cell of the first row of each course's block; the "
           "next cell is the course's name", part="layout", allowed="{courses}"),
    Column("wide", "participant", "first column of a block's table: the participant's "
           "code, or Mean for the row of the interface means", part="layout",
           allowed="participant codes, Mean"),
    Column("wide", "{interface} travel_s", "the participant's counted travel time with "
           "this interface on this course (Mean row: the mean over the participants)",
           unit="s", allowed=">= 0; empty: no counted trial", decimals=2, part="table"),
    Column("wide", "{interface} pins", "the participant's pins with this interface on "
           "this course (Mean row: the mean, with decimals)", unit="pins",
           allowed=">= 0; empty: no counted trial", decimals=2, part="table",
           precision="whole number; the Mean row 2 decimals"),
    Column("wide", "{interface} total_s", "the participant's counted total time (travel "
           "plus pin penalties) with this interface on this course (Mean row: the mean)",
           unit="s", allowed=">= 0; empty: no counted trial", decimals=2, part="table"),
)

_SUS_ALLOWED = f"{SUS_MIN} (strongly disagree) to {SUS_MAX} (strongly agree); empty: " \
               "not a SUS response"
_TLX_RATING_ALLOWED = (f"{TLX_RATING_MIN} to {TLX_RATING_MAX} in steps of "
                       f"{TLX_RATING_STEP}; empty: not a NASA-TLX response")

_ITEMS: tuple[Column, ...] = (
    Column("items", "study", "the study's name", allowed=_TEXT),
    Column("items", "participant", "the participant's pseudonymous code",
           allowed="letters, digits, - and _, up to 32 characters"),
    Column("items", "interface", "the interface the form was answered about",
           allowed="{interfaces}"),
    Column("items", "instrument", "the questionnaire: sus (System Usability Scale) or "
           "tlx (NASA Task Load Index)", allowed="sus, tlx"),
    Column("items", "response", "the response's id; a form answered again is a new "
           "response", allowed=">= 1", precision=_WHOLE),
    Column("items", "answered_at", "when the form was saved", unit="UTC",
           allowed=_TIMESTAMP),
    Column("items", "latest", "1: the participant's latest response of this instrument "
           "for this interface, the one the report counts; 0: answered again later",
           allowed=_FLAG),
    *(Column("items", f"sus_{n}", f"SUS item {n}: {text}", unit="points",
             allowed=_SUS_ALLOWED, precision=_WHOLE)
      for n, text in enumerate(SUS_ITEMS, start=1)),
    Column("items", "sus_score", "the SUS score: odd items (answer - 1), even items "
           "(5 - answer), summed, times 2.5", unit="points",
           allowed="0 to 100; empty: not a SUS response", precision=LOSSLESS),
    *(Column("items", f"tlx_{key}", f"NASA-TLX rating of {TLX_INFO[key].label}: "
             f"{TLX_INFO[key].description} ({TLX_INFO[key].low} to {TLX_INFO[key].high})",
             unit="points", allowed=_TLX_RATING_ALLOWED, precision=_WHOLE)
      for key in TLX_SUBSCALES),
    *(Column("items", f"tlx_tally_{key}", f"NASA-TLX weight of {TLX_INFO[key].label}: how "
             "many of the 15 pairwise comparisons picked it", unit="count",
             allowed="0 to 5 (the six sum to 15); empty: no weights given",
             precision=_WHOLE)
      for key in TLX_SUBSCALES),
    Column("items", "tlx_raw", "raw NASA-TLX: the mean of the six ratings", unit="points",
           allowed="0 to 100; empty: not a NASA-TLX response", precision=LOSSLESS),
    Column("items", "tlx_weighted", "weighted NASA-TLX: sum(rating x tally) / 15",
           unit="points", allowed="0 to 100; empty: no weights given",
           precision=LOSSLESS),
    Column("items", "tlx_pair_seed", "the seed the participant's order and sides of the "
           "15 pairs were drawn from (server/study/tlx_order.py)",
           allowed="0 to 2147483647; empty: order not stored", precision=_WHOLE),
    *(column
      for first, second in TLX_PAIRS
      for column in (
          Column("items", pair_column(first, second),
                 f"NASA-TLX pairwise comparison {TLX_INFO[first].label} vs "
                 f"{TLX_INFO[second].label}: the subscale picked as contributing more to "
                 "the workload", allowed=f"{first}, {second}; empty: not answered"),
          Column("items", f"{pair_column(first, second)}_position",
                 f"where the pair {first}/{second} came in the order the 15 pairs were "
                 "shown", allowed="1 to 15; empty: order not stored", precision=_WHOLE),
          Column("items", f"{pair_column(first, second)}_first",
                 f"the subscale of the pair {first}/{second} shown first (left)",
                 allowed=f"{first}, {second}; empty: side not stored"),
      )),
)

_AUDIT: tuple[Column, ...] = (
    Column("audit", "study", "the study's name", allowed=_TEXT),
    Column("audit", "id", "the entry's number; entries are appended in this order and "
           "never changed", allowed=">= 1", precision=_WHOLE),
    Column("audit", "at", "when the change was made", unit="UTC", allowed=_TIMESTAMP),
    Column("audit", "account", "who made it: the signed-in account, admin for the admin "
           "token", allowed=_TEXT),
    Column("audit", "action", "what was done (e.g. trial start, stop, abort, redo, "
           "correct, pins, notes, order, questionnaire, participant, consent)",
           allowed=_TEXT),
    Column("audit", "target", "what it was done to, e.g. trial 12, participant P01",
           allowed=_TEXT),
    Column("audit", "before", "the changed values before the change, as JSON",
           allowed="a JSON object; empty: nothing before (the change created it)"),
    Column("audit", "after", "the changed values after the change, as JSON",
           allowed="a JSON object; empty: nothing after (the change removed it)"),
)

_CODEBOOK: tuple[Column, ...] = (
    Column("codebook", "file", "the export the column is in (format= of the export "
           "request; the file is <study>-<file>.csv)", allowed=_join(FILES)),
    Column("codebook", "column", "the column's header as exported", allowed=_TEXT),
    Column("codebook", "meaning", "what the column holds", allowed=_TEXT),
    Column("codebook", "unit", "the unit of its values", allowed="s, pins, points, count, "
           "UTC; empty: none"),
    Column("codebook", "allowed_values", "the values it may hold", allowed=_TEXT),
    Column("codebook", "precision", "how its numbers are written: lossless (the shortest "
           "text that reads back as the same number), a fixed number of decimals "
           "(rounded), or whole numbers", allowed=f"{LOSSLESS}, N decimals, whole number; "
           "empty: not a number"),
)


def _with_precision(column: Column) -> Column:
    if column.precision or column.decimals is None:
        return column
    return replace(column, precision=f"{column.decimals} decimals")


CODEBOOK: tuple[Column, ...] = tuple(
    _with_precision(c) for c in (*_LONG, *_WIDE, *_ITEMS, *_AUDIT, *_CODEBOOK))


def _check(table: Sequence[Column]) -> None:
    seen: set[tuple[str, str]] = set()
    for column in table:
        if column.file not in FILES:
            raise ValueError(f"codebook: {column.name!r} is in an unknown file "
                             f"{column.file!r}")
        if (column.file, column.name) in seen:
            raise ValueError(f"codebook: {column.file} {column.name!r} appears twice")
        if not column.meaning:
            raise ValueError(f"codebook: {column.file} {column.name!r} has no meaning")
        seen.add((column.file, column.name))


_check(CODEBOOK)


def names(file: str, part: str | None = None) -> tuple[str, ...]:
    """The column names (``{interface}`` unexpanded) of a file, in order; of one part
    of it if given."""
    if file not in FILES:
        raise ValueError(f"unknown export {file!r} (one of {', '.join(FILES)})")
    found = tuple(c.name for c in CODEBOOK
                  if c.file == file and (part is None or c.part == part))
    if not found:
        raise ValueError(f"the codebook has no {part!r} columns in {file!r}")
    return found


def lookup(file: str, name: str) -> Column:
    """The codebook's entry of a column (its name as in the table, ``{interface}``
    unexpanded)."""
    for column in CODEBOOK:
        if column.file == file and column.name == name:
            return column
    raise KeyError(f"{file} column {name!r} is not in the codebook")


def entries(interfaces: Sequence[str], courses: Sequence[str]) -> list[Column]:
    """The codebook of one study: ``{interface}`` columns once per interface, and the
    allowed interfaces and courses named."""
    out: list[Column] = []
    for column in CODEBOOK:
        allowed = (column.allowed.replace("{interfaces}", _join(interfaces))
                   .replace("{courses}", _join(courses)))
        if "{interface}" in column.name:
            out.extend(replace(column, name=column.name.format(interface=interface),
                               allowed=allowed)
                       for interface in interfaces)
        else:
            out.append(replace(column, allowed=allowed))
    return out
