"""The segmented method: cut the stream into motion segments (segmenter.py), then name
each closed segment once, with a reject option, off the control loop.

Building, from a set's epochs, recordings and non-gesture stretches:

1. Segmenter thresholds from the data (segmenter.fit_settings).
2. Training segments: each recording is resampled and cut by the segmenter exactly as
   the rig will cut it. A segment is a performance of an epoch's gesture when it is the
   first segment to overlap that epoch and starts before START_SHARE of it has passed
   (the motion into a gesture and its first burst); every other segment is the null
   class: the moves out of a gesture, the rest of a gesture split by a pause, motion in
   the non-gesture stretches (cut the same way). Partial gestures join the null class
   too: the first PARTIAL_SHARE of every performance. Without recordings, each epoch is
   cut on its own.
3. The classifier: the best offline method (classifiers.TwoViewMiniRocket: MiniRocket
   features of a shape view and a timing view, one ridge classifier) over the gestures
   and the null class. The margin: the ridge's leave-one-out decision values (a
   performance and its partial left out together, ridge.leave_groups_out) give each
   training segment the name it would get unseen; the margin over the runner-up (the
   null class included) is the one of MARGINS that keeps the most right names for the
   fewest wrong ones (a wrong one counts WRONG_COST right ones: a false Circle switches
   the mode).

Recognising: the segmenter runs per sample on the caller's thread (O(1)); a closed
segment goes to a worker thread through a queue, and its decision comes back on a later
push: a gesture (GestureEvent, t the segment's last sample) when the best class is a
gesture by at least the margin, nothing otherwise. The push never waits for the
classifier. The classifier is fitted once per process for the same training segments
(cached, as verified.py caches its second opinion), when the first recognizer of a set
is made.

The model travels as templates: one per gesture (its median training segment as the
signal, the classifier's training segments of that gesture in its meta), the null
segments, segmenter settings and margin in the first template's meta.
"""

from __future__ import annotations

import hashlib
import queue
import threading
import time
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from server.recognition.classifiers import TwoViewMiniRocket
from server.recognition.replay import Stream
from server.recognition.segmenter import (
    MotionSegmenter,
    Segment,
    SegmenterSettings,
    fit_settings,
    segment_all,
)
from server.recognition.spotter import GestureEvent
from server.recognition.template import Template
from server.sensing.resample import FixedRateResampler

METHOD = "segmented"
NULL = "\0null"  # the null class's label (no gesture's name)
START_SHARE = 0.3
PARTIAL_SHARE = 0.4
MARGINS = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5)
WRONG_COST = 2.0
MIN_SEGMENT = 4  # samples: anything shorter is not classified
CLASSIFIERS_KEPT = 4  # fitted classifiers cached per process
DECIMALS = 5  # training segments as stored


