"""The streaming gesture spotter (server/recognition/spotter.py), on the synthetic wrist
model (server/recognition/synthetic.py) and the shipped starter templates."""

import numpy as np
import pytest

from server.recognition.channels import channel_scale
from server.recognition.spotter import Spotter, SpotterSettings
from server.recognition.starters import load_starters
from server.recognition.synthetic import GESTURES, synth_gesture, synth_stream
from server.recognition.template import Template, build_template

RATE = 50.0
SPACING = 3.0  # s between gesture starts
LATENCY = 1.5  # s: a gesture must be declared within this of its start


def spot(templates, stream, settings=None):
    spotter = Spotter(list(templates), RATE, settings)
    events = []
    for i, sample in enumerate(stream):
        event = spotter.push(sample, i / RATE)
        if event is not None:
            events.append(event)
    return events


def gesture_schedule(names, repeats, first=2.0):
    return [(names[i % len(names)], first + SPACING * i) for i in range(repeats * len(names))]


def match(events, schedule):
    """For each scheduled gesture, the events within LATENCY of its start; and the events
    that belong to no gesture."""
    hits = {i: [] for i in range(len(schedule))}
    stray = []
    for event in events:
        owners = [i for i, (_, t0) in enumerate(schedule) if t0 <= event.t <= t0 + LATENCY]
        if owners:
            hits[owners[0]].append(event)
        else:
            stray.append(event)
    return hits, stray


def smooth_template(name, length, channels, rng):
    raw = rng.normal(0.0, 1.0, (length + 20, channels))
    kernel = np.hanning(9)
    smooth = np.column_stack([np.convolve(raw[:, c], kernel, "same") for c in range(channels)])
    return Template(name, smooth[10:10 + length], RATE, 0.7)


def gyro_templates(names, columns, seed=0, repetitions=15):
    rng = np.random.default_rng(seed)
    templates = []
    for name in names:
        epochs = [synth_gesture(name, RATE, rng=rng, amplitude=rng.uniform(0.85, 1.15),
                                speed=rng.uniform(0.9, 1.1),
                                margin=rng.uniform(0.08, 0.2))[:, columns]
                  for _ in range(repetitions)]
        templates.append(build_template(name, epochs, RATE))
    return templates


# Scores ---------------------------------------------------------------------------------


def naive_scores(templates, stream, i):
    """Each template's score at sample i, recomputed from scratch."""
    scale = channel_scale(stream.shape[1])
    out = []
    for t in templates:
        if i + 1 < t.length:
            out.append(0.0)
            continue
        window = stream[i + 1 - t.length: i + 1]
        window = (window - window.mean(axis=0)) * scale
        template = (t.signal - t.signal.mean(axis=0)) * scale
        out.append(np.corrcoef(window.ravel(), template.ravel())[0, 1])
    return np.array(out)


def template_sets():
    rng = np.random.default_rng(11)
    return {
        "starters": (list(load_starters("right")), slice(0, 6)),
        "mixed-lengths-6ch": ([smooth_template(f"t{n}", n, 6, rng) for n in (12, 37, 80, 37)],
                              slice(0, 6)),
        "gyro-3ch": ([smooth_template(f"g{n}", n, 3, rng) for n in (20, 45)], slice(3, 6)),
        "gz-1ch": ([smooth_template(f"z{n}", n, 1, rng) for n in (15, 33, 60)], slice(5, 6)),
    }


@pytest.mark.parametrize("name", list(template_sets()))
def test_scores_equal_a_naive_recomputation(name):
    templates, columns = template_sets()[name]
    # Long enough to pass the spotter's periodic exact resynchronisation of its sums.
    schedule = gesture_schedule(GESTURES, 6)
    stream = synth_stream(100.0, "walking+tilting", gestures=schedule,
                          rng=np.random.default_rng(5))[:, columns]
    spotter = Spotter(templates, RATE)
    rng = np.random.default_rng(6)
    check = set(range(0, 90)) | set(rng.choice(len(stream), 400, replace=False).tolist())
    checked = 0
    for i, sample in enumerate(stream):
        spotter.push(sample, i / RATE)
        if i in check:
            np.testing.assert_allclose(spotter.scores, naive_scores(templates, stream, i),
                                       atol=1e-9, rtol=0)
            checked += 1
    assert checked == len(check)


