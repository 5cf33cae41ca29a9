"""Banded dynamic time warping between one segment and many exemplars at once.

Segments are compared by shape: each is resampled to a common number of points, its
per-channel means removed, channels scaled (channels.channel_scale) and the whole
divided by its root mean square, so that one number compares any two of them whatever
their duration, posture and size (the spotter's energy gate has already looked at
size). The warping path stays within a Sakoe-Chiba band; the local cost is the squared
distance between points; the distance is the path's total cost over the number of
points.

Every exemplar is the same length, so the dynamic programme runs once for all of them,
row by row. Within a row, D[j] = min(a[j], c[j] + D[j - 1]) with a[j] the best of the
two cells above; unrolled, D[j] = C[j] + min over k <= j of (a[k] - C[k]), C the row's
running sum of costs: a cumulative minimum, so a row is a handful of array operations.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from server.recognition.channels import channel_scale

OUTSIDE = 1e6  # the cost of a cell outside the band: never on a best path


def _resampled(values: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(len(target), channels): values (n, channels) read at target, fractions 0..1."""
    source = np.linspace(0.0, 1.0, len(values))
    return np.column_stack([np.interp(target, source, values[:, c])
                            for c in range(values.shape[1])])


def _unit(out: np.ndarray) -> np.ndarray:
    """Demeaned per channel and of unit RMS (all zeros stay zeros)."""
    out = out - out.mean(axis=0)
    rms = float(np.sqrt((out * out).mean()))
    return out / rms if rms > 1e-12 else out


def shape(segment: np.ndarray, points: int) -> np.ndarray:
    """(points, channels): a segment resampled, demeaned, scaled and of unit RMS."""
    segment = np.asarray(segment, dtype=float).reshape(len(segment), -1)
    out = _resampled(segment, np.linspace(0.0, 1.0, points))
    return _unit(out * channel_scale(out.shape[1]))


def crop(shape_: np.ndarray, start: float, stop: float) -> np.ndarray:
    """A shape of the same points from a window whose start and end are moved by
    start and stop (fractions of its length; beyond the shape, its ends are held),
    demeaned and of unit RMS again (its channels are scaled already)."""
    target = np.clip(np.linspace(start, 1.0 + stop, len(shape_)), 0.0, 1.0)
    return _unit(_resampled(shape_, target))


@cache
def band_penalty(points: int, radius: int) -> np.ndarray:
    """0 inside the band, OUTSIDE beyond it."""
    i, j = np.indices((points, points))
    return np.where(np.abs(i - j) <= radius, 0.0, OUTSIDE)


def distances(query: np.ndarray, exemplars: np.ndarray, radius: int) -> np.ndarray:
    """Banded DTW distances between shapes of one length (all from shape() with the
    same points): one query (points, channels) -> (n,) against n exemplars
    (n, points, channels); q queries (q, points, channels) -> (q, n)."""
    single = query.ndim == 2
    queries = query[None] if single else query
    q, points, _ = queries.shape
    n = len(exemplars)
    # cost[a, e, i, j] = |query_a[i] - exemplar_e[j]|^2
    channels = queries.shape[2]
    # cost[a, i, e, j] = |query_a[i] - exemplar_e[j]|^2, in the product's own layout.
    cost = (queries.reshape(q * points, channels)
            @ (-2.0 * exemplars.reshape(n * points, channels).T)).reshape(q, points, n, points)
    cost += (queries * queries).sum(axis=2)[:, :, None, None]
    cost += (exemplars * exemplars).sum(axis=2)[None, None, :, :]
    np.maximum(cost, 0.0, out=cost)
    cost += band_penalty(points, radius)[None, :, None, :]
    row = np.cumsum(cost[:, 0].reshape(q * n, points), axis=1)
    edge = np.full((q * n, 1), np.inf)
    for i in range(1, points):
        c = cost[:, i].reshape(q * n, points)
        above = np.minimum(np.concatenate([edge, row[:, :-1]], axis=1), row)
        running = np.cumsum(c, axis=1)
        row = running + np.minimum.accumulate(c + above - running, axis=1)
    out = (row[:, -1] / points).reshape(q, n)
    return out[0] if single else out


def pairwise(shapes: np.ndarray, radius: int) -> np.ndarray:
    """(n, n) symmetric banded DTW distances between shapes (n, points, channels)."""
    n = len(shapes)
    out = np.zeros((n, n))
    for i in range(n):
        out[i] = distances(shapes[i], shapes, radius)
    return np.minimum(out, out.T)
