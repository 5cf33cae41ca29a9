"""Resampling of irregularly timed samples onto a fixed-rate grid, one sample at a time.

Browsers deliver devicemotion at uneven intervals (and batch them); the recognizer's
templates are defined at a fixed rate. Each incoming sample emits every grid point that
lies between it and the previous one, linearly interpolated. Across a gap longer than
max_gap nothing is invented: the grid restarts at the new sample.

Values are plain sequences of floats (a sample's channels): at a handful of channels
per sample, Python arithmetic is cheaper than numpy's per-call overhead.
"""

from __future__ import annotations

from collections.abc import Sequence

Sample = tuple[float, ...]


class FixedRateResampler:
    def __init__(self, rate_hz: float, channels: int, max_gap: float = 0.2) -> None:
        self.period = 1.0 / rate_hz
        self.channels = channels
        self.max_gap = max_gap
        self._prev_t: float | None = None
        self._prev: Sample = ()
        self._next_grid_t = 0.0

    def reset(self) -> None:
        self._prev_t = None
        self._prev = ()

    def push(self, t: float, values: Sequence[float]) -> list[tuple[float, Sample]]:
        """Add a sample at time t (s); return the (time, values) grid points it completes,
        oldest first."""
        current = tuple(values)
        prev_t = self._prev_t
        self._prev_t = t
        prev, self._prev = self._prev, current
        if prev_t is None or t - prev_t > self.max_gap or t < prev_t:
            self._next_grid_t = t + self.period
            return [(t, current)]
        out: list[tuple[float, Sample]] = []
        span = t - prev_t
        if span > 0.0:
            while self._next_grid_t <= t + 1e-12:
                w = (self._next_grid_t - prev_t) / span
                out.append((self._next_grid_t,
                            tuple(a + w * (b - a) for a, b in zip(prev, current, strict=True))))
                self._next_grid_t += self.period
        return out
