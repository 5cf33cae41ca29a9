"""The segmented method: cut the stream into motion segments (segmenter.py), then name
each closed segment once, with a reject option, off the control loop.

Building, from a set's epochs, recordings and non-gesture stretches:

1. The segmenter (segmenter_settings): thresholds from the data (segmenter.fit_settings)
   for the posture energy and the jerk energy (at a few heights, JERK_ON_SCALES), each
   with chain_s, the longest pause it leaves inside an epoch (chain_gap); with
   recordings, the option whose candidates match the epochs best (cut_quality). A
   six-channel set (with a gyroscope) keeps the posture energy.
2. Training candidates: each recording is resampled and cut by the segmenter exactly
   as the rig will cut it. Chains: a segment that begins within chain_s of the last one
   may continue it (a gesture split at a pause), so every run of consecutive segments
   so joined, up to max_s long, ending at a segment, is a candidate, each segment alone
   included (candidates, chain_samples: the segments with the samples between them).
   The candidate that matches an epoch best (intersection over union, at least
   MIN_IOU) performs it; a near match (NEAR_SHARE of the best) is left out; every other
   candidate is the null class: the first part of a gesture split by a pause, its
   rest, the moves out of it, motion in the non-gesture stretches (cut the same way).
   Partial gestures join the null class too: the first PARTIAL_SHARE of every
   performance. Without recordings, each epoch is cut on its own.
3. The classifier: the best offline method (classifiers.TwoViewMiniRocket: MiniRocket
   features of a shape view and a timing view, one ridge classifier) over the gestures
   and the null class. The margin: the ridge's leave-one-out decision values (a
   performance and its partial left out together, ridge.leave_groups_out) give each
   training segment the name it would get unseen; the margin over the runner-up (the
   null class included) and a bias taken off the null class's score (NULL_BIASES) are
   those that keep the most right names for the fewest wrong ones (a wrong one counts
   WRONG_COST right ones: a false Circle switches the mode).

Recognising: the segmenter runs per sample on the caller's thread (O(1)); a closed
segment goes to a worker thread through a queue. The worker keeps the segments not yet
named that the new one may continue (chain_tail) and classifies every candidate ending
at it in one pass; its decision comes back on a later push: a gesture (GestureEvent, t
the segment's last sample) when some candidate's best class is a gesture by at least
the margin (the widest such), nothing otherwise. What is named is not chained again:
one declaration per performance. The push never waits for the
classifier. The classifier is fitted once per process for the same training segments
(cached, as verified.py caches its second opinion), when the first recognizer of a set
is made.

The model travels as templates: one per gesture (its median training segment as the
signal, the classifier's training segments of that gesture in its meta), the null
segments, segmenter settings, margin and null bias in the first template's meta.
"""

from __future__ import annotations

import hashlib
import queue
import threading
import time
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import pairwise

import numpy as np

from server.recognition.channels import IMU_CHANNEL_SCALE
from server.recognition.classifiers import TwoViewMiniRocket
from server.recognition.replay import Labelled, Stream
from server.recognition.segmenter import (
    ENERGIES,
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
NULL_BIASES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.8)
WRONG_COST = 2.0
MIN_SEGMENT = 4  # samples: anything shorter is not classified
CLASSIFIERS_KEPT = 4  # fitted classifiers cached per process
DECIMALS = 5  # training segments as stored
MIN_IOU = 0.1  # a candidate performs an epoch it matches at least this well...
NEAR_SHARE = 0.7  # ...and one matching it this share as well is left out of training
CHAIN_PERCENTILE = 95
# The jerk energy's thresholds tried, times those fit_settings gives: a gesture's slow
# parts have little jerk, and the lower bars may find them.
JERK_ON_SCALES = (1.0, 0.25, 0.06)
CHAIN_FACTOR = 1.2


