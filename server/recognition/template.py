"""Gesture templates: built from example epochs by alignment and averaging (the original
method), stored as JSON.

Building (Villani et al.): take one epoch as the reference; align every epoch to it by
the lag of maximum normalized cross-correlation; crop all to their common span; average.
Then repeat with the average as the reference, until the lags stop changing. Works for
any number of channels; epochs are (samples, channels) arrays at one fixed rate.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from server.recognition.channels import channel_scale


@dataclass
class Template:
    name: str
    signal: np.ndarray  # (samples, channels), SI units, at rate_hz
    rate_hz: float
    threshold: float
    n_epochs: int = 1
    meta: dict = field(default_factory=dict)

    @property
    def length(self) -> int:
        return int(self.signal.shape[0])

    @property
    def channels(self) -> int:
        return int(self.signal.shape[1])

    @property
    def duration(self) -> float:
        return self.length / self.rate_hz

    def to_json(self) -> dict:
        return {
            "name": self.name,
            "rate_hz": self.rate_hz,
            "threshold": self.threshold,
            "n_epochs": self.n_epochs,
            "meta": self.meta,
            "signal": np.round(self.signal, 6).tolist(),
        }

    @classmethod
    def from_json(cls, data: dict) -> Template:
        signal = np.asarray(data["signal"], dtype=float)
        if signal.ndim != 2 or signal.shape[0] < 2:
            raise ValueError(f"template {data.get('name')!r}: signal must be (samples, channels)")
        return cls(
            name=str(data["name"]),
            signal=signal,
            rate_hz=float(data["rate_hz"]),
            threshold=float(data["threshold"]),
            n_epochs=int(data.get("n_epochs", 1)),
            meta=dict(data.get("meta", {})),
        )


def save_templates(templates: list[Template], path: Path, note: str = "") -> None:
    payload = {"note": note, "templates": [t.to_json() for t in templates]}
    path.write_text(json.dumps(payload, indent=1) + "\n")


def load_templates(path: Path) -> list[Template]:
    payload = json.loads(Path(path).read_text())
    return [Template.from_json(item) for item in payload["templates"]]


def _prepare(epoch: np.ndarray) -> np.ndarray:
    epoch = np.asarray(epoch, dtype=float)
    if epoch.ndim == 1:
        epoch = epoch[:, None]
    return (epoch - epoch.mean(axis=0)) * channel_scale(epoch.shape[1])


def best_lag(epoch: np.ndarray, reference: np.ndarray, max_lag: int,
             min_overlap: int) -> tuple[int, float]:
    """Lag k maximising the normalized cross-correlation, with epoch[i] ~ reference[i + k].

    Normalized over the overlap of the two at each lag, summed over channels.
    """
    e = _prepare(epoch)
    r = _prepare(reference)
    n_e, n_r = len(e), len(r)
    # numpy's correlate, not scipy.signal's (which calls it for arrays this short):
    # importing scipy.signal took about 2 s of every server start.
    lags = np.arange(-(n_e - 1), n_r)  # correlate's 'full' output order
    raw = sum((np.correlate(r[:, c], e[:, c], mode="full") for c in range(e.shape[1])),
              np.zeros(len(lags)))
    # Overlap energies for each lag from cumulative sums of squares.
    ce = np.concatenate([[0.0], np.cumsum((e * e).sum(axis=1))])
    cr = np.concatenate([[0.0], np.cumsum((r * r).sum(axis=1))])
    r_start = np.clip(lags, 0, n_r)
    r_end = np.clip(lags + n_e, 0, n_r)
    e_start = r_start - lags
    e_end = r_end - lags
    overlap = r_end - r_start
    energy = (cr[r_end] - cr[r_start]) * (ce[e_end] - ce[e_start])
    valid = (overlap >= min_overlap) & (np.abs(lags) <= max_lag) & (energy > 0)
    if not valid.any():
        return 0, 0.0
    score = np.full(len(lags), -np.inf)
    score[valid] = raw[valid] / np.sqrt(energy[valid])
    i = int(np.argmax(score))
    return int(lags[i]), float(score[i])


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Correlation coefficient of two equal-shape multichannel signals (per-channel means
    removed, channels scaled, then one coefficient over all of them): the spotter's score."""
    x = _prepare(a).ravel()
    y = _prepare(b).ravel()
    denom = np.sqrt((x * x).sum() * (y * y).sum())
    return float((x * y).sum() / denom) if denom > 0 else 0.0


def align_and_average(epochs: list[np.ndarray], reference: np.ndarray, max_lag: int,
                      min_length: int) -> tuple[np.ndarray, list[int]]:
    """One round: align each epoch to reference, crop to the common span, average."""
    lags = [best_lag(e, reference, max_lag, min_length)[0] for e in epochs]
    starts = np.array(lags)
    ends = starts + np.array([len(e) for e in epochs])
    lo, hi = int(starts.max()), int(ends.min())
    if hi - lo < min_length:
        raise ValueError(
            f"epochs do not overlap by {min_length} samples once aligned (only {hi - lo}): "
            "select epochs that each contain the whole gesture"
        )
    stack = np.stack([np.asarray(e, float)[lo - s: hi - s]
                      for e, s in zip(epochs, lags, strict=True)])
    return stack.mean(axis=0), lags


def build_template(name: str, epochs: list[np.ndarray], rate_hz: float,
                   iterations: int = 5, max_lag_fraction: float = 0.3,
                   threshold: float | None = None,
                   threshold_bounds: tuple[float, float] = (0.6, 0.75)) -> Template:
    """Average epochs into a template; threshold from how well the epochs match it.

    Without an explicit threshold it is mean - 3 sd of the epochs' correlation with the
    final template, kept within threshold_bounds.
    """
    if len(epochs) < 1:
        raise ValueError(f"template {name!r}: needs at least one epoch")
    epochs = [np.asarray(e, dtype=float).reshape(len(e), -1) for e in epochs]
    channels = {e.shape[1] for e in epochs}
    if len(channels) != 1:
        raise ValueError(f"template {name!r}: epochs have different channel counts {channels}")
    lengths = np.array([len(e) for e in epochs])
    # Start from the epoch of median length: a typical repetition.
    reference = epochs[int(np.argsort(lengths)[len(lengths) // 2])]
    min_length = max(2, int(0.6 * np.median(lengths)))
    max_lag = max(1, int(max_lag_fraction * len(reference)))
    previous: list[int] | None = None
    for _ in range(iterations):
        reference, lags = align_and_average(epochs, reference, max_lag, min_length)
        if lags == previous:
            break
        previous = lags
    if threshold is None:
        scores = []
        for e in epochs:
            lag, _ = best_lag(e, reference, max_lag, len(reference))
            start = -lag
            segment = e[start: start + len(reference)] if start >= 0 else None
            if segment is not None and len(segment) == len(reference):
                scores.append(correlation(segment, reference))
        scores_arr = np.array(scores) if scores else np.array([threshold_bounds[0]])
        threshold = float(np.clip(scores_arr.mean() - 3 * scores_arr.std(), *threshold_bounds))
    return Template(name=name, signal=reference, rate_hz=rate_hz, threshold=threshold,
                    n_epochs=len(epochs))
