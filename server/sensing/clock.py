"""Mapping the watch's monotonic clock onto the server's, to know how old a sample is.

The offset server - device is estimated as the minimum of (arrival time - sample time)
over a sliding horizon: the least-delayed samples bound it, and queueing on a congested
network only ever adds delay. Sliding (rather than all-time) minimum lets clock drift
through. A sample is then as old as now - (t_device + offset): one delayed by a stalled
network reads old and is never acted upon.
"""

from __future__ import annotations

from collections import deque


class DeviceClock:
    def __init__(self, horizon: float = 30.0, buckets: int = 6) -> None:
        self.bucket_span = horizon / buckets
        self._buckets: deque[tuple[float, float]] = deque(maxlen=buckets)  # (start, min)
        self.offset: float | None = None

    def observe(self, device_time: float, arrival: float) -> None:
        candidate = arrival - device_time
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