@dataclass
class SegmentModel:
    rate_hz: float
    settings: SegmenterSettings
    segments: list[np.ndarray]  # training segments, (n, channels) each
    labels: list[str]  # their classes (NULL for the null class)
    margin: float = 0.0
    null_bias: float = 0.0  # taken off the null class's score (choose_margin)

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
                             "null_bias": self.null_bias,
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
                   segments, labels, float(first.get("margin", 0.0)),
                   float(first.get("null_bias", 0.0)))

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
        fitted = SegmentClassifier(self.segments, self.labels, self.margin, self.null_bias)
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
                 margin: float = 0.0, null_bias: float = 0.0) -> None:
        if len(set(labels)) < 2:
            raise ValueError("the segment classifier needs at least two classes (gestures "
                             "or a null class)")
        self.margin = margin
        self.null_bias = null_bias
        self.model = TwoViewMiniRocket()
        self.model.fit(list(segments), list(labels))
        self.classes = [str(c) for c in self.model.ridge.fitted_classes]

    def scores(self, segments: Sequence[np.ndarray]) -> np.ndarray:
        return biased(self.model.ridge.decision_function(self.model.features(list(segments))),
                      self.classes, self.null_bias)

    def decide(self, segment: np.ndarray) -> tuple[str | None, float, float]:
        """(gesture or None, its score, the runner-up's)."""
        return decide(self.scores([segment])[0], self.classes, self.margin)

    def decide_many(self, segments: Sequence[np.ndarray]
                    ) -> list[tuple[str | None, float, float]]:
        """decide() of each, in one pass of the features."""
        return [decide(row, self.classes, self.margin) for row in self.scores(segments)]


def biased(scores: np.ndarray, classes: Sequence[str], null_bias: float) -> np.ndarray:
    """The decision values with null_bias taken off the null class's (a copy)."""
    out = np.array(scores, dtype=float)
    if NULL in classes:
        out[..., list(classes).index(NULL)] -= null_bias
    return out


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


def chain_samples(chain: Sequence[Segment]) -> np.ndarray:
    """The samples of consecutive segments as one candidate: each segment, and between
    two the samples of their gap (Segment.gap)."""
    parts = [chain[0].samples]
    for segment in chain[1:]:
        if segment.gap is not None:
            parts.append(segment.gap)
        parts.append(segment.samples)
    return np.concatenate(parts)


def chain_tail(chain: list[Segment], segment: Segment, rate_hz: float,
               settings: SegmenterSettings) -> list[Segment]:
    """The segments a new one may be joined with (module notes, chains): the run of
    the last ones it follows within chain_s, its span at most max_s, and itself."""
    if segment.gap is None:
        return [segment]
    out = chain + [segment]
    longest = settings.max_s * rate_hz
    while len(out) > 1 and segment.end - out[0].start > longest:
        out.pop(0)
    return out


def candidates(segments: Sequence[Segment], rate_hz: float, settings: SegmenterSettings
               ) -> list[tuple[int, int]]:
    """(first, last) indices of every candidate of a whole stream's segments: each run
    of consecutive segments that chain_tail would join, ending at each segment."""
    out, chain = [], []  # type: ignore[var-annotated]
    positions: dict[int, int] = {}
    for j, segment in enumerate(segments):
        chain = chain_tail(chain, segment, rate_hz, settings)
        positions[id(segment)] = j
        for first in chain:
            out.append((positions[id(first)], j))
    return out


def _iou(a: tuple[float, float], b: tuple[float, float]) -> float:
    overlap = min(a[1], b[1]) - max(a[0], b[0])
    return max(0.0, overlap) / (max(a[1], b[1]) - min(a[0], b[0]))


