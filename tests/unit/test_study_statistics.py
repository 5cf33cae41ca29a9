"""Study report: tables, paired statistics, questionnaires (server/study/statistics.py).

Expected values are computed here independently, with numpy formulas and
scipy.stats.t for the t distribution, or by hand for the rank statistics.
"""

import json
import math
import random

import numpy as np
import pytest
from scipy import stats

from server.study.statistics import (
    INSTRUMENTS,
    QuestionnaireResult,
    TrialResult,
    participant_sort_key,
    penalty_total,
    study_report,
)

IFACES = ["watch", "remote"]
COURSES = ["slalom", "targets"]


def trial(p, iface, course, travel, pins=0, penalty=5.0, total=None):
    return TrialResult(p, iface, course, float(travel), pins,
                       float(travel + penalty * pins if total is None else total))


def paired_trials(course, a_totals, b_totals, prefix="P"):
    out = []
    for k, (a, b) in enumerate(zip(a_totals, b_totals, strict=True), start=1):
        out.append(trial(f"{prefix}{k:02d}", IFACES[0], course, a))
        out.append(trial(f"{prefix}{k:02d}", IFACES[1], course, b))
    return out


def dumps(report):
    return json.dumps(report, allow_nan=False)


def expected_t(diff):
    d = np.asarray(diff, dtype=float)
    n = d.size
    mean = d.mean()
    sd = math.sqrt(((d - mean) ** 2).sum() / (n - 1))
    se = sd / math.sqrt(n)
    t = mean / se
    p = 2 * stats.t.sf(abs(t), n - 1)
    half = stats.t.ppf(0.975, n - 1) * se
    return {"mean": mean, "sd": sd, "t": t, "p": p, "df": n - 1,
            "ci": (mean - half, mean + half), "dz": mean / sd}


# --- penalty ---------------------------------------------------------------------------


def test_penalty_total():
    assert penalty_total(42.5, 3, 5.0) == 57.5
    assert penalty_total(10.0, 0, 5.0) == 10.0
    assert penalty_total(10, 2, 0) == 10.0


@pytest.mark.parametrize("args", [(-1.0, 0, 5.0), (1.0, -1, 5.0), (1.0, 1.5, 5.0),
                                  (float("nan"), 0, 5.0), (1.0, 0, -5.0),
                                  (1.0, True, 5.0)])
def test_penalty_total_rejects_bad_values(args):
    with pytest.raises(ValueError):
        penalty_total(*args)


def test_participant_sort_key_is_natural():
    codes = ["P10", "P2", "P01", "X1", "P1", "A"]
    assert sorted(codes, key=participant_sort_key) == ["A", "P01", "P1", "P2", "P10", "X1"]


# --- the paired comparison -------------------------------------------------------------

# Five participants, hand-checked signed ranks: A - B = 3, -1, 4, 2, 5.
A_TOTALS = [43.0, 39.0, 50.0, 41.0, 60.0]
B_TOTALS = [40.0, 40.0, 46.0, 39.0, 55.0]


@pytest.fixture
def report():
    trials = paired_trials("slalom", A_TOTALS, B_TOTALS)
    trials += paired_trials("targets", [30.0, 31.0, 32.0], [31.0, 31.0, 30.0])
    return study_report(IFACES, COURSES, trials)


def test_report_is_strict_json(report):
    text = dumps(report)
    assert json.loads(text) == report


def test_t_test_ci_and_dz_match_independent_formulas(report):
    slalom = report["courses"]["slalom"]
    diff = np.array(A_TOTALS) - np.array(B_TOTALS)
    e = expected_t(diff)
    assert slalom["n_pairs"] == 5
    assert slalom["mean_difference_s"] == pytest.approx(e["mean"])
    assert slalom["mean_difference_s"] == pytest.approx(2.6)
    assert slalom["paired_t"]["t"] == pytest.approx(e["t"])
    assert slalom["paired_t"]["p"] == pytest.approx(e["p"])
    assert slalom["paired_t"]["df"] == 4
    assert slalom["ci95"][0] == pytest.approx(e["ci"][0])
    assert slalom["ci95"][1] == pytest.approx(e["ci"][1])
    assert slalom["cohen_dz"] == pytest.approx(e["dz"])
    assert slalom["cohen_dz"] == pytest.approx(e["t"] / math.sqrt(5))


