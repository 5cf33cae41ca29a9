"""The motion segmenter: segments where the motion is, one per performance, from the
channels a set has; and the segmented method rejecting a partial gesture."""

from __future__ import annotations

import numpy as np
import pytest

from server.recognition.methods import build_recognizer, make_spotter
from server.recognition.replay import Labelled
from server.recognition.segmented import SegmentedRecognizer
from server.recognition.segmenter import (
    MotionSegmenter,
    SegmenterSettings,
    fit_settings,
    segment_all,
)
from server.recognition.synthetic import (
    GESTURES,
    gesture_angles,
    gesture_duration,
    imu_from_motion,
    sample_at_rate,
    synth_gesture,
    synth_stream,
)

RATE = 50.0
SCHEDULE = [(GESTURES[i % 5], 2.0 + 3.0 * i) for i in range(10)]


def epochs(rng: np.random.Generator, n: int = 6) -> dict[str, list[np.ndarray]]:
    return {g: [synth_gesture(g, RATE, "right", rng, amplitude=rng.uniform(0.8, 1.2),
                              speed=rng.uniform(0.85, 1.15)) for _ in range(n)]
            for g in GESTURES}


@pytest.fixture(scope="module")
def settings() -> SegmenterSettings:
    every = [e for items in epochs(np.random.default_rng(3)).values() for e in items]
    null = [synth_stream(60.0, kind, rng=np.random.default_rng(4))
            for kind in ("rest", "tilting")]
    return fit_settings(every, null, RATE)


def spans(schedule):
    return [(t0, t0 + gesture_duration(name)) for name, t0 in schedule]


def overlapping(segments, start, end):
    return [s for s in segments if s.t_end > start and s.t_start < end]


def test_boundaries_within_a_tenth_of_a_second_at_rest(settings):
    stream = synth_stream(32.0, "rest", SCHEDULE, RATE, rng=np.random.default_rng(7),
                          vary=False)
    segments = segment_all(stream, RATE, settings)
    assert len(segments) == len(SCHEDULE)
    for segment, (start, end) in zip(segments, spans(SCHEDULE), strict=True):
        assert abs(segment.t_start - start) <= 0.1, (segment, start)
        assert abs(segment.t_end - end) <= 0.1, (segment, end)
        assert len(segment.samples) == segment.end - segment.start


@pytest.mark.parametrize("kind", ["rest", "walking", "tilting", "walking+tilting"])
def test_one_segment_per_performance(settings, kind):
    stream = synth_stream(32.0, kind, SCHEDULE, RATE, rng=np.random.default_rng(7))
    segments = segment_all(stream, RATE, settings)
    for start, end in spans(SCHEDULE):
        assert len(overlapping(segments, start, end)) == 1, (kind, start)


def test_walking_alone_opens_no_segment(settings):
    stream = synth_stream(120.0, "walking", rng=np.random.default_rng(8))
    assert segment_all(stream, RATE, settings) == []


@pytest.mark.parametrize("channels", [[0, 1, 2], [2]])
def test_accelerometer_only_sets(channels):
    """Without a gyroscope the energy is the dynamic acceleration alone."""
    rng = np.random.default_rng(3)
    every = [e[:, channels] for items in epochs(rng).values() for e in items]
    null = [synth_stream(60.0, "rest", rng=np.random.default_rng(4))[:, channels]]
    settings = fit_settings(every, null, RATE)
    stream = synth_stream(32.0, "rest", SCHEDULE, RATE, rng=np.random.default_rng(7),
                          vary=False)[:, channels]
    segments = segment_all(stream, RATE, settings)
    found = [len(overlapping(segments, start, end)) for start, end in spans(SCHEDULE)]
    # One axis does not see every gesture (a swing left moves no z), but what it sees
    # is one segment per performance.
    assert max(found) == 1
    assert sum(found) >= (len(SCHEDULE) - 2 if len(channels) == 3 else 4)


def test_too_long_motion_is_abandoned():
    settings = SegmenterSettings(on=0.5, off=0.1, max_s=1.0)
    segmenter = MotionSegmenter(1, RATE, settings)
    t = np.arange(0.0, 6.0, 1.0 / RATE)
    motion = np.where((t > 1.0) & (t < 4.0), 3.0 * np.sin(2 * np.pi * 2.0 * t), 0.0)
    out = [segmenter.push([v], float(x)) for v, x in zip(motion, t, strict=True)]
    assert [s for s in out if s is not None] == []


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="off <= on"):
        SegmenterSettings(on=0.1, off=0.5)
    with pytest.raises(ValueError, match="min_s < max_s"):
        SegmenterSettings(on=1.0, off=0.5, min_s=2.0, max_s=1.0)


def partial_circle(rate: float, rng: np.random.Generator) -> np.ndarray:
    """A Circle begun and left off 0.28 s into its 1 s (a sixth of the way round), the
    hand then still."""
    t = np.arange(0.0, 4.0, 1.0 / 500.0)
    azimuth, elevation, roll = gesture_angles("circle", np.minimum(t, 1.28), 1.0)
    imu = imu_from_motion(t, azimuth, elevation, roll)
    return sample_at_rate(t, imu, rate, rng, 0.05, 0.01)


@pytest.fixture(scope="module")
def recognizer() -> SegmentedRecognizer:
    rng = np.random.default_rng(3)
    schedule = [(GESTURES[i % 5], 2.0 + 3.0 * i) for i in range(30)]
    recording = synth_stream(92.0, "tilting", schedule, RATE, rng=np.random.default_rng(9))
    labelled = [Labelled(g, t0, t0 + gesture_duration(g)) for g, t0 in schedule]
    null = [synth_stream(60.0, kind, rng=np.random.default_rng(4))
            for kind in ("rest", "tilting")]
    built = build_recognizer("segmented", epochs(rng, 12), RATE, null,
                             [(np.arange(len(recording)) / RATE, recording, labelled)])
    return make_spotter(built, RATE)


def events(recognizer, stream):
    recognizer.reset()
    out = []
    for i, row in enumerate(stream.tolist()):
        event = recognizer.push(row, i / RATE)
        recognizer.wait_idle()
        if event is not None:
            out.append(event)
    return out


def test_a_partial_gesture_is_rejected_and_a_whole_one_named(recognizer):
    partial = partial_circle(RATE, np.random.default_rng(1))
    assert events(recognizer, partial) == []
    whole = synth_stream(4.0, "rest", [("circle", 1.0)], RATE, rng=np.random.default_rng(1))
    assert [e.gesture for e in events(recognizer, whole)] == ["circle"]


def test_one_declaration_per_performance(recognizer):
    schedule = [(GESTURES[i % 5], 2.0 + 3.0 * i) for i in range(10)]
    stream = synth_stream(32.0, "rest", schedule, RATE, rng=np.random.default_rng(21))
    found = events(recognizer, stream)
    for start, end in spans(schedule):
        assert len([e for e in found if start <= e.t <= end + 0.5]) <= 1
    assert len(found) >= 7
