"""SUS and NASA-TLX scoring and validation (server/study/questionnaires.py)."""

import itertools
import json

import numpy as np
import pytest

from server.study.questionnaires import (
    SUS_ITEMS,
    TLX_DESCRIPTIONS,
    TLX_INFO,
    TLX_LABELS,
    TLX_PAIR_KEYS,
    TLX_PAIRS,
    TLX_SUBSCALES,
    QuestionnaireError,
    TlxScore,
    pair_key,
    parse_pair_key,
    score_sus,
    score_tlx,
    tally_from_choices,
)

# --- SUS -----------------------------------------------------------------------------


def test_sus_has_the_ten_standard_items():
    assert len(SUS_ITEMS) == 10
    assert SUS_ITEMS[0].startswith("I think that I would like to use this system")
    assert "cumbersome" in SUS_ITEMS[7]
    assert all(isinstance(s, str) and s.endswith(".") for s in SUS_ITEMS)


@pytest.mark.parametrize(
    ("answers", "expected"),
    [
        ([3] * 10, 50.0),
        ([5, 1] * 5, 100.0),  # best: agree with positive, disagree with negative items
        ([1, 5] * 5, 0.0),  # worst
        ([5] * 10, 50.0),  # agreeing with everything is neutral
        ([1] * 10, 50.0),
        # Worked example: odd items 4,5,4,4,3 -> 3+4+3+3+2 = 15;
        # even items 2,1,2,3,2 -> 3+4+3+2+3 = 15; (15 + 15) x 2.5 = 75.
        ([4, 2, 5, 1, 4, 2, 4, 3, 3, 2], 75.0),
        # Another: odd 5,4,5,5,4 -> 4+3+4+4+3 = 18; even 1,2,1,1,2 -> 4+3+4+4+3 = 18; 90.
        ([5, 1, 4, 2, 5, 1, 5, 1, 4, 2], 90.0),
    ],
)
def test_sus_scores_hand_computed(answers, expected):
    assert score_sus(answers) == expected


def test_sus_score_matches_the_formula_for_random_answers():
    rng = np.random.default_rng(7)
    for _ in range(50):
        answers = [int(x) for x in rng.integers(1, 6, size=10)]
        odd = sum(a - 1 for a in answers[0::2])
        even = sum(5 - a for a in answers[1::2])
        assert score_sus(answers) == (odd + even) * 2.5
        assert 0 <= score_sus(answers) <= 100


def test_sus_accepts_integral_floats_numpy_ints_and_tuples():
    assert score_sus(tuple([3.0] * 10)) == 50.0
    assert score_sus(list(np.full(10, 3, dtype=np.int64))) == 50.0


@pytest.mark.parametrize(
    ("answers", "field", "fragment"),
    [
        ([3, 3, 3, 7, 3, 3, 3, 3, 3, 3], "item_4", "SUS item 4: answer 7 is outside 1..5"),
        ([0] + [3] * 9, "item_1", "SUS item 1: answer 0 is outside 1..5"),
        ([3] * 9, "item_10", "SUS item 10: answer missing"),
        ([], "item_1", "SUS item 1: answer missing"),
        ([3] * 11, "item_11", "SUS item 11: unexpected answer"),
        ([3, None] + [3] * 8, "item_2", "SUS item 2: answer missing"),
        ([3, 3, 2.5] + [3] * 7, "item_3", "SUS item 3: answer 2.5 is not an integer"),
        ([3] * 5 + ["4"] + [3] * 4, "item_6", "SUS item 6: answer '4' is not an integer"),
        ([3] * 9 + [True], "item_10", "not an integer"),
        ([3] * 8 + [float("nan"), 3], "item_9", "not an integer"),
    ],
)
def test_sus_validation_names_the_item(answers, field, fragment):
    with pytest.raises(QuestionnaireError) as info:
        score_sus(answers)
    assert info.value.field == field
    assert fragment in str(info.value)


@pytest.mark.parametrize("answers", ["3333333333", {1: 3}, 42, None])
def test_sus_rejects_non_sequences(answers):
    with pytest.raises(QuestionnaireError):
        score_sus(answers)


def test_questionnaire_error_is_a_value_error():
    assert issubclass(QuestionnaireError, ValueError)


# --- TLX metadata --------------------------------------------------------------------


def test_tlx_subscales_labels_and_descriptions():
    assert TLX_SUBSCALES == (
        "mental", "physical", "temporal", "performance", "effort", "frustration"
    )
    assert TLX_LABELS["mental"] == "Mental Demand"
    assert TLX_LABELS["frustration"] == "Frustration"
    assert set(TLX_DESCRIPTIONS) == set(TLX_SUBSCALES)
    assert all(d.endswith("?") for d in TLX_DESCRIPTIONS.values())
    assert TLX_INFO["performance"].low == "Perfect"
    assert TLX_INFO["performance"].high == "Failure"
    assert TLX_INFO["effort"].high == "Very High"


