"""The verified method: several templates per gesture propose candidates, and banded
DTW against the gesture's own epochs confirms or rejects each before it is declared.

Building, from each gesture's accepted epochs and the recordings' non-gesture stretches:

1. Clusters. A gesture's epochs are clustered by k-medoids on the correlation distance
   (1 - the best correlation over lags, as the quality report scores epochs); k from 1
   to K_MAX, clusters of at least MIN_CLUSTER epochs, by the silhouette
   (clustering.py). People perform a gesture in a few distinct ways (speeds, sizes,
   styles): one averaged template blurs them, one per cluster keeps each.
2. Templates. Each cluster is aligned and averaged by the original method; its
   threshold is loose (mean - 3 sd of its members' correlations, within
   THRESHOLD_BOUNDS), since the spotter is now asked for candidates only; its energy
   gate spans its members' window energies (10th to 90th percentile), widened by
   ENERGY_SLACK either way.
3. Exemplars. Every epoch, whole, as a DTW shape (dtw.shape: resampled to POINTS,
   demeaned, unit RMS). A candidate is compared over the gesture's 20th, 50th and 80th
   percentile epoch durations, each ending where the firing template's members
   typically end (their median tail after the template's window: the check waits for
   it) or a tenth of the median duration earlier.
4. Limits. Per gesture, the DTW distance a candidate must stay within: between the
   leave-one-out distances of its own epochs and those of negatives (the candidate
   stage run over the non-gesture stretches, and partial gestures: each epoch's span
   shifted by 40 and 60 % of its length), the threshold that passes the most of the
   first and the fewest of the second (Youden's J), never beyond LIMIT_CAP.
5. Non-gesture shapes. The query shapes of every candidate the stage proposes in the
   non-gesture stretches, and in the recordings the epochs come from wherever no
   accepted epoch explains it: outside every epoch's window (its start to
   replay.TOLERANCE_S after its end), or a candidate of another gesture than the
   epoch's checked before its end. These are the moves into a gesture, out of it and
   between them, which a recording's stretches clear of the epochs miss, and the start
   or middle of a long gesture taken for a short one. Nothing near a rejected epoch
   counts. At most NULL_KEPT, evenly spread.

Recognising, per sample: the spotter scores every template (its array path); each
gesture keeps its own candidate at the peak of its best qualifying template (threshold
and energy gate) for peak_hold samples, then is checked once the tail has passed:
confirmed when its nearest exemplar over the durations is within its limit, no other
gesture's exemplar is nearer, the motion is not the same motion going on, and a second
opinion agrees. Going on: the nearest window is within the gesture's limit of the window
of equal length just before it, at an energy within ONGOING_ENERGY of it either way.
Walking's steps are like that, and walking is rarely in a recording the set is built
from: on the bench's Wiimote set this check takes the false detections in 40 minutes
of non-gesture motion from 28 to 1 and costs no gesture. A gesture repeated with no
pause at all is taken for going on too (the own-gesture hold below already keeps one
performance from being declared twice). The second opinion is a ridge
classifier on MiniRocket features of the same shapes (ShapeClassifier) over the
gestures and a class of the set's non-gesture shapes, fitted from the exemplars, crops
of them and those shapes the first time the set is used in a process (a few tenths of a
second, then cached). It looks at all of the candidate's durations and ends: unless the
non-gesture class wins on every one, it names the gesture scoring highest on any, and
that must be the candidate's. It costs about 2 ms per confirmed candidate; on the
shared sets' streams it turns away most declarations on the moves around gestures and
many wrong names, for a few right ones (bench/bench_spotting.py). A set without
non-gesture shapes (built before them, or from no recordings) gets the classifier over
its gestures alone. A gesture is checked once per
half of its shortest template. When several are confirmed at once the nearest
(distance over limit) is declared; then every candidate is dropped and the spotter
holds off for the refractory period, and the declared gesture itself for its median
duration: one performance is declared once, however its end looks (a Circle that
toggles the mode must not toggle it back), as the original spotter holds off for its
template's length.

What it does not do: wait for a longer gesture that starts like a shorter one (a "hand
up" inside "hand up and down" is declared as soon as it is confirmed). Holding each
confirmation for such a longer explanation was tried and cost more in latency than it
gave (bench/bench_spotting.py).

The model travels as templates (Template.to_json); the verification data is in each
template's meta: its members' exemplars, tail and energy gate, the gesture's limit and
durations.
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections import OrderedDict, deque
from dataclasses import dataclass, field

import numpy as np

from server.recognition import dtw
from server.recognition.channels import channel_scale
from server.recognition.clustering import choose_clusters
from server.recognition.minirocket import MiniRocket
from server.recognition.quality import MIN_EPOCHS, build_gesture_template
from server.recognition.replay import TOLERANCE_S, Labelled, Stream
from server.recognition.ridge import RidgeClassifierLOO
from server.recognition.spotter import GestureEvent, Spotter, SpotterSettings
from server.recognition.template import Template, best_lag
from server.sensing.resample import FixedRateResampler

METHOD = "verified"
POINTS = 32  # DTW shapes: points per segment
RADIUS = 3  # Sakoe-Chiba band, points (10 %)
K_MAX = 4
MIN_CLUSTER = MIN_EPOCHS
LOOSE_SD = 3.0
THRESHOLD_BOUNDS = (0.5, 0.85)
ENERGY_SLACK = 2.0
ENERGY_QUANTILES = (0.1, 0.9)  # of the members' energies: an odd epoch does not set the gate
EXTENT_QUANTILES = (0.2, 0.5, 0.8)
END_STEP = 0.1  # the earlier end, as a fraction of the median duration
SHIFTS = (-0.6, -0.4, 0.4, 0.6)  # partial-gesture negatives, fractions of the epoch
# Unit-RMS shapes d apart correlate about 1 - d / 2 once warped: at most 1.3 keeps
# matches of a warped correlation of 0.35 and better.
LIMIT_CAP = 1.3
SECOND_OPINION_FEATURES = 2000
CROPS, CROP = 4, 0.2  # the second opinion's crops per exemplar, and how far their ends move
NULL = "\0null"  # the second opinion's class of non-gesture shapes (no gesture's name)
ONGOING_ENERGY = 1.5  # energy ratio within which a window may be the one before going on
NULL_KEPT = 300  # non-gesture shapes a set keeps (of the candidates in its null stretches)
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


# Building --------------------------------------------------------------------------------


def correlation_distance(epochs: list[np.ndarray]) -> np.ndarray:
    """1 - best correlation over lags (most of the shorter epoch overlapping)."""
    n = len(epochs)
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            out[i, j] = out[j, i] = 1.0 - _score(epochs[i], epochs[j])
    return out


def _score(epoch: np.ndarray, reference: np.ndarray) -> float:
    shorter = min(len(epoch), len(reference))
    return best_lag(epoch, reference, max(len(epoch), len(reference)),
                    max(2, int(0.8 * shorter)))[1]


def _start_in(epoch: np.ndarray, template: np.ndarray) -> int:
    """Where the template's window lies in the epoch (0 when the epoch is shorter)."""
    if len(epoch) < len(template):
        return 0
    lag, _ = best_lag(epoch, template, len(epoch), len(template))
    return int(np.clip(-lag, 0, len(epoch) - len(template)))