def test_wilcoxon_and_rank_biserial_by_hand(report):
    slalom = report["courses"]["slalom"]
    # |d| = 3, 1, 4, 2, 5 -> ranks 3, 1, 4, 2, 5; R+ = 3+4+2+5 = 14, R- = 1.
    assert slalom["wilcoxon"]["statistic"] == pytest.approx(1.0)
    # Exact two-sided p: subsets of ranks {1..5} with sum <= 1 are {} and {1}: 2 of 32,
    # doubled -> 4/32.
    assert slalom["wilcoxon"]["p"] == pytest.approx(4 / 32)
    assert slalom["rank_biserial"] == pytest.approx((14 - 1) / (14 + 1))


def test_reduction_share_and_means(report):
    slalom = report["courses"]["slalom"]
    mean_a, mean_b = np.mean(A_TOTALS), np.mean(B_TOTALS)
    assert slalom["interfaces"]["watch"]["mean_total_s"] == pytest.approx(mean_a)
    assert slalom["interfaces"]["remote"]["mean_total_s"] == pytest.approx(mean_b)
    assert slalom["interfaces"]["watch"]["n"] == 5
    assert slalom["interfaces"]["watch"]["sd_total_s"] == pytest.approx(
        np.std(A_TOTALS, ddof=1))
    assert slalom["interfaces"]["watch"]["median_total_s"] == 43.0
    assert slalom["reduction"] == pytest.approx(1 - mean_a / mean_b)
    # A faster only for P02 (39 < 40).
    assert slalom["share_faster"] == {"watch": pytest.approx(1 / 5),
                                      "remote": pytest.approx(4 / 5)}
    assert slalom["faster_count"] == {"watch": 1, "remote": 4}
    assert report["comparison"] == {"a": "watch", "b": "remote"}


def test_ties_count_for_neither_and_overall_share(report):
    targets = report["courses"]["targets"]
    # 30 < 31 (watch faster), 31 = 31 (tie), 32 > 30 (remote faster).
    assert targets["share_faster"] == {"watch": pytest.approx(1 / 3),
                                       "remote": pytest.approx(1 / 3)}
    overall = report["overall"]
    assert overall["n_pairs"] == 8
    assert overall["faster_count"] == {"watch": 2, "remote": 5}
    assert overall["share_faster"]["watch"] == pytest.approx(2 / 8)
    assert overall["share_faster"]["remote"] == pytest.approx(5 / 8)


