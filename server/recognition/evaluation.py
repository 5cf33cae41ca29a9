"""Evaluation of gesture classification methods on labelled examples.

A method is a classifier (classifiers.py) with fit(examples, labels) and
predict(examples); examples are (length, channels) arrays of any length. `paper` is the
original method, `best` the stronger one. evaluate() gives accuracy, per-class precision
and recall, the confusion matrix and the mean decision time per example, and warnings
(a test class that training has no example of: no method can name it, so its examples
all count as errors); stratified_folds() splits for cross-validation.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from server.recognition.classifiers import Classifier, TemplateClassifier, TwoViewMiniRocket

METHODS: dict[str, Callable[[], Classifier]] = {"paper": TemplateClassifier,
                                                "best": TwoViewMiniRocket}


def make_classifier(method: str) -> Classifier:
    if method not in METHODS:
        raise ValueError(f"--method {method!r}: known methods are {', '.join(METHODS)}")
    return METHODS[method]()


def stratified_folds(labels: Sequence[str], folds: int, seed: int = 0) -> list[np.ndarray]:
    """Test indices of each fold; every class is dealt out evenly across the folds."""
    if folds < 2:
        raise ValueError("--folds must be at least 2")
    counts = {label: labels.count(label) for label in set(labels)}
    if min(counts.values()) < folds:
        scarce = min(counts, key=counts.__getitem__)
        raise ValueError(f"--folds {folds}: class {scarce} has only {counts[scarce]} examples")
    rng = np.random.default_rng(seed)
    assignment = np.empty(len(labels), dtype=int)
    labels_arr = np.array(labels)
    for label in sorted(counts):
        members = np.nonzero(labels_arr == label)[0]
        rng.shuffle(members)
        start = rng.integers(folds)
        assignment[members] = (np.arange(len(members)) + start) % folds
    return [np.nonzero(assignment == k)[0] for k in range(folds)]


def report(true: Sequence[str], predicted: Sequence[str], method: str, n_train: int,
           decision_seconds: float) -> dict:
    labels = sorted(set(true) | set(predicted), key=label_order)
    index = {label: i for i, label in enumerate(labels)}
    confusion = np.zeros((len(labels), len(labels)), dtype=int)
    for t, p in zip(true, predicted, strict=True):
        confusion[index[t], index[p]] += 1
    per_class = {}
    for label, i in index.items():
        tp = int(confusion[i, i])
        predicted_as = int(confusion[:, i].sum())
        actual = int(confusion[i, :].sum())
        per_class[label] = {
            "precision": tp / predicted_as if predicted_as else 0.0,
            "recall": tp / actual if actual else 0.0,
            "support": actual,
        }
    return {
        "method": method,
        "accuracy": float(np.trace(confusion) / max(1, confusion.sum())),
        "labels": labels,
        "confusion": confusion.tolist(),
        "per_class": per_class,
        "n_train": n_train,
        "n_test": len(true),
        "decision_us": decision_seconds / max(1, len(true)) * 1e6,
    }


def label_order(label: str) -> tuple:
    """Sort key of class labels: numbers by value first, then words."""
    return (0, float(label), label) if _is_number(label) else (1, 0.0, label)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_classes(labels: Sequence[str]) -> None:
    if len(set(labels)) < 2:
        raise ValueError(f"labels: examples of at least two classes are needed to tell "
                         f"them apart, found {len(set(labels))}")


def evaluate(method: str, train_x: Sequence[np.ndarray], train_y: Sequence[str],
             test_x: Sequence[np.ndarray], test_y: Sequence[str]) -> dict:
    _check_classes(train_y)
    classifier = make_classifier(method)
    classifier.fit(train_x, train_y)
    start = time.perf_counter()
    predicted = classifier.predict(test_x)
    elapsed = time.perf_counter() - start
    result = report(list(test_y), predicted, method, len(train_y), elapsed)
    untrained = sorted(set(test_y) - set(train_y), key=label_order)
    result["untrained_classes"] = untrained
    result["warnings"] = [
        f"test class {label!r} ({list(test_y).count(label)} example(s)) is absent from the "
        "training set: no method can name it, so its examples count as errors"
        for label in untrained]
    return result


def cross_validate(method: str, examples: Sequence[np.ndarray], labels: Sequence[str],
                   folds: int, seed: int = 0) -> dict:
    _check_classes(labels)
    true, predicted, elapsed, n_train = [], [], 0.0, 0
    for test_index in stratified_folds(list(labels), folds, seed):
        test = set(test_index.tolist())
        train_x = [e for i, e in enumerate(examples) if i not in test]
        train_y = [lab for i, lab in enumerate(labels) if i not in test]
        classifier = make_classifier(method)
        classifier.fit(train_x, train_y)
        start = time.perf_counter()
        predicted += classifier.predict([examples[i] for i in test_index])
        elapsed += time.perf_counter() - start
        true += [labels[i] for i in test_index]
        n_train += len(train_y)
    result = report(true, predicted, method, round(n_train / folds), elapsed)
    result["folds"] = folds
    result["seed"] = seed
    # Every class is in every fold's training part (stratified_folds checks the counts).
    result["untrained_classes"] = []
    result["warnings"] = []
    return result
