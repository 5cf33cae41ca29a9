"""Evaluation: the original method as a classifier, metrics, stratified folds."""

from __future__ import annotations

import numpy as np
import pytest

from server.recognition.classifiers import resample_length
from server.recognition.evaluation import cross_validate, evaluate, report, stratified_folds
from server.recognition.synthetic import GESTURES, synth_gesture


def synthetic_set(n: int, seed: int) -> tuple[list[np.ndarray], list[str]]:
    rng = np.random.default_rng(seed)
    examples, labels = [], []
    for i in range(n):
        name = GESTURES[i % len(GESTURES)]
        examples.append(synth_gesture(name, 50.0, "right", rng, amplitude=rng.uniform(0.8, 1.2),
                                      speed=rng.uniform(0.85, 1.15),
                                      margin=rng.uniform(0.05, 0.2), accel_noise=0.3,
                                      gyro_noise=0.1))
        labels.append(name)
    return examples, labels


def test_paper_method_classifies_synthetic_gestures_of_varied_speed_and_size():
    train_x, train_y = synthetic_set(50, seed=1)
    test_x, test_y = synthetic_set(50, seed=2)
    result = evaluate("paper", train_x, train_y, test_x, test_y)
    assert result["accuracy"] >= 0.95
    assert result["n_train"] == 50 and result["n_test"] == 50
    assert result["labels"] == sorted(GESTURES)
    assert np.array(result["confusion"]).sum() == 50
    assert result["decision_us"] > 0


def test_report_computes_precision_recall_and_confusion():
    result = report(["a", "a", "b", "b"], ["a", "b", "b", "b"], "x", 4, 0.004)
    assert result["accuracy"] == 0.75
    assert result["confusion"] == [[1, 1], [0, 2]]
    assert result["per_class"]["a"] == {"precision": 1.0, "recall": 0.5, "support": 2}
    assert result["per_class"]["b"]["precision"] == pytest.approx(2 / 3)
    assert result["decision_us"] == pytest.approx(1000.0)


def test_numeric_labels_sort_as_numbers():
    assert report(["10", "2", "1"], ["10", "2", "1"], "x", 3, 0.0)["labels"] == ["1", "2", "10"]


def test_stratified_folds_partition_and_balance_every_class():
    labels = ["a"] * 10 + ["b"] * 7 + ["c"] * 5
    folds = stratified_folds(labels, 5, seed=3)
    flat = np.concatenate(folds)
    assert sorted(flat.tolist()) == list(range(len(labels)))
    for fold in folds:
        counts = {c: sum(labels[i] == c for i in fold) for c in "abc"}
        assert counts["a"] == 2 and counts["c"] == 1 and counts["b"] in (1, 2)
    assert [f.tolist() for f in stratified_folds(labels, 5, seed=3)] == \
        [f.tolist() for f in folds]


def test_folds_need_enough_examples_per_class():
    with pytest.raises(ValueError, match="class b has only 2"):
        stratified_folds(["a"] * 5 + ["b"] * 2, 3)
    with pytest.raises(ValueError, match="at least 2"):
        stratified_folds(["a"] * 5, 1)


def test_cross_validation_reports_every_example_once():
    x, y = synthetic_set(30, seed=4)
    result = cross_validate("paper", x, y, folds=3, seed=1)
    assert result["n_test"] == 30 and result["folds"] == 3
    assert result["accuracy"] >= 0.9


def test_unknown_method_is_refused():
    x, y = synthetic_set(10, seed=5)
    with pytest.raises(ValueError, match="known methods are"):
        evaluate("magic", x, y, x, y)


def test_resample_length_keeps_end_points_and_shape():
    example = np.column_stack([np.linspace(0, 1, 11), np.linspace(5, 3, 11)])
    out = resample_length(example, 21)
    assert out.shape == (21, 2)
    np.testing.assert_allclose(out[[0, -1]], example[[0, -1]])
    np.testing.assert_allclose(np.diff(out[:, 0]), 0.05)


def test_best_method_classifies_synthetic_six_channel_gestures():
    train_x, train_y = synthetic_set(50, seed=6)
    test_x, test_y = synthetic_set(50, seed=7)
    result = evaluate("best", train_x, train_y, test_x, test_y)
    assert result["method"] == "best"
    assert result["accuracy"] >= 0.95


def test_best_method_refuses_one_class_and_channel_mismatch():
    from server.recognition.classifiers import TwoViewMiniRocket

    x, y = synthetic_set(10, seed=8)
    with pytest.raises(ValueError, match="at least two classes"):
        TwoViewMiniRocket().fit(x, ["up"] * 10)
    classifier = TwoViewMiniRocket(num_features=840)
    classifier.fit(x, y)
    with pytest.raises(ValueError, match="channels"):
        classifier.predict([e[:, :3] for e in x])