def _energy_per_sample(window: np.ndarray) -> float:
    """Demeaned energy per sample in the spotter's scaled units."""
    x = (window - window.mean(axis=0)) * channel_scale(window.shape[1])
    return float((x * x).sum() / len(x))


def _shifted(epoch: np.ndarray, shift: float) -> np.ndarray:
    """The epoch's span moved by shift x its length, its first and last samples held
    beyond its ends."""
    n = len(epoch)
    padded = np.vstack([np.repeat(epoch[:1], n, axis=0), epoch, np.repeat(epoch[-1:], n, axis=0)])
    start = n + int(round(shift * n))
    return padded[start: start + n]


def _youden_limit(own: np.ndarray, negatives: np.ndarray) -> float:
    """The distance limit that passes the most own and the fewest negative distances."""
    # Few or easy negatives would leave the door wide open: no further than LIMIT_CAP.
    ceiling = LIMIT_CAP
    if len(negatives) == 0:
        return min(float(np.quantile(own, 0.95)), ceiling)
    candidates = np.unique(np.concatenate([own, negatives]))
    own_pass = np.searchsorted(np.sort(own), candidates, side="right") / len(own)
    neg_pass = np.searchsorted(np.sort(negatives), candidates, side="right") / len(negatives)
    best = int(np.argmax(own_pass - neg_pass))
    # Room for performances not seen: half-way to the next distance.
    above = candidates[best + 1] if best + 1 < len(candidates) else candidates[best]
    return float(min(0.5 * (candidates[best] + above), ceiling))


