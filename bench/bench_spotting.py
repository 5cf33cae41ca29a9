"""Streaming gesture spotting on the public gesture sets: the original method, the
verified one and the segmented one (segmented.py), side by side, on streams of test
examples embedded in non-gesture motion; then on six-channel watch streams of the wrist
model.

Data (`--data-dir DIR`, default the repository's copy in tests/data/ucr, which has the
Pebble sets whole and not the full Wiimote files; data_dir.py):

- GesturePebbleZ1, GesturePebbleZ2: one channel, a Pebble watch's z accelerometer axis.
  Units: m/s^2 by their range (|z| rarely above 9.8 when still, clipped at +-40, the
  sensor's +-4 g). Sign: the Pebble's z reads about -g with the watch face up, where
  the wrist model's reads +g; the data agree (median z over the examples -7.7 and -7.2
  m/s^2, the held-still gestures 1 and 5 near -9), so the model's z is negated for them.
  (Before December 2026 it was not: the non-gesture motion rested at +g, and every
  gesture began and ended with a 20 m/s^2 swing that no wrist makes.)
- Wiimote (3 axes): the archive's AllGestureWiimoteX/Y/Z files are NOT row-aligned (each
  axis was split into train and test and shuffled on its own: only 1 % of rows have the
  same length on the three axes). The three axes of one recording have the same length,
  and over train + test the multisets of (label, length) agree exactly, so a recording
  whose (label, length) is unique is paired without doubt: 542 of the 1000, about 54 per
  class. They are split as their X row is (train: 30 %). Units: g.
- Examples shorter than a quarter of their set's median length (recording glitches of 2
  to 8 samples) are left out; the table says how many remain.
- The archive gives no sampling rate; 100 Hz is assumed for both (the Wiimote's report
  rate; a Pebble gesture is then 2 s at the median). It sets the time scale of the
  non-gesture motion and the seconds below; the recognizers only see samples.

Non-gesture motion, in each set's channels and units: the rigid-body wrist model of
server/recognition/synthetic.py (rest, slow driving tilts up to about 45 degrees,
walking with its step bob and sway, walking while tilting), each stretch from a random
resting posture of the forearm, its accelerometer projected onto the set's axes (Pebble:
z; Wiimote: x, y, z), converted to the set's units and quantised to its resolution (taken
from the data). Stretches of different kinds are joined by 1 s cross-fades.

Streams: the test examples in random order, 2 to 5 s of non-gesture motion between them
(one kind per run of 20 examples, cycling through the four). The wrist moves from the
non-gesture posture to the example's first sample and back from its last over 0.5 to
1 s (minimum-jerk), and the non-gesture motion's fast part (steps, sensor noise) goes on
underneath the example. Plus 40 minutes of pure non-gesture motion (10 of each kind) for
the false-detection rate (until December 2026, 12: too few to tell 1 per 10 minutes
from none).

Training, as the Training page gives a build: the train split's examples are the epochs,
and a recording of them (embedded as the test ones are, in rest and tilting) is the
recording they come from; its stretches clear of the examples, and 2 minutes of rest and
tilting, are the non-gesture stretches. Walking is never shown to the recognizers. One
code path, the same defaults, for every set. The test streams have their own random
generator, so that what a build draws never changes them.

Naming ceiling: the offline best method (evaluation.py), trained on the train examples,
naming the test examples cut from the same stream at their true spans. No spotter names
more gestures rightly than a classifier told exactly where each one is, so a recall
target above it cannot be met by spotting better alone.

Decision on the true spans: the verified set's decision tests (within its gesture's DTW
limit, no other gesture's exemplar nearer, the second opinion naming it;
VerifiedSpotter.tests_on) on the same test examples cut at their true spans, and the
share passing all three: how much of what the decision itself turns away is left to the
candidate stage and the window guessing to lose.

Scoring, event level: a detection is true when its label is the gesture's and it is
declared between the gesture's start and 0.5 s after its end; each gesture takes at
most one detection; every other detection is false (wrong label, duplicate, or in
non-gesture motion). The 'any' columns score the same detections whatever gesture they
name: how well gestures are found, apart from how well they are told apart. Latency:
from the gesture's last sample to the declaration. 'DTW only': the verified method
without its second opinion (server/recognition/verified.py), side by side.
'repeat': performed gestures with more than one declaration (any name) in their
window; '/.95c': named recall over 0.95 x the naming ceiling (the target is 1.00 or
more). The segmented method decides off the loop: the replay lets its worker finish
each decision before the next sample and places the declaration where the rig would
make it, the worker's time for it later ('dec ms90': that time's 90th percentile).
Cost: the recognizer's push per sample, microseconds (median and 99th percentile).

Six-channel watch streams: sets built from the wrist model as the Training page builds
them (20 epochs per gesture of the templates' performers, sizes TRAIN_SIZES and speeds
TRAIN_SPEEDS; a recording of them in rest and in driving tilts; a minute each of rest
and tilting), tested on other performers (sizes and speeds outside those ranges), the
five gestures embedded in each kind of non-gesture motion, plus SYNTHETIC_NULL_MINUTES
of pure non-gesture motion per seed: Circle recall and precision, false Circles per
hour of that motion, all gestures' recall and precision, false detections per 10
minutes, latency p90.

Short runs while iterating: --sets (parts of set names), --methods, --null-minutes (of
each kind of pure non-gesture motion; the false-detection rate is then rougher) and
--no-watch (no six-channel watch streams or per-sample path). The targets hold for the
full run.

The last lines put it in the watch's terms: the rig's whole per-sample path
(bench_pipeline's measurement) with the synthetic starters (original method) and with
verified and segmented sets built from the wrist model (20 performances per gesture),
on the same stream, and how many samples took longer than a sample period.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import bench_pipeline
import data_dir
import numpy as np

from server.recognition.datasets import LabelledExamples, read_ucr, read_ucr_axis
from server.recognition.evaluation import label_order, make_classifier
from server.recognition.methods import (
    METHODS,
    TemplateSetLike,
    build_recognizer,
    check_method,
    make_spotter,
)
from server.recognition.replay import Labelled, Stream
from server.recognition.segmented import METHOD as SEGMENTED
from server.recognition.starters import load_starters
from server.recognition.synthetic import (
    GESTURES,
    SIM_RATE_HZ,
    distractor_motion,
    gesture_angles,
    gesture_duration,
    imu_from_motion,
    min_jerk,
    sample_at_rate,
    synth_gesture,
    synth_stream,
)
from server.recognition.verified import METHOD as VERIFIED
from server.recognition.verified import VerifiedModel, VerifiedSpotter
from server.sensing.attitude import STANDARD_GRAVITY
from server.training.template_sets import MIN_NULL_MS, NULL_MARGIN_MS

RATE_HZ = 100.0
KINDS = ("rest", "tilting", "walking", "walking+tilting")
TRAIN_NULL_KINDS = ("rest", "tilting")
TOLERANCE_S = 0.5
RAMP_S = (0.5, 1.0)  # s, the move into and out of a gesture
GAP_S = (2.0, 5.0)
RUN = 20  # examples per run of one non-gesture kind
NULL_MINUTES_PER_KIND = 10.0  # 40 min per set: a rate of 1 per 10 min is seen 4 times
TRAIN_NULL_S = 120.0
TEST_SEED = 1000
SYNTHETIC_SEEDS = 3
SYNTHETIC_RATE_HZ = 50.0
# The templates' performers (as the starters) and the test streams' others: smaller or
# larger, slower or quicker.
TRAIN_SIZES, TRAIN_SPEEDS = (0.8, 1.2), (0.85, 1.15)
TEST_SIZES, TEST_SPEEDS = ((0.65, 0.8), (1.2, 1.4)), ((0.7, 0.85), (1.15, 1.35))
SYNTHETIC_PER_GESTURE = 12  # per seed, in each test stream
SYNTHETIC_NULL_MINUTES = 20.0  # per seed, a quarter of each kind: an hour over 3 seeds


@dataclass(frozen=True)
class ChannelSpace:
    """How the wrist model's accelerometer maps onto a set's channels."""

    axes: tuple[int, ...]  # model accelerometer axes (0 x, 1 y, 2 z), one per channel
    unit: np.ndarray  # the set's units per m/s^2, per channel (its sign: the axis' sense)
    resolution: np.ndarray  # quantisation step per channel, in the set's units
    low: float  # the sensor's range (it clips), in the set's units
    high: float


@dataclass
class Dataset:
    name: str
    train: LabelledExamples
    test: LabelledExamples
    space: ChannelSpace
    dropped: int


def _resolution(examples: list[np.ndarray]) -> np.ndarray:
    stacked = np.concatenate(examples)
    out = []
    for channel in stacked.T:
        steps = np.diff(np.unique(channel))
        out.append(float(np.median(steps[steps > 1e-9])))
    return np.array(out)


def _drop_glitches(data: LabelledExamples, median: float) -> tuple[LabelledExamples, int]:
    keep = [i for i, e in enumerate(data.examples) if len(e) >= median / 4]
    return (LabelledExamples([data.examples[i] for i in keep], [data.labels[i] for i in keep],
                             data.source), len(data) - len(keep))


def _finish(name: str, train: LabelledExamples, test: LabelledExamples, axes: tuple[int, ...],
            unit: tuple[float, ...]) -> Dataset:
    median = float(np.median([len(e) for e in train.examples + test.examples]))
    train, dropped_train = _drop_glitches(train, median)
    test, dropped_test = _drop_glitches(test, median)
    values = np.concatenate(train.examples)
    space = ChannelSpace(axes, np.array(unit), _resolution(train.examples),
                         float(values.min()), float(values.max()))
    _check_orientation(name, space, values)
    return Dataset(name, train, test, space, dropped_train + dropped_test)


def _check_orientation(name: str, space: ChannelSpace, values: np.ndarray) -> None:
    """Where gravity dominates a channel of the data (|median| >= 0.5 g), the wrist
    model at rest must read it with the same sign: else every gesture in the streams
    starts and ends with a swing from one to the other."""
    rest = np.median(_motion("rest", 30.0, space, np.random.default_rng(0)), axis=0)
    data = np.median(values, axis=0)
    g = 0.5 * STANDARD_GRAVITY * np.abs(space.unit)
    wrong = [c for c in range(len(data)) if abs(data[c]) >= g[c]
             and np.sign(data[c]) != np.sign(rest[c])]
    if wrong:
        raise SystemExit(f"{name}: the wrist model at rest reads channel(s) {wrong} with "
                         f"the opposite sign to the data ({rest[wrong]} against "
                         f"{data[wrong]}); fix the ChannelSpace's unit signs")


def load_pebble(root: Path, name: str) -> Dataset:
    train = read_ucr([root / name / f"{name}_TRAIN.tsv"])
    test = read_ucr([root / name / f"{name}_TEST.tsv"])
    return _finish(name, train, test, (2,), (-1.0,))  # z reads -g face up (notes)


def load_wiimote(root: Path) -> Dataset:
    """The 3-axis recordings that can be paired without doubt (see the module notes)."""
    axes = []
    for axis in "XYZ":
        folder = root / f"AllGestureWiimote{axis}"
        rows = []
        for split in ("TRAIN", "TEST"):
            labels, series = read_ucr_axis(folder / f"AllGestureWiimote{axis}_{split}.tsv")
            rows += [(label, s, split) for label, s in zip(labels, series, strict=True)]
        axes.append(rows)
    keys = [Counter((label, len(s)) for label, s, _ in rows) for rows in axes]
    if not keys[0] == keys[1] == keys[2]:
        raise SystemExit("the Wiimote axis files do not hold the same recordings")
    by_key = [{(label, len(s)): (s, split) for label, s, split in rows} for rows in axes]
    train_x, train_y, test_x, test_y = [], [], [], []
    for key in sorted((k for k, n in keys[0].items() if n == 1),
                      key=lambda k: (int(k[0]), k[1])):
        parts = [d[key] for d in by_key]
        example = np.column_stack([p[0] for p in parts])
        if parts[0][1] == "TRAIN":
            train_x.append(example)
            train_y.append(key[0])
        else:
            test_x.append(example)
            test_y.append(key[0])
    source = "AllGestureWiimoteX/Y/Z (paired)"
    return _finish("Wiimote (3 axes)", LabelledExamples(train_x, train_y, source),
                   LabelledExamples(test_x, test_y, source), (0, 1, 2),
                   (1.0 / STANDARD_GRAVITY,) * 3)


WIIMOTE = tuple(f"AllGestureWiimote{axis}" for axis in "XYZ")


def datasets(root: Path) -> list[Dataset]:
    """The sets whose files are under root; the others are named as skipped."""
    out = []
    for names, load in ((("GesturePebbleZ1",), lambda: load_pebble(root, "GesturePebbleZ1")),
                        (("GesturePebbleZ2",), lambda: load_pebble(root, "GesturePebbleZ2")),
                        (WIIMOTE, lambda: load_wiimote(root))):
        if absent := data_dir.missing(root, names):
            data_dir.report_skipped(root, "/".join(names), absent)
        else:
            out.append(load())
    return out


# Non-gesture motion ----------------------------------------------------------------------


def _motion(kind: str, seconds: float, space: ChannelSpace,
            rng: np.random.Generator) -> np.ndarray:
    """(n, channels) of one kind of non-gesture motion from a random resting posture,
    in the set's units, before quantisation."""
    t = np.arange(0.0, seconds, 1.0 / SIM_RATE_HZ)
    azimuth, elevation, roll, body = distractor_motion(kind, t, rng)
    posture = (rng.normal(0.0, 0.2), rng.normal(0.0, 0.35), rng.normal(0.0, 0.5))
    imu = imu_from_motion(t, azimuth + posture[0], elevation + posture[1],
                          roll + posture[2], body=body)
    every = int(round(SIM_RATE_HZ / RATE_HZ))
    accel = imu[::every, :3] + rng.normal(0.0, 0.05, (len(imu[::every]), 3))
    return accel[:, list(space.axes)] * space.unit


