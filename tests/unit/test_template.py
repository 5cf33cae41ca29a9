"""Gesture templates (server/recognition/template.py) and the shipped starter templates
(server/recognition/starters.py)."""

import json

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

from server.recognition.starters import STARTER_PATH, generate, load_starters
from server.recognition.synthetic import GESTURES
from server.recognition.template import (
    Template,
    best_lag,
    build_template,
    correlation,
    load_templates,
    save_templates,
)


def smooth_random(n, channels, rng, sigma=4.0):
    return gaussian_filter1d(rng.normal(0.0, 1.0, (n, channels)), sigma, axis=0)


def waveform(n=60):
    """A known multichannel gesture-like waveform (3 channels)."""
    s = np.linspace(0.0, 1.0, n)
    bump = np.exp(-((s - 0.4) / 0.12) ** 2)
    wiggle = np.sin(2 * np.pi * s) * np.exp(-((s - 0.5) / 0.25) ** 2)
    ramp = np.tanh((s - 0.6) / 0.08) * np.exp(-((s - 0.6) / 0.2) ** 2)
    return np.column_stack([bump, wiggle, ramp])


@pytest.mark.parametrize("shift", [-23, -7, -1, 0, 1, 5, 17])
@pytest.mark.parametrize("channels", [1, 3, 6])
def test_best_lag_recovers_a_known_shift(shift, channels):
    rng = np.random.default_rng(100 + shift + channels)
    base = smooth_random(320, channels, rng)
    reference = base[60:260]
    # epoch[i] = reference[i + shift]
    epoch = base[60 + shift: 60 + shift + 150]
    lag, score = best_lag(epoch, reference, max_lag=40, min_overlap=100)
    assert lag == shift
    assert score > 0.9


def test_best_lag_respects_max_lag():
    rng = np.random.default_rng(3)
    base = smooth_random(300, 2, rng)
    reference = base[50:250]
    epoch = base[80:230]  # true lag +30
    lag, _ = best_lag(epoch, reference, max_lag=10, min_overlap=100)
    assert abs(lag) <= 10


def test_best_lag_without_a_valid_lag_is_zero():
    flat = np.ones((50, 2))
    assert best_lag(flat, flat, max_lag=5, min_overlap=10) == (0, 0.0)


def make_epochs(truth, rng, n=25, noise=0.03):
    epochs = []
    for _ in range(n):
        before, after = rng.integers(8, 25), rng.integers(8, 25)
        quiet = [rng.normal(0.0, noise, (k, truth.shape[1])) for k in (before, after)]
        body = truth + rng.normal(0.0, noise, truth.shape)
        epochs.append(np.vstack([quiet[0], body, quiet[1]]))
    return epochs


def aligned_correlation(template_signal, truth):
    lag, _ = best_lag(truth, template_signal, max_lag=len(template_signal),
                      min_overlap=len(truth))
    segment = template_signal[lag: lag + len(truth)]
    assert len(segment) == len(truth)
    return correlation(segment, truth)


@pytest.mark.parametrize("seed", [0, 1])
def test_build_template_recovers_the_waveform(seed):
    rng = np.random.default_rng(seed)
    truth = waveform()
    epochs = make_epochs(truth, rng)
    template = build_template("wave", epochs, 50.0)
    assert template.name == "wave"
    assert template.rate_hz == 50.0
    assert template.channels == 3
    assert template.n_epochs == len(epochs)
    assert template.length >= len(truth)
    assert aligned_correlation(template.signal, truth) > 0.95
    assert 0.6 <= template.threshold <= 0.75


def test_averaging_many_epochs_beats_one():
    rng = np.random.default_rng(7)
    truth = waveform()
    noisy = make_epochs(truth, rng, n=25, noise=0.3)
    averaged = build_template("wave", noisy, 50.0).signal
    single = build_template("wave", noisy[:1], 50.0).signal
    assert aligned_correlation(averaged, truth) > 0.95
    assert aligned_correlation(averaged, truth) > aligned_correlation(single, truth) + 0.05


def test_build_template_threshold_bounds_and_explicit_threshold():
    rng = np.random.default_rng(4)
    truth = waveform()
    epochs = make_epochs(truth, rng, noise=0.3)
    loose = build_template("w", epochs, 50.0, threshold_bounds=(0.1, 0.9))
    assert 0.1 <= loose.threshold <= 0.9
    tight = build_template("w", epochs, 50.0, threshold_bounds=(0.7, 0.72))
    assert 0.7 <= tight.threshold <= 0.72
    assert build_template("w", epochs, 50.0, threshold=0.83).threshold == 0.83


