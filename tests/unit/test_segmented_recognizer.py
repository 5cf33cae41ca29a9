"""The segmented recognizer's worker: closed segments are classified off the caller's
thread, decisions come back on later pushes, and a slow classifier never holds a push
up."""

from __future__ import annotations

import threading

import numpy as np

from server.recognition.segmented import NULL, SegmentedRecognizer, SegmentModel
from server.recognition.segmenter import SegmenterSettings
from server.recognition.synthetic import synth_stream

RATE = 50.0


def model() -> SegmentModel:
    rows = np.zeros((10, 6))
    return SegmentModel(RATE, SegmenterSettings(on=0.5, off=0.13), [rows, rows],
                        ["circle", NULL])


class Gate:
    """A classifier that names every segment Circle once let go, and counts."""

    def __init__(self) -> None:
        self.release = threading.Event()
        self.started = threading.Event()
        self.calls = 0

    def __call__(self, samples: np.ndarray):  # noqa: ANN204
        self.calls += 1
        self.started.set()
        self.release.wait(timeout=30.0)
        return "circle", 1.0, 0.0


def stream() -> np.ndarray:
    return synth_stream(8.0, "rest", [("circle", 1.0)], RATE, rng=np.random.default_rng(2))


def test_pushes_go_on_while_the_classifier_is_busy():
    gate = Gate()
    recognizer = SegmentedRecognizer(model(), RATE, classify=gate)
    rows = stream().tolist()
    handed_at = None
    events = []
    for i, row in enumerate(rows):
        events.append(recognizer.push(row, i / RATE))
        if handed_at is None and recognizer.pending:
            handed_at = i
            assert gate.started.wait(timeout=30.0)  # the worker has it, and waits
    # Every push after the hand-over returned while the classifier was still held.
    assert handed_at is not None and handed_at < len(rows) - 100
    assert not gate.release.is_set() and gate.calls == 1
    assert all(e is None for e in events)
    assert recognizer.pending == 1
    gate.release.set()
    recognizer.wait_idle()
    event = recognizer.push(rows[-1], len(rows) / RATE)  # the decision, on a later push
    assert event is not None and event.gesture == "circle"
    assert 1.0 < event.t < 2.5  # the segment's end, not the push's time
    assert recognizer.pending == 0
    recognizer.close()


def test_a_reset_drops_decisions_still_to_come():
    gate = Gate()
    recognizer = SegmentedRecognizer(model(), RATE, classify=gate)
    rows = stream().tolist()
    for i, row in enumerate(rows):
        recognizer.push(row, i / RATE)
    assert gate.started.wait(timeout=30.0)
    recognizer.reset()
    gate.release.set()
    got = [recognizer.push(row, i / RATE) for i, row in enumerate(rows[:10])]
    assert got == [None] * 10
    recognizer.close()


def test_a_failing_classifier_does_not_stop_recognising():
    calls = []

    def broken(samples):  # noqa: ANN001, ANN202
        calls.append(len(samples))
        if len(calls) == 1:
            raise RuntimeError("boom")
        return "circle", 1.0, 0.0

    recognizer = SegmentedRecognizer(model(), RATE, classify=broken)
    rows = synth_stream(8.0, "rest", [("circle", 1.0), ("circle", 4.0)], RATE,
                        rng=np.random.default_rng(2)).tolist()
    events = []
    for i, row in enumerate(rows):
        event = recognizer.push(row, i / RATE)
        recognizer.wait_idle()
        if event is not None:
            events.append(event)
    assert len(calls) == 2 and [e.gesture for e in events] == ["circle"]
    assert "boom" in recognizer.errors[0]
    recognizer.close()


def test_a_stored_segmented_set_is_ready_to_recognise():
    """Built as the Training page builds a set, stored as JSON and made ready: its
    classifier is the one fitted at the build, and it names a Circle."""
    from server.recognition.methods import build_set, make_spotter, ready_set
    from server.recognition.replay import Labelled
    from server.recognition.segmented import _classifiers
    from server.recognition.synthetic import GESTURES, gesture_duration, synth_gesture

    rng = np.random.default_rng(5)
    epochs = {g: [synth_gesture(g, RATE, "right", rng, amplitude=rng.uniform(0.8, 1.2),
                                speed=rng.uniform(0.85, 1.15)) for _ in range(8)]
              for g in GESTURES}
    schedule = [(GESTURES[i % 5], 2.0 + 3.0 * i) for i in range(20)]
    recording = synth_stream(62.0, "tilting", schedule, RATE, rng=np.random.default_rng(9))
    streams = [(np.arange(len(recording)) / RATE, recording,
                [Labelled(g, t0, t0 + gesture_duration(g)) for g, t0 in schedule])]
    null = [synth_stream(30.0, "rest", rng=np.random.default_rng(4))]
    templates, report = build_set("segmented", epochs, RATE, null, streams)
    assert report["method"] == "segmented" and "segmented" in report["methods"]
    assert "replay" in report["methods"]["segmented"]
    fitted = dict(_classifiers)
    ready = ready_set([t.to_json() for t in templates], "segmented")
    key = SegmentModel.from_templates(ready).key()
    assert key in fitted and _classifiers[key] is fitted[key]  # no second fit
    recognizer = make_spotter(ready, RATE)
    stream = synth_stream(4.0, "rest", [("circle", 1.0)], RATE, rng=np.random.default_rng(1))
    names = []
    for i, row in enumerate(stream.tolist()):
        event = recognizer.push(row, i / RATE)
        recognizer.wait_idle()
        if event is not None:
            names.append(event.gesture)
    assert names == ["circle"]
