"""Building a verified model (verified.py explains the method, steps 1 to 5): clusters
of each gesture's epochs, a loosely gated template per cluster, every epoch's DTW shape
as an exemplar, each gesture's limit from its own and negative distances, and the
non-gesture shapes the second opinion learns from."""

from __future__ import annotations

import numpy as np

from server.recognition import dtw
from server.recognition.clustering import choose_clusters
from server.recognition.quality import MIN_EPOCHS, build_gesture_template
from server.recognition.replay import TOLERANCE_S, Labelled, Stream
from server.recognition.template import best_lag
from server.recognition.verified_model import (
    POINTS,
    RADIUS,
    GestureModel,
    VerifiedModel,
    energy_per_sample,
)
from server.recognition.verified_spotter import VerifiedSpotter
from server.sensing.resample import FixedRateResampler

K_MAX = 4
MIN_CLUSTER = MIN_EPOCHS
LOOSE_SD = 3.0
THRESHOLD_BOUNDS = (0.5, 0.85)
ENERGY_SLACK = 2.0
ENERGY_QUANTILES = (0.1, 0.9)  # of the members' energies: an odd epoch does not set the gate
EXTENT_QUANTILES = (0.2, 0.5, 0.8)
SHIFTS = (-0.6, -0.4, 0.4, 0.6)  # partial-gesture negatives, fractions of the epoch
# Unit-RMS shapes d apart correlate about 1 - d / 2 once warped: at most 1.3 keeps
# matches of a warped correlation of 0.35 and better.
LIMIT_CAP = 1.3
NULL_KEPT = 300  # non-gesture shapes a set keeps (of the candidates in its null stretches)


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
            energy = [energy_per_sample(w) for w in windows]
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

