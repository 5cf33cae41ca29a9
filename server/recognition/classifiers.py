"""Gesture classifiers: labelled examples in, labels out.

Examples are (length, channels) arrays of any length and any channel count.

- `paper` (TemplateClassifier): the original method. One template per class, built by
  aligning and averaging the class's examples (template.py); a test example goes to the
  class whose template correlates best with it over a range of lags.
- `best` (TwoViewMiniRocket): MiniRocket features (minirocket.py) of two views of each
  example and one ridge classifier (ridge.py). The shape view resamples every example to
  a fixed length and z-normalises it (invariant to speed, size and offset); the timing
  view resamples all examples by one common factor and standardises channels with the
  training set's statistics (keeping duration, amplitude and the sensor's orientation to
  gravity, which often tell gestures apart). One configuration for every data set.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from server.recognition.minirocket import MiniRocket
from server.recognition.ridge import RidgeClassifierLOO
from server.recognition.template import best_lag, build_template


class Classifier(Protocol):
    name: str

    def fit(self, examples: Sequence[np.ndarray], labels: Sequence[str]) -> None: ...

    def predict(self, examples: Sequence[np.ndarray]) -> list[str]: ...


def resample_length(example: np.ndarray, length: int) -> np.ndarray:
    """Linear resampling of a (samples, channels) example to `length` samples."""
    example = np.asarray(example, dtype=float).reshape(len(example), -1)
    if len(example) == length:
        return example
    source = np.linspace(0.0, 1.0, len(example))
    target = np.linspace(0.0, 1.0, length)
    return np.column_stack([np.interp(target, source, example[:, c])
                            for c in range(example.shape[1])])


def z_normalise(example: np.ndarray) -> np.ndarray:
    """Each channel to zero mean and unit standard deviation (flat channels to zero)."""
    centred = example - example.mean(axis=0)
    spread = centred.std(axis=0)
    return centred / np.where(spread > 1e-12, spread, 1.0)


class TemplateClassifier:
    """The original method as a classifier: one aligned-average template per class."""

    name = "paper"

    def __init__(self, max_lag_fraction: float = 0.15) -> None:
        self.max_lag_fraction = max_lag_fraction
        self.length = 0
        self.templates: dict[str, np.ndarray] = {}

    def fit(self, examples: Sequence[np.ndarray], labels: Sequence[str]) -> None:
        self.length = int(np.median([len(e) for e in examples]))
        # Each example normalised first: the correlation ignores scale, and a template
        # should not lean towards the most vigorous performers.
        resampled = [z_normalise(resample_length(e, self.length)) for e in examples]
        self.templates = {}
        for label in sorted(set(labels)):
            epochs = [e for e, lab in zip(resampled, labels, strict=True) if lab == label]
            # With every lag within +-15 % the aligned epochs overlap by 70 %: the build
            # cannot fail for lack of a common span.
            template = build_template(label, epochs, rate_hz=1.0, threshold=0.0,
                                      max_lag_fraction=self.max_lag_fraction)
            self.templates[label] = template.signal

    def score(self, example: np.ndarray) -> dict[str, float]:
        example = resample_length(example, self.length)
        scores = {}
        for label, template in self.templates.items():
            # The template is the epochs' common span, shorter than an example: lags
            # reach across the difference, then the same +-15 % either side.
            max_lag = max(1, int(self.max_lag_fraction * len(template))) + \
                abs(len(example) - len(template))
            min_overlap = max(2, int(0.7 * min(len(template), len(example))))
            scores[label] = best_lag(example, template, max_lag, min_overlap)[1]
        return scores

    def predict(self, examples: Sequence[np.ndarray]) -> list[str]:
        out = []
        for example in examples:
            scores = self.score(example)
            out.append(max(scores, key=scores.__getitem__))
        return out


class TwoViewMiniRocket:
    """MiniRocket on a shape view and a timing view, one ridge classifier on both."""

    name = "best"

    def __init__(self, length: int = 128, num_features: int = 10_000,
                 timing_fill: float = 0.5, random_state: int = 0) -> None:
        self.length = length
        self.num_features = num_features
        self.timing_fill = timing_fill
        self.random_state = random_state

    def _shape_view(self, examples: Sequence[np.ndarray]) -> np.ndarray:
        """(n, channels, length): each example resampled to `length`, z-normalised."""
        return np.stack([z_normalise(resample_length(e, self.length)).T for e in examples])

    def _timing_view(self, examples: Sequence[np.ndarray]) -> np.ndarray:
        """(n, channels, length): one common time scale, training-set standardisation,
        zero padding at the end (an example too long for `length` is squeezed to it)."""
        out = np.zeros((len(examples), self.channels, self.length))
        for i, example in enumerate(examples):
            standard = (np.asarray(example, float).reshape(len(example), -1)
                        - self.channel_mean) / self.channel_std
            n = int(np.clip(round(len(example) * self.scale), 2, self.length))
            out[i, :, :n] = resample_length(standard, n).T
        return out

    def _check(self, examples: Sequence[np.ndarray]) -> None:
        channels = {np.asarray(e).reshape(len(e), -1).shape[1] for e in examples}
        if channels != {self.channels}:
            raise ValueError(f"examples have {sorted(channels)} channels; trained on "
                             f"{self.channels}")

    def fit(self, examples: Sequence[np.ndarray], labels: Sequence[str]) -> None:
        if len(set(labels)) < 2:
            raise ValueError("the best method needs at least two classes")
        stacked = np.concatenate([np.asarray(e, float).reshape(len(e), -1) for e in examples])
        self.channels = stacked.shape[1]
        self._check(examples)
        self.channel_mean = stacked.mean(axis=0)
        spread = stacked.std(axis=0)
        self.channel_std = np.where(spread > 1e-12, spread, 1.0)
        self.scale = self.timing_fill * self.length / float(np.median([len(e)
                                                                        for e in examples]))
        half = self.num_features // 2
        self.shape_rocket = MiniRocket(num_features=half, random_state=self.random_state)
        self.timing_rocket = MiniRocket(num_features=half, random_state=self.random_state + 1)
        features = np.hstack([self.shape_rocket.fit_transform(self._shape_view(examples)),
                              self.timing_rocket.fit_transform(self._timing_view(examples))])
        self.ridge = RidgeClassifierLOO().fit(features, np.asarray(labels))

    def features(self, examples: Sequence[np.ndarray]) -> np.ndarray:
        self._check(examples)
        return np.hstack([self.shape_rocket.transform(self._shape_view(examples)),
                          self.timing_rocket.transform(self._timing_view(examples))])

    def predict(self, examples: Sequence[np.ndarray]) -> list[str]:
        return [str(label) for label in self.ridge.predict(self.features(examples))]