def build_verified(epochs: dict[str, list[np.ndarray]], rate_hz: float,
                   null_stretches: list[np.ndarray] | None = None,
                   streams: list[Stream] | None = None,
                   rejected: list[list[Labelled]] | None = None
                   ) -> tuple[VerifiedModel, dict]:
    """The verified model and its build report from {gesture: [(samples, channels)]};
    streams: the recordings the epochs come from (times s, raw samples, labelled
    epochs), whose candidates away from the epochs teach the second opinion what
    non-gesture motion looks like; rejected: per stream, the epochs the experimenter
    rejected, near which no candidate is taken for non-gesture motion (a rejected epoch
    is often a sloppy performance, or another gesture than the one prompted)."""
    gestures, report, ordered = [], {}, {}
    for name, raw in epochs.items():
        if len(raw) < MIN_EPOCHS:
            raise ValueError(f"gesture {name}: {len(raw)} accepted epoch(s); at least "
                             f"{MIN_EPOCHS} are needed")
        items = [np.asarray(e, dtype=float).reshape(len(e), -1) for e in raw]
        medoids, assignment, width = choose_clusters(correlation_distance(items), K_MAX,
                                                     MIN_CLUSTER)
        templates, members_all, clusters = [], [], []
        for j in range(len(medoids)):
            members = [items[i] for i in np.nonzero(assignment == j)[0]]
            template, _ = build_gesture_template(name, members, rate_hz)
            own = [_score(m, template.signal) for m in members]
            threshold = float(np.clip(np.mean(own) - LOOSE_SD * np.std(own),
                                      *THRESHOLD_BOUNDS))
            starts = [_start_in(m, template.signal) for m in members]
            windows = [m[s: s + template.length] for m, s in zip(members, starts, strict=True)]
            energy = [_energy_per_sample(w) for w in windows]
            tail = int(np.median([max(0, len(m) - s - template.length)
                                  for m, s in zip(members, starts, strict=True)]))
            template.threshold = threshold
            template.meta = {"cluster": j, "clusters": len(medoids), "members": len(members),
                             "tail": tail,
                             "energy": [round(float(np.quantile(energy, ENERGY_QUANTILES[0]))
                                              / ENERGY_SLACK, 6),
                                        round(float(np.quantile(energy, ENERGY_QUANTILES[1]))
                                              * ENERGY_SLACK, 6)]}
            templates.append(template)
            members_all += members
            clusters.append({"epochs": len(members), "length": template.length,
                             "threshold": round(threshold, 4)})
        extents = sorted({max(4, int(round(q))) for q in
                          np.quantile([len(e) for e in items], EXTENT_QUANTILES)})
        exemplars = np.stack([dtw.shape(m, POINTS) for m in members_all])
        gestures.append(GestureModel(name, templates, exemplars, extents))
        ordered[name] = members_all
        report[name] = {"clusters": clusters, "silhouette": round(width, 3)}
    model = VerifiedModel(rate_hz, gestures)
    in_null = _set_limits(model, ordered, null_stretches or [])
    _set_null_shapes(model, in_null, streams or [], rejected)
    for g in model.gestures:
        report[g.name].update({
            "limit": round(g.limit, 4),
            "own_distances": [round(d, 4) for d in g.own],
            "own_beyond_limit": int(sum(d > g.limit for d in g.own)),
            "negatives": g.negatives})
    return model, report