def label_candidates(segments: Sequence[Segment], pairs: list[tuple[int, int]],
                     epochs: Sequence[tuple[str, float, float]], rate_hz: float
                     ) -> list[str | None]:
    """The class of each candidate (module notes, step 2): an epoch's gesture for the
    candidate that matches it best (intersection over union at least MIN_IOU), the null
    class for the others, None (left out of training) for a near match of an epoch
    (NEAR_SHARE of its best one's): neither it nor its absence tells anything."""
    step = 1.0 / rate_hz
    spans = [(segments[i].t_start, segments[j].t_end + step) for i, j in pairs]
    ious = np.array([[_iou(span, (start, end + step)) for _, start, end in epochs]
                     for span in spans]).reshape(len(spans), len(epochs))
    out: list[str | None] = [NULL] * len(pairs)
    if not len(epochs) or not len(pairs):
        return out
    best = ious.max(axis=0)
    for k in np.argsort(-best):
        if best[k] < MIN_IOU:
            break
        owner = int(np.argmax(ious[:, k]))
        if out[owner] == NULL and ious[owner].max() == ious[owner, k]:
            out[owner] = epochs[int(k)][0]
    for c in range(len(pairs)):
        if out[c] == NULL and (ious[c] >= NEAR_SHARE * np.maximum(best, MIN_IOU)).any():
            out[c] = None
    return out


def _cut_candidates(samples: np.ndarray, t0: float, rate_hz: float,
                    settings: SegmenterSettings,
                    epochs: Sequence[tuple[str, float, float]]
                    ) -> tuple[list[np.ndarray], list[str]]:
    cut = segment_all(samples, rate_hz, settings, t0)
    pairs = candidates(cut, rate_hz, settings)
    labels = label_candidates(cut, pairs, epochs, rate_hz)
    kept = [(chain_samples(cut[i: j + 1]), label) for (i, j), label
            in zip(pairs, labels, strict=True) if label is not None]
    return [k[0] for k in kept], [str(k[1]) for k in kept]


def _padded(epoch: np.ndarray, rate_hz: float) -> np.ndarray:
    epoch = np.asarray(epoch, dtype=float).reshape(len(epoch), -1)
    pad = int(round(0.5 * rate_hz))
    return np.concatenate([np.repeat(epoch[:1], pad, 0), epoch, np.repeat(epoch[-1:], pad, 0)])


def training_segments(epochs: dict[str, list[np.ndarray]], rate_hz: float,
                      settings: SegmenterSettings, null_stretches: Sequence[np.ndarray],
                      streams: Sequence[Stream] | None
                      ) -> tuple[list[np.ndarray], list[str], list[int]]:
    """(segments, classes, groups): the candidates of the recordings (or of each epoch
    cut on its own) and of the non-gesture stretches, labelled (label_candidates), and
    the partials; a performance and its partial share a group."""
    segments: list[np.ndarray] = []
    labels: list[str] = []
    if streams:
        for stream in streams:
            times, samples = _resampled(stream, rate_hz)
            if len(samples) < 2:
                continue
            found, named = _cut_candidates(samples, float(times[0]), rate_hz, settings,
                                           [(e.gesture, e.start, e.end) for e in stream[2]])
            segments += found
            labels += named
    else:
        pad = 0.5
        for gesture, items in epochs.items():
            for epoch in items:
                padded = _padded(epoch, rate_hz)
                span = (gesture, pad, pad + (len(padded) - 1) / rate_hz - 2 * pad)
                found, named = _cut_candidates(padded, 0.0, rate_hz, settings, [span])
                segments += found
                labels += named
    for stretch in null_stretches:
        found, _ = _cut_candidates(np.asarray(stretch, dtype=float), 0.0, rate_hz,
                                   settings, [])
        segments += found
        labels += [NULL] * len(found)
    groups = list(range(len(segments)))
    for i, (segment, label) in enumerate(zip(list(segments), list(labels), strict=True)):
        n = int(round(PARTIAL_SHARE * len(segment)))
        if label != NULL and n >= MIN_SEGMENT:
            segments.append(segment[:n])
            labels.append(NULL)
            groups.append(i)
    keep = [i for i, s in enumerate(segments) if len(s) >= MIN_SEGMENT]
    return [segments[i] for i in keep], [labels[i] for i in keep], [groups[i] for i in keep]


