"""Per-sample cost of sensing + recognition + control, against a naive recomputation.

The stream is the synthetic wrist model: driving tilts while walking, with a gesture
every 3 s. Per raw sample the measured path is what the rig does: SamplePipeline.push
(tilt filter, resampling, spotter), Controller.on_attitude and Controller.tick. The
naive baseline does the same sensing and control but recognises by recomputing, per
sample, np.corrcoef of the window against each template (after the same per-channel
demeaning and scaling). Both run over the same samples in this run.

Two template sets: the shipped starters (5 gestures, 6 channels, 0.7 to 1.1 s), and the
same gestures performed slowly so that every template is 2 s long (100 samples at 50 Hz,
the window bound of the issue).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from server.control.controller import Controller
from server.control.modes import Mode
from server.control.pipeline import SamplePipeline
from server.recognition.channels import channel_scale
from server.recognition.starters import load_starters
from server.recognition.synthetic import GESTURES, synth_gesture, synth_stream
from server.recognition.template import Template, build_template
from server.sensing.attitude import TiltFilter
from server.sensing.resample import FixedRateResampler

RATE = 50.0


def two_second_templates() -> list[Template]:
    rng = np.random.default_rng(4)
    out = []
    for name in GESTURES:
        speed = (1.0 if name == "circle" else 0.58) / 1.8
        epochs = [synth_gesture(name, RATE, "right", rng, speed=speed, margin=0.12)
                  for _ in range(8)]
        template = build_template(name, epochs, RATE)
        out.append(Template(name, template.signal[:100], RATE, template.threshold))
    return out


class NaiveRecognizer:
    """What the spotter replaces: per sample, np.corrcoef of the window against each
    template. The window is kept as cheaply as the spotter keeps it (a doubled ring
    buffer), so that the comparison is of the recognition itself."""

    def __init__(self, templates: list[Template]) -> None:
        self.scale = channel_scale(6)
        self.templates = [((t.signal - t.signal.mean(axis=0)) * self.scale).ravel()
                          for t in templates]
        self.lengths = [t.length for t in templates]
        self.size = max(self.lengths)
        self.ring = np.zeros((2 * self.size, 6))
        self.head = 0
        self.filled = 0

    def push(self, sample: np.ndarray) -> np.ndarray:
        self.ring[self.head] = sample
        self.ring[self.head + self.size] = sample
        self.head = (self.head + 1) % self.size
        self.filled += 1
        window = self.ring[self.head: self.head + self.size]
        scores = np.zeros(len(self.templates))
        for k, (template, length) in enumerate(zip(self.templates, self.lengths, strict=True)):
            if self.filled < length:
                continue
            part = window[-length:]
            part = (part - part.mean(axis=0)) * self.scale
            scores[k] = np.corrcoef(part.ravel(), template)[0, 1]
        return scores


def make_controller() -> Controller:
    controller = Controller(0.7, 3.5)
    controller.set_watch_connected(True)
    controller.request_mode(Mode.TELEOPERATED)
    return controller


def run_fast(templates, times, samples) -> list[int]:
    pipeline = SamplePipeline(templates, RATE)
    controller = make_controller()
    costs = []
    clock = time.perf_counter_ns
    for t, row in zip(times, samples, strict=True):
        start = clock()
        for event in pipeline.push(t, row):
            controller.on_gesture(event.gesture, t, t)
        controller.on_attitude(t, pipeline.up, pipeline.angular_rate, pipeline.attitude_error,
                               t)
        controller.tick(t, 0.02)
        costs.append(clock() - start)
    return costs


def run_naive(templates, times, samples) -> list[int]:
    tilt = TiltFilter()
    resampler = FixedRateResampler(RATE, 6)
    naive = NaiveRecognizer(templates)
    controller = make_controller()
    costs = []
    clock = time.perf_counter_ns
    for t, row in zip(times, samples, strict=True):
        start = clock()
        tilt.update(t, *row)
        for _, resampled in resampler.push(t, row):
            naive.push(np.asarray(resampled))
        controller.on_attitude(t, tilt.up, 0.0, tilt.error, t)
        controller.tick(t, 0.02)
        costs.append(clock() - start)
    return costs


def summary(costs: list[int]) -> tuple[float, float]:
    us = np.array(costs[200:]) / 1000.0  # past the warm-up
    return statistics.median(us), float(np.percentile(us, 99))


def main(seconds: float = 120.0) -> None:
    rng = np.random.default_rng(12)
    gestures = [(GESTURES[i % 5], 2.0 + 3.0 * i) for i in range(int(seconds / 3) - 1)]
    samples = synth_stream(seconds, "walking+tilting", gestures, RATE, rng=rng)
    # Irregular device timestamps, as a browser delivers them (16 to 24 ms apart).
    times = np.cumsum(rng.uniform(0.016, 0.024, len(samples))).tolist()
    samples = samples.tolist()  # the rig hands the pipeline plain floats, as parsed
    print(f"per-sample cost over {len(samples)} samples "
          f"({seconds:.0f} s of walking + tilting + gestures), microseconds")
    print(f"{'templates':<28}{'method':<34}{'median':>8}{'p99':>8}")
    for label, templates in (("starters (0.7-1.1 s)", list(load_starters("right"))),
                             ("2 s window (100 samples)", two_second_templates())):
        fast = summary(run_fast(templates, times, samples))
        naive = summary(run_naive(templates, times, samples))
        print(f"{label:<28}{'spotter (incremental)':<34}{fast[0]:>8.1f}{fast[1]:>8.1f}")
        print(f"{'':<28}{'naive np.corrcoef per template':<34}{naive[0]:>8.1f}{naive[1]:>8.1f}")
        print(f"{'':<28}{'speed-up (median)':<34}{naive[0] / fast[0]:>7.1f}x")
    print("target: median <= 50 us, and >= 3x faster than the naive recomputation")


if __name__ == "__main__":
    main()
