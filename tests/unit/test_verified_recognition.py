"""The verified method's parts: k-medoids and the choice of k, banded DTW, building
clustered templates with data-derived limits, and the verification stage turning away
candidates that are not gestures."""

from __future__ import annotations

import numpy as np
import pytest

from server.recognition import dtw
from server.recognition.clustering import choose_clusters, k_medoids, silhouette
from server.recognition.datasets import read_ucr
from server.recognition.replay import Labelled
from server.recognition.ridge import RidgeClassifierLOO
from server.recognition.synthetic import min_jerk, synth_gesture, synth_stream
from server.recognition.verified import (
    CROPS,
    NULL_KEPT,
    POINTS,
    ShapeClassifier,
    VerifiedModel,
    VerifiedSpotter,
    build_verified,
)
from tests.support.data import UCR

RATE = 50.0


def performances(name, n, rng, speed=(0.9, 1.1), margin=0.1):
    return [synth_gesture(name, RATE, "right", rng, amplitude=rng.uniform(0.85, 1.15),
                          speed=rng.uniform(*speed), margin=margin) for _ in range(n)]


def spot(spotter, stream):
    events = []
    for i, row in enumerate(np.asarray(stream).tolist()):
        event = spotter.push(row, i / RATE)
        if event is not None:
            events.append((event.gesture, event.t))
    return events


def found(events, schedule, within=1.6):
    """For each scheduled (name, start), the names of the events within `within` s."""
    return [[g for g, t in events if t0 <= t <= t0 + within] for _, t0 in schedule]


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(5)
    epochs = {name: performances(name, 8, rng) for name in ("up", "left", "circle")}
    null = [synth_stream(20.0, "tilting", rng=np.random.default_rng(6))]
    return build_verified(epochs, RATE, null)


# Clustering -----------------------------------------------------------------------------


def two_groups(rng, n=6):
    points = np.concatenate([rng.normal(0.0, 0.1, (n, 2)), rng.normal(3.0, 0.1, (n, 2))])
    return np.linalg.norm(points[:, None] - points[None], axis=2)


def test_k_medoids_finds_two_separate_groups_and_a_medoid_in_each():
    distance = two_groups(np.random.default_rng(0))
    medoids, assignment = k_medoids(distance, 2)
    assert sorted(assignment[medoids].tolist()) == [0, 1]
    assert len(set(assignment[:6].tolist())) == 1 and len(set(assignment[6:].tolist())) == 1
    assert assignment[0] != assignment[6]
    assert silhouette(distance, assignment) > 0.8


def test_k_is_chosen_from_the_data():
    rng = np.random.default_rng(1)
    medoids, _, width = choose_clusters(two_groups(rng), k_max=4, min_size=3)
    assert len(medoids) == 2 and width > 0.8
    blob = rng.normal(0.0, 1.0, (12, 2))
    one, assignment, _ = choose_clusters(np.linalg.norm(blob[:, None] - blob[None], axis=2),
                                         k_max=4, min_size=3)
    assert len(one) == 1 and set(assignment.tolist()) == {0}
    # Clusters below the minimum size are never chosen.
    medoids, assignment, _ = choose_clusters(two_groups(rng, n=2), k_max=4, min_size=3)
    assert len(medoids) == 1


def test_k_medoids_refuses_an_impossible_k():
    with pytest.raises(ValueError, match="k must be"):
        k_medoids(np.zeros((3, 3)), 4)


# DTW ------------------------------------------------------------------------------------


