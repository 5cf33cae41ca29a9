"""Mapping the watch's clock onto the server's (server/sensing/clock.py)."""

import numpy as np
import pytest

from server.sensing.clock import DeviceClock

TRUE_OFFSET = 1234.5  # server time - device time, s


def observe_batch(clock, device_times, delays):
    for d, delay in zip(device_times, delays, strict=True):
        clock.observe(d, d + TRUE_OFFSET + delay)


def test_offset_is_the_minimum_delay():
    rng = np.random.default_rng(0)
    clock = DeviceClock()
    device = np.arange(0.0, 5.0, 0.02)
    delays = rng.uniform(0.004, 0.08, len(device))
    delays[137] = 0.0015
    observe_batch(clock, device, delays)
    assert clock.offset == pytest.approx(TRUE_OFFSET + 0.0015, abs=1e-9)


def test_a_later_delayed_batch_does_not_change_the_offset():
    clock = DeviceClock()
    device = np.arange(0.0, 2.0, 0.02)
    observe_batch(clock, device, np.full(len(device), 0.003))
    before = clock.offset
    later = np.arange(2.0, 3.0, 0.02)
    observe_batch(clock, later, np.full(len(later), 1.5))  # a stalled network
    assert clock.offset == before


def test_a_sample_delayed_by_one_second_reads_one_second_old():
    clock = DeviceClock()
    device = np.arange(0.0, 2.0, 0.02)
    observe_batch(clock, device, np.full(len(device), 0.002))
    d = 2.5
    arrival = d + TRUE_OFFSET + 0.002 + 1.0
    clock.observe(d, arrival)
    age = arrival - clock.to_server(d)
    assert age == pytest.approx(1.0, abs=1e-6)
    # A prompt sample reads fresh.
    d2 = 2.6
    arrival2 = d2 + TRUE_OFFSET + 0.002
    clock.observe(d2, arrival2)
    assert arrival2 - clock.to_server(d2) == pytest.approx(0.0, abs=1e-6)


def test_to_server_before_any_sample_raises():
    with pytest.raises(RuntimeError):
        DeviceClock().to_server(1.0)


def test_offset_follows_drift_after_the_horizon():
    clock = DeviceClock(horizon=30.0, buckets=6)
    device = np.arange(0.0, 10.0, 0.1)
    observe_batch(clock, device, np.full(len(device), 0.001))
    assert clock.offset == pytest.approx(TRUE_OFFSET + 0.001)
    # The device clock has drifted: the true offset is now 0.2 s larger.
    for d in np.arange(10.0, 60.0, 0.1):
        clock.observe(d, d + TRUE_OFFSET + 0.2 + 0.001)
        if d < 20.0:
            # Within the horizon the old minimum still holds.
            assert clock.offset == pytest.approx(TRUE_OFFSET + 0.001)
    assert clock.offset == pytest.approx(TRUE_OFFSET + 0.201)


def test_an_honest_clock_is_never_taken_for_a_fast_one_through_stalls_and_jitter():
    rng = np.random.default_rng(1)
    clock = DeviceClock()
    device = np.arange(0.0, 120.0, 0.04)
    delays = rng.uniform(0.002, 0.06, len(device))
    delays[:40] += 0.8  # connected through a congested second
    for stall in (10.0, 30.0, 31.5, 80.0):  # 1.2 s stalls, one soon after another
        queued = (device >= stall) & (device < stall + 1.2)
        delays[queued] = stall + 1.2 - device[queued]
    observe_batch(clock, device, delays)
    assert not clock.runs_fast
    assert clock.gain < 1.0


def test_a_clock_that_runs_fast_is_found_within_seconds():
    for rate, within in ((1000.0, 2.1), (2.0, 3.2), (1.25, 7.1)):
        clock = DeviceClock()
        for arrival in np.arange(0.0, 20.0, 0.04):
            clock.observe(rate * arrival, arrival + TRUE_OFFSET)
            if clock.runs_fast:
                break
        assert clock.runs_fast and arrival < within, (rate, arrival)


def test_a_clock_far_off_is_found_within_a_few_batches():
    clock = DeviceClock()
    for k in range(5):  # batches spanning 10 s of device time each, 0.2 s apart
        assert not clock.runs_fast
        clock.observe(10.0 * k, TRUE_OFFSET + 0.2 * k)
    assert clock.runs_fast and clock.gain == pytest.approx(40.0 - 0.8)


def test_what_a_reconnecting_watch_queued_is_not_taken_for_a_fast_clock():
    clock = DeviceClock()
    device = np.arange(0.0, 30.0, 0.1)  # 10 Hz: the first 200 samples span 20 s
    arrival = np.maximum(device, 20.0) + TRUE_OFFSET + 0.01  # queued ones arrive at once
    for d, a in zip(device, arrival, strict=True):
        clock.observe(d, a)
    assert not clock.runs_fast