def test_tlx_pairs_are_the_fifteen_unordered_pairs_in_subscale_order():
    assert len(TLX_PAIRS) == 15
    assert len(set(TLX_PAIRS)) == 15
    order = {s: i for i, s in enumerate(TLX_SUBSCALES)}
    for a, b in TLX_PAIRS:
        assert order[a] < order[b]
    assert {frozenset(p) for p in TLX_PAIRS} == {
        frozenset(p) for p in itertools.combinations(TLX_SUBSCALES, 2)
    }
    assert TLX_PAIR_KEYS[0] == "mental/physical"
    assert tuple(f"{a}/{b}" for a, b in TLX_PAIRS) == TLX_PAIR_KEYS
    json.dumps(list(TLX_PAIR_KEYS))


def test_pair_key_is_canonical_in_either_order():
    assert pair_key("physical", "mental") == "mental/physical"
    assert pair_key("mental", "physical") == "mental/physical"
    assert parse_pair_key("frustration/effort") == ("effort", "frustration")
    assert parse_pair_key(("effort", "frustration")) == ("effort", "frustration")
    assert parse_pair_key(" mental / temporal ") == ("mental", "temporal")


@pytest.mark.parametrize("key", ["mental", "mental/mental", "mental/boredom",
                                 "a/b/c", 3, ("mental",)])
def test_parse_pair_key_rejects_bad_keys(key):
    with pytest.raises(QuestionnaireError):
        parse_pair_key(key)


# --- TLX tallies ---------------------------------------------------------------------


def choices_from_preference(preference):
    """Choices where, of each pair, the subscale earlier in ``preference`` wins."""
    rank = {s: i for i, s in enumerate(preference)}
    return {f"{a}/{b}": (a if rank[a] < rank[b] else b) for a, b in TLX_PAIRS}


def test_tally_from_a_total_order_gives_5_4_3_2_1_0():
    preference = ["effort", "mental", "frustration", "temporal", "physical", "performance"]
    tallies = tally_from_choices(choices_from_preference(preference))
    assert tallies == {s: 5 - i for i, s in enumerate(preference)}
    assert sum(tallies.values()) == 15


def test_tally_counts_picks():
    # A cyclic pattern: every subscale wins some; count by hand from the same picks.
    choices = {}
    for k, (a, b) in enumerate(TLX_PAIRS):
        choices[f"{a}/{b}"] = a if k % 2 == 0 else b
    expected = dict.fromkeys(TLX_SUBSCALES, 0)
    for pick in choices.values():
        expected[pick] += 1
    assert tally_from_choices(choices) == expected


def test_tally_accepts_reversed_and_tuple_keys():
    preference = list(TLX_SUBSCALES)
    base = choices_from_preference(preference)
    mixed = {}
    for k, (key, pick) in enumerate(base.items()):
        a, b = key.split("/")
        if k % 3 == 0:
            mixed[f"{b}/{a}"] = pick
        elif k % 3 == 1:
            mixed[(a, b)] = pick
        else:
            mixed[key] = pick
    assert tally_from_choices(mixed) == tally_from_choices(base)


def test_tally_missing_pair_is_named():
    choices = choices_from_preference(TLX_SUBSCALES)
    del choices["temporal/effort"]
    with pytest.raises(QuestionnaireError) as info:
        tally_from_choices(choices)
    assert info.value.field == "choices.temporal/effort"
    assert "missing" in str(info.value)


def test_tally_pick_outside_the_pair_is_named():
    choices = choices_from_preference(TLX_SUBSCALES)
    choices["mental/physical"] = "effort"
    with pytest.raises(QuestionnaireError) as info:
        tally_from_choices(choices)
    assert info.value.field == "choices.mental/physical"
    assert "'effort'" in str(info.value)


def test_tally_pair_answered_twice_is_rejected():
    choices = choices_from_preference(TLX_SUBSCALES)
    choices["physical/mental"] = "physical"
    with pytest.raises(QuestionnaireError) as info:
        tally_from_choices(choices)
    assert info.value.field == "choices.mental/physical"
    assert "twice" in str(info.value)


def test_tally_unknown_pair_is_rejected():
    choices = choices_from_preference(TLX_SUBSCALES)
    choices["mental/boredom"] = "mental"
    with pytest.raises(QuestionnaireError) as info:
        tally_from_choices(choices)
    assert "boredom" in str(info.value)


def test_tally_rejects_non_mapping_and_non_string_pick():
    with pytest.raises(QuestionnaireError):
        tally_from_choices(["mental"] * 15)
    choices = choices_from_preference(TLX_SUBSCALES)
    choices["mental/physical"] = 1
    with pytest.raises(QuestionnaireError):
        tally_from_choices(choices)