def test_scores_match_after_a_long_stretch_of_rest():
    templates = list(load_starters("right"))
    stream = synth_stream(120.0, "rest", gestures=[(GESTURES[k], 100.0 + 3 * k)
                                                   for k in range(5)])
    spotter = Spotter(templates, RATE)
    for i, sample in enumerate(stream):
        spotter.push(sample, i / RATE)
        if i % 97 == 0 or i > len(stream) - 50:
            np.testing.assert_allclose(spotter.scores, naive_scores(templates, stream, i),
                                       atol=1e-9, rtol=0)


# Recognition ----------------------------------------------------------------------------


@pytest.mark.parametrize("hand", ["right", "left"])
@pytest.mark.parametrize("kind", ["tilting", "walking"])
@pytest.mark.parametrize("seed", [0, 1])
def test_each_gesture_in_a_stream_of_other_motion_is_found_once(hand, kind, seed):
    schedule = gesture_schedule(GESTURES, 3)
    stream = synth_stream(schedule[-1][1] + SPACING, kind, gestures=schedule, hand=hand,
                          rng=np.random.default_rng(seed))
    events = spot(load_starters(hand), stream)
    hits, stray = match(events, schedule)
    assert stray == []
    for i, (name, t0) in enumerate(schedule):
        found = [(e.gesture, round(e.t - t0, 2)) for e in hits[i]]
        assert found and len(found) == 1, f"{name} at {t0} s: {found}"
        assert found[0][0] == name, f"{name} at {t0} s: {found}"


@pytest.mark.parametrize("kind", ["tilting", "walking+tilting"])
def test_recall_while_driving_across_many_performances(kind):
    """Gestures made while the wrist is tilted for driving (up to about 45 degrees) are
    still recognised: never as the wrong gesture, never twice, nearly always found."""
    schedule = gesture_schedule(GESTURES, 3)
    found = total = 0
    for seed in range(10, 18):
        stream = synth_stream(schedule[-1][1] + SPACING, kind, gestures=schedule,
                              rng=np.random.default_rng(seed))
        hits, stray = match(spot(load_starters("right"), stream), schedule)
        assert stray == []
        for i, (name, _) in enumerate(schedule):
            assert len(hits[i]) <= 1
            assert all(e.gesture == name for e in hits[i])
            found += len(hits[i])
            total += 1
    assert found / total >= 0.95


@pytest.mark.parametrize("kind", ["tilting", "walking", "walking+tilting"])
@pytest.mark.parametrize("seed", [21, 22])
def test_no_gesture_fires_in_ten_minutes_of_other_motion(kind, seed):
    stream = synth_stream(600.0, kind, rng=np.random.default_rng(seed))
    assert len(stream) == 30000
    events = spot(load_starters("right"), stream)
    assert [(e.gesture, round(e.t, 2)) for e in events] == []


def test_rest_never_fires():
    stream = synth_stream(120.0, "rest", rng=np.random.default_rng(3))
    assert spot(load_starters("right"), stream) == []
    # Not even with the energy gate opened wide: rest noise is not gesture-shaped.
    assert spot(load_starters("right"), stream, SpotterSettings(energy_ratio=1e6)) == []


@pytest.mark.parametrize("name", GESTURES)
def test_one_performance_fires_once(name):
    stream = synth_stream(6.0, "rest", gestures=[(name, 1.0)], rng=np.random.default_rng(2))
    templates = load_starters("right")
    spotter = Spotter(list(templates), RATE)
    threshold = {t.name: t.threshold for t in templates}[name]
    k = spotter.names.index(name)
    above, events = 0, []
    for i, sample in enumerate(stream):
        event = spotter.push(sample, i / RATE)
        above += spotter.scores[k] >= threshold
        if event is not None:
            events.append(event)
    assert above >= 2  # the score stays above threshold for several samples...
    assert [e.gesture for e in events] == [name]  # ...yet it fires once
    assert events[0].score >= threshold
    assert events[0].score - events[0].runner_up >= SpotterSettings().margin


@pytest.mark.parametrize("name", GESTURES)
def test_refractory_period_holds_off_a_second_firing(name):
    gap = 1.3 if name == "circle" else 0.9  # just after the first performance ends
    stream = synth_stream(6.0, "rest", gestures=[(name, 1.0), (name, 1.0 + gap)],
                          rng=np.random.default_rng(2), vary=False)
    assert [e.gesture for e in spot(load_starters("right"), stream)] == [name, name]
    held = spot(load_starters("right"), stream, SpotterSettings(refractory=3.0))
    assert [e.gesture for e in held] == [name]


