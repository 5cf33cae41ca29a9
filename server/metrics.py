"""The server's metrics, served at /api/metrics in the Prometheus text format: messages
in, errors by code (protocol errors, refused limits, HTTP errors), dead-man trips,
control-loop overruns and the sample-to-driver latency; and, to tell where a dead-man
trip came from, the gap between a watch's frames as the server handles them, how old a
batch's newest sample is by then, and how late each event loop wakes (LoopLagProbe).
One registry per app, so that several apps in one process (tests) do not share
counters."""

from __future__ import annotations

import asyncio
import contextlib
import time

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest

# Sample-to-driver latency buckets, seconds: the budget is milliseconds. Dense around
# the 20 ms target, so that a p99 near it can be read off (bench/bench_load.py).
LATENCY_BUCKETS = (0.0005, 0.001, 0.002, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.025, 0.03,
                   0.04, 0.05, 0.1, 0.25)
# Gaps, ages and lags, seconds: dense up to the dead-man time (0.5 s by default), so
# that how close a stream came to a trip can be read off.
GAP_BUCKETS = (0.005, 0.01, 0.02, 0.04, 0.06, 0.08, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5,
               0.75, 1.0, 2.0, 5.0)
LAG_PROBE_PERIOD = 0.02  # s between a loop-lag probe's wake-ups


class Metrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        r = self.registry
        self.messages = Counter("wristpilot_messages", "WebSocket frames received",
                                ["socket", "type"], registry=r)
        self.dropped = Counter("wristpilot_frames_dropped", "WebSocket frames dropped over "
                               "the frame rate limit (the client is told once a second)",
                               ["socket"], registry=r)
        self.errors = Counter("wristpilot_errors", "Errors answered, by code (protocol "
                              "error codes, refused limits, http_<status>)", ["code"],
                              registry=r)
        self.dead_man_trips = Counter("wristpilot_dead_man_trips", "Teleoperation stopped "
                                      "because fresh input stopped arriving", ["rig"],
                                      registry=r)
        self.last_trip = Gauge("wristpilot_dead_man_last_trip_seconds", "When the latest "
                               "dead-man trip came, on the server's monotonic clock (to "
                               "tell a trip after a watch fell silent from one before)",
                               ["rig"], registry=r)
        self.overruns = Counter("wristpilot_control_overruns", "Control ticks that came "
                                "more than one period late, or took longer than one",
                                ["rig"], registry=r)
        self.latency = Histogram("wristpilot_sample_to_driver_seconds", "From an imu "
                                 "batch's arrival to the command it produced reaching the "
                                 "driver", ["rig"], buckets=LATENCY_BUCKETS, registry=r)
        self.watch_gap = Histogram("wristpilot_watch_frame_gap_seconds", "Between one imu "
                                   "batch of the controlling watch and the next, as the "
                                   "server handles them", ["rig"], buckets=GAP_BUCKETS,
                                   registry=r)
        self.watch_gap_max = Gauge("wristpilot_watch_frame_gap_max_seconds", "The longest "
                                   "gap between two imu batches of a watch since the "
                                   "server started", ["rig"], registry=r)
        self.sample_age = Histogram("wristpilot_sample_age_seconds", "How old an imu "
                                    "batch's newest sample is (on the server's clock) when "
                                    "the rig takes it", ["rig"], buckets=GAP_BUCKETS,
                                    registry=r)
        self.loop_lag = Histogram("wristpilot_event_loop_lag_seconds", "How late an event "
                                  "loop ran a timer (web: the sockets and requests; "
                                  "rig-<name>: a rig's control loop)", ["loop"],
                                  buckets=GAP_BUCKETS, registry=r)
        self.loop_lag_max = Gauge("wristpilot_event_loop_lag_max_seconds", "The longest "
                                  "an event loop has been late since the server started",
                                  ["loop"], registry=r)
        self.watches = Gauge("wristpilot_watches_connected", "Controlling watches", ["rig"],
                             registry=r)
        self.consoles = Gauge("wristpilot_consoles_connected", "Console sockets open",
                              registry=r)
        self._probes: dict[str, asyncio.Task] = {}
        self._gap_max: dict[str, float] = {}

    def error(self, code: str) -> None:
        self.errors.labels(code=code).inc()

    def observe_watch_gap(self, rig: str, gap: float) -> None:
        self.watch_gap.labels(rig=rig).observe(gap)
        if gap > self._gap_max.get(rig, 0.0):
            self._gap_max[rig] = gap
            self.watch_gap_max.labels(rig=rig).set(gap)

    def probe_loop(self, name: str) -> None:
        """Measure the running event loop's lag under `name`, until stop_probes() (once
        per name: a second call for the same loop does nothing)."""
        task = self._probes.get(name)
        if task is not None and not task.done():
            return
        self._probes[name] = asyncio.get_running_loop().create_task(
            LoopLagProbe(self, name).run(), name=f"loop-lag-{name}")

    def stop_probe(self, name: str) -> None:
        task = self._probes.pop(name, None)
        if task is not None:
            task.cancel()

    def render(self) -> bytes:
        return generate_latest(self.registry)


class LoopLagProbe:
    """A timer every LAG_PROBE_PERIOD on one event loop: how much later than asked it
    runs is how long the loop was kept from everything else it had to do (a callback that
    did not yield, a thread that held the interpreter, a starved process)."""

    def __init__(self, metrics: Metrics, name: str, period: float = LAG_PROBE_PERIOD) -> None:
        self.histogram = metrics.loop_lag.labels(loop=name)
        self.max = metrics.loop_lag_max.labels(loop=name)
        self.period = period
        self.worst = 0.0

    async def run(self) -> None:
        with contextlib.suppress(asyncio.CancelledError):
            while True:
                asked = time.monotonic()
                await asyncio.sleep(self.period)
                lag = max(0.0, time.monotonic() - asked - self.period)
                self.histogram.observe(lag)
                if lag > self.worst:
                    self.worst = lag
                    self.max.set(lag)
