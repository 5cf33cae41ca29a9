"""The segmenter's jerk energy and the segmented method's chains: a segment starts and
ends where the sharp motion does, not where the wrist began to move towards it; a
gesture split at a pause is named once, as a whole; its first part alone is refused."""

from __future__ import annotations

import numpy as np
import pytest

from server.recognition.methods import build_recognizer, make_spotter
from server.recognition.replay import Labelled
from server.recognition.segmented import NULL, chain_samples, label_candidates
from server.recognition.segmenter import (
    SegmenterSettings,
    fit_settings,
    segment_all,
)
from server.recognition.synthetic import min_jerk
from tests.unit.test_segmenter import events  # the stream fed sample by sample, at RATE

RATE = 50.0
BURST_S = 0.5
PAUSE_S = 0.4


def burst(seconds: float, hz: float, amplitude: float = 2.0) -> np.ndarray:
    """Whole cycles of a sharp swing out and back: it starts and ends at full
    acceleration, as a flick of the wrist does."""
    t = np.arange(0.0, seconds, 1.0 / RATE)
    return amplitude * (1.0 - np.cos(2 * np.pi * hz * t))


def gesture(name: str, level: float) -> np.ndarray:
    """(n, 1): 'double' is a burst, a still pause, a burst; 'single' one long burst;
    both about the posture `level`."""
    if name == "double":
        signal = np.concatenate([burst(BURST_S, 4.0), np.zeros(int(PAUSE_S * RATE)),
                                 burst(BURST_S, 4.0)])
    else:
        signal = burst(1.2, 2.5 / 1.2 * 2)
    return (level + signal)[:, None]


def embed(names: list[str], rng: np.random.Generator, first: str | None = None
          ) -> tuple[np.ndarray, list[tuple[str, int, int]]]:
    """Rest at random postures, a smooth move to each gesture's posture and back (the
    move is no part of it), sensor noise; (stream, [(name, first, one past last)]).
    first: a leading partial gesture (the first burst of a 'double') before them."""
    level, parts, spans, n = 0.0, [], [], 0

    def add(piece: np.ndarray) -> None:
        nonlocal n
        parts.append(piece)
        n += len(piece)

    def move(to: float) -> None:
        nonlocal level
        steps = int(rng.uniform(0.5, 1.0) * RATE)
        add((level + (to - level) * min_jerk(np.linspace(0.0, 1.0, steps)))[:, None])
        level = to

    add(np.full((int(1.5 * RATE), 1), level))
    if first is not None:
        move(rng.uniform(-2.0, 2.0))
        add((level + burst(BURST_S, 4.0))[:, None])
        move(0.0)
        add(np.full((int(2.0 * RATE), 1), level))
    for name in names:
        move(rng.uniform(-2.0, 2.0))
        piece = gesture(name, level)
        spans.append((name, n, n + len(piece)))
        add(piece)
        move(rng.uniform(-1.0, 1.0))
        add(np.full((int(rng.uniform(1.5, 2.5) * RATE), 1), level))
    stream = np.concatenate(parts)
    return stream + rng.normal(0.0, 0.02, stream.shape), spans


def null_stretches(rng: np.random.Generator) -> list[np.ndarray]:
    """Rest and slow posture changes (no gesture)."""
    out = []
    for _ in range(3):
        levels = np.repeat(rng.uniform(-3.0, 3.0, 12), int(3 * RATE))
        kernel = np.ones(int(RATE)) / RATE
        slow = np.convolve(levels, kernel, "same")
        out.append(slow[:, None] + rng.normal(0.0, 0.02, (len(slow), 1)))
    return out


@pytest.fixture(scope="module")
def jerk_settings() -> SegmenterSettings:
    rng = np.random.default_rng(1)
    epochs = [gesture("single", 0.0) for _ in range(5)]
    return fit_settings(epochs, null_stretches(rng), RATE, "jerk")


