"""Mapping the watch's monotonic clock onto the server's, to know how old a sample is.

The offset server - device is estimated as the minimum of (arrival time - sample time)
over a sliding horizon: the least-delayed samples bound it, and queueing on a congested
network only ever adds delay. Sliding (rather than all-time) minimum lets clock drift
through. A sample is then as old as now - (t_device + offset): one delayed by a stalled
network reads old and is never acted upon.

That holds only for a watch clock that runs at the server's rate. One that runs fast
(a page stamping microseconds as milliseconds, a broken clock) makes every sample after
a stall look fresh. So after its first CALIBRATION_S, the offset may fall at most
MAX_GAIN_S (plus DRIFT of the elapsed time) below where it settled: an honest clock's
offset falls only when a sample arrives less delayed than all in the first seconds, by
far less; a fast one's falls without end. Past that, `runs_fast` is set and stays set.
In the first seconds the offset may fall by at most MAX_SETTLING_FALL_S (a first batch
that long delayed is not plausible), so that a clock far off (batches that span ten
seconds of device time each, microseconds) is refused within a few batches.
"""

from __future__ import annotations

from collections import deque

CALIBRATION_S = 2.0  # arrival time in which the offset may settle freely
MAX_GAIN_S = 1.0  # how far it may fall after that (a first congested second, say)
# How far it may fall within the first CALIBRATION_S: a reconnecting watch app first
# sends what it queued meanwhile (at most 200 samples: 20 s at 10 Hz), then fresh ones.
MAX_SETTLING_FALL_S = 30.0
DRIFT = 0.01  # of the elapsed time: far more than any quartz clock drifts


class DeviceClock:
    def __init__(self, horizon: float = 30.0, buckets: int = 6) -> None:
        self.bucket_span = horizon / buckets
        self._buckets: deque[tuple[float, float]] = deque(maxlen=buckets)  # (start, min)
        self.offset: float | None = None
        self._first_arrival: float | None = None
        self._first_offset = float("inf")
        self._settled = float("inf")  # the lowest offset of the first CALIBRATION_S
        # s the device clock has gained on the server's: since the first CALIBRATION_S,
        # or within them when it gained too much for them
        self.gain = 0.0
        self.runs_fast = False

    def observe(self, device_time: float, arrival: float) -> None:
        candidate = arrival - device_time
        if self._first_arrival is None:
            self._first_arrival, self._first_offset = arrival, candidate
        elapsed = arrival - self._first_arrival
        if elapsed <= CALIBRATION_S:
            self._settled = min(self._settled, candidate)
            if self._first_offset - candidate > MAX_SETTLING_FALL_S:
                self.gain = self._first_offset - candidate
                self.runs_fast = True
        else:
            self.gain = max(self.gain, self._settled - candidate)
            if self.gain > MAX_GAIN_S + DRIFT * elapsed:
                self.runs_fast = True
        if self._buckets and arrival - self._buckets[-1][0] < self.bucket_span:
            start, low = self._buckets[-1]
            self._buckets[-1] = (start, min(low, candidate))
        else:
            self._buckets.append((arrival, candidate))
        self.offset = min(low for _, low in self._buckets)

    def to_server(self, device_time: float) -> float:
        if self.offset is None:
            raise RuntimeError("no sample observed yet")
        return device_time + self.offset
