"""MiniRocket feature transform in plain numpy, written here from the method's description.

Dempster, Schmidt, Webb, "MINIROCKET: A Very Fast (Almost) Deterministic Transform for
Time Series Classification", KDD 2021. Summary of the method as implemented here:

* 84 fixed kernels of length 9: weight -1 everywhere except three positions with weight 2
  (all C(9,3) choices), so every kernel sums to zero.
* Dilations ``floor(2 ** e)`` for up to 32 exponents ``e`` spread evenly over
  ``[0, log2((L - 1) / 8)]`` (so the dilated kernel fits the input); duplicates merged, each
  dilation getting a number of features proportional to how many exponents mapped to it.
* For each (kernel, dilation) pair, ``k`` biases are quantiles of that pair's convolution
  output on one randomly chosen training example; the quantile levels come from the
  low-discrepancy sequence ``frac(i * golden_ratio)``.
* Feature = PPV, the proportion of positive values of ``conv - bias``.
* Zero padding ("same" output length) for every other (kernel, dilation) pair, "valid"
  convolution for the rest.
* Multichannel input: each (kernel, dilation) pair convolves a random subset of the
  channels (``floor(2 ** u)`` channels, ``u ~ U(0, log2(min(C, 9) + 1))``) and sums them.

Computation uses the paper's observation that with weights {-1, 2} the convolution is
``3 * (sum of the three "2" taps) - (sum of all nine taps)``: per dilation, the nine shifted
copies of the input are built once and reused by all 84 kernels, vectorised over examples.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

KERNEL_LENGTH = 9
KERNEL_INDICES = np.array(list(combinations(range(KERNEL_LENGTH), 3)), dtype=np.intp)  # (84, 3)
N_KERNELS = len(KERNEL_INDICES)
GOLDEN = (np.sqrt(5.0) + 1.0) / 2.0


def _dilations(length: int, features_per_kernel: int, max_dilations: int = 32
               ) -> tuple[np.ndarray, np.ndarray]:
    """Dilations and number of features (biases) per kernel for each dilation."""
    n = min(features_per_kernel, max_dilations)
    max_exp = np.log2(max(length - 1, 1) / (KERNEL_LENGTH - 1))
    max_exp = max(max_exp, 0.0)
    raw = np.floor(2.0 ** np.linspace(0.0, max_exp, n)).astype(int)
    dil, counts = np.unique(raw, return_counts=True)
    per = (counts * features_per_kernel / n).astype(int)
    per[: features_per_kernel - per.sum()] += 1  # hand out the remainder
    return dil, per


def ppv(conv: np.ndarray, biases: np.ndarray, sort_min: int = 6) -> np.ndarray:
    """Proportion of positive values of ``conv - b`` per row, for each bias: (n, k) float32.

    For few biases a direct comparison is cheapest; for many, sort each row once and
    locate all biases with one ``searchsorted`` on the rows laid end to end (each row
    shifted by a multiple of the value span so the rows stay in increasing order).
    """
    n, m = conv.shape
    k = len(biases)
    if k < sort_min:
        return (np.count_nonzero(conv[:, None, :] > biases[None, :, None], axis=2)
                / np.float32(m)).astype(np.float32)
    s = np.sort(conv, axis=1).astype(np.float64)
    lo = float(s[:, 0].min())
    span = float(s[:, -1].max()) - lo + 1.0
    rows = np.arange(n)[:, None]
    flat = (s - lo + rows * span).ravel()
    # clip so a bias beyond this block's value range cannot land in a neighbouring row
    q = np.clip(biases.astype(np.float64) - lo, -0.5, span - 0.5)[None, :] + rows * span
    n_le = np.searchsorted(flat, q.ravel(), side="right").reshape(n, k) - rows * m
    return ((m - n_le) / m).astype(np.float32)


@dataclass
class MiniRocket:
    """MiniRocket transform for fixed-length ``(n, n_channels, length)`` float input.

    Args:
        num_features: target feature count (rounded down to a multiple of 84).
        max_dilations: at most this many distinct dilation exponents per kernel.
        random_state: seed for the choice of bias example and channel subsets.
        dtype: working precision of the convolutions (float32 is ~2x faster, enough
            for quantile/threshold comparisons).
        batch_size: examples per block in ``transform`` (bounds the memory use).
    """

    num_features: int = 10_000
    max_dilations: int = 32
    random_state: int | None = 0
    dtype: type = np.float32
    batch_size: int = 256
    # At most this many examples go through the all-kernels-at-once path (small_block):
    # one streaming check's few windows, where the per-kernel loop's Python cost dominates.
    small_batch: int = 16
    # fitted state
    length_: int = field(init=False, default=0)
    n_channels_: int = field(init=False, default=0)
    dilations_: np.ndarray | None = field(init=False, repr=False, default=None)
    features_per_dilation_: np.ndarray | None = field(init=False, repr=False, default=None)
    channels_: list = field(init=False, repr=False, default_factory=list)  # per (d, k)
    biases_: list = field(init=False, repr=False, default_factory=list)  # per (d, k)
    stacked_: list = field(init=False, repr=False, default_factory=list)  # per d, small_block

    @staticmethod
    def _fitted(value: np.ndarray | None) -> np.ndarray:
        """A fitted attribute, or a clear error when fit has not been called."""
        if value is None:
            raise RuntimeError("MiniRocket is not fitted: call fit() first")
        return value

    @property
    def n_features_out(self) -> int:
        return int(self._fitted(self.features_per_dilation_).sum()) * N_KERNELS

    # -- convolution core -------------------------------------------------------------
    @staticmethod
    def _shift_sums(X: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
        """Shifted copies (9, n, c, L) of zero-padded X at dilation d, and their sum."""
        n, c, L = X.shape
        pad = (KERNEL_LENGTH - 1) * d // 2
        Xp = np.zeros((n, c, L + 2 * pad), dtype=X.dtype)
        Xp[:, :, pad: pad + L] = X
        taps = np.stack([Xp[:, :, j * d: j * d + L] for j in range(KERNEL_LENGTH)])
        return taps, taps.sum(axis=0)

    @staticmethod
    def _conv(taps: np.ndarray, total: np.ndarray, kernel: int, chans: np.ndarray,
              padded: bool, d: int) -> np.ndarray:
        """Convolution output (n, L or L - 8d) of one kernel summed over ``chans``."""
        a, b, c = KERNEL_INDICES[kernel]
        if len(chans) == 1:  # plain views: no fancy-index copies
            ch = int(chans[0])
            out = 3 * (taps[a, :, ch] + taps[b, :, ch] + taps[c, :, ch]) - total[:, ch]
        else:
            out = (3 * (taps[a] + taps[b] + taps[c]) - total)[:, chans].sum(axis=1)
        if not padded:
            edge = (KERNEL_LENGTH - 1) * d // 2
            out = out[:, edge: out.shape[1] - edge]
        return out

    # -- public API ---------------------------------------------------------------------
    def fit(self, X: np.ndarray) -> MiniRocket:
        """Choose dilations, channel subsets and biases from training data X (n, c, L)."""
        X = np.asarray(X, dtype=self.dtype)
        n, c, L = X.shape
        if L < 2:
            raise ValueError("series must have at least 2 samples")
        rng = np.random.default_rng(self.random_state)
        per_kernel = max(1, self.num_features // N_KERNELS)
        self.length_, self.n_channels_ = L, c
        dilations, features_per_dilation = _dilations(L, per_kernel, self.max_dilations)
        self.dilations_, self.features_per_dilation_ = dilations, features_per_dilation
        max_ch = np.log2(min(c, KERNEL_LENGTH) + 1)
        self.channels_, self.biases_, self.stacked_ = [], [], []
        q_index = 1
        for di, (d, k) in enumerate(zip(dilations, features_per_dilation, strict=True)):
            # one random training example per (kernel, dilation) supplies the biases
            picks = rng.integers(0, n, size=N_KERNELS)
            taps, total = self._shift_sums(X[picks], int(d))
            for ki in range(N_KERNELS):
                n_ch = int(2 ** rng.uniform(0, max_ch))
                chans = np.sort(rng.choice(c, size=min(n_ch, c), replace=False))
                padded = (ki + di) % 2 == 0
                conv = self._conv(taps[:, ki: ki + 1], total[ki: ki + 1], ki, chans,
                                  padded, int(d))[0]
                q = (np.arange(q_index, q_index + k) * GOLDEN) % 1.0
                q_index += k
                self.channels_.append(chans)
                self.biases_.append(np.quantile(conv.astype(np.float64), q).astype(self.dtype))
        return self

    def transform(self, X: np.ndarray) -> np.ndarray:
        """PPV features (n, n_features_out) as float32."""
        X = np.asarray(X, dtype=self.dtype)
        if X.shape[1:] != (self.n_channels_, self.length_):
            raise ValueError(f"expected (n, {self.n_channels_}, {self.length_}), got {X.shape}")
        if len(X) <= self.small_batch:
            return self._small_block(X)
        out = np.empty((len(X), self.n_features_out), dtype=np.float32)
        for start in range(0, len(X), self.batch_size):
            out[start: start + self.batch_size] = self._transform_block(
                X[start: start + self.batch_size])
        return out

    def _transform_block(self, X: np.ndarray) -> np.ndarray:
        feats = []
        combo = 0
        for di, d in enumerate(self._fitted(self.dilations_)):
            taps, total = self._shift_sums(X, int(d))
            for ki in range(N_KERNELS):
                conv = self._conv(taps, total, ki, self.channels_[combo], (ki + di) % 2 == 0,
                                  int(d))
                feats.append(ppv(conv, self.biases_[combo]))
                combo += 1
        return np.concatenate(feats, axis=1)

    def _stacked(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per dilation: biases (84, k), channel weights (84, c) of 0 and 1, and which
        kernels are zero padded (84,), from the per-(dilation, kernel) lists."""
        if not self.stacked_:
            combo = 0
            for di in range(len(self._fitted(self.dilations_))):
                rows = range(combo, combo + N_KERNELS)
                weights: np.ndarray = np.zeros((N_KERNELS, self.n_channels_), dtype=self.dtype)
                for ki, r in enumerate(rows):
                    weights[ki, self.channels_[r]] = 1
                padded = np.array([(ki + di) % 2 == 0 for ki in range(N_KERNELS)])
                self.stacked_.append((np.stack([self.biases_[r] for r in rows]), weights,
                                      padded))
                combo += N_KERNELS
        return self.stacked_

    def _small_block(self, X: np.ndarray) -> np.ndarray:
        """The same features as _transform_block, all 84 kernels of a dilation at once."""
        n, _, length = X.shape
        feats = []
        for d, (biases, weights, padded) in zip(self._fitted(self.dilations_), self._stacked(),
                                                strict=True):
            taps, total = self._shift_sums(X, int(d))
            a, b, c = KERNEL_INDICES.T
            per_channel = 3 * (taps[a] + taps[b] + taps[c]) - total  # (84, n, c, L)
            conv = np.einsum("knci,kc->kni", per_channel, weights)
            above = conv[:, :, None, :] > biases[:, None, :, None]  # (84, n, k, L)
            edge = (KERNEL_LENGTH - 1) * int(d) // 2
            whole = np.count_nonzero(above, axis=3) / np.float32(length)
            inner = (np.count_nonzero(above[..., edge: length - edge], axis=3)
                     / np.float32(length - 2 * edge))
            ppvs = np.where(padded[:, None, None], whole, inner)  # (84, n, k)
            feats.append(ppvs.transpose(1, 0, 2).reshape(n, -1))
        return np.concatenate(feats, axis=1).astype(np.float32)

    def fit_transform(self, X: np.ndarray) -> np.ndarray:
        return self.fit(X).transform(X)
