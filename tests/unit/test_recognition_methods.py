"""Recognition methods side by side: the factory that gives a rig the recognizer of a
set's method, a verified set surviving the JSON round trip, the report with both
methods' figures, the replay of a recording, and the confusion matrix as SVG."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from server.control.pipeline import SamplePipeline
from server.recognition.figures import confusion_svg
from server.recognition.methods import (
    TemplateSetLike,
    build_recognizer,
    build_set,
    make_spotter,
    method_of,
    verified_loo,
    with_method,
)
from server.recognition.replay import Labelled, replay
from server.recognition.spotter import Spotter
from server.recognition.starters import load_starters
from server.recognition.synthetic import gesture_duration, synth_gesture, synth_stream
from server.recognition.template import Template
from server.recognition.verified import VerifiedModel, VerifiedSpotter

RATE = 50.0
NAMES = ("up", "down", "circle")


def epochs_of(seed, n=6):
    rng = np.random.default_rng(seed)
    return {name: [synth_gesture(name, RATE, "right", rng, amplitude=rng.uniform(0.85, 1.15),
                                 speed=rng.uniform(0.9, 1.1), margin=0.1) for _ in range(n)]
            for name in NAMES}


def recording(seed):
    """(times s, raw samples, labelled epochs) of a stream with every gesture thrice."""
    schedule = [(NAMES[i % 3], 1.0 + 2.5 * i) for i in range(9)]
    samples = synth_stream(25.0, "rest", schedule, rng=np.random.default_rng(seed))
    times = np.arange(len(samples)) / RATE
    labelled = [Labelled(name, t0, t0 + gesture_duration(name)) for name, t0 in schedule]
    return times, samples, labelled


def events(recognizer, stream):
    out = []
    for i, row in enumerate(np.asarray(stream).tolist()):
        event = recognizer.push(row, i / RATE)
        if event is not None:
            out.append((event.gesture, round(event.t, 3)))
    return out


@pytest.fixture(scope="module")
def built():
    null = [synth_stream(20.0, "tilting", rng=np.random.default_rng(2))]
    return {method: build_set(method, epochs_of(1), RATE, null, [recording(3)])
            for method in ("paper", "verified")}


# The factory ----------------------------------------------------------------------------


def test_the_factory_gives_each_method_its_recognizer(built):
    paper, _ = built["paper"]
    verified, _ = built["verified"]
    assert method_of(paper) == "paper" and method_of(verified) == "verified"
    assert type(make_spotter(paper, RATE)) is Spotter
    assert type(make_spotter(verified, RATE)) is VerifiedSpotter
    assert type(make_spotter(list(load_starters("right")), RATE)) is Spotter  # no meta: paper
    assert type(make_spotter(TemplateSetLike("verified", verified), RATE)) is VerifiedSpotter
    # The rig's pipeline builds its recognizer through the factory too.
    assert type(SamplePipeline(verified).spotter) is VerifiedSpotter
    assert type(SamplePipeline(load_starters("right")).spotter) is Spotter


def test_the_factory_refuses_what_it_cannot_run(built):
    paper, _ = built["paper"]
    verified, _ = built["verified"]
    with pytest.raises(ValueError, match="known methods are paper, verified"):
        make_spotter(TemplateSetLike("magic", paper), RATE)
    with pytest.raises(ValueError, match="several methods"):
        make_spotter([*paper, *verified], RATE)
    stripped = [Template(t.name, t.signal, t.rate_hz, t.threshold, meta={"method": "verified"})
                for t in verified]
    with pytest.raises(ValueError, match="not a verified template set"):
        make_spotter(stripped, RATE)


def test_build_recognizer_is_the_set_without_its_report():
    recognizer = build_recognizer("verified", epochs_of(4, n=4), RATE)
    assert recognizer.method == "verified"
    assert type(make_spotter(recognizer, RATE)) is VerifiedSpotter


# Persistence ----------------------------------------------------------------------------


def test_a_verified_set_survives_the_json_round_trip(built):
    templates, _ = built["verified"]
    stored = json.loads(json.dumps([t.to_json() for t in templates]))
    loaded = [Template.from_json(item) for item in stored]
    assert method_of(loaded) == "verified"
    stream = recording(5)[1]
    before = events(make_spotter(templates, RATE), stream)
    after = events(make_spotter(loaded, RATE), stream)
    assert after == before
    assert [g for g, _ in after] == ["up", "down", "circle"] * 3


def test_marking_a_method_is_what_the_store_does_on_loading(built):
    templates, _ = built["paper"]
    marked = with_method([Template.from_json(t.to_json()) for t in templates], "paper")
    assert method_of(marked) == "paper"
    with pytest.raises(ValueError, match="known methods"):
        with_method(marked, "magic")


# The report -----------------------------------------------------------------------------


def test_a_verified_sets_leave_one_out_is_its_whole_decision(built, monkeypatch):
    """An epoch counts as recognised only when its nearest other epoch's gesture is
    within its limit and the second opinion, fitted without it, names that gesture too:
    an epoch the left-out opinion names otherwise, or takes for non-gesture motion, is
    rejected, whatever the DTW check says."""
    templates, _ = built["verified"]
    model = VerifiedModel.from_templates(templates)
    names = [g.name for g in model.gestures for _ in g.exemplars]
    assert model.left_out_opinions() is not None
    monkeypatch.setattr(VerifiedModel, "left_out_opinions", lambda self: list(names))
    agreeing = verified_loo(model)
    wrong = list(names)
    wrong[0] = "down" if names[0] != "down" else "up"
    wrong[-1] = None
    monkeypatch.setattr(VerifiedModel, "left_out_opinions", lambda self: list(wrong))
    disagreeing = verified_loo(model)
    first, last = NAMES.index(names[0]), NAMES.index(names[-1])
    assert np.array(agreeing["confusion"]).sum() == 18  # these epochs all pass the DTW check
    assert disagreeing["rejected"][first] == agreeing["rejected"][first] + 1
    assert disagreeing["rejected"][last] == agreeing["rejected"][last] + 1
    assert disagreeing["loo_accuracy"] == pytest.approx(agreeing["loo_accuracy"] - 2 / 18)


def test_a_verified_report_shows_both_methods_the_original_first(built):
    _, paper_report = built["paper"]
    _, report = built["verified"]
    assert list(paper_report["methods"]) == ["paper"]
    assert list(report["methods"]) == ["paper", "verified"]
    assert report["method"] == "verified" and report["baseline"] == "paper"
    for figures in report["methods"].values():
        assert figures["labels"] == list(NAMES)
        confusion = np.array(figures["confusion"])
        assert confusion.shape == (3, 3)
        assert confusion.sum() + sum(figures["rejected"]) == 18
        assert figures["loo_accuracy"] == pytest.approx(np.trace(confusion) / 18)
        replayed = figures["replay"]
        assert replayed["gestures"] == 9 and 0 <= replayed["found"] <= 9
        assert replayed["detections"] == replayed["found"] + replayed["false"]
    # The set's own method's figures are the report's top level, the original's stay in.
    assert report["loo_accuracy"] == report["methods"]["verified"]["loo_accuracy"]
    assert report["methods"]["paper"] == {**paper_report["methods"]["paper"]}
    assert set(report["gestures"]) == set(NAMES)  # the original's per-gesture figures
    assert set(report["verified"]) == set(NAMES)
    for details in report["verified"].values():
        assert details["limit"] > 0 and len(details["clusters"]) >= 1


def test_replay_counts_right_wrong_and_missing_detections():
    times, samples, labelled = recording(6)
    starters = list(load_starters("right"))
    scores = replay(lambda: make_spotter(starters, RATE), [(times, samples, labelled)], RATE)
    assert scores["gestures"] == 9 and scores["found"] == 9 and scores["false"] == 0
    assert scores["precision"] == 1.0 and scores["recall"] == 1.0
    assert scores["false_per_10_min"] == 0.0
    assert all(c == {"epochs": 3, "found": 3, "false": 0}
               for c in scores["per_gesture"].values())
    relabelled = [Labelled("left" if x.gesture == "up" else x.gesture, x.start, x.end)
                  for x in labelled]
    scores = replay(lambda: make_spotter(starters, RATE), [(times, samples, relabelled)], RATE)
    assert scores["found"] == 6 and scores["false"] == 3
    assert scores["recall"] == pytest.approx(6 / 9, abs=1e-4)
    # Which gesture goes unfound, and which is declared for nothing.
    assert scores["per_gesture"] == {
        "left": {"epochs": 3, "found": 0, "false": 0},
        "down": {"epochs": 3, "found": 3, "false": 0},
        "circle": {"epochs": 3, "found": 3, "false": 0},
        "up": {"epochs": 0, "found": 0, "false": 3},
    }


# The confusion matrix as SVG ------------------------------------------------------------


def test_the_confusion_picture_is_svg_with_every_count_and_safe_labels():
    svg = confusion_svg(["up", "<b>&down"], [[5, 1], [0, 6]], "Set #3: verified",
                        rejected=[2, 0], subtitle="leave-one-out accuracy 78.6 %")
    root = ET.fromstring(svg)
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    texts = [t.text for t in root.iter("{http://www.w3.org/2000/svg}text")]
    assert "Set #3: verified" in texts and "<b>&down" in texts
    assert {"5", "1", "0", "6"} <= set(texts)
    assert "rejected" in texts and "2" in texts and "8" in texts  # row total with rejected
    assert "<b>" not in svg
    plain = ET.fromstring(confusion_svg(["a", "b"], [[1, 0], [0, 1]], "t"))
    assert "rejected" not in [t.text for t in plain.iter("{http://www.w3.org/2000/svg}text")]


def test_the_confusion_picture_refuses_mismatched_shapes():
    with pytest.raises(ValueError, match="2 x 2"):
        confusion_svg(["a", "b"], [[1, 0]], "t")
    with pytest.raises(ValueError, match="rejected"):
        confusion_svg(["a", "b"], [[1, 0], [0, 1]], "t", rejected=[1])