def naive_dtw(a, b, radius):
    n = len(a)
    table = np.full((n + 1, n + 1), np.inf)
    table[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(max(1, i - radius), min(n, i + radius) + 1):
            cost = ((a[i - 1] - b[j - 1]) ** 2).sum()
            table[i, j] = cost + min(table[i - 1, j - 1], table[i - 1, j], table[i, j - 1])
    return table[n, n] / n


@pytest.mark.parametrize("channels", [1, 3, 6])
def test_banded_dtw_equals_the_textbook_recurrence(channels):
    rng = np.random.default_rng(channels)
    queries = rng.normal(size=(3, 20, channels))
    exemplars = rng.normal(size=(5, 20, channels))
    expected = np.array([[naive_dtw(q, e, 2) for e in exemplars] for q in queries])
    np.testing.assert_allclose(dtw.distances(queries, exemplars, 2), expected, atol=1e-6)
    np.testing.assert_allclose(dtw.distances(queries[1], exemplars, 2), expected[1], atol=1e-6)


def test_shapes_ignore_posture_and_size_and_dtw_absorbs_a_change_of_speed():
    rng = np.random.default_rng(2)
    gesture = synth_gesture("circle", RATE, rng=rng, margin=0.05)
    shifted = 2.5 * gesture + np.array([0.0, 3.0, -1.0, 0.2, 0.0, 0.0])
    np.testing.assert_allclose(dtw.shape(shifted, 32), dtw.shape(gesture, 32), atol=1e-9)
    faster = synth_gesture("circle", RATE, rng=rng, speed=1.25, margin=0.05)
    other = synth_gesture("up", RATE, rng=rng, margin=0.05)
    shapes = np.stack([dtw.shape(faster, 32), dtw.shape(other, 32)])
    near, far = dtw.distances(dtw.shape(gesture, 32), shapes, 3)
    assert near < far / 3


def test_a_crop_of_a_shape_is_the_shape_of_the_cropped_window():
    """The second opinion learns from crops of the stored exemplars: a crop must be what
    the raw window, cut there, would have given (and no crop, the shape itself)."""
    rng = np.random.default_rng(3)
    gesture = synth_gesture("circle", RATE, rng=rng, margin=0.05)
    whole = dtw.shape(gesture, 32)
    np.testing.assert_allclose(dtw.crop(whole, 0.0, 0.0), whole, atol=1e-9)
    n = len(gesture)
    inner = dtw.shape(gesture[n // 5: n - n // 10], 32)  # 32 points: the crop is coarser
    assert np.abs(dtw.crop(whole, 0.2, -0.1) - inner).mean() < np.abs(whole - inner).mean() / 3
    # Beyond its ends the shape is held: a window reaching past it.
    wider = dtw.shape(np.vstack([np.repeat(gesture[:1], n // 10, axis=0), gesture]), 32)
    assert np.abs(dtw.crop(whole, -0.1, 0.0) - wider).mean() < np.abs(whole - wider).mean() / 3


# Building -------------------------------------------------------------------------------


def test_a_gesture_performed_two_ways_gets_a_template_for_each(model):
    rng = np.random.default_rng(7)
    two_ways = performances("up", 6, rng, speed=(0.55, 0.6)) + \
        performances("up", 6, rng, speed=(1.4, 1.5))
    built, report = build_verified({"up": two_ways, "circle": performances("circle", 6, rng)},
                                   RATE)
    up = next(g for g in built.gestures if g.name == "up")
    assert len(up.templates) == 2
    lengths = sorted(t.length for t in up.templates)
    assert lengths[1] > 1.8 * lengths[0]  # one slow, one fast template
    assert sorted(c["epochs"] for c in report["up"]["clusters"]) == [6, 6]
    circle = next(g for g in built.gestures if g.name == "circle")
    assert len(circle.templates) == 1  # consistent performances: one template


def test_limits_pass_own_epochs_and_the_report_says_so(model):
    built, report = model
    for g in built.gestures:
        assert np.isfinite(g.limit) and g.limit > 0
        assert report[g.name]["negatives"] > 0
        beyond = report[g.name]["own_beyond_limit"]
        assert beyond == sum(d > g.limit for d in report[g.name]["own_distances"])
        assert beyond <= len(g.exemplars) // 4
        for t in g.templates:
            low, high = t.meta["energy"]
            assert 0 < low < high and 0.5 <= t.threshold <= 0.85


def test_too_few_epochs_are_refused():
    rng = np.random.default_rng(8)
    with pytest.raises(ValueError, match="gesture up: 2 accepted epoch"):
        build_verified({"up": performances("up", 2, rng),
                        "circle": performances("circle", 4, rng)}, RATE)


# Recognising ----------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["rest", "walking"])
def test_gestures_in_a_stream_are_found_once_each(model, kind):
    built, _ = model
    schedule = [(name, 1.5 + 2.5 * i) for i, name in enumerate(["up", "circle", "left"] * 3)]
    stream = synth_stream(schedule[-1][1] + 2.5, kind, schedule, rng=np.random.default_rng(9))
    events = spot(VerifiedSpotter(built, RATE), stream)
    hits = found(events, schedule)
    assert sum(h == [name] for h, (name, _) in zip(hits, schedule, strict=True)) >= 8
    assert len(events) == sum(len(h) for h in hits)  # nothing outside the gestures


def test_verification_turns_away_candidates_that_are_not_gestures(model):
    built, _ = model
    # With the candidate thresholds and energy gates opened wide, non-gesture motion
    # proposes many candidates; the DTW check confirms none of them...
    loose = VerifiedModel.from_templates(built.to_templates())
    for g in loose.gestures:
        for t in g.templates:
            t.threshold = 0.3
            t.meta["energy"] = [0.0, 1e9]
    stream = synth_stream(60.0, "walking+tilting", rng=np.random.default_rng(10))
    probe = VerifiedSpotter(loose, RATE, verify=False)
    spot(probe, stream)
    assert len(probe.unverified) >= 10
    checked = VerifiedSpotter(loose, RATE)
    assert spot(checked, stream) == []
    assert checked.candidates >= 10
    # ...while a real gesture, through the same loose candidate stage, still is.
    schedule = [("circle", 2.0), ("up", 5.0)]
    with_gestures = synth_stream(8.0, "rest", schedule, rng=np.random.default_rng(11))
    assert [g for g, _ in spot(VerifiedSpotter(loose, RATE), with_gestures)] == ["circle", "up"]


def test_a_candidate_nearer_another_gestures_epochs_is_not_declared_as_its_own(model):
    """With every gate opened, each gesture's templates propose on every performance;
    only the performed gesture is declared."""
    built, _ = model
    loose = VerifiedModel.from_templates(built.to_templates())
    for g in loose.gestures:
        for t in g.templates:
            t.threshold = 0.2
            t.meta["energy"] = [0.0, 1e9]
    schedule = [(name, 1.5 + 2.5 * i) for i, name in enumerate(["left", "up", "circle"] * 2)]
    stream = synth_stream(schedule[-1][1] + 2.5, "rest", schedule, rng=np.random.default_rng(12))
    probe = VerifiedSpotter(loose, RATE, verify=False)
    spot(probe, stream)
    assert len({name for name, _ in probe.unverified}) == 3  # every gesture proposed
    events = spot(VerifiedSpotter(loose, RATE), stream)
    assert [g for g, _ in events] == [name for name, _ in schedule]


def pebble_data():
    """GesturePebbleZ1's train and test splits, and its train examples as epochs by
    gesture (without the archive's few glitches of 2 to 8 samples)."""
    folder = UCR / "GesturePebbleZ1"
    train = read_ucr([folder / "GesturePebbleZ1_TRAIN.tsv"])
    test = read_ucr([folder / "GesturePebbleZ1_TEST.tsv"])
    epochs: dict[str, list[np.ndarray]] = {}
    for example, label in zip(train.examples, train.labels, strict=True):
        if len(example) >= 40:
            epochs.setdefault(label, []).append(example)
    return train, test, epochs


@pytest.fixture(scope="module")
def pebble():
    """A verified model of GesturePebbleZ1's train recordings, and a stream of 80 of its
    test recordings, each held still 1 s before and after: (model, rows, [(label, first
    sample, one past the last)])."""
    _, test, epochs = pebble_data()
    built, _ = build_verified(epochs, 100.0)
    parts, spans, position = [], [], 0
    for example, label in zip(test.examples[:80], test.labels[:80], strict=True):
        parts += [np.repeat(example[:1], 100, axis=0), example,
                  np.repeat(example[-1:], 100, axis=0)]
        spans.append((label, position + 100, position + 100 + len(example)))
        position += 200 + len(example)
    return built, np.vstack(parts).tolist(), spans


def declarations(spotter, rows):
    return [(event.gesture, i) for i, row in enumerate(rows)
            if (event := spotter.push(row, i / 100.0)) is not None]


def tally(spotter, rows, spans):
    """(right, wrong, outside): declarations inside a recording or within 0.5 s after
    it naming its gesture, naming another, and elsewhere."""
    right = wrong = outside = 0
    for gesture, at in declarations(spotter, rows):
        inside = [label for label, first, end in spans if first <= at < end + 50]
        right += bool(inside) and inside[0] == gesture
        wrong += bool(inside) and inside[0] != gesture
        outside += not inside
    return right, wrong, outside


def test_one_performance_is_declared_once_on_real_recordings(pebble):
    """The same gesture is never declared twice within its median duration (its end
    re-matching would toggle a Circle's mode back), and most recordings are found."""
    built, rows, _ = pebble
    declared = declarations(VerifiedSpotter(built, 100.0), rows)
    duration = {g.name: g.extents[len(g.extents) // 2] for g in built.gestures}
    last: dict[str, int] = {}
    for gesture, at in declared:
        assert at - last.get(gesture, -10**9) >= duration[gesture], (gesture, at, last)
        last[gesture] = at
    assert len(declared) >= 60


def test_the_second_opinion_turns_away_wrong_names_on_real_recordings(pebble):
    """With the shape classifier's second opinion, nearly as many recordings are named
    rightly as by the DTW check alone, and far fewer wrongly (tally)."""
    built, rows, spans = pebble
    right_alone, wrong_alone, _ = tally(VerifiedSpotter(built, 100.0, second_opinion=False),
                                        rows, spans)
    right, wrong, _ = tally(VerifiedSpotter(built, 100.0), rows, spans)
    # It trades a few right names for many wrong ones (40 and 25 alone; 38 and 14).
    assert right >= 0.9 * right_alone
    assert wrong <= 0.6 * wrong_alone


def test_left_out_the_second_opinion_names_each_epoch_as_refitted_without_it(pebble):
    """The Training report's leave-one-out for a verified set includes the second
    opinion: each epoch is named by the opinion as fitted without it and its crops. It
    names fewer rightly than the fit that saw them, and for the epochs checked here
    exactly what refitting without them names."""
    built, _, _ = pebble
    opinion = ShapeClassifier(built.gestures, np.zeros((0, POINTS, 1)), keep_training=True)
    features, names, groups = opinion._training
    truth = [g.name for g in built.gestures for _ in g.exemplars]
    seen = [opinion.name(e[None]) for g in built.gestures for e in g.exemplars]
    left_out = opinion.left_out_names()
    assert len(left_out) == len(truth)
    right_seen = np.mean([a == b for a, b in zip(seen, truth, strict=True)])
    right_left_out = np.mean([a == b for a, b in zip(left_out, truth, strict=True)])
    assert right_seen >= 0.95
    assert 0.6 <= right_left_out < right_seen
    z = (features - opinion.ridge.mean_) / opinion.ridge.scale_
    for k in (0, 50, len(truth) - 1):
        out = groups == k
        assert out.sum() == 1 + CROPS and set(names[out]) == {truth[k]}
        refit = RidgeClassifierLOO(alphas=np.array([opinion.ridge.alpha_]),
                                   standardise=False).fit(z[~out], names[~out])
        assert list(refit.classes_) == list(opinion.ridge.classes_)
        assert opinion._named(refit.decision_function(z[np.flatnonzero(out)[:1]])) == left_out[k]


def test_the_decisions_tests_on_a_whole_performance(model):
    """What the bench measures on true spans: a fresh performance passes each of the
    decision's tests as its own gesture, and taken for another it is turned away by
    the nearest-exemplar test and by the second opinion."""
    built, _ = model
    spotter = VerifiedSpotter(built, RATE)
    up = performances("up", 1, np.random.default_rng(40))[0]
    assert spotter.tests_on(up, "up") == {"within its limit": True,
                                          "nearest is its own": True,
                                          "second opinion": True}
    taken_for_circle = spotter.tests_on(up, "circle")
    assert not taken_for_circle["nearest is its own"]
    assert not taken_for_circle["second opinion"]


def test_the_second_opinion_is_fitted_once_per_set(model):
    """The rig makes a spotter from the stored templates at every watch connection: the
    classifier is fitted the first time only; a single gesture without non-gesture
    shapes has none (nothing to tell it from)."""
    built, _ = model
    stored = built.to_templates()
    first = VerifiedModel.from_templates(stored).second_opinion()
    assert first is not None
    assert VerifiedModel.from_templates(stored).second_opinion() is first
    alone = [t for t in stored if t.name == "up"]
    for t in alone:
        t.meta.pop("null_shapes", None)
    assert VerifiedModel.from_templates(alone).second_opinion() is None
    schedule = [("up", 1.5), ("up", 4.0)]
    stream = synth_stream(6.5, "rest", schedule, rng=np.random.default_rng(12))
    events = spot(VerifiedSpotter(VerifiedModel.from_templates(alone), RATE), stream)
    assert found(events, schedule) == [["up"], ["up"]]  # and it recognises without one


def recording(seconds_apart=3.0, repeats=3, seed=30):
    """A Training-page recording: the three gestures in turn, in tilting, with their
    epochs labelled as (times s, samples, epochs)."""
    names = ["up", "left", "circle"] * repeats
    schedule = [(name, 1.5 + seconds_apart * i) for i, name in enumerate(names)]
    samples = synth_stream(schedule[-1][1] + 3.0, "tilting", schedule,
                           rng=np.random.default_rng(seed))
    epochs = [Labelled(name, t0, t0 + 1.2) for name, t0 in schedule]
    return np.arange(len(samples)) / RATE, samples, epochs


def test_the_recordings_show_the_second_opinion_non_gesture_motion_away_from_epochs():
    """The candidates a recording's moves between gestures propose become the second
    opinion's non-gesture class; those within an epoch's window do not. They travel
    with the stored set."""
    rng = np.random.default_rng(5)
    epochs = {name: performances(name, 8, rng) for name in ("up", "left", "circle")}
    times, samples, labelled = recording()
    with_epochs, _ = build_verified(epochs, RATE, [], [(times, samples, labelled)])
    unlabelled, _ = build_verified(epochs, RATE, [], [(times, samples, [])])
    assert unlabelled.null_shapes is not None
    assert len(unlabelled.null_shapes) <= NULL_KEPT
    kept = 0 if with_epochs.null_shapes is None else len(with_epochs.null_shapes)
    assert kept < len(unlabelled.null_shapes)
    restored = VerifiedModel.from_templates(unlabelled.to_templates()).null_shapes
    np.testing.assert_allclose(restored, unlabelled.null_shapes, atol=1e-4)
    nothing, _ = build_verified(epochs, RATE)
    assert nothing.null_shapes is None


def test_another_gestures_candidates_inside_an_epoch_are_non_gesture_shapes():
    """A candidate of one gesture checked inside another's epoch is no performance of
    either: labelled with gestures that were not performed there, the recording gives
    more non-gesture shapes than labelled rightly."""
    rng = np.random.default_rng(5)
    epochs = {name: performances(name, 8, rng) for name in ("up", "left", "circle")}
    times, samples, labelled = recording()
    swap = {"up": "left", "left": "circle", "circle": "up"}
    mislabelled = [Labelled(swap[e.gesture], e.start, e.end) for e in labelled]

    def kept(epochs_of_recording):
        built, _ = build_verified(epochs, RATE, [], [(times, samples, epochs_of_recording)])
        return 0 if built.null_shapes is None else len(built.null_shapes)

    assert kept(mislabelled) > kept(labelled)


PEBBLE_REST = -9.6  # m/s^2: the Pebble's z, face up


def with_moves(examples, labels, rng):
    """Pebble recordings as a wrist makes them: from rest (face up), a 0.5 to 1 s move
    into each recording's first sample and back from its last, 1 to 2 s of rest between:
    (samples, [(label, first sample, one past the last)])."""
    parts, spans, position = [], [], 0
    for example, label in zip(examples, labels, strict=True):
        if len(example) < 40:
            continue
        rest = np.full((int(rng.uniform(100, 200)), 1), PEBBLE_REST)
        into, out = (min_jerk(np.linspace(0.0, 1.0, int(rng.uniform(50, 100))))[:, None]
                     for _ in range(2))
        parts += [rest, (1 - into) * PEBBLE_REST + into * example[0], example,
                  (1 - out) * example[-1] + out * PEBBLE_REST]
        start = position + len(rest) + len(into)
        spans.append((label, start, start + len(example)))
        position = start + len(example) + len(out)
    parts.append(np.full((150, 1), PEBBLE_REST))
    return np.vstack(parts), spans


def test_the_recordings_moves_teach_the_second_opinion_to_turn_them_away():
    """Built from a recording of GesturePebbleZ1's train examples with the moves into
    and out of them, the second opinion turns away most declarations on the moves of
    the test examples that it makes without its non-gesture class, keeps the right
    ones, and names fewer wrongly: the starts of long gestures, which the recording
    shows taken for short ones, are non-gesture shapes too."""
    train, test, epochs = pebble_data()
    samples, spans = with_moves(train.examples, train.labels, np.random.default_rng(1))
    recorded = (np.arange(len(samples)) / 100.0, samples,
                [Labelled(label, first / 100.0, (end - 1) / 100.0) for label, first, end in spans])
    built, _ = build_verified(epochs, 100.0, [], [recorded])
    stored = built.to_templates()
    for t in stored:
        t.meta.pop("null_shapes", None)
    without = VerifiedModel.from_templates(stored)
    rows, spans = with_moves(test.examples, test.labels, np.random.default_rng(2))
    rows = rows.tolist()
    right_without, wrong_without, outside_without = tally(VerifiedSpotter(without, 100.0),
                                                          rows, spans)
    right, wrong, outside = tally(VerifiedSpotter(built, 100.0), rows, spans)
    # 100, 57 and 112 without; 97, 39 and 16 with (104, 73 and 14 when another gesture's
    # candidates inside an epoch were left out of the non-gesture shapes).
    assert outside_without >= 50
    assert outside <= outside_without / 3
    assert right >= 0.9 * right_without
    assert wrong <= 0.8 * wrong_without


def test_reset_forgets_a_half_seen_gesture(model):
    built, _ = model
    spotter = VerifiedSpotter(built, RATE)
    stream = synth_stream(4.0, "rest", [("circle", 1.0)], rng=np.random.default_rng(14))
    half = int(1.5 * RATE)
    spot(spotter, stream[:half])
    spotter.reset()
    assert spot(spotter, stream[half:]) == []
    assert [g for g, _ in spot(VerifiedSpotter(built, RATE), stream)] == ["circle"]


def test_rate_mismatch_is_refused(model):
    with pytest.raises(ValueError, match="Hz"):
        VerifiedSpotter(model[0], 25.0)


def test_a_prepared_set_makes_its_spotters_without_fitting(model, monkeypatch):
    """The server prepares a set off the event loop (its second opinion takes up to a
    second to fit) before the rig makes its spotter, which then fits nothing."""
    from server.recognition import verified
    from server.recognition.methods import make_spotter, ready_set, with_method

    built, _ = model
    stored = with_method(built.to_templates(), "verified")
    stored[0].meta["exemplars"][0][0][0] += 1e-3  # a set this process has not seen
    fits = []
    original = verified.ShapeClassifier.__init__

    def counted(self, *args):
        fits.append(1)
        original(self, *args)

    monkeypatch.setattr(verified.ShapeClassifier, "__init__", counted)
    ready_set([t.to_json() for t in stored], "verified")
    assert len(fits) == 1
    spotter = make_spotter(stored, RATE)
    assert len(fits) == 1 and spotter._second is not None


def test_a_rejected_epoch_is_not_taken_for_non_gesture_motion():
    """The experimenter rejected three epochs of a recording: the gestures performed
    there teach the second opinion nothing about non-gesture motion (they would if only
    the accepted epochs were known)."""
    from server.recognition.methods import build_set

    rng = np.random.default_rng(5)
    epochs = {name: performances(name, 8, rng) for name in ("up", "left", "circle")}
    times, samples, labelled = recording()
    accepted = [(times, samples, labelled[3:])]

    def null_shapes(templates):
        found = VerifiedModel.from_templates(templates).null_shapes
        return 0 if found is None else len(found)

    unaware, _ = build_set("verified", epochs, RATE, [], accepted)
    aware, _ = build_set("verified", epochs, RATE, [], accepted, [(times, samples, labelled)])
    assert null_shapes(unaware) > 0
    assert null_shapes(aware) == 0


def test_the_same_motion_going_on_is_not_a_gesture(model):
    """Circles drawn one after another for 12 s, each as long as a circle's epoch, are
    motion going on, like walking's steps: past the first, none is declared (without
    the check, most are). The same circles with a second of rest between them are each
    declared."""
    built, _ = model
    circle = next(g for g in built.gestures if g.name == "circle")
    period = circle.extents[len(circle.extents) // 2] / RATE
    on_and_on = [("circle", 1.5 + period * i) for i in range(int(12.0 / period))]
    stream = synth_stream(on_and_on[-1][1] + 2.5, "rest", on_and_on, vary=False,
                          rng=np.random.default_rng(40))
    events = spot(VerifiedSpotter(built, RATE), stream)
    assert len(events) <= 1 and all(t < 1.5 + 2 * period for _, t in events)
    unchecked = VerifiedSpotter(built, RATE)
    unchecked._ongoing = lambda *args: False
    assert len(spot(unchecked, stream)) >= len(on_and_on) // 3
    apart = [("circle", 1.5 + (period + 1.0) * i) for i in range(6)]
    stream = synth_stream(apart[-1][1] + 2.5, "rest", apart, vary=False,
                          rng=np.random.default_rng(41))
    assert found(spot(VerifiedSpotter(built, RATE), stream), apart) == [["circle"]] * 6
