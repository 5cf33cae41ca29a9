"""Streaming gesture spotter: correlation of the last samples with every template.

Per fixed-rate sample, for each template of length L_k, the score is the correlation
coefficient between the template and the last L_k samples (per-channel means removed,
channels scaled, one coefficient over all channels; see template.correlation). A gesture
is declared when the best score exceeds its template's threshold by a margin over the
runner-up, at the score's peak; then the spotter holds off for a refractory period.
An energy gate keeps rest and slow tilting from matching: the window's motion energy
must be within a factor of the template's.

The cost per sample is one matrix-vector product (templates x window) plus O(channels)
running sums: templates are stored demeaned and normalised, zero-padded at the front to
the longest length, and the window lives in a doubled ring buffer so that it is always
one contiguous slice. Running sums are recomputed exactly now and then against drift.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from server.recognition.channels import channel_scale
from server.recognition.template import Template


@dataclass(frozen=True)
class GestureEvent:
    gesture: str
    score: float
    runner_up: float
    t: float  # time of the sample that completed the gesture, s


@dataclass
class SpotterSettings:
    margin: float = 0.1
    refractory: float = 0.6  # s; at least the declared template's length is held off too
    energy_ratio: float = 4.0  # window energy within [1/ratio, ratio] x template energy
    peak_hold: int = 2  # samples the best score must stop rising for before declaring


class Spotter:
    RESYNC_EVERY = 4096

    def __init__(self, templates: list[Template], rate_hz: float,
                 settings: SpotterSettings | None = None) -> None:
        if not templates:
            raise ValueError("the spotter needs at least one template")
        channels = {t.channels for t in templates}
        if len(channels) != 1:
            raise ValueError(f"templates have different channel counts: {sorted(channels)}")
        for t in templates:
            if abs(t.rate_hz - rate_hz) > 1e-9:
                raise ValueError(f"template {t.name!r} is at {t.rate_hz} Hz, spotter at {rate_hz}")
        self.settings = settings or SpotterSettings()
        self.rate_hz = rate_hz
        self.templates = list(templates)
        self.names = [t.name for t in templates]
        self.channels = channels.pop()
        self.scale = channel_scale(self.channels)
        self.window = max(t.length for t in templates)
        self.lengths = np.array([t.length for t in templates])
        self.thresholds = np.array([t.threshold for t in templates])

        w, c = self.window, self.channels
        matrix = np.zeros((len(templates), w, c))
        energy_per_sample = np.empty(len(templates))
        for k, t in enumerate(templates):
            s = (t.signal - t.signal.mean(axis=0)) * self.scale
            norm = np.sqrt((s * s).sum())
            if norm == 0:
                raise ValueError(f"template {t.name!r} is flat: it has no motion to match")
            matrix[k, w - t.length:] = s / norm
            energy_per_sample[k] = norm * norm / t.length
        self._matrix = matrix.reshape(len(templates), w * c)
        self._low = energy_per_sample / self.settings.energy_ratio
        self._high = energy_per_sample * self.settings.energy_ratio

        # Running sums per distinct template length.
        self._group_lengths = np.unique(self.lengths)
        self._group_of = np.searchsorted(self._group_lengths, self.lengths)
        self._sum = np.zeros((len(self._group_lengths), c))
        self._sum_sq = np.zeros((len(self._group_lengths), c))
        self.reset()

    def reset(self) -> None:
        self._buffer = np.zeros((2 * self.window, self.channels))
        self._head = 0  # next write position in [0, window)
        self._count = 0
        self._sum[:] = 0.0
        self._sum_sq[:] = 0.0
        self._since_resync = 0
        self._hold_until = -1
        self._candidate: tuple[int, float, float, float] | None = None  # k, score, runner, t
        self._candidate_age = 0
        self.scores = np.zeros(len(self.templates))

    def _window_view(self) -> np.ndarray:
        return self._buffer[self._head: self._head + self.window]

    def _resync(self) -> None:
        view = self._window_view()
        for g, length in enumerate(self._group_lengths):
            part = view[self.window - length:]
            self._sum[g] = part.sum(axis=0)
            self._sum_sq[g] = (part * part).sum(axis=0)
        self._since_resync = 0

    def push(self, sample: np.ndarray, t: float) -> GestureEvent | None:
        """Add one fixed-rate sample (SI units, channels as the templates); maybe a gesture."""
        x = sample * self.scale
        w = self.window
        head = self._head
        # Samples leaving each length group's window (still in the buffer before the write).
        for g, length in enumerate(self._group_lengths):
            if self._count >= length:
                old = self._buffer[head + w - length]
                self._sum[g] -= old
                self._sum_sq[g] -= old * old
        self._sum += x
        self._sum_sq += x * x
        self._buffer[head] = x
        self._buffer[head + w] = x
        self._head = head = (head + 1) % w
        self._count += 1
        self._since_resync += 1
        if self._since_resync >= self.RESYNC_EVERY:
            self._resync()

        view = self._buffer[head: head + w].reshape(-1)
        numerators = self._matrix @ view
        energy = (self._sum_sq - self._sum * self._sum / self._group_lengths[:, None]).sum(axis=1)
        energy_k = energy[self._group_of]
        with np.errstate(divide="ignore", invalid="ignore"):
            scores = np.where(energy_k > 1e-12, numerators / np.sqrt(energy_k), 0.0)
        scores[self.lengths > self._count] = 0.0
        self.scores = scores
        energy_per_sample = energy_k / self.lengths
        return self._decide(scores, energy_per_sample, t)

    def _decide(self, scores: np.ndarray, energy_per_sample: np.ndarray,
                t: float) -> GestureEvent | None:
        if self._count <= self._hold_until:
            return None
        order = np.argsort(scores)
        best, runner = int(order[-1]), int(order[-2]) if len(order) > 1 else -1
        best_score = float(scores[best])
        runner_score = float(scores[runner]) if runner >= 0 else 0.0
        qualifies = (
            best_score >= self.thresholds[best]
            and best_score - runner_score >= self.settings.margin
            and self._low[best] <= energy_per_sample[best] <= self._high[best]
        )
        candidate = self._candidate
        if qualifies and (candidate is None or best_score > candidate[1]):
            self._candidate = (best, best_score, runner_score, t)
            self._candidate_age = 0
            return None
        if candidate is None:
            return None
        self._candidate_age += 1
        if self._candidate_age < self.settings.peak_hold:
            return None
        k, score, runner_up, t_peak = candidate
        self._candidate = None
        hold = max(int(round(self.settings.refractory * self.rate_hz)), int(self.lengths[k]))
        self._hold_until = self._count + hold
        return GestureEvent(self.names[k], score, runner_up, t_peak)
