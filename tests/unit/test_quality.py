"""Template sets from epochs: templates, suggested thresholds, leave-one-out report."""

from __future__ import annotations

import numpy as np
import pytest

from server.recognition.quality import build_template_set
from server.recognition.synthetic import GESTURES, synth_gesture, synth_stream


def epochs_of(names, n, seed):
    rng = np.random.default_rng(seed)
    return {name: [synth_gesture(name, 50.0, "right", rng, amplitude=rng.uniform(0.85, 1.15),
                                 speed=rng.uniform(0.9, 1.1), margin=0.1) for _ in range(n)]
            for name in names}


def test_report_and_thresholds_from_clean_epochs_and_null_motion():
    epochs = epochs_of(GESTURES, 6, seed=1)
    null = [synth_stream(20.0, "tilting", rng=np.random.default_rng(2))]
    templates, report = build_template_set(epochs, 50.0, null)
    assert [t.name for t in templates] == list(GESTURES)
    assert report["loo_accuracy"] == 1.0
    assert np.trace(report["confusion"]) == 30
    for template in templates:
        g = report["gestures"][template.name]
        assert g["epochs"] == 6 and len(g["own_scores"]) == 6
        assert template.threshold == g["threshold"] or abs(template.threshold
                                                           - g["threshold"]) < 1e-4
        # Above what non-gesture motion reaches, below what the gesture's own epochs reach.
        assert g["null_p99"] is not None and template.threshold > g["null_p99"]
        assert g["own_below_threshold"] <= 1


def test_a_gesture_with_fewer_than_three_epochs_is_refused():
    epochs = epochs_of(("up", "down"), 3, seed=3)
    epochs["down"] = epochs["down"][:2]
    with pytest.raises(ValueError, match="gesture down: 2 accepted epoch"):
        build_template_set(epochs, 50.0)


def test_epochs_at_very_different_speeds_are_resampled_rather_than_refused():
    rng = np.random.default_rng(4)
    slow = [synth_gesture("circle", 50.0, "right", rng, speed=0.5, margin=0.1) for _ in range(3)]
    fast = [synth_gesture("circle", 50.0, "right", rng, speed=1.6, margin=0.1) for _ in range(3)]
    epochs = {"circle": slow + fast, "up": epochs_of(("up",), 4, seed=5)["up"]}
    templates, report = build_template_set(epochs, 50.0)
    assert report["gestures"]["circle"]["resampled"] is True
    assert report["gestures"]["up"]["resampled"] is False
    lengths = sorted(len(e) for e in epochs["circle"])
    circle = next(t for t in templates if t.name == "circle")
    assert lengths[0] < circle.length < lengths[-1]
