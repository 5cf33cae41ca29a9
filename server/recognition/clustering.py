"""k-medoids on a precomputed distance matrix, and the choice of k from the data.

Alternating k-medoids (Park & Jun's simple scheme): start from spread-out medoids
(k-means++-like, deterministic: first the most central item, then each next the item
farthest from the medoids so far), assign every item to its nearest medoid, move each
medoid to the member with the smallest total distance to its cluster, repeat until
nothing changes.

k is chosen by the mean silhouette (Rousseeuw 1987) over k = 2..k_max, clusters below a
minimum size not allowed; one cluster unless the best silhouette shows real structure.
"""

from __future__ import annotations

import numpy as np

MIN_SILHOUETTE = 0.25  # below it the items form one group (Kaufman & Rousseeuw: "weak")


def k_medoids(distance: np.ndarray, k: int, iterations: int = 50
              ) -> tuple[np.ndarray, np.ndarray]:
    """(medoid indices (k,), assignment (n,) to 0..k-1)."""
    n = len(distance)
    if not 1 <= k <= n:
        raise ValueError(f"k must be in 1..{n}, got {k}")
    medoids = [int(np.argmin(distance.sum(axis=1)))]
    while len(medoids) < k:
        nearest = distance[:, medoids].min(axis=1)
        medoids.append(int(np.argmax(nearest)))
    medoids_arr = np.array(medoids)
    for _ in range(iterations):
        assignment = np.argmin(distance[:, medoids_arr], axis=1)
        moved = medoids_arr.copy()
        for j in range(k):
            members = np.nonzero(assignment == j)[0]
            if members.size:
                inner = distance[np.ix_(members, members)].sum(axis=1)
                moved[j] = members[int(np.argmin(inner))]
        if np.array_equal(moved, medoids_arr):
            break
        medoids_arr = moved
    assignment = np.argmin(distance[:, medoids_arr], axis=1)
    return medoids_arr, assignment


def silhouette(distance: np.ndarray, assignment: np.ndarray) -> float:
    """Mean silhouette width; items alone in their cluster count 0."""
    labels = np.unique(assignment)
    if len(labels) < 2:
        return 0.0
    widths = []
    for i in range(len(distance)):
        own = assignment == assignment[i]
        own[i] = False
        if not own.any():
            widths.append(0.0)
            continue
        a = distance[i, own].mean()
        b = min(distance[i, assignment == other].mean() for other in labels
                if other != assignment[i])
        widths.append((b - a) / max(a, b) if max(a, b) > 0 else 0.0)
    return float(np.mean(widths))


def choose_clusters(distance: np.ndarray, k_max: int, min_size: int
                    ) -> tuple[np.ndarray, np.ndarray, float]:
    """(medoids, assignment, silhouette) of the best k in 1..k_max."""
    best = (*k_medoids(distance, 1), 0.0)
    for k in range(2, min(k_max, len(distance) // min_size) + 1):
        medoids, assignment = k_medoids(distance, k)
        if np.bincount(assignment, minlength=k).min() < min_size:
            continue
        width = silhouette(distance, assignment)
        if width >= MIN_SILHOUETTE and width > best[2]:
            best = (medoids, assignment, width)
    return best