def test_rank_biserial_with_tied_and_zero_differences():
    # d = 2, -2, 3, 0, 5, 1: drop the 0; |d| 2, 2, 3, 5, 1 -> ranks 2.5, 2.5, 4, 5, 1.
    # R+ = 2.5 + 4 + 5 + 1 = 12.5, R- = 2.5.
    b = [50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
    a = [52.0, 48.0, 53.0, 50.0, 55.0, 51.0]
    report = study_report(IFACES, ["slalom"], paired_trials("slalom", a, b))
    c = report["courses"]["slalom"]
    assert c["rank_biserial"] == pytest.approx((12.5 - 2.5) / 15)
    assert c["wilcoxon"]["statistic"] == pytest.approx(2.5)
    assert c["n_pairs"] == 6
    assert c["share_faster"]["watch"] == pytest.approx(1 / 6)
    assert c["share_faster"]["remote"] == pytest.approx(4 / 6)
    dumps(report)


def test_random_data_matches_formulas():
    rng = np.random.default_rng(11)
    for n in (2, 3, 8, 13):
        a = np.round(rng.uniform(20, 80, n), 3)
        b = np.round(rng.uniform(20, 80, n), 3)
        report = study_report(IFACES, ["slalom"], paired_trials("slalom", a, b))
        c = report["courses"]["slalom"]
        e = expected_t(a - b)
        assert c["paired_t"]["t"] == pytest.approx(e["t"])
        assert c["paired_t"]["p"] == pytest.approx(e["p"])
        assert c["ci95"] == pytest.approx(list(e["ci"]))
        assert c["cohen_dz"] == pytest.approx(e["dz"])
        d = a - b
        ranks = stats.rankdata(np.abs(d))
        r_plus, r_minus = ranks[d > 0].sum(), ranks[d < 0].sum()
        assert c["rank_biserial"] == pytest.approx((r_plus - r_minus) / (r_plus + r_minus))
        assert c["wilcoxon"]["statistic"] == pytest.approx(min(r_plus, r_minus))
        assert c["reduction"] == pytest.approx(1 - a.mean() / b.mean())
        dumps(report)


# --- tables ----------------------------------------------------------------------------


def test_table_rows_sorted_with_missing_cells_as_none():
    trials = [
        trial("P10", "watch", "slalom", 40.0, pins=1),
        trial("P10", "remote", "slalom", 50.0, pins=2),
        trial("P2", "watch", "slalom", 30.0),
        trial("P1", "remote", "slalom", 45.0, pins=0),
        trial("P1", "watch", "slalom", 35.5, pins=3),
    ]
    report = study_report(IFACES, ["slalom"], trials)
    table = report["courses"]["slalom"]["table"]
    assert [r["participant"] for r in table["rows"]] == ["P1", "P2", "P10"]
    p1 = table["rows"][0]["interfaces"]
    assert p1["watch"] == {"travel_time_s": 35.5, "pins": 3, "total_time_s": 50.5}
    assert table["rows"][1]["interfaces"]["remote"] == {
        "travel_time_s": None, "pins": None, "total_time_s": None}
    mean = table["mean"]
    assert mean["watch"]["travel_time_s"] == pytest.approx((40 + 30 + 35.5) / 3)
    assert mean["watch"]["pins"] == pytest.approx(4 / 3)
    assert mean["watch"]["total_time_s"] == pytest.approx((45 + 30 + 50.5) / 3)
    assert mean["remote"]["total_time_s"] == pytest.approx((60 + 45) / 2)
    c = report["courses"]["slalom"]
    assert c["interfaces"]["watch"]["n"] == 3
    assert c["interfaces"]["remote"]["n"] == 2
    # P2 has only the watch: two pairs (P1, P10).
    assert c["n_pairs"] == 2
    assert c["pairs"] == ["P1", "P10"]
    assert c["paired_mean_total_s"]["watch"] == pytest.approx((50.5 + 45) / 2)
    assert c["reduction"] == pytest.approx(1 - ((50.5 + 45) / 2) / ((45 + 60) / 2))
    dumps(report)


def test_empty_course_and_empty_study():
    report = study_report(IFACES, COURSES, [])
    for course in COURSES:
        c = report["courses"][course]
        assert c["table"]["rows"] == []
        assert c["interfaces"]["watch"] == {"n": 0, "mean_travel_s": None, "mean_pins": None,
                                            "mean_total_s": None, "sd_total_s": None,
                                            "median_total_s": None}
        assert c["n_pairs"] == 0
        assert c["mean_difference_s"] is None
        assert c["reduction"] is None
        assert c["share_faster"] == {"watch": None, "remote": None}
        assert c["note"]
    assert report["overall"]["n_pairs"] == 0
    assert report["overall"]["share_faster"] == {"watch": None, "remote": None}
    dumps(report)


def test_one_pair_gives_descriptives_but_no_tests():
    report = study_report(IFACES, ["slalom"], paired_trials("slalom", [40.0], [50.0]))
    c = report["courses"]["slalom"]
    assert c["n_pairs"] == 1
    assert c["mean_difference_s"] == -10.0
    assert c["reduction"] == pytest.approx(0.2)
    assert c["ci95"] is None
    assert c["paired_t"] == {"t": None, "p": None, "df": None}
    assert c["wilcoxon"] == {"statistic": None, "p": None}
    assert c["cohen_dz"] is None
    assert c["rank_biserial"] is None
    assert "2" in c["note"]
    dumps(report)


def test_all_zero_differences_give_none_and_a_note():
    report = study_report(IFACES, ["slalom"],
                          paired_trials("slalom", [40.0, 41.0, 42.0], [40.0, 41.0, 42.0]))
    c = report["courses"]["slalom"]
    assert c["mean_difference_s"] == 0.0
    assert c["wilcoxon"] == {"statistic": None, "p": None}
    assert c["rank_biserial"] is None
    assert c["paired_t"]["t"] is None
    assert c["cohen_dz"] is None
    assert "zero" in c["note"]
    assert c["share_faster"] == {"watch": 0.0, "remote": 0.0}
    dumps(report)


def test_constant_nonzero_differences_give_no_t_but_a_wilcoxon():
    report = study_report(IFACES, ["slalom"],
                          paired_trials("slalom", [42.0, 43.0, 44.0], [40.0, 41.0, 42.0]))
    c = report["courses"]["slalom"]
    assert c["paired_t"]["t"] is None
    assert c["ci95"] is None
    assert c["cohen_dz"] is None
    assert c["wilcoxon"]["statistic"] == 0.0
    assert c["rank_biserial"] == 1.0
    assert "equal" in c["note"]
    dumps(report)


def test_zero_mean_of_b_gives_no_reduction():
    report = study_report(IFACES, ["slalom"],
                          paired_trials("slalom", [1.0, 2.0], [0.0, 0.0]))
    assert report["courses"]["slalom"]["reduction"] is None
    dumps(report)


def test_three_interfaces_compare_the_first_two():
    ifaces = ["watch", "remote", "joystick"]
    trials = []
    for k, (a, b, c) in enumerate([(40, 50, 10), (42, 47, 11), (39, 49, 12)], start=1):
        trials += [trial(f"P{k}", "watch", "slalom", a), trial(f"P{k}", "remote", "slalom", b),
                   trial(f"P{k}", "joystick", "slalom", c)]
    report = study_report(ifaces, ["slalom"], trials)
    c = report["courses"]["slalom"]
    assert c["interfaces"]["joystick"]["mean_total_s"] == pytest.approx(11.0)
    assert set(c["share_faster"]) == {"watch", "remote"}
    assert c["share_faster"]["watch"] == 1.0
    assert c["mean_difference_s"] == pytest.approx(np.mean([-10, -5, -10]))
    assert c["table"]["rows"][0]["interfaces"]["joystick"]["total_time_s"] == 10.0


def test_single_interface_has_no_comparison():
    trials = [trial("P1", "watch", "slalom", 40.0), trial("P2", "watch", "slalom", 44.0)]
    report = study_report(["watch"], ["slalom"], trials)
    assert report["comparison"] is None
    assert report["courses"]["slalom"]["n_pairs"] == 0
    assert report["courses"]["slalom"]["interfaces"]["watch"]["mean_total_s"] == 42.0
    dumps(report)


def test_report_does_not_depend_on_trial_order():
    rng = np.random.default_rng(5)
    trials = []
    for k in range(1, 14):
        for course in COURSES:
            for iface in IFACES:
                if rng.random() < 0.9:
                    trials.append(trial(f"P{k:02d}", iface, course,
                                        float(rng.uniform(20, 90)), int(rng.integers(0, 4))))
    reference = dumps(study_report(IFACES, COURSES, trials))
    shuffled = list(trials)
    random.Random(1).shuffle(shuffled)
    assert dumps(study_report(IFACES, COURSES, shuffled)) == reference


# --- questionnaires --------------------------------------------------------------------


def test_questionnaire_summary_and_paired_comparison():
    sus_watch = [80.0, 72.5, 90.0, 65.0]
    sus_remote = [70.0, 75.0, 60.0, 55.0]
    qs = []
    for k, (w, r) in enumerate(zip(sus_watch, sus_remote, strict=True), start=1):
        qs.append(QuestionnaireResult(f"P{k}", "watch", "sus", w))
        qs.append(QuestionnaireResult(f"P{k}", "remote", "sus", r))
    qs.append(QuestionnaireResult("P1", "watch", "tlx_raw", 40.0))
    report = study_report(IFACES, COURSES, [], qs)
    q = report["questionnaires"]
    assert set(q) == set(INSTRUMENTS)
    watch = q["sus"]["interfaces"]["watch"]
    assert watch["n"] == 4
    assert watch["mean"] == pytest.approx(np.mean(sus_watch))
    assert watch["sd"] == pytest.approx(np.std(sus_watch, ddof=1))
    assert watch["median"] == pytest.approx(np.median(sus_watch))
    assert sorted(watch["scores"].values()) == sorted(sus_watch)  # for box plots
    paired = q["sus"]["paired"]
    e = expected_t(np.array(sus_watch) - np.array(sus_remote))
    assert paired["n_pairs"] == 4
    assert paired["mean_difference"] == pytest.approx(e["mean"])
    assert paired["t"] == pytest.approx(e["t"])
    assert paired["t_p"] == pytest.approx(e["p"])
    assert paired["df"] == 3
    # d = 10, -2.5, 30, 10 -> |d| ranks 2.5, 1, 4, 2.5: R- = 1, exact p = 2 * 2/16.
    assert paired["wilcoxon_statistic"] == pytest.approx(1.0)
    assert paired["wilcoxon_p"] == pytest.approx(
        stats.wilcoxon(sus_watch, sus_remote).pvalue)
    tlx = q["tlx_raw"]
    assert tlx["interfaces"]["watch"] == {"n": 1, "mean": 40.0, "sd": None, "median": 40.0,
                                          "scores": {"P1": 40.0}}
    assert tlx["interfaces"]["remote"]["n"] == 0
    assert tlx["paired"]["n_pairs"] == 0
    assert tlx["paired"]["t"] is None
    assert tlx["paired"]["wilcoxon_p"] is None
    assert q["tlx_weighted"]["interfaces"]["watch"]["mean"] is None
    dumps(report)


# --- validation ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad",
    [
        TrialResult("P1", "joystick", "slalom", 1.0, 0, 1.0),
        TrialResult("P1", "watch", "maze", 1.0, 0, 1.0),
        TrialResult("", "watch", "slalom", 1.0, 0, 1.0),
        TrialResult("P1", "watch", "slalom", -1.0, 0, 1.0),
        TrialResult("P1", "watch", "slalom", 1.0, 0, float("nan")),
        TrialResult("P1", "watch", "slalom", float("inf"), 0, 1.0),
        TrialResult("P1", "watch", "slalom", 1.0, -1, 1.0),
        TrialResult("P1", "watch", "slalom", 1.0, 1.5, 1.0),
    ],
)
def test_bad_trials_are_rejected(bad):
    with pytest.raises(ValueError):
        study_report(IFACES, COURSES, [bad])


