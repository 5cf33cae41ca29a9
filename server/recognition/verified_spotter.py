"""Recognising with a verified model (verified.py explains the method): VerifiedSpotter
keeps each gesture's candidate from the templates' scores and declares it once DTW
against the gesture's exemplars, the going-on check and the second opinion confirm it;
with verify=False it is the probe that building runs over non-gesture motion."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from server.recognition import dtw
from server.recognition.spotter import GestureEvent, Spotter, SpotterSettings
from server.recognition.verified_model import (
    POINTS,
    RADIUS,
    GestureModel,
    VerifiedModel,
    energy_per_sample,
)

ONGOING_ENERGY = 1.5  # energy ratio within which a window may be the one before going on


def _ratio(distance: float, limit: float) -> float:
    """A DTW distance over the gesture's limit: within it at 1 or less."""
    return distance / limit if limit > 0 else math.inf


@dataclass(frozen=True)
class Confirmation:
    gesture: str
    ratio: float  # nearest distance / the gesture's limit (<= 1)
    score: float  # the candidate's correlation
    t: float  # stream time of the candidate's peak


class VerifiedSpotter:
    """Streaming recogniser of a VerifiedModel, pushed like Spotter."""

    def __init__(self, model: VerifiedModel, rate_hz: float,
                 settings: SpotterSettings | None = None, verify: bool = True,
                 second_opinion: bool = True) -> None:
        """Of settings, refractory and peak_hold apply; the margin and the energy ratio
        give way to the DTW check and the clusters' own energy gates. verify=False: a
        probe for building, which declares nothing but keeps (gesture, nearest
        distance) of every candidate in `unverified`. second_opinion=False: the DTW
        check alone decides (the benchmark's comparison)."""
        if abs(model.rate_hz - rate_hz) > 1e-9:
            raise ValueError(f"the model is at {model.rate_hz} Hz, the spotter at {rate_hz}")
        self.model = model
        self.settings = settings or SpotterSettings()
        self.rate_hz = rate_hz
        self._verify = verify
        self._second = model.second_opinion() if verify and second_opinion else None
        templates = model.templates
        # Templates come grouped by gesture, so the rows of either path are too.
        self.spotter = Spotter(templates, rate_hz, self.settings)
        self.names = [g.name for g in model.gestures]
        rows = self.spotter.row_templates
        self._row_tail = [int(templates[k].meta["tail"]) for k in rows]
        self._thresholds, _, _ = self.spotter.row_limits
        # The cheap test needs positive thresholds (THRESHOLD_BOUNDS of verified_build; a
        # hand-edited set without them is scored in full on every sample).
        self._skippable = bool((self._thresholds > 0).all())
        self._inverse_thresholds = [1.0 / x if x > 0 else 0.0 for x in self._thresholds.tolist()]
        self._low = np.array([templates[k].meta["energy"][0] * templates[k].length
                              for k in rows])
        self._high = np.array([templates[k].meta["energy"][1] * templates[k].length
                               for k in rows])
        self._row_gesture = [self.names.index(templates[k].name) for k in rows]
        self._threshold_list = self._thresholds.tolist()
        self._low_list, self._high_list = self._low.tolist(), self._high.tolist()
        # Every gesture's exemplars in one array, for the nearest-gesture check.
        self._all_exemplars = np.concatenate([g.exemplars for g in model.gestures])
        self._exemplar_gesture = np.concatenate([np.full(len(g.exemplars), i)
                                                 for i, g in enumerate(model.gestures)])
        self._quiet_gap = [min(t.length for t in g.templates) // 2 for g in model.gestures]
        self._own_hold = [g.extents[len(g.extents) // 2] for g in model.gestures]
        self._refractory = int(round(self.settings.refractory * rate_hz))
        longest = max(max(g.extents) + 2 * g.end_step for g in model.gestures)
        # Twice the longest window: the check compares it with the one before.
        self._history: deque = deque(maxlen=2 * longest + 2)
        self.reset()

    def reset(self) -> None:
        self.spotter.reset()
        self._history.clear()
        n = len(self.names)
        self._open: list[list | None] = [None] * n  # row, score, peak count, t, age
        self._open_count = 0
        self._due: list[tuple[int, int, list]] = []  # (count to check at, gesture, open)
        self._quiet = [-1] * n  # per gesture: no new candidate until this count
        self._block_until = -1
        self.candidates = 0
        self.unverified: list[tuple[str, float]] = []
        self.unverified_shapes: list[np.ndarray] = []  # each candidate's queries

    @property
    def count(self) -> int:
        return self.spotter.count

    def push(self, sample, t: float) -> GestureEvent | None:  # noqa: ANN001
        """One fixed-rate sample; returns a gesture when one is declared."""
        self._history.append(sample)
        scored: tuple[np.ndarray | list[float], np.ndarray | list[float]] | None
        if self._open_count or not self._skippable:
            scored = self.spotter.update(sample)
        else:  # mostly nothing is near a gesture, and that is cheap to tell
            scored = self.spotter.update_if_near(sample, self._inverse_thresholds)
        count = self.spotter.count
        if scored is not None and count > self._block_until:
            # Arrays on the spotter's array path, lists of floats on the other.
            raw_scores, raw_energies = scored
            scores: list[float] = raw_scores if isinstance(raw_scores, list) \
                else raw_scores.tolist()
            energies: list[float] = raw_energies if isinstance(raw_energies, list) \
                else raw_energies.tolist()
            if self._open_count or any(s >= threshold for s, threshold
                                       in zip(scores, self._threshold_list, strict=True)):
                self._track(scores, energies, t)
        return self._check_due() if self._due else None

    def _track(self, scores: list[float], energies: list[float], t: float) -> None:
        # Plain floats: a few dozen rows at most, and numpy's per-call cost would dominate.
        best = [-math.inf] * len(self.names)
        best_row = [0] * len(self.names)
        low, high, thresholds, gesture = self._low_list, self._high_list, \
            self._threshold_list, self._row_gesture
        for row, (score, energy) in enumerate(zip(scores, energies, strict=True)):
            g = gesture[row]
            if score > best[g] and score >= thresholds[row] and low[row] <= energy <= high[row]:
                best[g], best_row[g] = score, row
        count = self.spotter.count
        for g, open_ in enumerate(self._open):
            if open_ is None and count <= self._quiet[g]:
                continue
            if best[g] > -math.inf and (open_ is None or best[g] > open_[1]):
                if open_ is None:
                    self._open_count += 1
                self._open[g] = [best_row[g], best[g], count, t, 0]
                continue
            if open_ is None:
                continue
            open_[4] += 1
            if open_[4] < self.settings.peak_hold:
                continue
            self._open[g] = None
            self._open_count -= 1
            # One check per motion: this gesture's next candidate only once half of
            # its shortest template has passed.
            self._quiet[g] = open_[2] + self._quiet_gap[g]
            check_at = open_[2] + self._row_tail[open_[0]] + self.model.gestures[g].end_step
            self._due.append((check_at, g, open_))

    def _check_due(self) -> GestureEvent | None:
        count = self.spotter.count
        ripe = [d for d in self._due if d[0] <= count]
        if not ripe:
            return None
        self._due = [d for d in self._due if d[0] > count]
        confirmed = [c for c in (self._check(g, open_) for _, g, open_ in ripe) if c is not None]
        if not confirmed:
            return None
        return self._declare(min(confirmed, key=lambda c: c.ratio))

    def _check(self, g: int, open_: list) -> Confirmation | None:
        _, score, _, t_peak, _ = open_
        self.candidates += 1
        model = self.model.gestures[g]
        history = list(self._history)
        step = model.end_step
        shapes, spans = [], []
        for back in (0, step):
            for length in model.extents:
                if length + back > len(history):
                    continue
                end = len(history) - back
                shapes.append(dtw.shape(np.asarray(history[end - length: end]), POINTS))
                spans.append((end - length, end))
        if not shapes:
            return None
        queries = np.stack(shapes)
        nearest = dtw.distances(queries, model.exemplars, RADIUS).min(axis=1)
        best = int(np.argmin(nearest))
        if not self._verify:
            self.unverified.append((model.name, float(nearest[best])))
            self.unverified_shapes.append(queries)
            return None
        ratio = _ratio(float(nearest[best]), model.limit)
        if ratio > 1.0:
            return None  # most candidates end here, after the cheaper comparison
        # Close enough to its own gesture; confirmed if no other gesture's epoch is nearer
        # and the second opinion names it too (not another, nor non-gesture motion).
        if self._nearer_elsewhere(g, queries[best], float(nearest[best])):
            return None
        if self._ongoing(history, spans[best], queries[best], model):
            return None
        if self._second is not None and self._second.name(queries) != model.name:
            return None
        return Confirmation(model.name, ratio, score, t_peak)

    def _nearer_elsewhere(self, g: int, query: np.ndarray, distance: float) -> bool:
        """Whether another gesture's exemplar is nearer the query than distance."""
        others = self._exemplar_gesture != g
        return bool(others.any()) and float(dtw.distances(
            query, self._all_exemplars[others], RADIUS).min()) < distance

    def tests_on(self, segment: np.ndarray, gesture: str) -> dict[str, bool]:
        """The decision's tests on one whole segment taken as a performance of gesture,
        with no candidate stage and no window to guess (the going-on check, which needs
        the stream before it, is left out): within the gesture's limit, no other
        gesture's exemplar nearer, the second opinion naming it. Measures which test
        turns true performances away (bench/bench_spotting.py)."""
        g = self.names.index(gesture)
        model = self.model.gestures[g]
        query = dtw.shape(np.asarray(segment, dtype=float), POINTS)
        nearest = float(dtw.distances(query, model.exemplars, RADIUS).min())
        return {"within its limit": _ratio(nearest, model.limit) <= 1.0,
                "nearest is its own": not self._nearer_elsewhere(g, query, nearest),
                "second opinion": self._second is None
                or self._second.name(query[None]) == gesture}

    @staticmethod
    def _ongoing(history: list, span: tuple[int, int], shape: np.ndarray,
                 model: GestureModel) -> bool:
        """Whether the window history[start:end] (whose DTW shape is shape) is the
        motion of the window of equal length just before it going on (walking's steps,
        say): as like it as the gesture's epochs are like each other (within its
        limit), at about the same energy. A performance follows something else: rest,
        a move, another gesture."""
        start, end = span
        if start - (end - start) < 0:
            return False
        earlier = np.asarray(history[start - (end - start): start])
        window = np.asarray(history[start:end])
        ratio = energy_per_sample(window) / max(energy_per_sample(earlier), 1e-12)
        if not 1.0 / ONGOING_ENERGY <= ratio <= ONGOING_ENERGY:
            return False
        distance = dtw.distances(dtw.shape(earlier, POINTS), shape[None], RADIUS)[0]
        return float(distance) <= model.limit

    def _declare(self, confirmation: Confirmation) -> GestureEvent:
        self._block_until = self.spotter.count + self._refractory
        g = self.names.index(confirmation.gesture)
        self._quiet[g] = max(self._quiet[g], self.spotter.count + self._own_hold[g])
        self._open = [None] * len(self.names)
        self._open_count = 0
        self._due = []
        # runner_up: the method's second opinion is the DTW check, not another score.
        return GestureEvent(confirmation.gesture, confirmation.score, 0.0, confirmation.t)
