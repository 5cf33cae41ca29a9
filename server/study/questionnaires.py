"""Questionnaire items and scoring for the usability study: the System Usability Scale
(SUS) and the NASA Task Load Index (NASA-TLX), raw and weighted.

Pure functions without I/O. Every invalid answer raises :class:`QuestionnaireError`
whose ``field`` names the offending answer in a JSON-friendly way:

- SUS: ``"item_4"`` (items numbered 1..10 as printed on the form);
- TLX ratings: ``"ratings.mental"``; tallies: ``"tallies.effort"``;
- TLX pairwise choices: ``"choices.mental/physical"``.

TLX pairwise comparisons are keyed by the string ``"<first>/<second>"`` with the two
subscales in the order of :data:`TLX_SUBSCALES` (see :data:`TLX_PAIR_KEYS`); the value
of a choice is the key of the subscale picked as contributing more to the workload.

Accepted numbers: Python or numpy integers, and floats with an integral value
(``3.0``, as a JSON client may send); never booleans, strings or fractional values.
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

__all__ = [
    "QuestionnaireError",
    "SUS_ITEMS",
    "SUS_MIN",
    "SUS_MAX",
    "score_sus",
    "TlxSubscale",
    "TLX_SUBSCALES",
    "TLX_INFO",
    "TLX_LABELS",
    "TLX_DESCRIPTIONS",
    "TLX_PAIRS",
    "TLX_PAIR_KEYS",
    "TLX_PAIR_SEPARATOR",
    "TLX_RATING_MIN",
    "TLX_RATING_MAX",
    "TLX_RATING_STEP",
    "pair_key",
    "parse_pair_key",
    "tally_from_choices",
    "TlxScore",
    "score_tlx",
    "form_spec",
]


class QuestionnaireError(ValueError):
    """An answer is missing, extra or outside its range; ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field
        self.message = message


# --- System Usability Scale (Brooke, 1996) -------------------------------------------

SUS_ITEMS: tuple[str, ...] = (
    "I think that I would like to use this system frequently.",
    "I found the system unnecessarily complex.",
    "I thought the system was easy to use.",
    "I think that I would need the support of a technical person to be able to use "
    "this system.",
    "I found the various functions in this system were well integrated.",
    "I thought there was too much inconsistency in this system.",
    "I would imagine that most people would learn to use this system very quickly.",
    "I found the system very cumbersome to use.",
    "I felt very confident using the system.",
    "I needed to learn a lot of things before I could get going with this system.",
)
SUS_MIN = 1  # "Strongly disagree"
SUS_MAX = 5  # "Strongly agree"


def _as_int(value: object) -> int | None:
    """The integer ``value`` stands for, or None if it is not an integral number."""
    if isinstance(value, bool):
        return None
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        f = float(value)
        if math.isfinite(f) and f.is_integer():
            return int(f)
    return None


def score_sus(answers: Sequence[int]) -> float:
    """SUS score 0..100 from the 10 answers (1..5) in item order.

    Odd items (1, 3, ...) contribute ``answer - 1``, even items ``5 - answer``; the sum
    times 2.5 is the score. All 10 answers are required.
    """
    if isinstance(answers, str | bytes | Mapping) or not isinstance(answers, Sequence):
        raise QuestionnaireError("answers", "SUS answers must be a list of 10 integers")
    n_items = len(SUS_ITEMS)
    if len(answers) > n_items:
        raise QuestionnaireError(
            f"item_{n_items + 1}",
            f"SUS item {n_items + 1}: unexpected answer (SUS has {n_items} items, "
            f"{len(answers)} answers given)",
        )
    total = 0
    for index in range(n_items):
        number = index + 1
        field = f"item_{number}"
        if index >= len(answers) or answers[index] is None:
            raise QuestionnaireError(field, f"SUS item {number}: answer missing")
        raw = answers[index]
        answer = _as_int(raw)
        if answer is None:
            raise QuestionnaireError(
                field, f"SUS item {number}: answer {raw!r} is not an integer"
            )
        if not SUS_MIN <= answer <= SUS_MAX:
            raise QuestionnaireError(
                field, f"SUS item {number}: answer {answer} is outside {SUS_MIN}..{SUS_MAX}"
            )
        # Items are numbered from 1: odd items are positively worded.
        total += (answer - 1) if number % 2 == 1 else (5 - answer)
    return total * 2.5


# --- NASA Task Load Index (Hart & Staveland, 1988) -----------------------------------


@dataclass(frozen=True)
class TlxSubscale:
    """One TLX subscale as shown on the form: label, question, scale end labels."""

    key: str
    label: str
    description: str
    low: str
    high: str


TLX_SUBSCALES: tuple[str, ...] = (
    "mental",
    "physical",
    "temporal",
    "performance",
    "effort",
    "frustration",
)