def _crossfade(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """a then b, the last n samples of a blended into the first n of b."""
    n = min(n, len(a), len(b))
    weight = min_jerk(np.linspace(0.0, 1.0, n))[:, None]
    return np.concatenate([a[:-n], (1 - weight) * a[-n:] + weight * b[:n], b[n:]])


def non_gesture(kinds: list[tuple[str, float]], space: ChannelSpace,
                rng: np.random.Generator) -> np.ndarray:
    """Stretches of the given (kind, seconds), cross-faded, before quantisation."""
    out = None
    for kind, seconds in kinds:
        part = _motion(kind, seconds + 1.0, space, rng)
        out = part if out is None else _crossfade(out, part, int(RATE_HZ))
    return out


def quantise(stream: np.ndarray, space: ChannelSpace) -> np.ndarray:
    """As the sensor delivers it: clipped to its range, on its resolution."""
    clipped = np.clip(stream, space.low, space.high)
    return np.round(clipped / space.resolution) * space.resolution


def _fast_part(stream: np.ndarray) -> np.ndarray:
    """What a 0.5 s moving average leaves: steps, sway and sensor noise."""
    width = int(0.5 * RATE_HZ)
    kernel = np.ones(width) / width
    pad = np.pad(stream, ((width, width), (0, 0)), mode="edge")
    slow = np.column_stack([np.convolve(pad[:, c], kernel, "same")[width:-width]
                            for c in range(stream.shape[1])])
    return stream - slow


@dataclass(frozen=True)
class Truth:
    label: str
    start: int  # first sample of the example
    end: int  # one past its last sample


def embedded_stream(data: LabelledExamples, space: ChannelSpace, rng: np.random.Generator,
                    kinds: tuple[str, ...] = KINDS) -> tuple[np.ndarray, list[Truth]]:
    order = rng.permutation(len(data))
    pieces, truths, position = [], [], 0
    for run_index, first in enumerate(range(0, len(order), RUN)):
        members = order[first: first + RUN]
        kind = kinds[run_index % len(kinds)]
        gaps = [int(rng.uniform(*GAP_S) * RATE_HZ) for _ in members]
        ramps = [[int(rng.uniform(*RAMP_S) * RATE_HZ) for _ in range(2)] for _ in members]
        total = sum(gaps) + sum(len(data.examples[i]) + sum(r) for i, r in
                                zip(members, ramps, strict=True)) + int(GAP_S[0] * RATE_HZ)
        base = _motion(kind, total / RATE_HZ + 0.1, space, rng)[:total]
        fast = _fast_part(base)
        stream = base.copy()
        cursor = 0
        for i, gap, (ramp_in, ramp_out) in zip(members, gaps, ramps, strict=True):
            example = data.examples[i]
            start = cursor + gap + ramp_in
            end = start + len(example)
            into = min_jerk(np.linspace(0.0, 1.0, ramp_in))[:, None]
            out = min_jerk(np.linspace(0.0, 1.0, ramp_out))[:, None]
            before = slice(start - ramp_in, start)
            after = slice(end, end + ramp_out)
            stream[before] = (1 - into) * base[before] + into * (example[0] + fast[before])
            stream[start:end] = example + fast[start:end]
            stream[after] = (1 - out) * (example[-1] + fast[after]) + out * base[after]
            truths.append(Truth(data.labels[i], position + start, position + end))
            cursor = end + ramp_out
        pieces.append(stream)
        position += len(stream)
    return quantise(np.concatenate(pieces), space), truths


def null_stream(space: ChannelSpace, rng: np.random.Generator,
                minutes_per_kind: float = NULL_MINUTES_PER_KIND) -> np.ndarray:
    kinds = [(kind, 60.0) for _ in range(max(1, math.ceil(minutes_per_kind)))
             for kind in KINDS]
    rng.shuffle(kinds)
    stream = non_gesture(kinds, space, rng)
    return quantise(stream[: int(minutes_per_kind * len(KINDS) * 60 * RATE_HZ)], space)


def training_data(train: LabelledExamples, space: ChannelSpace, rng: np.random.Generator
                  ) -> tuple[list[np.ndarray], list[Stream]]:
    """What the Training page gives a build: a recording of the train examples (embedded
    as the test ones are, in rest and tilting), with its epochs, and its non-gesture
    stretches (those clear of every example by as much, and as long, as the page takes:
    server/training/template_sets.py), plus 2 minutes of rest and tilting."""
    share = TRAIN_NULL_S / 4
    kinds = [(TRAIN_NULL_KINDS[i % 2], share) for i in range(4)]
    null = [quantise(_motion(kind, seconds, space, rng), space) for kind, seconds in kinds]
    recording, truths = embedded_stream(train, space, rng, TRAIN_NULL_KINDS)
    clear = np.ones(len(recording), dtype=bool)
    margin = int(NULL_MARGIN_MS / 1000.0 * RATE_HZ)
    for truth in truths:
        clear[max(0, truth.start - margin): truth.end + margin] = False
    edges = np.flatnonzero(np.diff(np.concatenate([[0], clear.astype(int), [0]])))
    null += [recording[a:z] for a, z in zip(edges[::2], edges[1::2], strict=True)
             if z - a >= MIN_NULL_MS / 1000.0 * RATE_HZ]
    epochs = [Labelled(t.label, t.start / RATE_HZ, (t.end - 1) / RATE_HZ) for t in truths]
    return null, [(np.arange(len(recording)) / RATE_HZ, recording, epochs)]


# Running and scoring ---------------------------------------------------------------------


def run(spotter, stream: np.ndarray, rate_hz: float = RATE_HZ
        ) -> tuple[list[tuple[str, int]], list[int]]:
    """Detections (label, sample index of the declaration) and the cost of each push.

    A recognizer that decides off the loop (segmented) is let finish each decision
    before the next sample (the replay runs faster than real time), and its declaration
    is placed where the rig would have it: the worker's time for it later, in samples."""
    detections, costs = [], []
    clock = time.perf_counter_ns
    wait = getattr(spotter, "wait_idle", None)
    rows = stream.tolist()
    for i, row in enumerate(rows):
        start = clock()
        event = spotter.push(row, i / rate_hz)
        costs.append(clock() - start)
        if wait is not None:
            wait()
        if event is not None:
            late = math.ceil(getattr(spotter, "last_decision_s", 0.0) * rate_hz)
            detections.append((event.gesture, i + late))
    return detections, costs


def score(detections: list[tuple[str, int]], truths: list[Truth],
          any_label: bool = False, rate_hz: float = RATE_HZ) -> dict:
    """Event-level matching (module notes); any_label: a detection of any gesture in a
    gesture's window counts, which separates finding gestures from naming them."""
    tolerance = int(TOLERANCE_S * rate_hz)
    taken = [False] * len(truths)
    latencies, true_positive = [], 0
    starts = np.array([t.start for t in truths])
    for label, at in detections:
        # The gestures whose window holds this declaration (at most two when close).
        index = int(np.searchsorted(starts, at, side="right")) - 1
        for j in (index, index - 1):
            if j < 0 or taken[j]:
                continue
            truth = truths[j]
            if truth.start <= at < truth.end + tolerance and (any_label
                                                              or truth.label == label):
                taken[j] = True
                true_positive += 1
                latencies.append((at - (truth.end - 1)) / rate_hz)
                break
    per_gesture = {label: (sum(t and x.label == label for t, x in zip(taken, truths,
                                                                      strict=True)),
                           sum(x.label == label for x in truths))
                   for label in sorted({x.label for x in truths}, key=label_order)}
    ats = np.array(sorted(at for _, at in detections))
    repeated = sum(int(np.searchsorted(ats, t.end + tolerance) - np.searchsorted(ats, t.start))
                   > 1 for t in truths)
    return {"tp": true_positive, "detections": len(detections), "gestures": len(truths),
            "latencies": latencies, "per_gesture": per_gesture, "repeated": repeated}


def summary_us(costs: list[int]) -> tuple[float, float]:
    us = np.array(costs[500:]) / 1000.0
    return statistics.median(us), float(np.percentile(us, 99))


def evaluate(dataset: Dataset, method: str, seed: int = 0,
             second_opinion: bool = True,
             null_minutes_per_kind: float = NULL_MINUTES_PER_KIND) -> dict:
    """second_opinion=False: the verified method with its DTW check alone."""
    rng = np.random.default_rng(seed)
    train_null, recordings = training_data(dataset.train, dataset.space, rng)
    epochs: dict[str, list[np.ndarray]] = {}
    for example, label in zip(dataset.train.examples, dataset.train.labels, strict=True):
        epochs.setdefault(label, []).append(example)
    started = time.perf_counter()
    recognizer = build_recognizer(method, epochs, RATE_HZ, train_null, recordings)

    def spotter():
        if second_opinion:
            return make_spotter(recognizer, RATE_HZ)
        model = VerifiedModel.from_templates(recognizer.templates)
        return VerifiedSpotter(model, RATE_HZ, second_opinion=False)

    first = spotter()  # the first of a set fits its second opinion: part of building
    build_s = time.perf_counter() - started
    # The test streams have their own generator: they stay the same whatever the build
    # draws.
    tests = np.random.default_rng(TEST_SEED + seed)
    stream, truths = embedded_stream(dataset.test, dataset.space, tests)
    null = null_stream(dataset.space, tests, null_minutes_per_kind)
    detections, costs = run(first, stream)
    result = score(detections, truths)
    found = score(detections, truths, any_label=True)
    result["found_tp"] = found["tp"]
    result["found_latencies"] = found["latencies"]
    result["decision_ms"] = [1000.0 * x for x in getattr(first, "decision_s", [])]
    null_detections, null_costs = run(spotter(), null)
    gesture_samples = sum(t.end - t.start for t in truths)
    if method == VERIFIED and second_opinion:
        result["decision"] = decision_on_true_spans(first, stream, truths)
    result.update({
        "null_fp": len(null_detections), "null_minutes": len(null) / RATE_HZ / 60,
        "gap_fp_minutes": (len(stream) - gesture_samples) / RATE_HZ / 60,
        "cost": summary_us(costs + null_costs), "build_s": build_s,
        "stream_minutes": len(stream) / RATE_HZ / 60,
    })
    return result


def watch_pipeline_costs(seconds: float = 120.0) -> dict[str, tuple[float, float, int]]:
    """Median and p99 microseconds per raw sample of the rig's path, per method, and
    how many samples took longer than a sample period."""
    rng = np.random.default_rng(21)
    epochs = {name: [synth_gesture(name, bench_pipeline.RATE, "right", rng,
                                   amplitude=rng.uniform(0.8, 1.2), speed=rng.uniform(0.85, 1.15),
                                   margin=rng.uniform(0.08, 0.2),
                                   posture=tuple(rng.normal(0.0, 0.1, 3)))
                     for _ in range(20)] for name in GESTURES}
    null = [synth_stream(60.0, "tilting", rng=np.random.default_rng(22))]
    verified = build_recognizer("verified", epochs, bench_pipeline.RATE, null).templates
    segmented = build_recognizer(SEGMENTED, epochs, bench_pipeline.RATE, null).templates
    rng = np.random.default_rng(12)
    schedule = [(GESTURES[i % 5], 2.0 + 3.0 * i) for i in range(int(seconds / 3) - 1)]
    samples = synth_stream(seconds, "walking+tilting", schedule, bench_pipeline.RATE, rng=rng)
    times = np.cumsum(rng.uniform(0.016, 0.024, len(samples))).tolist()
    rows = samples.tolist()
    sets = {"paper": list(load_starters("right")), "verified": verified,
            SEGMENTED: segmented}
    out = {}
    period_ns = 1e9 / bench_pipeline.RATE
    for method, templates in sets.items():
        costs = bench_pipeline.run_fast(templates, times, rows)
        out[f"{method} ({len(templates)} templates)"] = (
            *bench_pipeline.summary(costs), sum(c > period_ns for c in costs))
    return out


def naming_ceiling(dataset: Dataset, seed: int = 0) -> float:
    """Accuracy of the best offline method on the test examples cut from the stream at
    their true spans (module notes)."""
    stream, truths = embedded_stream(dataset.test, dataset.space,
                                     np.random.default_rng(TEST_SEED + seed))
    classifier = make_classifier("best")
    classifier.fit(dataset.train.examples, dataset.train.labels)
    named = classifier.predict([stream[t.start: t.end] for t in truths])
    return float(np.mean([n == t.label for n, t in zip(named, truths, strict=True)]))


def decision_on_true_spans(spotter: VerifiedSpotter, stream: np.ndarray,
                           truths: list[Truth]) -> dict[str, float]:
    """The share of test examples, cut from the stream at their true spans, that pass
    each of the verified decision's tests, and all of them (VerifiedSpotter.tests_on)."""
    passed = [spotter.tests_on(stream[t.start: t.end], t.label) for t in truths]
    shares = {test: float(np.mean([p[test] for p in passed])) for test in passed[0]}
    shares["all three"] = float(np.mean([all(p.values()) for p in passed]))
    return shares


def _watch_motion(seconds: float, kind: str, gestures: list[tuple[str, float, float, float]],
                  rng: np.random.Generator) -> np.ndarray:
    """(n, 6) watch samples at SYNTHETIC_RATE_HZ: one kind of non-gesture motion from a
    random resting posture, the gestures (name, start s, size, speed) on top."""
    t = np.arange(0.0, seconds, 1.0 / SIM_RATE_HZ)
    azimuth, elevation, roll, body = distractor_motion(kind, t, rng)
    posture = (rng.normal(0.0, 0.2), rng.normal(0.0, 0.3), rng.normal(0.0, 0.3))
    azimuth, elevation, roll = azimuth + posture[0], elevation + posture[1], roll + posture[2]
    for name, t0, size, speed in gestures:
        da, de, dr = gesture_angles(name, t, t0, size, speed)
        azimuth, elevation, roll = azimuth + da, elevation + de, roll + dr
    imu = imu_from_motion(t, azimuth, elevation, roll, body=body)
    return sample_at_rate(t, imu, SYNTHETIC_RATE_HZ, rng, 0.05, 0.01)


def _performances(count: int, rng: np.random.Generator, sizes, speeds, gap=(2.0, 4.0),
                  names: tuple[str, ...] = GESTURES) -> list[tuple[str, float, float, float]]:
    """count of each gesture in random order, gap s of motion between them; sizes and
    speeds a range or a tuple of ranges (one drawn each time)."""
    def draw(ranges) -> float:
        ranges = ranges if isinstance(ranges[0], tuple) else (ranges,)
        return float(rng.uniform(*ranges[rng.integers(len(ranges))]))
    order = [n for n in names for _ in range(count)]
    rng.shuffle(order)
    out, t = [], 2.0
    for name in order:
        size, speed = draw(sizes), draw(speeds)
        out.append((name, t, size, speed))
        t += gesture_duration(name, speed) + rng.uniform(*gap)
    return out


def synthetic_set(method: str, seed: int) -> TemplateSetLike:
    """A set built as the Training page builds one, from the wrist model: epochs of the
    templates' performers, a recording of them in rest and tilting, non-gesture
    stretches of rest and tilting."""
    rng = np.random.default_rng(500 + seed)
    epochs = {name: [synth_gesture(name, SYNTHETIC_RATE_HZ, "right", rng,
                                   amplitude=rng.uniform(*TRAIN_SIZES),
                                   speed=rng.uniform(*TRAIN_SPEEDS),
                                   margin=rng.uniform(0.08, 0.2),
                                   posture=tuple(rng.normal(0.0, 0.1, 3)))
                     for _ in range(20)] for name in GESTURES}
    null = [_watch_motion(60.0, kind, [], rng) for kind in ("rest", "tilting")]
    streams = []
    for kind in ("rest", "tilting"):
        schedule = _performances(4, rng, TRAIN_SIZES, TRAIN_SPEEDS)
        seconds = schedule[-1][1] + 4.0
        samples = _watch_motion(seconds, kind, schedule, rng)
        labelled = [Labelled(name, t0, t0 + gesture_duration(name, speed))
                    for name, t0, _, speed in schedule]
        streams.append((np.arange(len(samples)) / SYNTHETIC_RATE_HZ, samples, labelled))
    return build_recognizer(method, epochs, SYNTHETIC_RATE_HZ, null, streams)


def synthetic_watch(seeds: int = SYNTHETIC_SEEDS, methods: tuple[str, ...] = METHODS
                    ) -> None:
    """Circle recall and false Circles per hour on six-channel watch streams (module
    notes), every method, pooled over the seeds."""
    print(f"six-channel watch streams (wrist model, {SYNTHETIC_RATE_HZ:.0f} Hz): the five "
          f"gestures by other performers (sizes {TEST_SIZES}, speeds {TEST_SPEEDS}; the "
          f"templates' {TRAIN_SIZES}, {TRAIN_SPEEDS}) in rest, driving tilts, walking and "
          f"both; {seeds} seeds, {SYNTHETIC_PER_GESTURE} of each gesture and "
          f"{SYNTHETIC_NULL_MINUTES:.0f} min of non-gesture motion per seed")
    print(f"{'method':<11}{'Circle rec':>11}{'Circle prec':>12}{'false Circle/h':>15}"
          f"{'all rec':>9}{'all prec':>9}{'FP/10m':>8}{'lat p90':>8}")
    rate = SYNTHETIC_RATE_HZ
    totals = {method: Counter() for method in methods}
    latencies: dict[str, list[float]] = {method: [] for method in methods}
    for seed in range(seeds):
        rng = np.random.default_rng(TEST_SEED + 77 * seed)
        tests, nulls = [], []
        for k, kind in enumerate(KINDS):
            count = SYNTHETIC_PER_GESTURE // len(KINDS) + (k < SYNTHETIC_PER_GESTURE
                                                           % len(KINDS))
            schedule = _performances(count, rng, TEST_SIZES, TEST_SPEEDS)
            samples = _watch_motion(schedule[-1][1] + 4.0, kind, schedule, rng)
            truths = [Truth(name, int(round(t0 * rate)),
                            int(round((t0 + gesture_duration(name, speed)) * rate)) + 1)
                      for name, t0, _, speed in schedule]
            tests.append((samples, truths))
            nulls.append(_watch_motion(SYNTHETIC_NULL_MINUTES * 60.0 / len(KINDS), kind, [],
                                       rng))
        for method in methods:
            built = synthetic_set(method, seed)
            total = totals[method]
            for samples, truths in tests:
                found, _ = run(make_spotter(built, rate), samples, rate)
                r = score(found, truths, rate_hz=rate)
                circle = r["per_gesture"].get("circle", (0, 0))
                total.update({"right": r["tp"], "declared": len(found),
                              "performed": len(truths), "circle_right": circle[0],
                              "circles": circle[1],
                              "circle_declared": sum(g == "circle" for g, _ in found)})
                latencies[method] += r["latencies"]
            for null in nulls:
                found, _ = run(make_spotter(built, rate), null, rate)
                total.update({"false_circles": sum(g == "circle" for g, _ in found),
                              "false": len(found)})
                total["null_s"] += len(null) / rate
    for method, total in totals.items():
        hours = total["null_s"] / 3600.0
        lat = np.array(latencies[method] or [np.nan])
        print(f"{method:<11}{total['circle_right'] / max(1, total['circles']):>11.3f}"
              f"{total['circle_right'] / max(1, total['circle_declared']):>12.3f}"
              f"{total['false_circles'] / hours:>15.1f}"
              f"{total['right'] / max(1, total['performed']):>9.3f}"
              f"{total['right'] / max(1, total['declared']):>9.3f}"
              f"{total['false'] / (hours * 6.0):>8.1f}{np.percentile(lat, 90):>8.2f}")
    print("targets: Circle recall >= 0.98, at most 1 false Circle per hour of non-gesture "
          "motion (the driving motion included)")


