"""A template set from accepted epochs, and its quality report.

For each gesture: the template (template.build_template, the original method) and the
correlation of each of its epochs with it; a threshold suggested from the data in the
spirit of GRT's null rejection, mean - k sd of those correlations, raised above what
the non-gesture stretches of the recordings reach (their 99th percentile plus a small
margin) when that is higher; and leave-one-out accuracy with its confusion matrix, each
epoch classified by templates built without it. Epochs performed at speeds so different
that, once aligned, they share no common span are resampled to their median length first
(build_gesture_template), as the offline classifier does, rather than refused.
"""

from __future__ import annotations

import numpy as np

from server.recognition.classifiers import resample_length
from server.recognition.template import Template, best_lag, build_template

MIN_EPOCHS = 3
NULL_MARGIN = 0.02
THRESHOLD_BOUNDS = (0.5, 0.9)  # few, very alike epochs would otherwise ask for ~1


def _score(epoch: np.ndarray, template: np.ndarray) -> float:
    """Best correlation of an epoch with a template over lags, with most of the shorter
    one overlapping."""
    shorter = min(len(epoch), len(template))
    max_lag = max(len(epoch), len(template))
    return best_lag(epoch, template, max_lag, max(2, int(0.8 * shorter)))[1]


def _null_scores(template: np.ndarray, stretches: list[np.ndarray], step: int = 5) -> list:
    scores = []
    length = len(template)
    for stretch in stretches:
        for start in range(0, len(stretch) - length + 1, step):
            window = stretch[start: start + length]
            scores.append(best_lag(window, template, 0, length)[1])
    return scores


def build_gesture_template(gesture: str, epochs: list[np.ndarray], rate_hz: float,
                           **options) -> tuple[Template, bool]:
    """The original method's template of one gesture, and whether the epochs had to be
    resampled first. Epochs performed at very different speeds have no common span once
    aligned; then each is resampled to the median length before aligning and averaging
    (as the offline classifier does), so that the build does not fail."""
    try:
        return build_template(gesture, epochs, rate_hz, **options), False
    except ValueError:
        median = int(np.median([len(e) for e in epochs]))
        resampled = [resample_length(e, median) for e in epochs]
        # Lags within +-15 % keep 70 % of every resampled epoch in the common span.
        options["max_lag_fraction"] = min(options.get("max_lag_fraction", 0.15), 0.15)
        return build_template(gesture, resampled, rate_hz, **options), True


def build_template_set(epochs: dict[str, list[np.ndarray]], rate_hz: float,
                       null_stretches: list[np.ndarray] | None = None,
                       k: float = 2.0, loo: bool = True) -> tuple[list[Template], dict]:
    """Templates and report from {gesture: [(samples, channels) epochs]} at rate_hz
    (loo=False: without the leave-one-out confusion, which costs the most)."""
    if len(epochs) < 1:
        raise ValueError("no accepted epochs")
    for gesture, items in epochs.items():
        if len(items) < MIN_EPOCHS:
            raise ValueError(f"gesture {gesture}: {len(items)} accepted epoch(s); at least "
                             f"{MIN_EPOCHS} are needed")
    null_stretches = null_stretches or []
    templates, per_gesture = [], {}
    for gesture, items in epochs.items():
        built, resampled = build_gesture_template(gesture, items, rate_hz)
        own = [_score(e, built.signal) for e in items]
        null = _null_scores(built.signal, null_stretches)
        null_p99 = float(np.percentile(null, 99)) if null else None
        threshold = float(np.mean(own) - k * np.std(own))
        if null_p99 is not None:
            threshold = max(threshold, null_p99 + NULL_MARGIN)
        threshold = float(np.clip(threshold, *THRESHOLD_BOUNDS))
        built.threshold = threshold
        templates.append(built)
        per_gesture[gesture] = {
            "epochs": len(items), "length": built.length, "threshold": round(threshold, 4),
            "own_scores": [round(s, 4) for s in own],
            "own_below_threshold": int(sum(s < threshold for s in own)),
            "null_p99": None if null_p99 is None else round(null_p99, 4),
            "null_windows": len(null),
            "resampled": resampled,
        }
    labels = list(epochs)
    confusion = np.zeros((len(labels), len(labels)), dtype=int)
    signals = {t.name: t.signal for t in templates}
    for i, gesture in enumerate(labels if loo else []):
        for held_out in range(len(epochs[gesture])):
            rest = [e for j, e in enumerate(epochs[gesture]) if j != held_out]
            candidates = dict(signals)
            candidates[gesture] = build_gesture_template(gesture, rest, rate_hz, iterations=2,
                                                         threshold=0.0)[0].signal
            scores = {g: _score(epochs[gesture][held_out], s) for g, s in candidates.items()}
            confusion[i, labels.index(max(scores, key=scores.__getitem__))] += 1
    report = {
        "method": "paper",
        "labels": labels,
        "confusion": confusion.tolist(),
        "loo_accuracy": float(np.trace(confusion) / confusion.sum()) if loo else None,
        "gestures": per_gesture,
        "k": k,
    }
    return templates, report