def cut_quality(streams: Sequence[Stream], rate_hz: float, settings: SegmenterSettings
                ) -> float:
    """How well a segmenter's candidates match the recordings' epochs: the mean over the
    epochs of the best intersection over union of a candidate with it."""
    scores: list[float] = []
    step = 1.0 / rate_hz
    for stream in streams:
        times, samples = _resampled(stream, rate_hz)
        if len(samples) < 2:
            continue
        cut = segment_all(samples, rate_hz, settings, float(times[0]))
        spans = [(cut[i].t_start, cut[j].t_end + step)
                 for i, j in candidates(cut, rate_hz, settings)]
        for e in stream[2]:
            scores.append(max((_iou(s, (e.start, e.end + step)) for s in spans),
                              default=0.0))
    return float(np.mean(scores)) if scores else 0.0


def chain_gap(streams: Sequence[Stream] | None, epochs: Sequence[np.ndarray],
              rate_hz: float, settings: SegmenterSettings) -> float:
    """chain_s: the longest pause the segmenter leaves inside an epoch (the gaps
    between the segments over one epoch of the recordings, or of each epoch cut on its
    own; their CHAIN_PERCENTILE, times CHAIN_FACTOR), at most half of max_s."""
    wide = replace(settings, chain_s=0.0)
    gaps: list[float] = []
    cuts: list[tuple[list[Segment], list[Labelled] | None]]
    if streams:
        cuts = []
        for stream in streams:
            times, samples = _resampled(stream, rate_hz)
            if len(samples) >= 2:
                cuts.append((segment_all(samples, rate_hz, wide, float(times[0])),
                             stream[2]))
    else:
        cuts = [(segment_all(_padded(e, rate_hz), rate_hz, wide), None) for e in epochs]
    for cut, labelled in cuts:
        spans = [(e.start, e.end) for e in labelled] if labelled is not None \
            else [(-np.inf, np.inf)]
        for start, end in spans:
            inside = [s for s in cut if s.t_end >= start and s.t_start <= end]
            gaps += [b.t_start - a.t_end for a, b in pairwise(inside)]
    if not gaps:
        return 0.0
    return float(min(settings.max_s / 2.0,
                     CHAIN_FACTOR * np.percentile(gaps, CHAIN_PERCENTILE) + 1.0 / rate_hz))


def segmenter_settings(epochs: dict[str, list[np.ndarray]], rate_hz: float,
                       null_stretches: Sequence[np.ndarray],
                       streams: Sequence[Stream] | None) -> tuple[SegmenterSettings, dict]:
    """The set's segmenter (module notes, step 1): for each energy, thresholds from the
    data (and lower ones for the jerk energy, JERK_ON_SCALES) and chain_s; with
    recordings, the one whose candidates match their epochs best (cut_quality), else
    the posture energy. (settings, {option: quality})."""
    every = [e for items in epochs.values() for e in items]
    options, quality = {}, {}
    imu = bool(every) and np.asarray(every[0]).reshape(len(every[0]), -1).shape[1] \
        == len(IMU_CHANNEL_SCALE)
    # A gyroscope sees a gesture's motion about any posture: the posture energy then.
    for energy in ENERGIES if streams and not imu else ("posture",):
        for scale in JERK_ON_SCALES if energy == "jerk" else (1.0,):
            settings = fit_settings(every, null_stretches, rate_hz, energy, scale)
            settings = replace(settings, chain_s=chain_gap(streams, every, rate_hz,
                                                           settings))
            name = energy if scale == 1.0 else f"{energy} x{scale:g}"
            options[name] = settings
            quality[name] = cut_quality(streams, rate_hz, settings) if streams else 0.0
    chosen = max(options, key=lambda name: quality[name])
    return options[chosen], quality


