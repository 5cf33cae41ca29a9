"""Streaming gesture spotter: correlation of the last samples with every template.

Per fixed-rate sample, for each template of length L_k, the score is the correlation
coefficient between the template and the last L_k samples (per-channel means removed,
channels scaled, one coefficient over all channels; see template.correlation). A gesture
is declared when the best score exceeds its template's threshold by a margin over the
runner-up, at the score's peak; then the spotter holds off for a refractory period.
An energy gate keeps rest and slow tilting from matching: the window's motion energy
must be within a factor of the template's.

The cost per sample is two small matrix products and a short loop over templates:
templates are stored demeaned and normalised, zero-padded at the front to the longest
length; the window (each sample with its |x|^2 beside it) lives in a doubled ring buffer
so that it is always one contiguous slice. One product gives every template's
numerator; the other, of each template's span mask with the window, gives the window's
per-channel sums and sum of squares over that span, hence its demeaned energy. Nothing
is accumulated, so nothing drifts. (numpy's per-call overhead dominates at these sizes,
so the last steps are on plain floats.)
"""

from __future__ import annotations

import math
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

        w, c, k_count = self.window, self.channels, len(templates)
        # Templates over the augmented window (c channels and a zero column for |x|^2).
        matrix = np.zeros((k_count, w, c + 1))
        span_mask = np.zeros((k_count, w))
        energy_per_sample = np.empty(k_count)
        for k, t in enumerate(templates):
            s = (t.signal - t.signal.mean(axis=0)) * self.scale
            norm = np.sqrt((s * s).sum())
            if norm == 0:
                raise ValueError(f"template {t.name!r} is flat: it has no motion to match")
            matrix[k, w - t.length:, :c] = s / norm
            span_mask[k, w - t.length:] = 1.0
            energy_per_sample[k] = norm * norm / t.length
        self._matrix = matrix.reshape(k_count, w * (c + 1))
        self._span_mask = span_mask
        # Plain floats for the per-sample arithmetic, where numpy scalars cost more.
        self._scale = self.scale.tolist()
        self._inverse_lengths = (1.0 / self.lengths).tolist()
        self._low = (energy_per_sample / self.settings.energy_ratio).tolist()
        self._high = (energy_per_sample * self.settings.energy_ratio).tolist()
        self._thresholds = self.thresholds.tolist()
        self._lengths = self.lengths.tolist()
        self.reset()

    def reset(self) -> None:
        w, c = self.window, self.channels
        self._buffer = np.zeros((2 * w, c + 1))  # (scaled x, |x|^2) rows, each written twice
        self._head = 0  # next write position in [0, window)
        self._count = 0
        self._hold_until = -1
        self._candidate: tuple[int, float, float, float] | None = None  # k, score, runner, t
        self._candidate_age = 0
        self.scores = [0.0] * len(self.templates)

    def push(self, sample, t: float) -> GestureEvent | None:  # noqa: ANN001
        """Add one fixed-rate sample (a sequence of floats in SI units, channels as the
        templates, at the spotter's rate); returns a gesture when one is declared."""
        w, c, head, buffer = self.window, self.channels, self._head, self._buffer
        row = [value * scale for value, scale in zip(sample, self._scale, strict=True)]
        square = 0.0
        for value in row:
            square += value * value
        row.append(square)
        buffer[head] = row
        buffer[head + w] = buffer[head]
        self._head = head = (head + 1) % w
        self._count += 1
        window = self._buffer[head: head + w]
        numerators = (self._matrix @ window.reshape(-1)).tolist()
        stats = (self._span_mask @ window).tolist()  # per template: channel sums, sum |x|^2
        scores, energies = [], []
        for k, inverse_length in enumerate(self._inverse_lengths):
            sums = stats[k]
            square_of_sums = 0.0
            for ch in range(c):
                square_of_sums += sums[ch] * sums[ch]
            energy = sums[c] - square_of_sums * inverse_length
            energies.append(energy)
            scores.append(numerators[k] / math.sqrt(energy) if energy > 1e-12 else 0.0)
        if self._count < w:
            scores = [s if n <= self._count else 0.0 for s, n in zip(scores, self._lengths,
                                                                    strict=True)]
        self.scores = scores
        return self._decide(scores, energies, t)

    def _decide(self, scores: list[float], energy: list[float],
                t: float) -> GestureEvent | None:
        if self._count <= self._hold_until:
            return None
        best, best_score, runner_score = 0, -2.0, -2.0
        for k, score in enumerate(scores):
            if score > best_score:
                best, best_score, runner_score = k, score, best_score
            elif score > runner_score:
                runner_score = score
        if len(scores) == 1:
            runner_score = 0.0
        energy_per_sample = energy[best] / self._lengths[best]
        qualifies = (
            best_score >= self._thresholds[best]
            and best_score - runner_score >= self.settings.margin
            and self._low[best] <= energy_per_sample <= self._high[best]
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
        hold = max(int(round(self.settings.refractory * self.rate_hz)), self._lengths[k])
        self._hold_until = self._count + hold
        return GestureEvent(self.names[k], score, runner_up, t_peak)
