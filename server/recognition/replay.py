"""A recorded stream replayed through a recognizer, scored against its labelled epochs
at the event level: a detection is true when its gesture is the epoch's and it is
declared between the epoch's start and TOLERANCE_S after its end (each epoch takes one);
every other detection is false. Raw samples go through the fixed-rate resampler first,
as the rig's pipeline does. Per gesture too: how many of its epochs were found, and how
many false declarations named it, so that a report shows which gesture the recognizer
misses or fires for nothing.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from server.sensing.resample import FixedRateResampler

if TYPE_CHECKING:  # methods imports this module
    from server.recognition.methods import Recognizer

TOLERANCE_S = 0.5


@dataclass(frozen=True)
class Labelled:
    gesture: str
    start: float  # s
    end: float  # s


Stream = tuple[Sequence[float], np.ndarray, list[Labelled]]  # times s, raw samples, epochs


def detections(make: Callable[[], Recognizer], times: Sequence[float], samples: np.ndarray,
               rate_hz: float) -> list[tuple[str, float]]:
    """(gesture, time of the declaration in s) of a new recognizer over the stream."""
    recognizer = make()
    resampler = FixedRateResampler(rate_hz, samples.shape[1], max_gap=float("inf"))
    out = []
    for t, row in zip(times, np.asarray(samples, dtype=float).tolist(), strict=True):
        for grid_t, values in resampler.push(float(t), row):
            event = recognizer.push(values, grid_t)
            if event is not None:
                out.append((event.gesture, grid_t))
    return out


def score(found: list[tuple[str, float]], truths: list[Labelled], duration_s: float) -> dict:
    truths = sorted(truths, key=lambda x: x.start)
    taken = [False] * len(truths)
    latencies = []
    for gesture, at in found:
        for i, truth in enumerate(truths):
            if not taken[i] and truth.gesture == gesture \
                    and truth.start <= at <= truth.end + TOLERANCE_S:
                taken[i] = True
                latencies.append(at - truth.end)
                break
    true = sum(taken)
    quiet = max(0.0, duration_s - sum(t.end - t.start for t in truths))
    false = len(found) - true
    per_gesture: dict[str, dict[str, int]] = {}
    for truth, hit in zip(truths, taken, strict=True):
        counts = per_gesture.setdefault(truth.gesture, {"epochs": 0, "found": 0, "false": 0})
        counts["epochs"] += 1
        counts["found"] += int(hit)
    for gesture, declared in Counter(g for g, _ in found).items():
        counts = per_gesture.setdefault(gesture, {"epochs": 0, "found": 0, "false": 0})
        counts["false"] = declared - counts["found"]
    return {
        "gestures": len(truths), "detections": len(found), "found": true, "false": false,
        "precision": round(true / len(found), 4) if found else None,
        "recall": round(true / len(truths), 4) if truths else None,
        "non_gesture_minutes": round(quiet / 60.0, 3),
        "false_per_10_min": round(false / (quiet / 600.0), 2) if quiet > 0 else None,
        "latency_median_s": round(float(np.median(latencies)), 3) if latencies else None,
        "per_gesture": per_gesture,
    }


def replay(make: Callable[[], Recognizer],
           streams: list[Stream],
           rate_hz: float) -> dict:
    """Scores of one recognizer over several (times s, samples, labelled epochs) streams,
    pooled."""
    found, truths, duration, offset = [], [], 0.0, 0.0
    for times, samples, labelled in streams:
        if len(times) < 2:
            continue
        t0 = float(times[0])
        # Streams laid end to end on one clock, an hour apart, so that nothing pairs up
        # across them.
        shift = offset - t0
        found += [(g, t + shift) for g, t in detections(make, times, samples, rate_hz)]
        truths += [Labelled(x.gesture, x.start + shift, x.end + shift) for x in labelled]
        duration += float(times[-1]) - t0
        offset += float(times[-1]) - t0 + 3600.0
    return score(found, truths, duration)