def test_build_template_accepts_one_dimensional_epochs():
    rng = np.random.default_rng(8)
    truth = waveform()[:, :1]
    epochs = [e[:, 0] for e in make_epochs(truth, rng, n=10)]
    template = build_template("w", epochs, 50.0)
    assert template.channels == 1
    assert aligned_correlation(template.signal, truth) > 0.95


def test_channel_count_mismatch_raises():
    rng = np.random.default_rng(0)
    epochs = [rng.normal(size=(40, 3)), rng.normal(size=(40, 2))]
    with pytest.raises(ValueError, match="channel"):
        build_template("mixed", epochs, 50.0)


def test_no_epochs_raises():
    with pytest.raises(ValueError, match="epoch"):
        build_template("empty", [], 50.0)


def test_json_round_trip_preserves_the_template(tmp_path):
    rng = np.random.default_rng(2)
    templates = [
        Template("a", rng.normal(0.0, 5.0, (40, 6)), 50.0, 0.71, n_epochs=12,
                 meta={"hand": "left", "who": "p01"}),
        Template("b", rng.normal(0.0, 1.0, (23, 1)), 50.0, 0.65),
    ]
    path = tmp_path / "templates.json"
    save_templates(templates, path, note="test")
    assert json.loads(path.read_text())["note"] == "test"
    loaded = load_templates(path)
    assert [t.name for t in loaded] == ["a", "b"]
    for original, copy in zip(templates, loaded, strict=True):
        assert copy.signal.shape == original.signal.shape
        np.testing.assert_allclose(copy.signal, original.signal, atol=1e-6, rtol=0)
        assert copy.rate_hz == original.rate_hz
        assert copy.threshold == original.threshold
        assert copy.n_epochs == original.n_epochs
        assert copy.meta == original.meta


@pytest.mark.parametrize("signal", [[1.0, 2.0, 3.0], [[1.0, 2.0]]])
def test_from_json_rejects_a_signal_that_is_not_samples_by_channels(signal):
    data = {"name": "bad", "rate_hz": 50.0, "threshold": 0.7, "signal": signal}
    with pytest.raises(ValueError, match="bad"):
        Template.from_json(data)


def test_correlation_is_one_for_an_affine_copy_and_minus_one_for_its_negative():
    rng = np.random.default_rng(1)
    a = smooth_random(50, 6, rng)
    assert correlation(a, a + 3.0) == pytest.approx(1.0)
    assert correlation(a, -a) == pytest.approx(-1.0)
    assert correlation(a, np.zeros_like(a)) == 0.0


def test_shipped_starters_are_what_generate_produces():
    shipped = json.loads(STARTER_PATH.read_text())
    regenerated = json.loads(json.dumps(generate()))
    assert regenerated == shipped
    for hand in ("right", "left"):
        loaded = load_starters(hand)
        expected = [Template.from_json(item) for item in regenerated["hands"][hand]]
        assert [t.name for t in loaded] == [t.name for t in expected]
        for a, b in zip(loaded, expected, strict=True):
            np.testing.assert_array_equal(a.signal, b.signal)
            assert a.threshold == b.threshold


@pytest.mark.parametrize("hand", ["right", "left"])
def test_starters_hold_the_five_gestures_at_50hz_with_6_channels(hand):
    templates = load_starters(hand)
    assert sorted(t.name for t in templates) == sorted(GESTURES)
    assert set(GESTURES) == {"up", "down", "left", "right", "circle"}
    for t in templates:
        assert t.channels == 6
        assert t.rate_hz == 50.0
        assert 0.0 < t.threshold < 1.0
        assert np.isfinite(t.signal).all()
        # At rest the accelerometer reads about 1 g.
        assert np.linalg.norm(t.signal[0, :3]) == pytest.approx(9.81, rel=0.1)


def test_left_and_right_starters_differ():
    right = {t.name: t.signal for t in load_starters("right")}
    left = {t.name: t.signal for t in load_starters("left")}
    assert any(not np.allclose(right[name], left[name]) for name in right
               if right[name].shape == left[name].shape)


def test_unknown_hand_for_starters_raises_naming_hand():
    with pytest.raises(ValueError, match="hand"):
        load_starters("both")
