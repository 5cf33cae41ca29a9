"""Counterbalancing of conditions across participants: balanced Latin squares (Williams
designs), the order of interfaces and courses for a participant, and the participant's
planned sequence of trials.

Participants are numbered from 1 (P01 is participant 1). Conditions are indices
``0..n-1`` in the square and names elsewhere.

Trial schemes of :func:`plan_trials`:

- ``"blocked"``: one block per interface, in the participant's interface order; each
  block runs every course in the participant's course order (the same order in every
  block). Two interfaces, three courses, P01: A1 A2 A3 B1 B2 B3.
- ``"abba"``: course by course in the participant's course order; each course is run
  with every interface, the interface order reversing from one course to the next
  (A B | B A | A B ...; with three interfaces A B C | C B A | ...). Two courses give the
  classic A B B A session.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "SCHEMES",
    "PlannedTrial",
    "balanced_latin_square",
    "interface_order",
    "course_order",
    "plan_trials",
]

SCHEMES: tuple[str, ...] = ("blocked", "abba")


@dataclass(frozen=True)
class PlannedTrial:
    """One planned trial; ``order_index`` is its 0-based position in the session."""

    order_index: int
    interface: str
    course: str

    @property
    def trial_number(self) -> int:
        """The 1-based trial number used in exports (``order_index + 1``)."""
        return self.order_index + 1


def balanced_latin_square(n: int) -> list[list[int]]:
    """Orders of ``n`` conditions balanced for first-order carryover (Williams, 1949).

    Even ``n``: ``n`` rows in which each condition immediately precedes every other
    exactly once. Odd ``n`` (> 1): ``2n`` rows, the square followed by its rows
    reversed, so each ordered adjacent pair appears exactly twice. Each row is a
    permutation of ``0..n-1``, and so is each column of each n-row half. ``n = 1``
    gives ``[[0]]``.
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"balanced_latin_square: n must be a positive integer, got {n!r}")
    n = int(n)
    # First row 0, 1, n-1, 2, n-2, ...: its successive differences are all distinct
    # modulo n (even n), which is what balances the adjacent pairs.
    first: list[int] = [0]
    low, high = 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    square = [[(c + shift) % n for c in first] for shift in range(n)]
    if n % 2 == 1 and n > 1:
        square += [list(reversed(row)) for row in square]
    return square


def _check_participant(participant_number: int) -> int:
    if (
        isinstance(participant_number, bool)
        or not isinstance(participant_number, numbers.Integral)
        or participant_number < 1
    ):
        raise ValueError(
            f"participant number must be an integer >= 1, got {participant_number!r}"
        )
    return int(participant_number)


def _check_conditions(conditions: Sequence[str], what: str) -> list[str]:
    if isinstance(conditions, str):
        raise ValueError(f"{what} must be a sequence of names, not a string")
    names = list(conditions)
    if not names:
        raise ValueError(f"{what}: at least one is needed")
    seen: set[str] = set()
    for name in names:
        if not isinstance(name, str) or not name:
            raise ValueError(f"{what}: {name!r} is not a non-empty name")
        if name in seen:
            raise ValueError(f"{what}: {name!r} appears twice")
        seen.add(name)
    return names


def _square_row(participant_number: int, names: list[str]) -> list[str]:
    square = balanced_latin_square(len(names))
    row = square[(participant_number - 1) % len(square)]
    return [names[i] for i in row]


def interface_order(participant_number: int, interfaces: Sequence[str]) -> list[str]:
    """The order of interfaces for a participant: with two interfaces A B for odd
    participant numbers and B A for even ones; with more, row
    ``(participant_number - 1) mod rows`` of the balanced Latin square."""
    number = _check_participant(participant_number)
    names = _check_conditions(interfaces, "interfaces")
    # For two interfaces the square is [[0, 1], [1, 0]], so this is the AB/BA parity rule.
    return _square_row(number, names)


def course_order(participant_number: int, courses: Sequence[str]) -> list[str]:
    """The order of courses for a participant: row ``(participant_number - 1) mod rows``
    of the balanced Latin square of the courses."""
    number = _check_participant(participant_number)
    names = _check_conditions(courses, "courses")
    return _square_row(number, names)


def plan_trials(
    participant_number: int,
    interfaces: Sequence[str],
    courses: Sequence[str],
    scheme: str = "blocked",
) -> list[PlannedTrial]:
    """The participant's trials in session order under ``scheme`` (see module doc)."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r} (expected one of {', '.join(SCHEMES)})")
    iface_seq = interface_order(participant_number, interfaces)
    course_seq = course_order(participant_number, courses)
    pairs: list[tuple[str, str]] = []
    if scheme == "blocked":
        pairs = [(i, c) for i in iface_seq for c in course_seq]
    else:
        for k, course in enumerate(course_seq):
            seq = iface_seq if k % 2 == 0 else list(reversed(iface_seq))
            pairs.extend((i, course) for i in seq)
    return [PlannedTrial(order_index=k, interface=i, course=c) for k, (i, c) in enumerate(pairs)]