def test_jerk_boundaries_within_a_tenth_of_a_second_of_the_sharp_motion(jerk_settings):
    stream, spans = embed(["single"] * 6, np.random.default_rng(2))
    segments = segment_all(stream, RATE, jerk_settings)
    assert len(segments) == len(spans)
    for segment, (_, start, end) in zip(segments, spans, strict=True):
        # The smooth move into the gesture's posture is not part of it.
        assert abs(segment.start - start) / RATE <= 0.1, (segment.start, start)
        assert abs(segment.end - end) / RATE <= 0.1, (segment.end, end)


def test_a_pause_splits_a_gesture_and_the_chain_joins_it_back(jerk_settings):
    stream, spans = embed(["double"], np.random.default_rng(3))
    settings = SegmenterSettings(**{**jerk_settings.to_json(), "chain_s": 1.0})
    segments = segment_all(stream, RATE, settings)
    assert len(segments) == 2  # one per burst: the pause is still
    first, second = segments
    assert first.gap is None and second.gap is not None
    # The two and the pause between them, sample for sample as the stream has them.
    assert np.array_equal(chain_samples(segments), stream[first.start: second.end])
    _, start, end = spans[0]
    assert abs(first.start - start) / RATE <= 0.1 and abs(second.end - end) / RATE <= 0.1


def test_without_chains_no_segment_carries_its_gap(jerk_settings):
    stream, _ = embed(["double"], np.random.default_rng(3))
    assert all(s.gap is None for s in segment_all(stream, RATE, jerk_settings))


def test_the_best_match_of_an_epoch_performs_it_and_its_parts_are_null(jerk_settings):
    stream, spans = embed(["double"], np.random.default_rng(3))
    settings = SegmenterSettings(**{**jerk_settings.to_json(), "chain_s": 1.0})
    segments = segment_all(stream, RATE, settings)
    pairs = [(0, 0), (1, 1), (0, 1)]
    epochs = [(name, a / RATE, (z - 1) / RATE) for name, a, z in spans]
    assert label_candidates(segments, pairs, epochs, RATE) == [NULL, NULL, "double"]


def test_bad_energy_is_refused():
    with pytest.raises(ValueError, match="energy 'gyro'"):
        SegmenterSettings(on=1.0, off=0.5, energy="gyro")
    with pytest.raises(ValueError, match="energy 'gyro'"):
        fit_settings([np.zeros((10, 1))], [], RATE, "gyro")


def test_settings_round_trip_with_their_energy(jerk_settings):
    again = SegmenterSettings.from_json(jerk_settings.to_json())
    assert again == jerk_settings and again.energy == "jerk"


@pytest.fixture(scope="module")
def recognizer():
    rng = np.random.default_rng(4)
    order = ["double", "single"] * 10
    recording, spans = embed(order, rng)
    labelled = [Labelled(name, a / RATE, (z - 1) / RATE) for name, a, z in spans]
    epochs: dict[str, list[np.ndarray]] = {}
    for name, a, z in spans:
        epochs.setdefault(name, []).append(recording[a:z])
    built = build_recognizer("segmented", epochs, RATE, null_stretches(rng),
                             [(np.arange(len(recording)) / RATE, recording, labelled)])
    return make_spotter(built, RATE)


def test_a_gesture_split_at_a_pause_is_named_once_as_a_whole(recognizer):
    stream, spans = embed(["double", "single", "double", "double", "single"],
                          np.random.default_rng(5))
    found = events(recognizer, stream)
    assert [e.gesture for e in found] == [name for name, _, _ in spans]
    for event, (_, start, end) in zip(found, spans, strict=True):
        assert start / RATE <= event.t <= end / RATE + 0.5


def test_the_first_part_of_a_gesture_alone_is_refused(recognizer):
    stream, spans = embed(["single"], np.random.default_rng(6), first="double")
    assert [e.gesture for e in events(recognizer, stream)] == ["single"]
