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
is accumulated, so nothing drifts. numpy's per-call overhead dominates at these sizes:
with few templates the last steps are on plain floats, with many (the verified method's
several templates per gesture) on arrays, whose cost hardly grows with their number.

Templates that share a name are variants of one gesture: the margin is then over the
best template of another gesture. For callers that decide for themselves (the verified
method, verified.py): push_candidate and hold check a candidate before it becomes a
gesture; update scores without deciding; update_if_near first tells, from one product,
whether any template can reach its threshold at all.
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


VECTOR_FROM = 10  # templates from which the per-template steps run on arrays


class Spotter:
    def __init__(self, templates: list[Template], rate_hz: float,
                 settings: SpotterSettings | None = None, arrays: bool | None = None) -> None:
        """arrays: force the array path (True) or the float path (False); by default
        the array path from VECTOR_FROM templates."""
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
        gestures = list(dict.fromkeys(self.names))
        self._group = [gestures.index(n) for n in self.names]
        self._several = len(gestures) > 1
        self._vector = len(templates) >= VECTOR_FROM if arrays is None else arrays

        w, c, k_count = self.window, self.channels, len(templates)
        # In the array path the rows are sorted by gesture, so that one reduceat gives
        # each gesture's best score.
        order = np.argsort(self._group, kind="stable") if self._vector else np.arange(k_count)
        # Templates over the augmented window (c channels and a zero column for |x|^2).
        matrix = np.zeros((k_count, w, c + 1))
        span_mask = np.zeros((k_count, w))
        energy_per_sample = np.empty(k_count)
        for row, k in enumerate(order):
            t = templates[k]
            s = (t.signal - t.signal.mean(axis=0)) * self.scale
            norm = np.sqrt((s * s).sum())
            if norm == 0:
                raise ValueError(f"template {t.name!r} is flat: it has no motion to match")
            matrix[row, w - t.length:, :c] = s / norm
            span_mask[row, w - t.length:] = 1.0
            energy_per_sample[row] = norm * norm / t.length
        self._matrix = matrix.reshape(k_count, w * (c + 1))
        self._span_mask = span_mask
        self._row_template = order.tolist()  # row -> template index
        self._unsort = np.argsort(order)
        sorted_groups = np.array(self._group)[order]
        self._group_starts = np.nonzero(np.r_[True, sorted_groups[1:] != sorted_groups[:-1]])[0]
        self._row_group = sorted_groups.tolist()
        self._row_lengths = self.lengths[order]
        self._inverse_lengths_array = 1.0 / self._row_lengths
        self._sum_channels = np.r_[np.ones(c), 0.0]
        # Plain floats for the per-sample arithmetic, where numpy scalars cost more.
        self._scale = self.scale.tolist()
        self._inverse_lengths = self._inverse_lengths_array.tolist()
        self._low = (energy_per_sample / self.settings.energy_ratio).tolist()
        self._high = (energy_per_sample * self.settings.energy_ratio).tolist()
        self._thresholds = self.thresholds[order].tolist()
        self._lengths = self._row_lengths.tolist()
        self._shortest = int(self.lengths.min())
        self._probe: np.ndarray | None = None
        self.reset()

    def reset(self) -> None:
        w, c = self.window, self.channels
        self._buffer = np.zeros((2 * w, c + 1))  # (scaled x, |x|^2) rows, each written twice
        self._head = 0  # next write position in [0, window)
        self._count = 0
        self._hold_until = -1
        self._candidate: tuple[int, float, float, float] | None = None  # row, score, runner, t
        self._candidate_age = 0
        self._row_scores: list[float] | np.ndarray = [0.0] * len(self.templates)

    @property
    def scores(self) -> list[float]:
        """Each template's score at the last sample, in the templates' order."""
        return [float(self._row_scores[row]) for row in self._unsort]

    @property
    def count(self) -> int:
        """Samples pushed since the last reset."""
        return self._count

    def recent(self, n: int) -> np.ndarray:
        """The last n (<= window) samples, (n, channels), as pushed (unscaled)."""
        head, w = self._head, self.window
        return self._buffer[head + w - n: head + w, :self.channels] / self.scale

    def push(self, sample, t: float) -> GestureEvent | None:  # noqa: ANN001
        """Add one fixed-rate sample (a sequence of floats in SI units, channels as the
        templates, at the spotter's rate); returns a gesture when one is declared."""
        candidate = self.push_candidate(sample, t)
        if candidate is None:
            return None
        k, score, runner_up, t_peak = candidate
        self.hold(k)
        return GestureEvent(self.names[k], score, runner_up, t_peak)

    def hold(self, k: int) -> None:
        """Hold off after declaring template k: the refractory period, and at least the
        template's length."""
        hold = max(int(round(self.settings.refractory * self.rate_hz)),
                   int(self.lengths[k]))
        self._hold_until = self._count + hold

    def push_candidate(self, sample, t: float  # noqa: ANN001
                       ) -> tuple[int, float, float, float] | None:
        """As push, but returns (template index, score, runner-up, t of the peak) and
        leaves holding off to the caller."""
        numerators, stats = self._products(sample)
        if self._vector:
            scores, energies = self._row_arrays(numerators, stats)
            return self._decide_arrays(scores, energies, t)
        return self._decide_floats(numerators.tolist(), stats.tolist(), t)

    def update(self, sample) -> tuple[np.ndarray | list[float], np.ndarray | list[float]]:  # noqa: ANN001
        """Add one sample and only score it: (scores, demeaned window energies) per
        row, rows ordered as row_templates; arrays on the array path, lists of floats
        on the other (where they are cheaper)."""
        numerators, stats = self._products(sample)
        if self._vector:
            return self._row_arrays(numerators, stats)
        return self._row_floats(numerators.tolist(), stats.tolist())

    def update_if_near(self, sample, inverse_thresholds: list[float]  # noqa: ANN001
                       ) -> tuple[np.ndarray | list[float], np.ndarray | list[float]] | None:
        """As update(), but None, cheaply, when no row's score can reach its threshold
        (inverse_thresholds: 1 / each row's threshold, inf where it is not positive).

        Adding samples never lowers a span's demeaned energy, so every template's
        window energy is at least that over the shortest template's span, and its score
        at most numerator / sqrt(that): when that bound is below every threshold, the
        other span sums are not needed. One product gives the numerators and the
        shortest span's sums."""
        c, k_count, shortest = self.channels, len(self.templates), self._shortest
        window = self._advance(sample)
        probe = (self._probe_matrix() @ window.reshape(-1)).tolist()
        reach = max(n * i for n, i in zip(probe[:k_count], inverse_thresholds, strict=True))
        sums = probe[k_count:]
        least = sums[c] - sum(v * v for v in sums[:c]) / shortest
        if reach <= 0.0 or reach * reach < least:
            return None
        stats = self._span_mask @ window
        if self._vector:
            return self._row_arrays(np.array(probe[:k_count]), stats)
        return self._row_floats(probe[:k_count], stats.tolist())

    def _probe_matrix(self) -> np.ndarray:
        if self._probe is None:
            w, c = self.window, self.channels
            selector = np.zeros((c + 1, w, c + 1))
            for ch in range(c + 1):
                selector[ch, w - self._shortest:, ch] = 1.0
            self._probe = np.vstack([self._matrix, selector.reshape(c + 1, -1)])
        return self._probe

    @property
    def row_templates(self) -> list[int]:
        """The template index of each row of update()'s arrays."""
        return list(self._row_template)

    @property
    def row_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per row: the threshold, and the energy gate's bounds on the window's
        demeaned energy (not per sample)."""
        lengths = self._row_lengths
        return (np.array(self._thresholds), np.array(self._low) * lengths,
                np.array(self._high) * lengths)

    @property
    def group_starts(self) -> np.ndarray:
        """The first row of each gesture in update()'s arrays (gestures in order of
        first appearance)."""
        return self._group_starts.copy()

    def _products(self, sample) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
        window = self._advance(sample)
        # Every template's numerator; per template the channel sums and sum of |x|^2.
        return self._matrix @ window.reshape(-1), self._span_mask @ window

    def _advance(self, sample) -> np.ndarray:  # noqa: ANN001
        """Write one sample into the ring; the window (last `window` rows) after it."""
        w, head, buffer = self.window, self._head, self._buffer
        row = [value * scale for value, scale in zip(sample, self._scale, strict=True)]
        square = 0.0
        for value in row:
            square += value * value
        row.append(square)
        buffer[head] = row
        buffer[head + w] = buffer[head]
        self._head = head = (head + 1) % w
        self._count += 1
        return buffer[head: head + w]

    def _row_arrays(self, numerators: np.ndarray, stats: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        # Demeaned energy: sum |x|^2 - |sum x|^2 / length (the weights drop the |x|^2
        # column from the sum of squares).
        c = self.channels
        energies = stats[:, c] - ((stats * stats) @ self._sum_channels) \
            * self._inverse_lengths_array
        scores = numerators / np.sqrt(np.maximum(energies, 1e-12))
        if self._count < self.window:
            scores[self._row_lengths > self._count] = 0.0
        self._row_scores = scores
        return scores, energies

    def _row_floats(self, numerators: list[float], stats: list[list[float]]
                    ) -> tuple[list[float], list[float]]:
        c = self.channels
        scores, energies = [], []
        for k, inverse_length in enumerate(self._inverse_lengths):
            sums = stats[k]
            square_of_sums = 0.0
            for ch in range(c):
                square_of_sums += sums[ch] * sums[ch]
            energy = sums[c] - square_of_sums * inverse_length
            energies.append(energy)
            scores.append(numerators[k] / math.sqrt(energy) if energy > 1e-12 else 0.0)
        if self._count < self.window:
            scores = [s if n <= self._count else 0.0 for s, n in zip(scores, self._lengths,
                                                                    strict=True)]
        self._row_scores = scores
        return scores, energies

    def _decide_floats(self, numerators: list[float], stats: list[list[float]],
                       t: float) -> tuple[int, float, float, float] | None:
        scores, energies = self._row_floats(numerators, stats)
        if self._count <= self._hold_until:
            return None
        best, best_score = 0, -2.0
        for k, score in enumerate(scores):
            if score > best_score:
                best, best_score = k, score
        if self._candidate is None and best_score < self._thresholds[best]:
            return None  # the common case: nothing near a gesture
        runner_score = 0.0
        if self._several:
            group = self._row_group[best]
            runner_score = max(s for s, g in zip(scores, self._row_group, strict=True)
                               if g != group)
        return self._qualify(best, best_score, runner_score, energies[best], t)

    def _decide_arrays(self, scores: np.ndarray, energies: np.ndarray,
                       t: float) -> tuple[int, float, float, float] | None:
        if self._count <= self._hold_until:
            return None
        best = int(scores.argmax())
        best_score = float(scores[best])
        if self._candidate is None and best_score < self._thresholds[best]:
            return None  # the common case: nothing near a gesture
        runner_score = 0.0
        if self._several:
            group_best = np.maximum.reduceat(scores, self._group_starts).tolist()
            group_best[self._row_group[best]] = -2.0
            runner_score = max(group_best)
        return self._qualify(best, best_score, runner_score, float(energies[best]), t)

    def _qualify(self, best: int, best_score: float, runner_score: float, energy: float,
                 t: float) -> tuple[int, float, float, float] | None:
        energy_per_sample = energy / self._lengths[best]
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
        self._candidate = None
        row, score, runner_up, t_peak = candidate
        return self._row_template[row], score, runner_up, t_peak
