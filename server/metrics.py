"""The server's metrics, served at /api/metrics in the Prometheus text format: messages
in, errors by code (protocol errors, refused limits, HTTP errors), dead-man trips,
control-loop overruns and the sample-to-driver latency. One registry per app, so that
several apps in one process (tests) do not share counters."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest

# Sample-to-driver latency buckets, seconds: the budget is milliseconds. Dense around
# the 20 ms target, so that a p99 near it can be read off (bench/bench_load.py).
LATENCY_BUCKETS = (0.0005, 0.001, 0.002, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.025, 0.03,
                   0.04, 0.05, 0.1, 0.25)


class Metrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        r = self.registry
        self.messages = Counter("wristpilot_messages", "WebSocket frames received",
                                ["socket", "type"], registry=r)
        self.errors = Counter("wristpilot_errors", "Errors answered, by code (protocol "
                              "error codes, refused limits, http_<status>)", ["code"],
                              registry=r)
        self.dead_man_trips = Counter("wristpilot_dead_man_trips", "Teleoperation stopped "
                                      "because fresh input stopped arriving", ["rig"],
                                      registry=r)
        self.overruns = Counter("wristpilot_control_overruns", "Control ticks that came "
                                "more than one period late, or took longer than one",
                                ["rig"], registry=r)
        self.latency = Histogram("wristpilot_sample_to_driver_seconds", "From an imu "
                                 "batch's arrival to the command it produced reaching the "
                                 "driver", ["rig"], buckets=LATENCY_BUCKETS, registry=r)
        self.watches = Gauge("wristpilot_watches_connected", "Controlling watches", ["rig"],
                             registry=r)
        self.consoles = Gauge("wristpilot_consoles_connected", "Console sockets open",
                              registry=r)

    def error(self, code: str) -> None:
        self.errors.labels(code=code).inc()

    def render(self) -> bytes:
        return generate_latest(self.registry)