@pytest.mark.parametrize("name", GESTURES)
def test_energy_gate_rejects_a_tiny_version_of_a_gesture(name):
    normal = synth_gesture(name, RATE, margin=1.0, rng=np.random.default_rng(4))
    assert [e.gesture for e in spot(load_starters("right"), normal)] == [name]
    tiny_slow = synth_gesture(name, RATE, amplitude=0.2, speed=0.3, margin=1.0,
                              rng=np.random.default_rng(4))
    assert spot(load_starters("right"), tiny_slow) == []
    # A fifth of the size at normal speed has the right shape (it matches with the gate
    # open) but 1/25 of the energy: the gate is what keeps it out.
    tiny = synth_gesture(name, RATE, amplitude=0.2, margin=1.0, rng=np.random.default_rng(4))
    assert spot(load_starters("right"), tiny) == []
    assert [e.gesture for e in spot(load_starters("right"), tiny,
                                    SpotterSettings(energy_ratio=1e6))] == [name]


def test_event_time_is_the_stream_time_of_the_peak():
    stream = synth_stream(5.0, "rest", gestures=[("up", 1.0)], rng=np.random.default_rng(2))
    spotter = Spotter(list(load_starters("right")), RATE)
    t_offset = 1000.0
    events = [e for e in (spotter.push(s, t_offset + i / RATE) for i, s in enumerate(stream))
              if e is not None]
    assert len(events) == 1
    assert t_offset + 1.0 < events[0].t < t_offset + 1.0 + LATENCY


def test_reset_empties_the_window():
    spotter = Spotter(list(load_starters("right")), RATE)
    stream = synth_stream(3.0, "walking", rng=np.random.default_rng(1))
    for i, sample in enumerate(stream):
        spotter.push(sample, i / RATE)
    assert np.abs(np.asarray(spotter.scores)).max() > 0.0
    spotter.reset()
    spotter.push(stream[0], 0.0)
    assert np.all(np.asarray(spotter.scores) == 0.0)  # no template fits in one sample


def test_a_single_template_spotter_finds_only_its_gesture():
    circle = [t for t in load_starters("right") if t.name == "circle"]
    schedule = gesture_schedule(GESTURES, 2)
    stream = synth_stream(schedule[-1][1] + SPACING, "walking", gestures=schedule,
                          rng=np.random.default_rng(0))
    hits, stray = match(spot(circle, stream), schedule)
    assert stray == []
    assert [[e.gesture for e in hits[i]] for i in range(len(schedule))] == \
        [["circle"] if name == "circle" else [] for name, _ in schedule]


# Other channel counts -------------------------------------------------------------------


def test_three_channel_templates_work():
    columns = slice(3, 6)  # gyroscope only
    templates = gyro_templates(GESTURES, columns)
    assert all(t.channels == 3 for t in templates)
    schedule = gesture_schedule(GESTURES, 2)
    stream = synth_stream(schedule[-1][1] + SPACING, "rest", gestures=schedule,
                          rng=np.random.default_rng(3))[:, columns]
    hits, stray = match(spot(templates, stream), schedule)
    assert stray == []
    assert [[e.gesture for e in hits[i]] for i in range(len(schedule))] == \
        [[name] for name, _ in schedule]


def test_one_channel_templates_work():
    columns = slice(5, 6)  # yaw rate only: enough to tell a left swing from a right one
    names = ("left", "right")
    templates = gyro_templates(names, columns)
    assert all(t.channels == 1 for t in templates)
    schedule = gesture_schedule(names, 3)
    stream = synth_stream(schedule[-1][1] + SPACING, "rest", gestures=schedule,
                          rng=np.random.default_rng(3))[:, columns]
    hits, stray = match(spot(templates, stream), schedule)
    assert stray == []
    assert [[e.gesture for e in hits[i]] for i in range(len(schedule))] == \
        [[name] for name, _ in schedule]
    quiet = synth_stream(60.0, "walking", rng=np.random.default_rng(4))[:, columns]
    assert spot(templates, quiet) == []


# Errors ---------------------------------------------------------------------------------


def test_no_templates_raises():
    with pytest.raises(ValueError, match="template"):
        Spotter([], RATE)


def test_mixed_channel_counts_raise():
    rng = np.random.default_rng(0)
    templates = [smooth_template("a", 20, 6, rng), smooth_template("b", 20, 3, rng)]
    with pytest.raises(ValueError, match="channel"):
        Spotter(templates, RATE)


def test_wrong_rate_raises_naming_the_template():
    rng = np.random.default_rng(0)
    odd = smooth_template("odd", 20, 6, rng)
    odd.rate_hz = 100.0
    with pytest.raises(ValueError, match="odd"):
        Spotter([smooth_template("a", 20, 6, rng), odd], RATE)
    with pytest.raises(ValueError):
        Spotter(list(load_starters("right")), 25.0)