def test_duplicate_counted_trial_is_rejected():
    t = trial("P1", "watch", "slalom", 40.0)
    with pytest.raises(ValueError, match="more than one"):
        study_report(IFACES, COURSES, [t, t])


@pytest.mark.parametrize(
    "bad",
    [
        QuestionnaireResult("P1", "watch", "nps", 5.0),
        QuestionnaireResult("P1", "joystick", "sus", 5.0),
        QuestionnaireResult("P1", "watch", "sus", float("nan")),
        QuestionnaireResult("", "watch", "sus", 50.0),
    ],
)
def test_bad_questionnaires_are_rejected(bad):
    with pytest.raises(ValueError):
        study_report(IFACES, COURSES, [], [bad])


def test_duplicate_questionnaire_is_rejected():
    q = QuestionnaireResult("P1", "watch", "sus", 50.0)
    with pytest.raises(ValueError):
        study_report(IFACES, COURSES, [], [q, q])


@pytest.mark.parametrize(("ifaces", "courses"), [(["a", "a"], COURSES), (IFACES, ["x", "x"]),
                                                 ([], COURSES), ("ab", COURSES)])
def test_bad_condition_lists_are_rejected(ifaces, courses):
    with pytest.raises(ValueError):
        study_report(ifaces, courses, [])
