"""NASA-TLX's pairwise comparisons in a participant's order (server/study/tlx_order.py):
all 15 pairs once each, shuffled and with random sides by the seed, the same for a
seed and different between seeds; and the form spec that carries the order."""

from __future__ import annotations

from collections import Counter

import pytest

from server.study.questionnaires import (
    TLX_PAIR_KEYS,
    TLX_PAIRS,
    QuestionnaireError,
    form_spec,
    pair_key,
)
from server.study.tlx_order import SEED_LIMIT, check_pair_order, new_seed, pair_order

SEEDS = range(200)


def test_every_pair_once_for_every_seed():
    for seed in SEEDS:
        order = pair_order(seed)
        assert len(order) == 15
        assert sorted(pair_key(left, right) for left, right in order) == sorted(TLX_PAIR_KEYS)
        assert all(left != right for left, right in order)


def test_same_seed_same_order():
    for seed in (0, 1, 7, 123456789, SEED_LIMIT - 1):
        assert pair_order(seed) == pair_order(seed)


def test_orders_differ_between_seeds():
    orders = {tuple(pair_order(seed)) for seed in SEEDS}
    assert len(orders) == len(SEEDS)
    # Not just the sides: the sequence of pairs itself changes.
    sequences = {tuple(pair_key(*p) for p in pair_order(seed)) for seed in SEEDS}
    assert len(sequences) == len(SEEDS)


def test_sides_are_random():
    canonical = set(TLX_PAIRS)
    swapped = [sum((left, right) not in canonical for left, right in pair_order(seed))
               for seed in SEEDS]
    # 15 coin tosses per order: about half swapped, never always the canonical side.
    mean = sum(swapped) / len(swapped)
    assert 6.0 < mean < 9.0
    assert min(swapped) < 15 and max(swapped) > 0
    # Each subscale appears on the left of some pair and on the right of another.
    left = Counter(p[0] for seed in SEEDS for p in pair_order(seed))
    right = Counter(p[1] for seed in SEEDS for p in pair_order(seed))
    assert set(left) == set(right) == {s for pair in TLX_PAIRS for s in pair}


def test_positions_are_random():
    # Over many seeds, the canonical first pair lands in many positions.
    first = pair_key(*TLX_PAIRS[0])
    positions = {[pair_key(*p) for p in pair_order(seed)].index(first) for seed in SEEDS}
    assert len(positions) >= 12


def test_seeds_are_drawn_in_range():
    seeds = {new_seed() for _ in range(50)}
    assert all(0 <= s < SEED_LIMIT for s in seeds)
    assert len(seeds) > 45


def test_seed_must_be_an_integer():
    for bad in ("1", 1.5, True, None):
        with pytest.raises(TypeError):
            pair_order(bad)  # type: ignore[arg-type]


def test_stored_orders_are_checked():
    order = pair_order(5)
    assert check_pair_order([list(p) for p in order]) == order
    with pytest.raises(QuestionnaireError):
        check_pair_order([list(p) for p in order[:-1]])
    with pytest.raises(QuestionnaireError):
        check_pair_order([*order[:-1], order[0]])
    with pytest.raises(QuestionnaireError):
        check_pair_order([["mental", "mental"], *order[1:]])


def test_form_spec_shows_the_order_given_and_no_default_rating():
    order = pair_order(42)
    spec = form_spec(order)
    pairs = spec["tlx"]["pairs"]
    assert [(p["first"], p["second"]) for p in pairs] == order
    assert [p["position"] for p in pairs] == list(range(1, 16))
    assert [p["key"] for p in pairs] == [pair_key(*p) for p in order]
    assert spec["tlx"]["default"] is None
    assert [(p["first"], p["second"]) for p in form_spec()["tlx"]["pairs"]] == list(TLX_PAIRS)
