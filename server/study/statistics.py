"""Analysis of a within-subject interface comparison: per-course tables and means, the
paired comparison of the study's first interface (A) with its second (B), and
questionnaire summaries. Pure functions on plain values; the report is a JSON-ready
dict (no NaN or infinity: undefined statistics are None).

Sign convention: differences are A - B, so a positive mean difference (or a positive
t, d_z or rank-biserial r) means A took longer than B.

Descriptive values (means, ``mean_difference_s``, ``reduction``, ``share_faster``) are
given from one pair on; inferential ones (t-test, CI, Wilcoxon, effect sizes) need at
least two pairs and are None otherwise, with a ``note`` saying why.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "INSTRUMENTS",
    "TrialResult",
    "QuestionnaireResult",
    "penalty_total",
    "participant_sort_key",
    "study_report",
]

INSTRUMENTS: tuple[str, ...] = ("sus", "tlx_raw", "tlx_weighted")


@dataclass(frozen=True)
class TrialResult:
    """The counted trial of one participant with one interface on one course."""

    participant: str
    interface: str
    course: str
    travel_time_s: float
    pins: int
    total_time_s: float


@dataclass(frozen=True)
class QuestionnaireResult:
    """One questionnaire score of one participant for one interface."""

    participant: str
    interface: str
    instrument: str  # one of INSTRUMENTS
    score: float


def penalty_total(travel_time_s: float, pins: int, penalty_per_pin_s: float) -> float:
    """Score of a trial: travel time plus the penalty for each touched pin (seconds)."""
    for name, value in (("travel_time_s", travel_time_s), ("penalty_per_pin_s",
                                                            penalty_per_pin_s)):
        if not _is_finite_nonnegative(value):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    if not _is_count(pins):
        raise ValueError(f"pins must be an integer >= 0, got {pins!r}")
    return float(travel_time_s) + float(penalty_per_pin_s) * int(pins)


def participant_sort_key(code: str) -> tuple[Any, ...]:
    """Natural order of participant codes: P2 before P10; the plain code breaks ties."""
    parts = re.split(r"(\d+)", code)
    return (
        tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in parts if p),
        code,
    )


# --- helpers -------------------------------------------------------------------------


def _is_finite_nonnegative(value: object) -> bool:
    return (
        not isinstance(value, bool)
        and isinstance(value, numbers.Real)
        and math.isfinite(float(value))
        and float(value) >= 0
    )


def _is_count(value: object) -> bool:
    return not isinstance(value, bool) and isinstance(value, numbers.Integral) and int(value) >= 0


def _num(value: Any) -> float | None:
    """A plain float for JSON, or None for anything undefined (NaN, inf, None)."""
    if value is None:
        return None
    f = float(value)
    return f if math.isfinite(f) else None


def _mean(values: Sequence[float] | np.ndarray) -> float | None:
    return _num(np.mean(values)) if len(values) else None


def _sd(values: Sequence[float]) -> float | None:
    return _num(np.std(values, ddof=1)) if len(values) >= 2 else None


def _median(values: Sequence[float]) -> float | None:
    return _num(np.median(values)) if len(values) else None


def _check_names(names: Sequence[str], what: str) -> list[str]:
    if isinstance(names, str):
        raise ValueError(f"{what} must be a sequence of names, not a string")
    out = list(names)
    if len(set(out)) != len(out):
        raise ValueError(f"{what}: duplicate names in {out!r}")
    for name in out:
        if not isinstance(name, str) or not name:
            raise ValueError(f"{what}: {name!r} is not a non-empty name")
    return out


def _signed_ranks(diff: np.ndarray) -> tuple[float, float]:
    """R+ and R-: sums of the ranks of |d| (ties averaged) over the positive and the
    negative differences, zero differences dropped first."""
    nonzero = diff[diff != 0]
    if nonzero.size == 0:
        return 0.0, 0.0
    from scipy import stats  # here, not at import: scipy.stats takes seconds to load

    ranks = stats.rankdata(np.abs(nonzero))
    return float(ranks[nonzero > 0].sum()), float(ranks[nonzero < 0].sum())


def _paired_tests(a: np.ndarray, b: np.ndarray) -> dict[str, Any]:
    """Paired t-test with CI, Wilcoxon signed-rank, d_z and rank-biserial r of a - b."""
    n = int(a.size)
    diff = a - b
    out: dict[str, Any] = {
        "ci95": None,
        "paired_t": {"t": None, "p": None, "df": None},
        "wilcoxon": {"statistic": None, "p": None},
        "cohen_dz": None,
        "rank_biserial": None,
        "note": None,
    }
    if n < 2:
        out["note"] = f"{n} pair(s): at least 2 are needed for tests and effect sizes"
        return out
    # Imported here, not with the module: scipy.stats takes seconds to load, and every
    # server start (the study store imports this module) would pay for it.
    from scipy import stats

    notes: list[str] = []
    # Equal differences make sd 0: t would be infinite or undefined, so report none.
    if np.all(diff == diff[0]):
        notes.append("all differences are equal: t-test and d_z are undefined")
    else:
        res = stats.ttest_rel(a, b)
        ci = res.confidence_interval(0.95)
        low, high = _num(ci.low), _num(ci.high)
        out["ci95"] = [low, high] if low is not None and high is not None else None
        out["paired_t"] = {"t": _num(res.statistic), "p": _num(res.pvalue),
                           "df": int(res.df)}
        sd = float(np.std(diff, ddof=1))
        out["cohen_dz"] = _num(float(np.mean(diff)) / sd) if sd > 0 else None
    if np.all(diff == 0):
        notes.append("all differences are zero: Wilcoxon test and rank-biserial r "
                     "are undefined")
    else:
        w = stats.wilcoxon(a, b)
        out["wilcoxon"] = {"statistic": _num(w.statistic), "p": _num(w.pvalue)}
        r_plus, r_minus = _signed_ranks(diff)
        out["rank_biserial"] = _num((r_plus - r_minus) / (r_plus + r_minus))
    out["note"] = "; ".join(notes) if notes else None
    return out


def _share_faster(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> tuple[
        dict[str, float | None], dict[str, int]]:
    n = int(a.size)
    counts = {name_a: int(np.sum(a < b)), name_b: int(np.sum(b < a))}
    shares = {k: (v / n if n else None) for k, v in counts.items()}
    return shares, counts


# --- report --------------------------------------------------------------------------


def _validate_trials(
    trials: Sequence[TrialResult], interfaces: list[str], courses: list[str]
) -> dict[tuple[str, str, str], TrialResult]:
    by_key: dict[tuple[str, str, str], TrialResult] = {}
    for t in trials:
        where = f"trial ({t.participant!r}, {t.interface!r}, {t.course!r})"
        if not isinstance(t.participant, str) or not t.participant:
            raise ValueError(f"{where}: participant code must be a non-empty string")
        if t.interface not in interfaces:
            raise ValueError(f"{where}: interface is not one of {interfaces!r}")
        if t.course not in courses:
            raise ValueError(f"{where}: course is not one of {courses!r}")
        for name in ("travel_time_s", "total_time_s"):
            if not _is_finite_nonnegative(getattr(t, name)):
                raise ValueError(f"{where}: {name} must be a finite number >= 0")
        if not _is_count(t.pins):
            raise ValueError(f"{where}: pins must be an integer >= 0")
        key = (t.participant, t.interface, t.course)
        if key in by_key:
            raise ValueError(f"{where}: more than one counted trial")
        by_key[key] = t
    return by_key


def _course_report(
    course: str,
    interfaces: list[str],
    by_key: dict[tuple[str, str, str], TrialResult],
    participants: list[str],
) -> dict[str, Any]:
    rows = []
    for p in participants:
        cells: dict[str, dict[str, Any]] = {}
        present = False
        for iface in interfaces:
            t = by_key.get((p, iface, course))
            present = present or t is not None
            cells[iface] = {
                "travel_time_s": float(t.travel_time_s) if t else None,
                "pins": int(t.pins) if t else None,
                "total_time_s": float(t.total_time_s) if t else None,
            }
        if present:
            rows.append({"participant": p, "interfaces": cells})

    per_iface: dict[str, dict[str, Any]] = {}
    mean_row: dict[str, dict[str, float | None]] = {}
    for iface in interfaces:
        done = [by_key[(p, iface, course)] for p in participants
                if (p, iface, course) in by_key]
        travel = [float(t.travel_time_s) for t in done]
        pins = [float(t.pins) for t in done]
        total = [float(t.total_time_s) for t in done]
        per_iface[iface] = {
            "n": len(done),
            "mean_travel_s": _mean(travel),
            "mean_pins": _mean(pins),
            "mean_total_s": _mean(total),
            "sd_total_s": _sd(total),
            "median_total_s": _median(total),
        }
        mean_row[iface] = {
            "travel_time_s": per_iface[iface]["mean_travel_s"],
            "pins": per_iface[iface]["mean_pins"],
            "total_time_s": per_iface[iface]["mean_total_s"],
        }

    report: dict[str, Any] = {
        "table": {"rows": rows, "mean": mean_row},
        "interfaces": per_iface,
    }
    report.update(_comparison(course, interfaces, by_key, participants))
    return report


def _comparison(
    course: str,
    interfaces: list[str],
    by_key: dict[tuple[str, str, str], TrialResult],
    participants: list[str],
) -> dict[str, Any]:
    if len(interfaces) < 2:
        empty = _paired_tests(np.zeros(0), np.zeros(0))
        empty["note"] = "one interface only: nothing to compare"
        return {"n_pairs": 0, "pairs": [], "paired_mean_total_s": {},
                "mean_difference_s": None, "reduction": None,
                "share_faster": {}, "faster_count": {}, **empty}
    name_a, name_b = interfaces[0], interfaces[1]
    pairs = [p for p in participants
             if (p, name_a, course) in by_key and (p, name_b, course) in by_key]
    a = np.array([float(by_key[(p, name_a, course)].total_time_s) for p in pairs])
    b = np.array([float(by_key[(p, name_b, course)].total_time_s) for p in pairs])
    mean_a, mean_b = _mean(a), _mean(b)
    reduction = None
    if mean_a is not None and mean_b is not None and mean_b > 0:
        reduction = _num(1.0 - mean_a / mean_b)
    shares, counts = _share_faster(a, b, name_a, name_b)
    out: dict[str, Any] = {
        "n_pairs": len(pairs),
        "pairs": pairs,
        "paired_mean_total_s": {name_a: mean_a, name_b: mean_b},
        "mean_difference_s": _mean(a - b),
        "reduction": reduction,
        "share_faster": shares,
        "faster_count": counts,
    }
    out.update(_paired_tests(a, b))
    return out


def _questionnaire_report(
    questionnaires: Sequence[QuestionnaireResult], interfaces: list[str]
) -> dict[str, Any]:
    scores: dict[tuple[str, str, str], float] = {}
    for q in questionnaires:
        where = f"questionnaire ({q.participant!r}, {q.interface!r}, {q.instrument!r})"
        if q.instrument not in INSTRUMENTS:
            raise ValueError(f"{where}: instrument is not one of {INSTRUMENTS!r}")
        if q.interface not in interfaces:
            raise ValueError(f"{where}: interface is not one of {interfaces!r}")
        if not isinstance(q.participant, str) or not q.participant:
            raise ValueError(f"{where}: participant code must be a non-empty string")
        if (isinstance(q.score, bool) or not isinstance(q.score, numbers.Real)
                or not math.isfinite(float(q.score))):
            raise ValueError(f"{where}: score must be a finite number")
        key = (q.instrument, q.interface, q.participant)
        if key in scores:
            raise ValueError(f"{where}: given twice")
        scores[key] = float(q.score)

    out: dict[str, Any] = {}
    for instrument in INSTRUMENTS:
        per_iface: dict[str, dict[str, Any]] = {}
        by_iface: dict[str, dict[str, float]] = {}
        for iface in interfaces:
            values = {p: s for (ins, i, p), s in scores.items()
                      if ins == instrument and i == iface}
            by_iface[iface] = values
            codes = sorted(values, key=participant_sort_key)
            ordered = [values[p] for p in codes]
            per_iface[iface] = {"n": len(ordered), "mean": _mean(ordered),
                                "sd": _sd(ordered), "median": _median(ordered),
                                "scores": {p: values[p] for p in codes}}
        paired: dict[str, Any] = {"n_pairs": 0, "mean_difference": None, "t": None,
                                  "t_p": None, "df": None, "wilcoxon_statistic": None,
                                  "wilcoxon_p": None, "note": None}
        if len(interfaces) >= 2:
            va, vb = by_iface[interfaces[0]], by_iface[interfaces[1]]
            common = sorted(set(va) & set(vb), key=participant_sort_key)
            a = np.array([va[p] for p in common])
            b = np.array([vb[p] for p in common])
            tests = _paired_tests(a, b)
            paired.update({
                "n_pairs": len(common),
                "mean_difference": _mean(a - b),
                "t": tests["paired_t"]["t"],
                "t_p": tests["paired_t"]["p"],
                "df": tests["paired_t"]["df"],
                "wilcoxon_statistic": tests["wilcoxon"]["statistic"],
                "wilcoxon_p": tests["wilcoxon"]["p"],
                "note": tests["note"],
            })
        else:
            paired["note"] = "one interface only: nothing to compare"
        out[instrument] = {"interfaces": per_iface, "paired": paired}
    return out


def study_report(
    interfaces: Sequence[str],
    courses: Sequence[str],
    trials: Sequence[TrialResult],
    questionnaires: Sequence[QuestionnaireResult] = (),
) -> dict[str, Any]:
    """The study's analysis as a JSON-serialisable dict (see module doc for the rules).

    Shape::

        {"interfaces": [...], "course_names": [...],
         "comparison": {"a": A, "b": B} | None,
         "courses": {course: {
             "table": {"rows": [{"participant", "interfaces": {iface: {travel_time_s,
                                  pins, total_time_s}}}],  # natural participant order
                       "mean": {iface: {travel_time_s, pins, total_time_s}}},
             "interfaces": {iface: {n, mean_travel_s, mean_pins, mean_total_s,
                                    sd_total_s, median_total_s}},
             "n_pairs", "pairs", "paired_mean_total_s": {A, B}, "mean_difference_s",
             "ci95": [low, high], "paired_t": {t, p, df}, "wilcoxon": {statistic, p},
             "cohen_dz", "rank_biserial", "reduction", "share_faster": {A, B},
             "faster_count": {A, B}, "note"}},
         "overall": {"n_pairs", "share_faster": {A, B}, "faster_count": {A, B}},
         "questionnaires": {instrument: {"interfaces": {iface: {n, mean, sd, median,
                                                                scores: {participant: score}}},
                            "paired": {n_pairs, mean_difference, t, t_p, df,
                                       wilcoxon_statistic, wilcoxon_p, note}}}}

    ``trials`` are the counted trials only, at most one per (participant, interface,
    course); a trial naming an interface or course outside the study raises ValueError.
    Table means and ``interfaces`` use every trial of that interface; the comparison
    uses only the participants with both A and B on that course.
    """
    iface_names = _check_names(interfaces, "interfaces")
    course_names = _check_names(courses, "courses")
    if not iface_names:
        raise ValueError("interfaces: at least one is needed")
    by_key = _validate_trials(trials, iface_names, course_names)
    participants = sorted({t.participant for t in trials}, key=participant_sort_key)

    course_reports = {c: _course_report(c, iface_names, by_key, participants)
                      for c in course_names}

    overall: dict[str, Any] = {"n_pairs": 0, "share_faster": {}, "faster_count": {}}
    comparison = None
    if len(iface_names) >= 2:
        name_a, name_b = iface_names[0], iface_names[1]
        comparison = {"a": name_a, "b": name_b}
        n_pairs = sum(r["n_pairs"] for r in course_reports.values())
        counts = {name: sum(r["faster_count"][name] for r in course_reports.values())
                  for name in (name_a, name_b)}
        overall = {
            "n_pairs": n_pairs,
            "share_faster": {k: (v / n_pairs if n_pairs else None)
                             for k, v in counts.items()},
            "faster_count": counts,
        }

    return {
        "interfaces": iface_names,
        "course_names": course_names,
        "comparison": comparison,
        "courses": course_reports,
        "overall": overall,
        "questionnaires": _questionnaire_report(questionnaires, iface_names),
    }
