"""Ridge classifier with the regularisation chosen by efficient leave-one-out CV, in numpy.

Equivalent in spirit to scikit-learn's ``RidgeClassifierCV(alphas=...)`` (generalised
cross-validation mode): one-vs-rest targets in {-1, +1}, features standardised, an
unpenalised intercept (by centring), and for each alpha the exact leave-one-out residuals
``(y - H y) / (1 - diag H)`` from one eigendecomposition of the smaller Gram matrix.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class RidgeClassifierLOO:
    """Multi-class ridge classifier with alpha picked by leave-one-out squared error.

    Args:
        alphas: candidate regularisation strengths.
        standardise: scale features to zero mean / unit variance on the training data.
    """

    alphas: np.ndarray = field(default_factory=lambda: np.logspace(-3, 3, 10))
    standardise: bool = True
    # fitted state (None until fit)
    classes_: np.ndarray | None = field(init=False, repr=False, default=None)
    alpha_: float = field(init=False, default=np.nan)
    coef_: np.ndarray | None = field(init=False, repr=False, default=None)  # (p, n_classes)
    intercept_: np.ndarray | None = field(init=False, repr=False, default=None)
    mean_: np.ndarray | None = field(init=False, repr=False, default=None)
    scale_: np.ndarray | None = field(init=False, repr=False, default=None)

    @staticmethod
    def _fitted(value: np.ndarray | None) -> np.ndarray:
        """A fitted attribute, or a clear error when fit has not been called."""
        if value is None:
            raise RuntimeError("RidgeClassifierLOO is not fitted: call fit() first")
        return value

    @property
    def fitted_classes(self) -> np.ndarray:
        """classes_, known to be set (fit has been called)."""
        return self._fitted(self.classes_)

    def fit(self, F: np.ndarray, y: np.ndarray) -> RidgeClassifierLOO:
        F = np.asarray(F, dtype=np.float64)
        y = np.asarray(y)
        classes, yi = np.unique(y, return_inverse=True)
        self.classes_ = classes
        n, p = F.shape
        Y = -np.ones((n, len(classes)))
        Y[np.arange(n), yi] = 1.0
        mean = self.mean_ = F.mean(axis=0)
        sd = F.std(axis=0) if self.standardise else np.ones(p)
        scale = self.scale_ = np.where(sd > 1e-12, sd, 1.0)
        Z = (F - mean) / scale
        y_mean = Y.mean(axis=0)
        Yc = Y - y_mean
        if n <= p:  # dual: eigendecomposition of the n x n Gram matrix
            lam, Q = np.linalg.eigh(Z @ Z.T)
        else:  # primal: through the p x p covariance, mapped to left singular vectors
            lam, V = np.linalg.eigh(Z.T @ Z)
            keep = lam > 1e-10 * lam.max()
            lam, V = lam[keep], V[:, keep]
            Q = Z @ V / np.sqrt(lam)
        lam = np.clip(lam, 0.0, None)
        QtY = Q.T @ Yc
        best: tuple[float, float | None] = (np.inf, None)
        for a in self.alphas:
            shrink = lam / (lam + a)  # eigenvalues of the hat matrix
            Yhat = Q @ (shrink[:, None] * QtY)
            h = (Q * Q) @ shrink + 1.0 / n  # + 1/n: leverage of the intercept
            err = ((Yc - Yhat) / (1.0 - h)[:, None]) ** 2
            score = float(err.sum())
            if score < best[0]:
                best = (score, a)
        if best[1] is None:  # no alphas, or every leave-one-out error is NaN
            raise ValueError("ridge: no alpha gives a finite leave-one-out error")
        a = float(best[1])
        self.alpha_ = a
        if n <= p:
            dual = Q @ (QtY / (lam + a)[:, None])  # (n, k)
            self.coef_ = Z.T @ dual
        else:
            self.coef_ = np.linalg.solve(Z.T @ Z + a * np.eye(p), Z.T @ Yc)
        self.intercept_ = y_mean
        return self

    def decision_function(self, F: np.ndarray) -> np.ndarray:
        Z = (np.asarray(F, dtype=np.float64) - self._fitted(self.mean_)) \
            / self._fitted(self.scale_)
        return Z @ self._fitted(self.coef_) + self._fitted(self.intercept_)

    def predict(self, F: np.ndarray) -> np.ndarray:
        return self.fitted_classes[np.argmax(self.decision_function(F), axis=1)]

    def leave_groups_out(self, F: np.ndarray, y: np.ndarray, groups: np.ndarray) -> np.ndarray:
        """(n, classes) decision values of each row of the training data (F, y) as the
        fit without its group would give them, at the fitted alpha and standardisation:
        exact for that fixed design, from one n x n solve (e_-g = (I - H_gg)^-1 e_g for a
        quadratic penalty, H the hat matrix). Rows that share a group are left out
        together: an example and its crops, say, so that none of them vouches for it."""
        Z = (np.asarray(F, dtype=np.float64) - self._fitted(self.mean_)) \
            / self._fitted(self.scale_)
        classes = self.fitted_classes
        groups = np.asarray(groups)
        n = len(Z)
        # H = I - alpha (ZZ' + alpha I)^-1, in place (n is a few thousand at most); Z's
        # columns are centred, so the intercept's hat 11'/n is orthogonal to ridge's.
        diagonal = np.diag_indices(n)
        hat = Z @ Z.T
        hat[diagonal] += self.alpha_
        hat = np.linalg.inv(hat)
        hat *= -self.alpha_
        hat[diagonal] += 1.0
        hat += 1.0 / n
        labels = np.searchsorted(classes, np.asarray(y))
        Y = -np.ones((n, len(classes)))
        Y[np.arange(n), labels] = 1.0
        residual = Y - hat @ Y
        out = np.empty_like(Y)
        for group in np.unique(groups):
            rows = np.flatnonzero(groups == group)
            block = np.eye(len(rows)) - hat[np.ix_(rows, rows)]
            out[rows] = Y[rows] - np.linalg.solve(block, residual[rows])
        return out