def test_flat_template_raises_naming_it():
    rng = np.random.default_rng(0)
    flat = Template("still", np.tile([0.0, 0.0, 9.81, 0.0, 0.0, 0.0], (30, 1)), RATE, 0.7)
    with pytest.raises(ValueError, match="still"):
        Spotter([smooth_template("a", 20, 6, rng), flat], RATE)


# Many templates, several per gesture ----------------------------------------------------


@pytest.mark.parametrize("arrays", [True, False])
def test_many_templates_score_as_a_naive_recomputation_on_either_path(arrays):
    rng = np.random.default_rng(12)
    # Names repeat (variants of one gesture), in no particular order.
    templates = [smooth_template(f"g{k % 4}", n, 6, rng)
                 for k, n in enumerate((12, 40, 25, 33, 60, 18, 47, 29, 52, 21, 36, 44))]
    stream = synth_stream(30.0, "walking+tilting", gestures=gesture_schedule(GESTURES, 2),
                          rng=np.random.default_rng(13))
    spotter = Spotter(templates, RATE, arrays=arrays)
    for i, sample in enumerate(stream):
        spotter.push(sample, i / RATE)
        if i < 70 or i % 37 == 0:
            np.testing.assert_allclose(spotter.scores, naive_scores(templates, stream, i),
                                       atol=1e-9, rtol=0)


@pytest.mark.parametrize("arrays", [True, False])
def test_a_second_template_of_the_same_gesture_is_no_runner_up(arrays):
    """Two near-identical variants of one gesture score alike; the margin is over other
    gestures, so the gesture is still declared (and under its own name)."""
    circle = next(t for t in load_starters("right") if t.name == "circle")
    twin = Template("circle", circle.signal * 1.01 + 0.001, RATE, circle.threshold)
    others = [t for t in load_starters("right") if t.name != "circle"]
    stream = synth_stream(6.0, "rest", gestures=[("circle", 1.0)], rng=np.random.default_rng(2))
    events = spot_with(Spotter([circle, twin, *others], RATE, arrays=arrays), stream)
    assert [e.gesture for e in events] == ["circle"]
    assert events[0].score - events[0].runner_up >= SpotterSettings().margin
    # Under different names the twin is a runner-up as close as can be: nothing fires.
    rival = Template("rival", twin.signal, RATE, circle.threshold)
    assert spot_with(Spotter([circle, rival, *others], RATE, arrays=arrays), stream) == []


def spot_with(spotter, stream):
    events = []
    for i, sample in enumerate(stream):
        event = spotter.push(sample, i / RATE)
        if event is not None:
            events.append(event)
    return events


@pytest.mark.parametrize("arrays", [True, False])
def test_update_scores_without_deciding(arrays):
    templates = list(load_starters("right"))
    stream = synth_stream(4.0, "rest", gestures=[("circle", 1.0)], rng=np.random.default_rng(2))
    scorer = Spotter(templates, RATE, arrays=arrays)
    deciding = Spotter(templates, RATE)
    for i, sample in enumerate(stream):
        scores, energies = scorer.update(sample)
        deciding.push(sample, i / RATE)
        assert len(energies) == len(templates)
        rows = scorer.row_templates
        np.testing.assert_allclose([scores[r] for r in np.argsort(rows)], deciding.scores,
                                   atol=1e-12)


@pytest.mark.parametrize("arrays", [True, False])
def test_the_cheap_nearness_test_never_hides_a_score_above_threshold(arrays):
    templates = list(load_starters("right"))
    thresholds = [0.35, 0.5, 0.6, 0.45, 0.55]  # lower than the starters': more to catch
    inverse = [1.0 / x for x in thresholds]
    stream = synth_stream(40.0, "walking+tilting", gestures=gesture_schedule(GESTURES, 2),
                          rng=np.random.default_rng(14))
    cheap = Spotter(templates, RATE, arrays=arrays)
    full = Spotter(templates, RATE)
    skipped = 0
    for sample in stream:
        near = cheap.update_if_near(sample, inverse)
        full.push(sample, 0.0)
        above = any(s >= x for s, x in zip(full.scores, thresholds, strict=True))
        if near is None:
            skipped += 1
            assert not above
        else:
            rows = cheap.row_templates
            np.testing.assert_allclose([near[0][r] for r in np.argsort(rows)], full.scores,
                                       atol=1e-12)
    assert skipped > len(stream) // 2  # and it does skip most samples
