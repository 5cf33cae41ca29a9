"""Per-sample processing: attitude, resampling and gesture spotting for one watch.

Sensing (the tilt filter, on every raw sample at its own timestamp) feeds the control
roll and pitch; the fixed-rate resampled stream feeds the spotter. Synchronous and free
of I/O: the rig calls it for each sample of each imu batch, the benchmark directly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from server.recognition.methods import make_spotter
from server.recognition.spotter import GestureEvent, SpotterSettings
from server.recognition.template import Template
from server.sensing.attitude import TiltFilter
from server.sensing.resample import FixedRateResampler


class SamplePipeline:
    def __init__(self, templates: list[Template] | tuple[Template, ...], rate_hz: float = 50.0,
                 spotter_settings: SpotterSettings | None = None,
                 filter_time_constant: float = 0.5) -> None:
        self.rate_hz = rate_hz
        self.tilt = TiltFilter(filter_time_constant)
        self.resampler = FixedRateResampler(rate_hz, 6)
        # The set's method decides the recognizer (templates carry it in their meta).
        self.spotter = make_spotter(list(templates), rate_hz, spotter_settings)
        self.angular_rate = 0.0

    def reset(self) -> None:
        self.tilt.reset()
        self.resampler.reset()
        self.spotter.reset()
        self.angular_rate = 0.0

    @property
    def up(self) -> tuple[float, float, float]:
        return self.tilt.up

    @property
    def attitude_error(self) -> float:
        return self.tilt.error

    def push(self, t: float, sample: Sequence[float]) -> list[GestureEvent]:
        """One raw sample: t in s (device clock), sample = (ax, ay, az, gx, gy, gz) in SI."""
        ax, ay, az, gx, gy, gz = sample
        self.tilt.update(t, ax, ay, az, gx, gy, gz)
        self.angular_rate = math.sqrt(gx * gx + gy * gy + gz * gz)
        events = []
        for grid_t, resampled in self.resampler.push(t, (ax, ay, az, gx, gy, gz)):
            event = self.spotter.push(resampled, grid_t)
            if event is not None:
                events.append(event)
        return events