def main(data: Path | str | None = None, synthetic_seeds: int = SYNTHETIC_SEEDS,
         methods: tuple[str, ...] = METHODS, null_minutes: float = NULL_MINUTES_PER_KIND,
         sets: tuple[str, ...] = (), watch: bool = True) -> None:
    """sets: run only the sets whose names contain one of these (all when empty);
    null_minutes: of each kind of pure non-gesture motion per set; watch: the
    six-channel watch streams and the watch's per-sample path too (short runs while
    iterating leave them out)."""
    root = data_dir.resolve(data)
    print("streaming spotting: test examples embedded in non-gesture motion "
          f"(assumed {RATE_HZ:.0f} Hz), event level")
    print(f"{'dataset':<18}{'method':<11}{'gest':>5}{'prec':>7}{'recall':>7}{'/.95c':>7}"
          f"{'FP/10m':>8}{'lat p50':>8}{'lat p90':>8}{'us p50':>8}{'us p99':>8}"
          f"{'build s':>8}{'any prec':>9}{'any rec':>8}{'any lat90':>10}{'repeat':>7}"
          f"{'dec ms90':>9}")
    runs = [(method, method, True) for method in methods] + \
        ([("DTW only", VERIFIED, False)] if VERIFIED in methods else [])
    ceilings, per_gesture, decisions = {}, {}, {}
    for dataset in datasets(root):
        if sets and not any(s.lower() in dataset.name.lower() for s in sets):
            continue
        ceilings[dataset.name] = ceiling = naming_ceiling(dataset)
        for label, method, second_opinion in runs:
            r = evaluate(dataset, method, second_opinion=second_opinion,
                         null_minutes_per_kind=null_minutes)
            precision = r["tp"] / r["detections"] if r["detections"] else 0.0
            recall = r["tp"] / r["gestures"]
            found_precision = r["found_tp"] / r["detections"] if r["detections"] else 0.0
            fp10 = r["null_fp"] / r["null_minutes"] * 10
            lat = np.array(r["latencies"]) if r["latencies"] else np.array([np.nan])
            found_lat = np.array(r["found_latencies"] or [np.nan])
            decision = np.percentile(r["decision_ms"], 90) if r["decision_ms"] else np.nan
            p50, p99 = r["cost"]
            print(f"{dataset.name:<18}{label:<11}{r['gestures']:>5}{precision:>7.3f}"
                  f"{recall:>7.3f}{recall / (0.95 * ceiling):>7.2f}{fp10:>8.1f}"
                  f"{np.median(lat):>8.2f}{np.percentile(lat, 90):>8.2f}{p50:>8.1f}"
                  f"{p99:>8.1f}{r['build_s']:>8.1f}{found_precision:>9.3f}"
                  f"{r['found_tp'] / r['gestures']:>8.3f}{np.percentile(found_lat, 90):>10.2f}"
                  f"{r['repeated']:>7d}{decision:>9.1f}")
            if second_opinion and method in (VERIFIED, SEGMENTED):
                per_gesture[(dataset.name, method)] = r["per_gesture"]
            if method == VERIFIED and second_opinion:
                decisions[dataset.name] = r["decision"]
    print("targets: any-name precision and recall >= 0.95 and one declaration per "
          "performed gesture ('repeat': gestures declared more than once in their "
          "window); named recall >= 0.95 x the naming ceiling ('/.95c' >= 1.00), named "
          f"precision >= 0.90; at most 1 false detection per 10 min of non-gesture motion "
          f"({null_minutes * len(KINDS):.0f} min per set); latency p90 <= 0.5 s "
          "after the gesture's last sample (a segmented declaration placed where the rig "
          "would make it: after the worker's time, 'dec ms90' its 90th percentile); 'any': "
          "a detection of any gesture in a gesture's window counts (found, whatever it "
          "was named); 'DTW only': verified without its second opinion; build s includes "
          "fitting the classifiers")
    print("naming ceiling (the best offline method on the test examples cut from the "
          "stream at their true spans): " + ", ".join(f"{name} {value:.3f}" for name, value
                                                     in ceilings.items()))
    if decisions:
        print("verified decision on the test examples cut at their true spans (no "
              "candidate stage, no window to guess; share passing each test):")
    for name, shares in decisions.items():
        print(f"  {name:<18}" + "  ".join(f"{test} {share:.3f}" for test, share
                                        in shares.items()))
    print("named rightly per gesture (gesture right/performed):")
    for (name, method), counts in per_gesture.items():
        print(f"  {name:<18}{method:<11}" + "  ".join(f"{label} {right}/{total}"
                                                   for label, (right, total)
                                                   in counts.items()))
    if not watch:
        return
    print()
    synthetic_watch(synthetic_seeds, methods)
    print()
    print("the watch's per-sample path (sensing + recognition + control, 6 channels, 50 Hz, "
          "walking + tilting + gestures), microseconds; overruns: samples whose path took "
          "longer than a sample period (20 ms)")
    for label, (p50, p99, overruns) in watch_pipeline_costs().items():
        print(f"{label:<30}{'median':>8}{p50:>8.1f}{'p99':>6}{p99:>8.1f}"
              f"{'overruns':>10}{overruns:>4d}")
    print("target: median <= 50 us, no overrun")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    data_dir.add_argument(parser)
    parser.add_argument("--synthetic-seeds", type=int, default=SYNTHETIC_SEEDS,
                        help="seeds of the six-channel watch streams")
    parser.add_argument("--methods", default=",".join(METHODS),
                        help="comma-separated methods to run (default: all)")
    parser.add_argument("--null-minutes", type=float, default=NULL_MINUTES_PER_KIND,
                        help="minutes of each kind of pure non-gesture motion per set "
                             f"(default {NULL_MINUTES_PER_KIND:g}; fewer for short runs)")
    parser.add_argument("--sets", default="",
                        help="comma-separated parts of set names to run (default: all)")
    parser.add_argument("--no-watch", action="store_true",
                        help="leave out the six-channel watch streams and the watch's "
                             "per-sample path")
    arguments = parser.parse_args()
    if not arguments.null_minutes > 0:
        parser.error(f"--null-minutes {arguments.null_minutes}: must be more than 0")
    main(arguments.data_dir, arguments.synthetic_seeds,
         tuple(check_method(m) for m in arguments.methods.split(",")),
         arguments.null_minutes, tuple(s for s in arguments.sets.split(",") if s),
         not arguments.no_watch)