# --- TLX scores ----------------------------------------------------------------------

RATINGS = {"mental": 70, "physical": 20, "temporal": 50, "performance": 30,
           "effort": 60, "frustration": 40}
TALLIES = {"mental": 5, "physical": 0, "temporal": 3, "performance": 2,
           "effort": 4, "frustration": 1}


def test_tlx_raw_and_weighted_worked_example():
    score = score_tlx(RATINGS, TALLIES)
    assert isinstance(score, TlxScore)
    # (70 + 20 + 50 + 30 + 60 + 40) / 6 = 270 / 6 = 45
    assert score.raw == 45.0
    # (70*5 + 20*0 + 50*3 + 30*2 + 60*4 + 40*1) / 15 = (350+0+150+60+240+40)/15 = 56
    assert score.weighted == pytest.approx(56.0)
    assert score.ratings == RATINGS
    assert score.tallies == TALLIES


def test_tlx_without_tallies_has_no_weighted_score():
    score = score_tlx(RATINGS)
    assert score.weighted is None
    assert score.tallies is None
    assert score.raw == pytest.approx(np.mean(list(RATINGS.values())))


@pytest.mark.parametrize(("value", "expected"), [(0, 0.0), (100, 100.0), (55, 55.0)])
def test_tlx_uniform_ratings_give_that_rating(value, expected):
    ratings = dict.fromkeys(TLX_SUBSCALES, value)
    tallies = tally_from_choices(choices_from_preference(TLX_SUBSCALES))
    score = score_tlx(ratings, tallies)
    assert score.raw == expected
    assert score.weighted == pytest.approx(expected)


def test_tlx_weighted_matches_formula_for_random_cases():
    rng = np.random.default_rng(3)
    for _ in range(30):
        ratings = {s: int(rng.integers(0, 21)) * 5 for s in TLX_SUBSCALES}
        preference = list(rng.permutation(TLX_SUBSCALES))
        tallies = tally_from_choices(choices_from_preference(preference))
        score = score_tlx(ratings, tallies)
        r = np.array([ratings[s] for s in TLX_SUBSCALES], dtype=float)
        w = np.array([tallies[s] for s in TLX_SUBSCALES], dtype=float)
        assert score.raw == pytest.approx(r.mean())
        assert score.weighted == pytest.approx(float(r @ w) / 15)


@pytest.mark.parametrize(
    ("change", "field", "fragment"),
    [
        ({"mental": 105}, "ratings.mental", "outside 0..100"),
        ({"physical": -5}, "ratings.physical", "outside 0..100"),
        ({"temporal": 42}, "ratings.temporal", "not a multiple of 5"),
        ({"effort": 42.5}, "ratings.effort", "not an integer"),
        ({"effort": "50"}, "ratings.effort", "not an integer"),
        ({"frustration": None}, "ratings.frustration", "missing"),
        ({"boredom": 50}, "ratings.boredom", "unknown subscale"),
    ],
)
def test_tlx_rating_validation_names_the_field(change, field, fragment):
    ratings = {**RATINGS, **change}
    with pytest.raises(QuestionnaireError) as info:
        score_tlx(ratings)
    assert info.value.field == field
    assert fragment in str(info.value)


def test_tlx_missing_rating_is_named():
    ratings = dict(RATINGS)
    del ratings["performance"]
    with pytest.raises(QuestionnaireError) as info:
        score_tlx(ratings)
    assert info.value.field == "ratings.performance"


@pytest.mark.parametrize(
    ("change", "field", "fragment"),
    [
        ({"physical": -1, "temporal": 4}, "tallies.physical", "outside 0..5"),
        ({"mental": 6, "effort": 3}, "tallies.mental", "outside 0..5"),
        ({"physical": 1}, "tallies", "sum to 16"),
        ({"mental": 4}, "tallies", "sum to 14"),
        ({"temporal": 2.5, "performance": 2.5}, "tallies.temporal", "not an integer"),
        ({"effort": None}, "tallies.effort", "missing"),
        ({"boredom": 0}, "tallies.boredom", "unknown subscale"),
    ],
)
def test_tlx_tally_validation_names_the_field(change, field, fragment):
    tallies = {**TALLIES, **change}
    with pytest.raises(QuestionnaireError) as info:
        score_tlx(RATINGS, tallies)
    assert info.value.field == field
    assert fragment in str(info.value)


def test_tlx_missing_tally_is_named():
    tallies = dict(TALLIES)
    del tallies["frustration"]
    with pytest.raises(QuestionnaireError) as info:
        score_tlx(RATINGS, tallies)
    assert info.value.field == "tallies.frustration"


def test_tlx_rejects_non_mapping_ratings():
    with pytest.raises(QuestionnaireError) as info:
        score_tlx([50] * 6)
    assert info.value.field == "ratings"
