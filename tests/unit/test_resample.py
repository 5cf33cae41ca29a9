"""Resampling irregular samples onto a fixed-rate grid (server/sensing/resample.py)."""

import numpy as np
import pytest

from server.sensing.resample import FixedRateResampler


def jittered_times(n, rng, mean=0.016, jitter=0.005, start=3.7):
    return start + np.cumsum(rng.uniform(mean - jitter, mean + jitter, n))


def feed(resampler, times, values):
    out_t, out_v = [], []
    for t, v in zip(times, values, strict=True):
        for grid_t, grid_v in resampler.push(float(t), v):
            # Nothing is emitted for a time the samples have not yet reached.
            assert grid_t <= t + 1e-9
            out_t.append(grid_t)
            out_v.append(grid_v)
    return np.array(out_t), np.array(out_v)


def ramp(t):
    return np.column_stack([2.0 + 3.0 * t, -1.0 * t, 0.5 + 0.0 * t])


def sine(t):
    return np.column_stack([np.sin(2 * np.pi * 1.3 * t), np.cos(2 * np.pi * 0.7 * t)])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_linear_ramp_on_a_50hz_grid(seed):
    rng = np.random.default_rng(seed)
    times = jittered_times(400, rng)
    values = ramp(times)
    out_t, out_v = feed(FixedRateResampler(50.0, 3), times, values)
    np.testing.assert_allclose(np.diff(out_t), 0.02, atol=1e-9)
    assert out_t[0] == times[0]
    # The grid covers the input span, every point of it.
    assert out_t[-1] == pytest.approx(times[-1], abs=0.02)
    assert len(out_t) == int(np.floor((times[-1] - times[0]) / 0.02 + 1e-9)) + 1
    # Linear interpolation of a linear signal is exact.
    np.testing.assert_allclose(out_v, ramp(out_t), atol=1e-9)


@pytest.mark.parametrize("seed", [0, 5])
def test_sine_is_interpolated_linearly_between_the_samples(seed):
    rng = np.random.default_rng(seed)
    times = jittered_times(600, rng)
    values = sine(times)
    out_t, out_v = feed(FixedRateResampler(50.0, 2), times, values)
    np.testing.assert_allclose(np.diff(out_t), 0.02, atol=1e-9)
    for c in range(2):
        np.testing.assert_allclose(out_v[:, c], np.interp(out_t, times, values[:, c]),
                                   atol=1e-9)
    # And close to the signal itself (the linear interpolation error at 16 ms steps).
    np.testing.assert_allclose(out_v, sine(out_t), atol=0.01)


def test_output_is_a_copy():
    resampler = FixedRateResampler(50.0, 1)
    value = np.array([1.0])
    (_, first), = resampler.push(0.0, value)
    value[0] = 99.0
    assert first[0] == 1.0


def test_gap_longer_than_max_gap_restarts_the_grid():
    resampler = FixedRateResampler(50.0, 1, max_gap=0.2)
    times = np.arange(0.0, 1.0, 0.016)
    out_t, _ = feed(resampler, times, ramp(times)[:, :1])
    gap_t = float(times[-1]) + 0.5
    out = resampler.push(gap_t, np.array([7.0]))
    # Nothing is invented across the gap: only the new sample itself.
    assert len(out) == 1
    assert out[0][0] == gap_t
    assert out[0][1][0] == 7.0
    # The grid continues from the new sample.
    later = resampler.push(gap_t + 0.05, np.array([8.0]))
    assert [t for t, _ in later] == pytest.approx([gap_t + 0.02, gap_t + 0.04])
    assert [v[0] for _, v in later] == pytest.approx([7.4, 7.8])


def test_gap_within_max_gap_is_interpolated():
    resampler = FixedRateResampler(50.0, 1, max_gap=0.2)
    resampler.push(0.0, np.array([0.0]))
    out = resampler.push(0.15, np.array([1.5]))
    assert [t for t, _ in out] == pytest.approx([0.02 * k for k in range(1, 8)])
    assert [v[0] for _, v in out] == pytest.approx([0.2 * k for k in range(1, 8)])


def test_time_going_backwards_restarts():
    resampler = FixedRateResampler(50.0, 1)
    for t in np.arange(10.0, 10.5, 0.016):
        resampler.push(float(t), np.array([t]))
    out = resampler.push(2.0, np.array([-1.0]))
    assert len(out) == 1
    assert out[0][0] == 2.0
    assert out[0][1][0] == -1.0
    nxt = resampler.push(2.03, np.array([-1.3]))
    assert [t for t, _ in nxt] == pytest.approx([2.02])
    assert nxt[0][1][0] == pytest.approx(-1.2)


def test_repeated_timestamp_emits_nothing_and_does_not_break():
    resampler = FixedRateResampler(50.0, 1)
    resampler.push(0.0, np.array([0.0]))
    resampler.push(0.01, np.array([1.0]))
    assert resampler.push(0.01, np.array([1.0])) == []
    out = resampler.push(0.03, np.array([3.0]))
    assert [t for t, _ in out] == pytest.approx([0.02])
    assert np.isfinite(out[0][1]).all()
    assert out[0][1][0] == pytest.approx(2.0)


def test_reset_starts_a_new_grid():
    resampler = FixedRateResampler(50.0, 1)
    for t in np.arange(0.0, 0.3, 0.016):
        resampler.push(float(t), np.array([0.0]))
    resampler.reset()
    out = resampler.push(0.305, np.array([5.0]))
    assert [t for t, _ in out] == [0.305]
