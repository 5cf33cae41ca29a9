"""Streaming evaluation of a recognition method on a labelled continuous recording
(`wristpilot gestures spot`): a set is built from labelled examples, the stream is
resampled and pushed through its recognizer as the rig does, and the declarations are
scored event by event against the stream's labelled spans.

The stream is a CSV: a `t` column (s, strictly increasing), one column per channel (as
many as the examples have, in their order) and a `label` column, empty where no
gesture is performed. A run of consecutive rows with one label is one performance.
Scoring as replay.py: a declaration is true when it names the performance's gesture
between its first sample and replay.TOLERANCE_S after its last; each performance takes
one; detection figures count a declaration of any name in that window.
"""

from __future__ import annotations

import csv
import math
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from server.recognition.datasets import DatasetError, LabelledExamples
from server.recognition.evaluation import label_order
from server.recognition.methods import build_recognizer, make_spotter
from server.recognition.replay import TOLERANCE_S, Labelled
from server.sensing.resample import FixedRateResampler

NONE = "(none)"


def read_stream(path: Path, known: Sequence[str], channels: int
                ) -> tuple[np.ndarray, np.ndarray, list[Labelled]]:
    """(times s, samples (n, channels), performances) of a stream CSV; a DatasetError
    names the file and row of anything wrong."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise DatasetError(f"{path}: {exc.strerror or exc}") from None
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    if not header:
        raise DatasetError(f"{path}: empty file")
    header = [h.strip() for h in header]
    for needed in ("t", "label"):
        if needed not in header:
            raise DatasetError(f"{path}, row 1: no `{needed}` column (the header has "
                               f"{', '.join(header)})")
    value_columns = [i for i, h in enumerate(header) if h not in ("t", "label")]
    if len(value_columns) != channels:
        raise DatasetError(f"{path}, row 1: {len(value_columns)} channel column(s), the "
                           f"training examples have {channels}")
    t_col, label_col = header.index("t"), header.index("label")
    known_set = set(known)
    times: list[float] = []
    rows: list[list[float]] = []
    labels: list[str] = []
    for number, fields in enumerate(reader, start=2):
        if not fields:
            continue
        if len(fields) != len(header):
            raise DatasetError(f"{path}, row {number}: {len(fields)} fields, the header "
                               f"has {len(header)}")
        try:
            t = float(fields[t_col])
            values = [float(fields[i]) for i in value_columns]
        except ValueError:
            raise DatasetError(f"{path}, row {number}: not a number") from None
        if not math.isfinite(t) or not all(math.isfinite(v) for v in values):
            raise DatasetError(f"{path}, row {number}: NaN or infinite value")
        if times and t <= times[-1]:
            raise DatasetError(f"{path}, row {number}: t {t} is not after the previous "
                               f"row's {times[-1]} (rows must be sorted by t)")
        label = fields[label_col].strip()
        if label and label not in known_set:
            raise DatasetError(f"{path}, row {number}: unknown label {label!r} (the "
                               f"training examples have {', '.join(sorted(known_set))})")
        times.append(t)
        rows.append(values)
        labels.append(label)
    if len(times) < 2:
        raise DatasetError(f"{path}: fewer than two samples")
    performances, start = [], None
    for i, label in enumerate(labels + [""]):
        if start is not None and (i == len(labels) or label != labels[start]):
            performances.append(Labelled(labels[start], times[start], times[i - 1]))
            start = None
        if start is None and i < len(labels) and label:
            start = i
    return np.array(times), np.array(rows, dtype=float), performances


def _matches(found: list[tuple[str, float]], truths: list[Labelled], any_name: bool
             ) -> tuple[list[int | None], list[bool]]:
    """For each performance the index of the declaration it takes (or None), and for
    each declaration whether it was taken."""
    taken_by: list[int | None] = [None] * len(truths)
    used = [False] * len(found)
    for k, (gesture, at) in enumerate(found):
        for i, truth in enumerate(truths):
            if taken_by[i] is None and (any_name or truth.gesture == gesture) \
                    and truth.start <= at <= truth.end + TOLERANCE_S:
                taken_by[i] = k
                used[k] = True
                break
    return taken_by, used


def _ratio(a: int, b: int) -> float | None:
    return round(a / b, 4) if b else None


def evaluate_stream(train: LabelledExamples, stream: Path, rate_hz: float | None = None,
                    method: str = "segmented") -> dict:
    """The figures `gestures spot` writes (README: "Evaluating on a stream")."""
    if len(set(train.labels)) < 2:
        raise DatasetError("--train: examples of at least two gestures are needed")
    times, samples, truths = read_stream(stream, sorted(set(train.labels)), train.channels)
    if rate_hz is None:
        rate_hz = 1.0 / float(np.median(np.diff(times)))
    if not (rate_hz > 0 and math.isfinite(rate_hz)):
        raise DatasetError(f"--rate {rate_hz}: must be a positive number of Hz")
    epochs: dict[str, list[np.ndarray]] = {}
    for example, label in zip(train.examples, train.labels, strict=True):
        epochs.setdefault(label, []).append(example)
    recognizer = make_spotter(build_recognizer(method, epochs, rate_hz), rate_hz)
    resampler = FixedRateResampler(rate_hz, samples.shape[1], max_gap=float("inf"))
    wait = getattr(recognizer, "wait_idle", None)
    found: list[tuple[str, float]] = []
    latency_extra: list[float] = []
    for t, row in zip(times.tolist(), samples.tolist(), strict=True):
        for grid_t, values in resampler.push(t, row):
            event = recognizer.push(values, grid_t)
            if wait is not None:
                wait()  # faster than real time: decide before the next sample, as the rig
            if event is not None:
                found.append((event.gesture, grid_t))
                latency_extra.append(getattr(recognizer, "last_decision_s", 0.0))
    named, named_used = _matches(found, truths, any_name=False)
    detected, detected_used = _matches(found, truths, any_name=True)
    duration = float(times[-1] - times[0])
    quiet = max(0.0, duration - sum(x.end - x.start for x in truths))
    false = len(found) - sum(detected_used)
    latencies = [found[k][1] - truth.end + latency_extra[k]
                 for truth, k in zip(truths, detected, strict=True) if k is not None]
    labels = sorted({x.gesture for x in truths} | {g for g, _ in found}, key=label_order)
    columns = labels + [NONE]
    confusion = np.zeros((len(labels) + 1, len(columns)), dtype=int)
    for truth, k in zip(truths, detected, strict=True):
        confusion[labels.index(truth.gesture), columns.index(found[k][0]) if k is not None
                  else len(labels)] += 1
    for k, used in enumerate(detected_used):
        if not used:
            confusion[len(labels), labels.index(found[k][0])] += 1
    per_truth = Counter(sum(1 for g, at in found if x.start <= at <= x.end + TOLERANCE_S)
                        for x in truths)
    return {
        "method": method, "rate_hz": rate_hz, "gestures": len(truths),
        "detections": len(found),
        "detection_precision": _ratio(sum(detected_used), len(found)),
        "detection_recall": _ratio(sum(k is not None for k in detected), len(truths)),
        "named_precision": _ratio(sum(named_used), len(found)),
        "named_recall": _ratio(sum(k is not None for k in named), len(truths)),
        "false_detections": false,
        "non_gesture_minutes": round(quiet / 60.0, 3),
        "false_per_10_min": round(false / (quiet / 600.0), 3) if quiet > 0 else None,
        "declarations_per_gesture": {str(n): c for n, c in sorted(per_truth.items())},
        "latency_p50_s": round(float(np.median(latencies)), 3) if latencies else None,
        "latency_p90_s": round(float(np.percentile(latencies, 90)), 3) if latencies else None,
        "confusion": {"rows": labels + [NONE], "columns": columns,
                      "matrix": confusion.tolist()},
    }