@dataclass
class SegmentModel:
    rate_hz: float
    settings: SegmenterSettings
    segments: list[np.ndarray]  # training segments, (n, channels) each
    labels: list[str]  # their classes (NULL for the null class)
    margin: float = 0.0

    @property
    def gestures(self) -> list[str]:
        return list(dict.fromkeys(label for label in self.labels if label != NULL))

    @property
    def channels(self) -> int:
        return int(self.segments[0].shape[1])

    def to_templates(self) -> list[Template]:
        out: list[Template] = []
        for gesture in self.gestures:
            mine = [s for s, label in zip(self.segments, self.labels, strict=True)
                    if label == gesture]
            median = sorted(mine, key=len)[len(mine) // 2]
            meta: dict[str, object] = {
                "method": METHOD, "segments": [np.round(s, DECIMALS).tolist() for s in mine]}
            if not out:
                meta.update({"segmenter": self.settings.to_json(), "margin": self.margin,
                             "null_segments": [np.round(s, DECIMALS).tolist() for s, label
                                               in zip(self.segments, self.labels,
                                                      strict=True) if label == NULL]})
            out.append(Template(gesture, median, self.rate_hz, 0.0, len(mine), meta))
        return out

    @classmethod
    def from_templates(cls, templates: Sequence[Template]) -> SegmentModel:
        if not templates:
            raise ValueError("a segmented template set needs at least one template")
        first = templates[0].meta
        if "segmenter" not in first:
            raise ValueError("segmented templates: the first one carries no segmenter "
                             "settings (stored by another version?)")
        segments, labels = [], []
        for t in templates:
            for s in t.meta["segments"]:
                segments.append(np.asarray(s, dtype=float).reshape(len(s), -1))
                labels.append(t.name)
        for s in first.get("null_segments", []):
            segments.append(np.asarray(s, dtype=float).reshape(len(s), -1))
            labels.append(NULL)
        return cls(templates[0].rate_hz, SegmenterSettings.from_json(first["segmenter"]),
                   segments, labels, float(first.get("margin", 0.0)))

    def key(self) -> bytes:
        digest = hashlib.sha256()
        for s, label in zip(self.segments, self.labels, strict=True):
            digest.update(label.encode() + b"\0" + np.ascontiguousarray(s).tobytes())
        return digest.digest()

    def classifier(self) -> SegmentClassifier:
        """The fitted classifier, once per process for the same training segments."""
        key = self.key()
        with _lock:
            if key in _classifiers:
                _classifiers.move_to_end(key)
                return _classifiers[key]
        fitted = SegmentClassifier(self.segments, self.labels, self.margin)
        with _lock:
            kept = _classifiers.setdefault(key, fitted)
            while len(_classifiers) > CLASSIFIERS_KEPT:
                _classifiers.popitem(last=False)
            return kept


_classifiers: OrderedDict[bytes, SegmentClassifier] = OrderedDict()
_lock = threading.Lock()


class SegmentClassifier:
    """Names a segment, or refuses to: the best offline method over the gestures and a
    null class, with a margin (module notes)."""

    def __init__(self, segments: Sequence[np.ndarray], labels: Sequence[str],
                 margin: float = 0.0) -> None:
        if len(set(labels)) < 2:
            raise ValueError("the segment classifier needs at least two classes (gestures "
                             "or a null class)")
        self.margin = margin
        self.model = TwoViewMiniRocket()
        self.model.fit(list(segments), list(labels))
        self.classes = [str(c) for c in self.model.ridge.fitted_classes]

    def scores(self, segments: Sequence[np.ndarray]) -> np.ndarray:
        return self.model.ridge.decision_function(self.model.features(list(segments)))

    def decide(self, segment: np.ndarray) -> tuple[str | None, float, float]:
        """(gesture or None, its score, the runner-up's)."""
        return decide(self.scores([segment])[0], self.classes, self.margin)


def decide(scores: np.ndarray, classes: Sequence[str], margin: float
           ) -> tuple[str | None, float, float]:
    order = np.argsort(scores)[::-1]
    best, runner = float(scores[order[0]]), float(scores[order[1]])
    name = classes[int(order[0])]
    if name == NULL or best - runner < margin:
        return None, best, runner
    return name, best, runner


# Building --------------------------------------------------------------------------------


def _resampled(stream: Stream, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, samples) of a recording on the fixed-rate grid, as the rig's pipeline."""
    times, samples, _ = stream
    samples = np.asarray(samples, dtype=float)
    resampler = FixedRateResampler(rate_hz, samples.shape[1], max_gap=float("inf"))
    out_t, out = [], []
    for t, row in zip(times, samples.tolist(), strict=True):
        for grid_t, values in resampler.push(float(t), row):
            out_t.append(grid_t)
            out.append(values)
    return np.array(out_t), np.array(out, dtype=float).reshape(len(out), samples.shape[1])


def performed_epochs(segments: list[Segment], epochs: list[tuple[str, float, float]]
                     ) -> list[int | None]:
    """The epoch each segment of a recording performs (module notes, step 2), by its
    index in epochs ((gesture, start s, end s)), or None: the null class."""
    owners: list[int | None] = [None] * len(segments)
    for k, (_, start, end) in enumerate(epochs):
        latest = start + START_SHARE * (end - start)
        for i, segment in enumerate(segments):
            if segment.t_end < start or segment.t_start > end:
                continue
            if segment.t_start <= latest and owners[i] is None:
                owners[i] = k
            break  # only the first segment to overlap it
    return owners


def label_segments(segments: list[Segment], epochs: list[tuple[str, float, float]]
                   ) -> list[str]:
    """The class of each segment of a recording (module notes, step 2); epochs are
    (gesture, start s, end s)."""
    return [NULL if k is None else epochs[k][0] for k in performed_epochs(segments, epochs)]


def recording_cuts(stream: Stream, rate_hz: float, settings: SegmenterSettings) -> dict:
    """The segmenter's cuts on a recording (times s, raw samples, labelled epochs),
    resampled and cut as the rig and a build cut it, against its epochs: each segment
    (start_s, end_s of its first and last sample, on the recording's clock) with the
    epoch it performs (performed_epochs; null: none), and each epoch with its segment,
    or why it has none: "none" (no segment overlaps it: its motion stayed under the
    thresholds, or was shorter than min_s or longer than max_s), "late" (the first
    segment over it starts after START_SHARE of it), "merged" (that segment performs an
    earlier epoch: one segment over both)."""
    times, _, labelled = stream
    spans = [(e.gesture, e.start, e.end) for e in labelled]
    grid_t, samples = _resampled(stream, rate_hz) if len(times) >= 2 else (
        np.zeros(0), np.zeros((0, 1)))
    cut = segment_all(samples, rate_hz, settings, float(grid_t[0])) if len(samples) >= 2 \
        else []
    owners = performed_epochs(cut, spans)
    performs = {k: i for i, k in enumerate(owners) if k is not None}
    epochs = []
    for k, (gesture, start, end) in enumerate(spans):
        why = None
        if k not in performs:
            first = next((i for i, s in enumerate(cut)
                          if not (s.t_end < start or s.t_start > end)), None)
            owner = None if first is None else owners[first]
            why = "none" if first is None else "merged" if owner is not None and owner < k \
                else "late"
        epochs.append({"index": k, "gesture": gesture, "start_s": start, "end_s": end,
                       "segment": performs.get(k), "why": why})
    segments = [{"start_s": round(s.t_start, 4), "end_s": round(s.t_end, 4),
                 "epoch": owner, "gesture": None if owner is None else spans[owner][0]}
                for s, owner in zip(cut, owners, strict=True)]
    return {"rate_hz": rate_hz, "settings": settings.to_json(), "segments": segments,
            "epochs": epochs, "found": len(segments), "labelled": len(spans),
            "matched": len(performs)}


def training_segments(epochs: dict[str, list[np.ndarray]], rate_hz: float,
                      settings: SegmenterSettings, null_stretches: Sequence[np.ndarray],
                      streams: Sequence[Stream] | None
                      ) -> tuple[list[np.ndarray], list[str], list[int]]:
    """(segments, classes, groups): a performance and its partial share a group."""
    segments, labels = [], []
    if streams:
        for stream in streams:
            times, samples = _resampled(stream, rate_hz)
            if len(samples) < 2:
                continue
            cut = segment_all(samples, rate_hz, settings, float(times[0]))
            found = label_segments(cut, [(e.gesture, e.start, e.end) for e in stream[2]])
            segments += [s.samples for s in cut]
            labels += found
    else:
        pad = int(round(0.5 * rate_hz))
        for gesture, items in epochs.items():
            for epoch in items:
                epoch = np.asarray(epoch, dtype=float).reshape(len(epoch), -1)
                padded = np.concatenate([np.repeat(epoch[:1], pad, 0), epoch,
                                         np.repeat(epoch[-1:], pad, 0)])
                cut = segment_all(padded, rate_hz, settings)
                if cut:
                    segments.append(cut[0].samples)
                    labels.append(gesture)
                    segments += [s.samples for s in cut[1:]]
                    labels += [NULL] * (len(cut) - 1)
    for stretch in null_stretches:
        cut = segment_all(stretch, rate_hz, settings)
        segments += [s.samples for s in cut]
        labels += [NULL] * len(cut)
    groups = list(range(len(segments)))
    for i, (segment, label) in enumerate(zip(list(segments), list(labels), strict=True)):
        n = int(round(PARTIAL_SHARE * len(segment)))
        if label != NULL and n >= MIN_SEGMENT:
            segments.append(segment[:n])
            labels.append(NULL)
            groups.append(i)
    keep = [i for i, s in enumerate(segments) if len(s) >= MIN_SEGMENT]
    return [segments[i] for i in keep], [labels[i] for i in keep], [groups[i] for i in keep]


def choose_margin(scores: np.ndarray, classes: Sequence[str], labels: Sequence[str]
                  ) -> float:
    """The margin of MARGINS that keeps the most right names for the fewest wrong
    ones over the (left-out) decision values."""
    best, best_value = 0.0, -np.inf
    for margin in MARGINS:
        right = wrong = 0
        for row, label in zip(scores, labels, strict=True):
            name, _, _ = decide(row, classes, margin)
            if name is None:
                continue
            right += name == label
            wrong += name != label
        value = right - WRONG_COST * wrong
        if value > best_value:
            best, best_value = margin, value
    return best


def build_segmented(epochs: dict[str, list[np.ndarray]], rate_hz: float,
                    null_stretches: list[np.ndarray] | None = None,
                    streams: list[Stream] | None = None) -> tuple[SegmentModel, dict]:
    """(model, report) of the segmented method (module notes)."""
    null_stretches = null_stretches or []
    every = [e for items in epochs.values() for e in items]
    settings = fit_settings(every, null_stretches, rate_hz)
    segments, labels, groups = training_segments(epochs, rate_hz, settings, null_stretches,
                                                 streams)
    # As stored (to_templates): a stored set's classifier is then the one cached here.
    segments = [np.round(s, DECIMALS) for s in segments]
    named = sorted({label for label in labels if label != NULL})
    missing = sorted(set(epochs) - set(named))
    if len(set(labels)) < 2:
        raise ValueError(f"segmented: the segmenter found {len(segments)} segment(s) of "
                         f"{len(set(labels))} class(es) in the recordings; at least two "
                         "classes are needed")
    classifier = SegmentClassifier(segments, labels)
    left_out = classifier.model.ridge.leave_groups_out(
        classifier.model.features(segments), np.asarray(labels), np.asarray(groups))
    margin = choose_margin(left_out, classifier.classes, labels)
    classifier.margin = margin
    model = SegmentModel(rate_hz, settings, segments, labels, margin)
    with _lock:
        _classifiers[model.key()] = classifier
    decided = [decide(row, classifier.classes, margin)[0] for row in left_out]
    gestures = [i for i, label in enumerate(labels) if label != NULL]
    confusion = np.zeros((len(named), len(named)), dtype=int)
    rejected = [0] * len(named)
    for i in gestures:
        guess = decided[i]
        if guess is None:
            rejected[named.index(labels[i])] += 1
        else:
            confusion[named.index(labels[i]), named.index(guess)] += 1
    report = {
        "segmenter": settings.to_json(), "margin": margin,
        "labels": named, "confusion": confusion.tolist(), "rejected": rejected,
        "segments": {label: labels.count(label) for label in named},
        "null_segments": labels.count(NULL),
        "gestures_without_segments": missing,
        "loo_named": sum(decided[i] == labels[i] for i in gestures) / max(1, len(gestures)),
        "loo_false": sum(decided[i] is not None for i, label in enumerate(labels)
                         if label == NULL),
    }
    return model, report


# Recognising -----------------------------------------------------------------------------


def _work(inbox: queue.Queue, outbox: queue.Queue, classify) -> None:  # noqa: ANN001
    """The worker: decide each segment handed over, until told to stop (None). It holds
    no reference to the recognizer, so that one dropped lets its worker go."""
    while True:
        item = inbox.get()
        if item is None:
            return
        generation, segment = item
        started = time.perf_counter()
        try:
            name, score, runner = classify(segment.samples)
        except Exception as exc:  # noqa: BLE001 - one bad segment must not stop recognising
            outbox.put((generation, segment, None, 0.0, 0.0, 0.0, repr(exc)))
            continue
        outbox.put((generation, segment, name, score, runner, time.perf_counter() - started,
                    None))


class SegmentedRecognizer:
    """Streaming recognizer of a SegmentModel, pushed like Spotter (module notes)."""

    def __init__(self, model: SegmentModel, rate_hz: float, classify=None) -> None:  # noqa: ANN001
        """classify: segment samples -> (gesture or None, score, runner-up); by default
        the model's fitted classifier (tests give a slow one)."""
        if abs(model.rate_hz - rate_hz) > 1e-9:
            raise ValueError(f"the model is at {model.rate_hz} Hz, the recognizer at "
                             f"{rate_hz}")
        self.model = model
        self.rate_hz = rate_hz
        self.segmenter = MotionSegmenter(model.channels, rate_hz, model.settings)
        self._classify = classify or model.classifier().decide
        self._inbox: queue.Queue = queue.Queue()
        self._outbox: queue.Queue = queue.Queue()
        self._worker: threading.Thread | None = None
        self._generation = 0
        self.pending = 0  # segments handed over and not yet decided
        self.decision_s: list[float] = []  # the worker's time per decided segment
        self.last_decision_s = 0.0  # of the last gesture returned
        self.errors: list[str] = []

    def _start(self) -> None:
        self._worker = threading.Thread(target=_work, name="segment-classifier", daemon=True,
                                        args=(self._inbox, self._outbox, self._classify))
        self._worker.start()
        weakref.finalize(self, self._inbox.put, None)

    def reset(self) -> None:
        """Back to no stream; decisions still to come for segments before it are
        dropped."""
        self.segmenter.reset()
        self._generation += 1
        self.pending = 0

    def close(self) -> None:
        """Stops the worker (a recognizer dropped stops it too)."""
        self._inbox.put(None)

    def push(self, sample: Sequence[float], t: float) -> GestureEvent | None:
        """One fixed-rate sample; a gesture when a decision has come back naming one."""
        segment = self.segmenter.push(sample, t)
        if segment is not None:
            if self._worker is None:
                self._start()
            self.pending += 1
            self._inbox.put((self._generation, segment))
        if not self.pending:
            return None
        return self._collect()

    def _collect(self) -> GestureEvent | None:
        while True:
            try:
                generation, segment, name, score, runner, seconds, error = \
                    self._outbox.get_nowait()
            except queue.Empty:
                return None
            if generation != self._generation:
                continue
            self.pending -= 1
            self.decision_s.append(seconds)
            if error is not None:
                self.errors.append(error)
            if name is not None:
                self.last_decision_s = seconds
                return GestureEvent(name, score, runner, segment.t_end)

    def wait_idle(self) -> None:
        """Blocks until the worker has decided every segment handed to it (for
        benchmarks replaying a stream faster than real time; never on the rig)."""
        while self.pending and self._outbox.empty():
            time.sleep(0.0005)