TLX_INFO: dict[str, TlxSubscale] = {
    s.key: s
    for s in (
        TlxSubscale("mental", "Mental Demand", "How mentally demanding was the task?",
                    "Very Low", "Very High"),
        TlxSubscale("physical", "Physical Demand", "How physically demanding was the task?",
                    "Very Low", "Very High"),
        TlxSubscale("temporal", "Temporal Demand",
                    "How hurried or rushed was the pace of the task?",
                    "Very Low", "Very High"),
        # Performance runs from good to bad so that, like the others, high means more load.
        TlxSubscale("performance", "Performance",
                    "How successful were you in accomplishing what you were asked to do?",
                    "Perfect", "Failure"),
        TlxSubscale("effort", "Effort",
                    "How hard did you have to work to accomplish your level of performance?",
                    "Very Low", "Very High"),
        TlxSubscale("frustration", "Frustration",
                    "How insecure, discouraged, irritated, stressed, and annoyed were you?",
                    "Very Low", "Very High"),
    )
}
TLX_LABELS: dict[str, str] = {k: TLX_INFO[k].label for k in TLX_SUBSCALES}
TLX_DESCRIPTIONS: dict[str, str] = {k: TLX_INFO[k].description for k in TLX_SUBSCALES}

TLX_RATING_MIN = 0
TLX_RATING_MAX = 100
TLX_RATING_STEP = 5

TLX_PAIRS: tuple[tuple[str, str], ...] = tuple(itertools.combinations(TLX_SUBSCALES, 2))
TLX_PAIR_SEPARATOR = "/"


def pair_key(first: str, second: str) -> str:
    """The canonical JSON key of a pairwise comparison, e.g. ``"mental/physical"``.

    The two subscales may be given in either order; the key lists them in the order of
    :data:`TLX_SUBSCALES`.
    """
    for s in (first, second):
        if s not in TLX_INFO:
            raise QuestionnaireError("choices", f"TLX: unknown subscale {s!r}")
    if first == second:
        raise QuestionnaireError("choices", f"TLX: {first!r} cannot be compared with itself")
    i, j = TLX_SUBSCALES.index(first), TLX_SUBSCALES.index(second)
    a, b = (first, second) if i < j else (second, first)
    return f"{a}{TLX_PAIR_SEPARATOR}{b}"


TLX_PAIR_KEYS: tuple[str, ...] = tuple(pair_key(a, b) for a, b in TLX_PAIRS)


def parse_pair_key(key: object) -> tuple[str, str]:
    """The ordered pair (as in :data:`TLX_PAIRS`) for a key ``"a/b"`` or a tuple ``(a, b)``,
    in either order."""
    if isinstance(key, str):
        parts = key.split(TLX_PAIR_SEPARATOR)
    elif isinstance(key, tuple | list):
        parts = list(key)
    else:
        raise QuestionnaireError("choices", f"TLX: {key!r} is not a pair of subscales")
    if len(parts) != 2 or not all(isinstance(p, str) for p in parts):
        raise QuestionnaireError(
            f"choices.{key}", f"TLX: {key!r} is not a pair like 'mental/physical'"
        )
    a, b = (p.strip() for p in parts)
    try:
        canonical = pair_key(a, b)
    except QuestionnaireError as exc:
        raise QuestionnaireError(f"choices.{key}", f"TLX choice {key!r}: {exc.message}") from None
    first, second = canonical.split(TLX_PAIR_SEPARATOR)
    return first, second


def tally_from_choices(choices: Mapping[object, str]) -> dict[str, int]:
    """Weights (tallies 0..5, summing to 15) from the 15 pairwise picks.

    ``choices`` maps each pair (key ``"mental/physical"``, either order, or a tuple) to
    the subscale picked. Every one of the 15 pairs must be answered exactly once.
    """
    if not isinstance(choices, Mapping):
        raise QuestionnaireError("choices", "TLX choices must be an object keyed by pair")
    picked: dict[str, str] = {}
    for key, pick in choices.items():
        first, second = parse_pair_key(key)
        canonical = pair_key(first, second)
        field = f"choices.{canonical}"
        if canonical in picked:
            raise QuestionnaireError(field, f"TLX choice {canonical}: answered twice")
        if not isinstance(pick, str) or pick.strip() not in (first, second):
            raise QuestionnaireError(
                field, f"TLX choice {canonical}: {pick!r} is neither {first!r} nor {second!r}"
            )
        picked[canonical] = pick.strip()
    for canonical in TLX_PAIR_KEYS:
        if canonical not in picked:
            raise QuestionnaireError(
                f"choices.{canonical}", f"TLX choice {canonical}: missing"
            )
    tallies = dict.fromkeys(TLX_SUBSCALES, 0)
    for pick in picked.values():
        tallies[pick] += 1
    return tallies


@dataclass(frozen=True)
class TlxScore:
    """Raw TLX (mean of the six ratings) and, with tallies, the weighted TLX."""

    raw: float
    weighted: float | None
    ratings: dict[str, int]
    tallies: dict[str, int] | None