def _set_limits(model: VerifiedModel, members: dict[str, list[np.ndarray]],
                null_stretches: list[np.ndarray]) -> list[np.ndarray]:
    """Sets each gesture's limit; returns the query shapes of the candidates in the
    null stretches."""
    negatives: dict[str, list[float]] = {g.name: [] for g in model.gestures}
    in_null: list[np.ndarray] = []
    probe = VerifiedSpotter(model, model.rate_hz, verify=False)
    for stretch in null_stretches:
        probe.reset()
        for i, row in enumerate(np.asarray(stretch, dtype=float).tolist()):
            probe.push(row, i / model.rate_hz)
        for name, distance in probe.unverified:
            negatives[name].append(distance)
        in_null += probe.unverified_shapes
    for g in model.gestures:
        pair = dtw.pairwise(g.exemplars, RADIUS)
        np.fill_diagonal(pair, np.inf)
        own = pair.min(axis=1)
        for i, epoch in enumerate(members[g.name]):
            others = np.delete(g.exemplars, i, axis=0)
            shapes = np.stack([dtw.shape(_shifted(epoch, s), POINTS) for s in SHIFTS])
            negatives[g.name] += dtw.distances(shapes, others, RADIUS).min(axis=1).tolist()
        g.own = own.tolist()
        g.negatives = len(negatives[g.name])
        g.limit = _youden_limit(own, np.array(negatives[g.name]))
    return in_null


def _set_null_shapes(model: VerifiedModel, in_null: list[np.ndarray],
                     streams: list[Stream], rejected: list[list[Labelled]] | None) -> None:
    """The shapes of the candidates the stage proposes in non-gesture motion: all of
    those in the null stretches (in_null), and those of the recordings that no epoch
    may explain (_explained): moving into a gesture, out of it, between them, and
    another gesture's candidate inside one. At most NULL_KEPT, evenly spread."""
    probe = VerifiedSpotter(model, model.rate_hz, verify=False)
    found = list(in_null)
    for index, (times, samples, labelled) in enumerate(streams):
        probe.reset()
        unsure = rejected[index] if rejected else []
        resampler = FixedRateResampler(model.rate_hz, samples.shape[1], max_gap=float("inf"))
        for t, row in zip(times, np.asarray(samples, dtype=float).tolist(), strict=True):
            for grid_t, values in resampler.push(float(t), row):
                before = len(probe.unverified_shapes)
                probe.push(values, grid_t)
                for k in range(before, len(probe.unverified_shapes)):
                    if not _explained(grid_t, probe.unverified[k][0], labelled, unsure):
                        found.append(probe.unverified_shapes[k])
    if found:
        every = np.concatenate(found)
        keep = np.unique(np.linspace(0, len(every) - 1, min(NULL_KEPT, len(every))).astype(int))
        model.null_shapes = every[keep]


def _explained(t: float, gesture: str, accepted: list[Labelled],
               rejected: list[Labelled]) -> bool:
    """Whether a candidate of `gesture` checked at t may be a performance: within an
    accepted epoch's window (its start to TOLERANCE_S after its end) when it is the
    epoch's gesture, only after the end when it is another; within a rejected epoch's
    window whatever its gesture. Before an epoch's end, another gesture's query windows
    hold the move into it and part of it, no whole gesture of any kind (a long
    gesture's start or middle is easily taken for a short one); a rejected epoch may
    hold any gesture, or none whole."""
    return any((e.start if gesture == e.gesture else e.end) <= t <= e.end + TOLERANCE_S
               for e in accepted) or any(e.start <= t <= e.end + TOLERANCE_S
                                         for e in rejected)


# Recognising -----------------------------------------------------------------------------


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
        # The cheap test needs positive thresholds (THRESHOLD_BOUNDS; a hand-edited set
        # without them is scored in full on every sample).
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
        ratio = _energy_per_sample(window) / max(_energy_per_sample(earlier), 1e-12)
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
