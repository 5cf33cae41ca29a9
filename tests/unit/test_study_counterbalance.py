"""Balanced Latin squares, interface and course orders, trial plans
(server/study/counterbalance.py)."""

from collections import Counter

import pytest

from server.study.counterbalance import (
    SCHEMES,
    PlannedTrial,
    balanced_latin_square,
    course_order,
    interface_order,
    plan_trials,
)


def adjacent_pairs(rows):
    return Counter((row[k], row[k + 1]) for row in rows for k in range(len(row) - 1))


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7, 8])
def test_square_rows_and_columns_are_permutations(n):
    square = balanced_latin_square(n)
    expected_rows = n if n % 2 == 0 else 2 * n
    assert len(square) == expected_rows
    for row in square:
        assert sorted(row) == list(range(n))
    # Each n-row half (the square, and for odd n its mirror) is a Latin square.
    for start in range(0, expected_rows, n):
        half = square[start:start + n]
        for col in range(n):
            assert sorted(r[col] for r in half) == list(range(n))


@pytest.mark.parametrize("n", [2, 4, 6, 8])
def test_even_square_has_every_ordered_adjacent_pair_exactly_once(n):
    pairs = adjacent_pairs(balanced_latin_square(n))
    expected = {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(pairs) == expected
    assert set(pairs.values()) == {1}


@pytest.mark.parametrize("n", [3, 5, 7])
def test_odd_square_with_mirror_has_every_ordered_adjacent_pair_twice(n):
    pairs = adjacent_pairs(balanced_latin_square(n))
    expected = {(a, b) for a in range(n) for b in range(n) if a != b}
    assert set(pairs) == expected
    assert set(pairs.values()) == {2}


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7])
def test_each_condition_is_equally_often_first(n):
    square = balanced_latin_square(n)
    firsts = Counter(row[0] for row in square)
    assert len(firsts) == n
    assert len(set(firsts.values())) == 1


def test_small_squares():
    assert balanced_latin_square(1) == [[0]]
    assert balanced_latin_square(2) == [[0, 1], [1, 0]]
    assert balanced_latin_square(4)[0] == [0, 1, 3, 2]


@pytest.mark.parametrize("n", [0, -1, 2.0, True, "3"])
def test_square_rejects_bad_sizes(n):
    with pytest.raises(ValueError):
        balanced_latin_square(n)


# --- interface and course orders -----------------------------------------------------


@pytest.mark.parametrize("number", range(1, 14))
def test_two_interfaces_alternate_by_parity(number):
    order = interface_order(number, ["watch", "remote"])
    assert order == (["watch", "remote"] if number % 2 == 1 else ["remote", "watch"])


def test_p01_starts_with_the_first_interface():
    assert interface_order(1, ("A", "B")) == ["A", "B"]
    assert interface_order(2, ("A", "B")) == ["B", "A"]


def test_three_interfaces_follow_the_square():
    names = ["A", "B", "C"]
    square = balanced_latin_square(3)
    for number in range(1, 14):
        row = square[(number - 1) % len(square)]
        assert interface_order(number, names) == [names[i] for i in row]


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_course_order_cycles_through_the_square(n):
    courses = [f"c{i}" for i in range(n)]
    square = balanced_latin_square(n)
    seen = []
    for number in range(1, 2 * len(square) + 1):
        order = course_order(number, courses)
        assert order == [courses[i] for i in square[(number - 1) % len(square)]]
        seen.append(tuple(order))
    assert seen[: len(square)] == seen[len(square):]


def test_one_interface_is_just_itself():
    assert interface_order(5, ["watch"]) == ["watch"]


@pytest.mark.parametrize(
    "args",
    [
        (0, ["A", "B"]),
        (-3, ["A", "B"]),
        (1.5, ["A", "B"]),
        (True, ["A", "B"]),
        (1, []),
        (1, ["A", "A"]),
        (1, "AB"),
        (1, ["A", ""]),
    ],
)
def test_orders_reject_bad_input(args):
    with pytest.raises(ValueError):
        interface_order(*args)
    with pytest.raises(ValueError):
        course_order(*args)


# --- trial plans ---------------------------------------------------------------------

IFACES = ["watch", "remote"]
COURSES = ["slalom", "targets", "building"]


def test_blocked_plan_for_p01_and_p02():
    p1 = plan_trials(1, IFACES, COURSES)
    c1 = course_order(1, COURSES)
    assert [(t.interface, t.course) for t in p1] == (
        [("watch", c) for c in c1] + [("remote", c) for c in c1]
    )
    assert [t.order_index for t in p1] == list(range(6))
    assert [t.trial_number for t in p1] == list(range(1, 7))
    p2 = plan_trials(2, IFACES, COURSES, scheme="blocked")
    c2 = course_order(2, COURSES)
    assert [(t.interface, t.course) for t in p2] == (
        [("remote", c) for c in c2] + [("watch", c) for c in c2]
    )


@pytest.mark.parametrize("number", range(1, 13))
def test_blocked_plan_covers_every_condition_once(number):
    plan = plan_trials(number, IFACES, COURSES)
    assert all(isinstance(t, PlannedTrial) for t in plan)
    assert Counter((t.interface, t.course) for t in plan) == Counter(
        (i, c) for i in IFACES for c in COURSES
    )
    # Blocks: the interface changes exactly once, and both blocks use the same order.
    first_block = [t.course for t in plan[:3]]
    second_block = [t.course for t in plan[3:]]
    assert first_block == second_block == course_order(number, COURSES)
    assert len({t.interface for t in plan[:3]}) == 1
    assert [plan[0].interface, plan[3].interface] == interface_order(number, IFACES)


def test_abba_plan_two_courses_is_a_b_b_a():
    plan = plan_trials(1, ["A", "B"], ["x", "y"], scheme="abba")
    courses = course_order(1, ["x", "y"])
    assert [(t.interface, t.course) for t in plan] == [
        ("A", courses[0]), ("B", courses[0]), ("B", courses[1]), ("A", courses[1])
    ]
    plan2 = plan_trials(2, ["A", "B"], ["x", "y"], scheme="abba")
    assert [t.interface for t in plan2] == ["B", "A", "A", "B"]


@pytest.mark.parametrize("number", range(1, 8))
def test_abba_plan_three_interfaces_mirrors_course_by_course(number):
    ifaces = ["A", "B", "C"]
    plan = plan_trials(number, ifaces, COURSES, scheme="abba")
    order = interface_order(number, ifaces)
    courses = course_order(number, COURSES)
    expected = []
    for k, course in enumerate(courses):
        seq = order if k % 2 == 0 else order[::-1]
        expected += [(i, course) for i in seq]
    assert [(t.interface, t.course) for t in plan] == expected
    assert [t.order_index for t in plan] == list(range(9))


def test_schemes_are_documented():
    assert set(SCHEMES) == {"blocked", "abba"}


@pytest.mark.parametrize(
    ("args", "kwargs"),
    [
        ((0, IFACES, COURSES), {}),
        ((1, [], COURSES), {}),
        ((1, IFACES, []), {}),
        ((1, ["A", "A"], COURSES), {}),
        ((1, IFACES, ["x", "x"]), {}),
        ((1, IFACES, COURSES), {"scheme": "random"}),
    ],
)
def test_plan_rejects_bad_input(args, kwargs):
    with pytest.raises(ValueError):
        plan_trials(*args, **kwargs)