def _validate_subscale_mapping(values: object, name: str) -> Mapping[str, object]:
    if not isinstance(values, Mapping):
        raise QuestionnaireError(name, f"TLX {name} must be an object keyed by subscale")
    for key in values:
        if key not in TLX_INFO:
            raise QuestionnaireError(
                f"{name}.{key}",
                f"TLX {name}: unknown subscale {key!r} (expected one of "
                f"{', '.join(TLX_SUBSCALES)})",
            )
    missing = [key for key in TLX_SUBSCALES if key not in values or values[key] is None]
    if missing:
        # Every gap at once, by name: an untouched slider is not an answer, and a
        # participant told one at a time would go back and forth.
        named = ", ".join(f"{key} ({TLX_INFO[key].label})" for key in missing)
        raise QuestionnaireError(f"{name}.{missing[0]}", f"TLX {name} {named}: missing")
    return values


def _validate_ratings(ratings: Mapping[str, object]) -> dict[str, int]:
    _validate_subscale_mapping(ratings, "ratings")
    out: dict[str, int] = {}
    for key in TLX_SUBSCALES:
        field = f"ratings.{key}"
        raw = ratings[key]
        value = _as_int(raw)
        if value is None:
            raise QuestionnaireError(field, f"TLX rating {key}: {raw!r} is not an integer")
        if not TLX_RATING_MIN <= value <= TLX_RATING_MAX:
            raise QuestionnaireError(
                field,
                f"TLX rating {key}: {value} is outside {TLX_RATING_MIN}..{TLX_RATING_MAX}",
            )
        if value % TLX_RATING_STEP:
            raise QuestionnaireError(
                field, f"TLX rating {key}: {value} is not a multiple of {TLX_RATING_STEP}"
            )
        out[key] = value
    return out


def _validate_tallies(tallies: Mapping[str, object]) -> dict[str, int]:
    _validate_subscale_mapping(tallies, "tallies")
    n_pairs = len(TLX_PAIRS)
    max_tally = len(TLX_SUBSCALES) - 1
    out: dict[str, int] = {}
    for key in TLX_SUBSCALES:
        field = f"tallies.{key}"
        raw = tallies[key]
        value = _as_int(raw)
        if value is None:
            raise QuestionnaireError(field, f"TLX tally {key}: {raw!r} is not an integer")
        if not 0 <= value <= max_tally:
            raise QuestionnaireError(
                field, f"TLX tally {key}: {value} is outside 0..{max_tally}"
            )
        out[key] = value
    total = sum(out.values())
    if total != n_pairs:
        raise QuestionnaireError(
            "tallies", f"TLX tallies: they sum to {total}, expected {n_pairs}"
        )
    return out


def score_tlx(
    ratings: Mapping[str, int], tallies: Mapping[str, int] | None = None
) -> TlxScore:
    """Raw TLX = mean of the six ratings (0..100, steps of 5); with ``tallies`` (each
    0..5, summing to 15) also the weighted TLX = sum(rating x tally) / 15."""
    checked_ratings = _validate_ratings(ratings)
    raw = sum(checked_ratings.values()) / len(TLX_SUBSCALES)
    if tallies is None:
        return TlxScore(raw=raw, weighted=None, ratings=checked_ratings, tallies=None)
    checked_tallies = _validate_tallies(tallies)
    weighted = (
        sum(checked_ratings[k] * checked_tallies[k] for k in TLX_SUBSCALES) / len(TLX_PAIRS)
    )
    return TlxScore(
        raw=raw, weighted=weighted, ratings=checked_ratings, tallies=checked_tallies
    )


# --- The forms as the console draws them ---------------------------------------------


def form_spec(pair_order: Sequence[tuple[str, str]] | None = None) -> dict:
    """What a page needs to draw the SUS and NASA-TLX forms: the item texts, the
    subscales with their questions and scale ends, and the 15 pairwise comparisons keyed
    as :func:`tally_from_choices` expects them, in `pair_order` ((left, right) as shown,
    see server/study/tlx_order.py) or else in the canonical order. TLX ratings have no
    default: a page shows each slider unset until it is moved."""
    order = list(pair_order) if pair_order is not None else list(TLX_PAIRS)
    return {
        "sus": {"items": list(SUS_ITEMS), "min": SUS_MIN, "max": SUS_MAX,
                "anchors": {"min": "Strongly disagree", "max": "Strongly agree"}},
        "tlx": {"subscales": [{"key": key, "label": TLX_INFO[key].label,
                               "description": TLX_INFO[key].description,
                               "low": TLX_INFO[key].low, "high": TLX_INFO[key].high}
                              for key in TLX_SUBSCALES],
                "min": TLX_RATING_MIN, "max": TLX_RATING_MAX, "step": TLX_RATING_STEP,
                "default": None,
                "pairs": [{"position": index + 1, "key": pair_key(left, right),
                           "first": left, "second": right}
                          for index, (left, right) in enumerate(order)]},
    }
