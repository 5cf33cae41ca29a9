"""The verified method's model (verified.py explains the method): a gesture's clustered
templates, exemplars and DTW limit (GestureModel), the second opinion (ShapeClassifier,
fitted once per process and cached), and the set as a whole (VerifiedModel) with its
travel as templates. Building it is verified_build.py; recognising with it,
verified_spotter.py."""

from __future__ import annotations

import hashlib
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from server.recognition import dtw
from server.recognition.channels import channel_scale
from server.recognition.minirocket import MiniRocket
from server.recognition.ridge import RidgeClassifierLOO
from server.recognition.template import Template

METHOD = "verified"
POINTS = 32  # DTW shapes: points per segment
RADIUS = 3  # Sakoe-Chiba band, points (10 %)
END_STEP = 0.1  # the earlier end, as a fraction of the median duration
SECOND_OPINION_FEATURES = 2000
CROPS, CROP = 4, 0.2  # the second opinion's crops per exemplar, and how far their ends move
NULL = "\0null"  # the second opinion's class of non-gesture shapes (no gesture's name)
SECOND_OPINIONS_KEPT = 8  # fitted classifiers cached per process, by the exemplars


@dataclass
class GestureModel:
    name: str
    templates: list[Template]  # one per cluster
    exemplars: np.ndarray  # (n, POINTS, channels): every epoch's shape, cluster by cluster
    extents: list[int]  # candidate durations, samples
    limit: float = math.inf
    own: list[float] = field(default_factory=list)  # leave-one-out distances (report)
    negatives: int = 0  # how many negatives set the limit (report)

    @property
    def end_step(self) -> int:
        return max(1, int(round(END_STEP * self.extents[len(self.extents) // 2])))


def _opinion_rows(gestures: list[GestureModel], null_shapes: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The second opinion's training shapes (n, POINTS, channels), their names, and
    their groups: each exemplar's with its crops, each null shape its own."""
    rng = np.random.default_rng(0)
    shapes, names, groups = [], [], []
    exemplars = [(g.name, exemplar) for g in gestures for exemplar in g.exemplars]
    for k, (name, exemplar) in enumerate(exemplars):
        shapes += [exemplar] + [dtw.crop(exemplar, *rng.uniform(-CROP, CROP, 2))
                                for _ in range(CROPS)]
        names += [name] * (1 + CROPS)
        groups += [k] * (1 + CROPS)
    shapes += list(null_shapes)
    names += [NULL] * len(null_shapes)
    groups += range(len(exemplars), len(exemplars) + len(null_shapes))
    return np.stack(shapes), np.array(names), np.array(groups)


class ShapeClassifier:
    """The second opinion: MiniRocket features of DTW shapes (POINTS, channels) and a
    ridge classifier over the gestures and, when the set carries non-gesture shapes, a
    null class of them. Fitted from the exemplars, CROPS crops of each (its ends moved
    by up to CROP of its length either way: a candidate's window is never cut exactly
    where the epoch was) and the null shapes."""

    def __init__(self, gestures: list[GestureModel], null_shapes: np.ndarray,
                 keep_training: bool = False) -> None:
        """keep_training: keep what it was fitted from, for left_out_names."""
        shapes, names, groups = _opinion_rows(gestures, null_shapes)
        self.rocket = MiniRocket(num_features=SECOND_OPINION_FEATURES, random_state=0)
        features = self.rocket.fit_transform(shapes.transpose(0, 2, 1))
        self.ridge = RidgeClassifierLOO().fit(features, names)
        self._training = (features, names, groups) if keep_training else None
        classes = [str(c) for c in self.ridge.fitted_classes]
        self._null = classes.index(NULL) if NULL in classes else None
        self._gestures = [i for i, c in enumerate(classes) if c != NULL]
        self._classes = classes

    def name(self, shapes: np.ndarray) -> str | None:
        """The gesture (n, POINTS, channels) shapes of one candidate show, over all
        of them, or None when every one of them looks like non-gesture motion."""
        return self._named(self.ridge.decision_function(
            self.rocket.transform(np.asarray(shapes).transpose(0, 2, 1))))

    def _named(self, scores: np.ndarray) -> str | None:
        gestures = scores[:, self._gestures]
        if self._null is not None and (scores[:, self._null] > gestures.max(axis=1)).all():
            return None
        return self._classes[self._gestures[int(np.argmax(gestures.max(axis=0)))]]

    def left_out_names(self) -> list[str | None]:
        """For every exemplar, gesture by gesture as fitted: the name it gets from this
        opinion fitted without it and its crops, at the same features, standardisation
        and regularisation (ridge.leave_groups_out). Once: it lets the training go."""
        if self._training is None:
            raise ValueError("fitted without keep_training")
        features, names, groups = self._training
        self._training = None  # a few MB that a cached opinion need not keep
        scores = self.ridge.leave_groups_out(features, names, groups)
        firsts = np.flatnonzero(np.r_[True, groups[1:] != groups[:-1]])
        return [self._named(scores[[row]]) for row in firsts if names[row] != NULL]


_second_opinions: OrderedDict[bytes, ShapeClassifier] = OrderedDict()
# Reports build spotters in worker threads while the rigs do in the event loop.
_second_opinions_lock = threading.Lock()


def _remember(key: bytes, opinion: ShapeClassifier) -> ShapeClassifier:
    """Caches a fitted opinion (the first fitted for a key stays, if two raced)."""
    with _second_opinions_lock:
        kept = _second_opinions.setdefault(key, opinion)
        _second_opinions.move_to_end(key)
        while len(_second_opinions) > SECOND_OPINIONS_KEPT:
            _second_opinions.popitem(last=False)
        return kept


@dataclass
class VerifiedModel:
    rate_hz: float
    gestures: list[GestureModel]
    # (n, POINTS, channels): candidates' shapes in the recordings' non-gesture stretches
    null_shapes: np.ndarray | None = None

    def _opinion_input(self) -> tuple[bytes, np.ndarray] | None:
        """(cache key, null shapes) of the set's second opinion; None with a single
        gesture and no null shapes: nothing to tell apart."""
        null = self.null_shapes if self.null_shapes is not None else np.zeros((0, POINTS, 1))
        if len(self.gestures) + (len(null) > 0) < 2:
            return None
        digest = hashlib.sha256()
        for g in self.gestures:
            digest.update(g.name.encode() + b"\0" + np.ascontiguousarray(g.exemplars).tobytes())
        digest.update(b"\0null\0" + np.ascontiguousarray(null).tobytes())
        return digest.digest(), null

    def second_opinion(self) -> ShapeClassifier | None:
        """The set's ShapeClassifier (None: nothing to tell apart), fitted once per
        process for the same exemplars."""
        found = self._opinion_input()
        if found is None:
            return None
        key, null = found
        with _second_opinions_lock:
            if key in _second_opinions:
                _second_opinions.move_to_end(key)
                return _second_opinions[key]
        return _remember(key, ShapeClassifier(self.gestures, null))

    def left_out_opinions(self) -> list[str | None] | None:
        """For every exemplar, gesture by gesture: the second opinion's name for it when
        fitted without it (ShapeClassifier.left_out_names); None when the set has no
        second opinion. The opinion fitted on the way is kept as second_opinion's."""
        found = self._opinion_input()
        if found is None:
            return None
        key, null = found
        opinion = ShapeClassifier(self.gestures, null, keep_training=True)
        names = opinion.left_out_names()
        _remember(key, opinion)
        return names

    @property
    def templates(self) -> list[Template]:
        return [t for g in self.gestures for t in g.templates]

    def to_templates(self) -> list[Template]:
        """The templates with the verification data in their meta (module notes)."""
        out: list[Template] = []
        for g in self.gestures:
            start = 0
            for template in g.templates:
                size = int(template.meta["members"])
                meta = {**template.meta, "method": METHOD, "limit": round(g.limit, 6),
                        "extents": list(g.extents), "points": POINTS,
                        "exemplars": np.round(g.exemplars[start: start + size], 4).tolist()}
                if not out and self.null_shapes is not None and len(self.null_shapes):
                    meta["null_shapes"] = np.round(self.null_shapes, 4).tolist()
                out.append(Template(template.name, template.signal, template.rate_hz,
                                    template.threshold, template.n_epochs, meta))
                start += size
        return out

    @classmethod
    def from_templates(cls, templates: list[Template]) -> VerifiedModel:
        if not templates:
            raise ValueError("a verified template set needs at least one template")
        by_name: dict[str, list[Template]] = {}
        for t in templates:
            missing = [k for k in ("exemplars", "limit", "extents", "tail", "energy")
                       if k not in t.meta]
            if missing:
                raise ValueError(f"template {t.name!r}: no {', '.join(missing)} in its meta; "
                                 "not a verified template set")
            if int(t.meta.get("points", POINTS)) != POINTS:
                raise ValueError(f"template {t.name!r}: exemplars of {t.meta['points']} "
                                 f"points, this version compares {POINTS}")
            by_name.setdefault(t.name, []).append(t)
        gestures = []
        for name, group in by_name.items():
            parts = [np.asarray(t.meta["exemplars"], dtype=float).reshape(-1, POINTS,
                                                                         t.channels)
                     for t in group]
            exemplars = np.concatenate(parts)
            if not len(exemplars):
                raise ValueError(f"gesture {name!r}: no exemplars")
            first = group[0].meta
            gestures.append(GestureModel(name, group, exemplars,
                                         [int(e) for e in first["extents"]],
                                         float(first["limit"])))
        null = [np.asarray(t.meta["null_shapes"], dtype=float).reshape(-1, POINTS, t.channels)
                for t in templates if t.meta.get("null_shapes")]
        return cls(templates[0].rate_hz, gestures, null[0] if null else None)


def energy_per_sample(window: np.ndarray) -> float:
    """Demeaned energy per sample in the spotter's scaled units."""
    x = (window - window.mean(axis=0)) * channel_scale(window.shape[1])
    return float((x * x).sum() / len(x))

