"""Resampling of irregularly timed samples onto a fixed-rate grid, one sample at a time.

Browsers deliver devicemotion at uneven intervals (and batch them); the recognizer's
templates are defined at a fixed rate. Each incoming sample emits every grid point that
lies between it and the previous one, linearly interpolated. Across a gap longer than
max_gap nothing is invented: the grid restarts at the new sample.
"""

from __future__ import annotations

import numpy as np


class FixedRateResampler:
    def __init__(self, rate_hz: float, channels: int, max_gap: float = 0.2) -> None:
        self.period = 1.0 / rate_hz
        self.channels = channels
        self.max_gap = max_gap
        self._prev_t: float | None = None
        self._prev: np.ndarray | None = None
        self._next_grid_t = 0.0

    def reset(self) -> None:
        self._prev_t = None
        self._prev = None

    def push(self, t: float, values: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """Add a sample at time t (s); return the (time, values) grid points it completes,
        oldest first."""
        if self._prev_t is None or t - self._prev_t > self.max_gap or t < self._prev_t:
            self._prev_t = t
            self._prev = values.copy()
            self._next_grid_t = t + self.period
            return [(t, values.copy())]
        out: list[tuple[float, np.ndarray]] = []
        prev_t, prev = self._prev_t, self._prev
        span = t - prev_t
        if span > 0.0:
            while self._next_grid_t <= t + 1e-12:
                w = (self._next_grid_t - prev_t) / span
                out.append((self._next_grid_t, prev + w * (values - prev)))
                self._next_grid_t += self.period
        self._prev_t = t
        self._prev = values.copy()
        return out