def choose_margin(scores: np.ndarray, classes: Sequence[str], labels: Sequence[str]
                  ) -> tuple[float, float]:
    """(margin, null bias) of MARGINS and NULL_BIASES that keep the most right names for
    the fewest wrong ones over the (left-out) decision values: a training set holds
    many more null candidates than performances, which leans the ridge towards the null
    class; the bias takes that lean off as far as it pays."""
    best, best_value = (0.0, 0.0), -np.inf
    for null_bias in NULL_BIASES:
        rows = biased(scores, classes, null_bias)
        for margin in MARGINS:
            right = wrong = 0
            for row, label in zip(rows, labels, strict=True):
                name, _, _ = decide(row, classes, margin)
                if name is None:
                    continue
                right += name == label
                wrong += name != label
            value = right - WRONG_COST * wrong
            if value > best_value:
                best, best_value = (margin, null_bias), value
    return best


def build_segmented(epochs: dict[str, list[np.ndarray]], rate_hz: float,
                    null_stretches: list[np.ndarray] | None = None,
                    streams: list[Stream] | None = None) -> tuple[SegmentModel, dict]:
    """(model, report) of the segmented method (module notes)."""
    null_stretches = null_stretches or []
    settings, quality = segmenter_settings(epochs, rate_hz, null_stretches, streams)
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
    margin, null_bias = choose_margin(left_out, classifier.classes, labels)
    classifier.margin, classifier.null_bias = margin, null_bias
    left_out = biased(left_out, classifier.classes, null_bias)
    model = SegmentModel(rate_hz, settings, segments, labels, margin, null_bias)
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
        "segmenter": settings.to_json(), "cut_quality": quality, "margin": margin,
        "null_bias": null_bias,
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


def best_decision(decisions: Sequence[tuple[str | None, float, float]]
                  ) -> tuple[str | None, float, float]:
    """Of the decisions on a segment's candidates, the named one with the widest margin
    over its runner-up; (None, ...) when none is named."""
    named = [d for d in decisions if d[0] is not None]
    if not named:
        return max(decisions, key=lambda d: d[1] - d[2])
    return max(named, key=lambda d: d[1] - d[2])


def _work(inbox: queue.Queue, outbox: queue.Queue, classify_many, rate_hz: float,  # noqa: ANN001
          settings: SegmenterSettings) -> None:
    """The worker: decide each segment handed over, with the unnamed segments before it
    that it may continue (chain_tail), until told to stop (None). It holds no reference
    to the recognizer, so that one dropped lets its worker go."""
    chain: list[Segment] = []
    current = None
    while True:
        item = inbox.get()
        if item is None:
            return
        generation, segment = item
        if generation != current:
            chain, current = [], generation
        chain = chain_tail(chain, segment, rate_hz, settings)
        started = time.perf_counter()
        try:
            decisions = classify_many([chain_samples(chain[k:]) for k in range(len(chain))])
            name, score, runner = best_decision(decisions)
        except Exception as exc:  # noqa: BLE001 - one bad segment must not stop recognising
            outbox.put((generation, segment, None, 0.0, 0.0, 0.0, repr(exc)))
            continue
        if name is not None:
            chain = []  # what is named is not named again
        outbox.put((generation, segment, name, score, runner, time.perf_counter() - started,
                    None))


class SegmentedRecognizer:
    """Streaming recognizer of a SegmentModel, pushed like Spotter (module notes)."""

    def __init__(self, model: SegmentModel, rate_hz: float, classify=None) -> None:  # noqa: ANN001
        """classify: segment samples -> (gesture or None, score, runner-up); by default
        the model's fitted classifier, all of a segment's candidates in one pass (tests
        give a slow one)."""
        if abs(model.rate_hz - rate_hz) > 1e-9:
            raise ValueError(f"the model is at {model.rate_hz} Hz, the recognizer at "
                             f"{rate_hz}")
        self.model = model
        self.rate_hz = rate_hz
        self.segmenter = MotionSegmenter(model.channels, rate_hz, model.settings)
        self._classify_many = (model.classifier().decide_many if classify is None
                               else lambda candidates: [classify(c) for c in candidates])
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
                                        args=(self._inbox, self._outbox, self._classify_many,
                                              self.rate_hz, self.model.settings))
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
