"""The MiniRocket transform and the ridge classifier behind the `best` method."""

from __future__ import annotations

import numpy as np
import pytest

from server.recognition.minirocket import KERNEL_INDICES, MiniRocket, ppv
from server.recognition.ridge import RidgeClassifierLOO


def test_84_kernels_of_three_twos_that_sum_to_zero():
    assert KERNEL_INDICES.shape == (84, 3)
    weights = -np.ones((84, 9))
    weights[np.arange(84)[:, None], KERNEL_INDICES] = 2.0
    np.testing.assert_array_equal(weights.sum(axis=1), 0.0)
    assert len({tuple(row) for row in KERNEL_INDICES}) == 84


def test_ppv_counts_values_above_each_bias_both_ways():
    rng = np.random.default_rng(0)
    conv = rng.normal(size=(7, 50))
    biases = np.sort(rng.normal(size=9))
    expected = (conv[:, None, :] > biases[None, :, None]).mean(axis=2)
    np.testing.assert_allclose(ppv(conv, biases), expected, atol=1e-6)  # sorted path
    np.testing.assert_allclose(ppv(conv, biases[:3]), expected[:, :3], atol=1e-6)  # direct


def test_convolution_matches_a_direct_dilated_convolution():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(2, 1, 40)).astype(np.float32)
    d = 2
    taps, total = MiniRocket._shift_sums(x, d)
    out = MiniRocket._conv(taps, total, 5, np.array([0]), True, d)
    weights = -np.ones(9)
    weights[KERNEL_INDICES[5]] = 2.0
    padded = np.pad(x[:, 0], ((0, 0), (8, 8)))
    direct = np.array([[sum(weights[j] * padded[n, 8 + t + (j - 4) * d] for j in range(9))
                        for t in range(40)] for n in range(2)])
    np.testing.assert_allclose(out, direct, atol=1e-4)


def test_transform_is_deterministic_bounded_and_shaped():
    rng = np.random.default_rng(2)
    x = rng.normal(size=(20, 3, 64))
    a = MiniRocket(num_features=840, random_state=4).fit(x)
    b = MiniRocket(num_features=840, random_state=4).fit(x)
    fa, fb = a.transform(x), b.transform(x)
    assert fa.shape == (20, a.n_features_out) and a.n_features_out <= 840
    np.testing.assert_array_equal(fa, fb)
    assert fa.min() >= 0.0 and fa.max() <= 1.0
    with pytest.raises(ValueError, match="expected"):
        a.transform(rng.normal(size=(2, 3, 50)))


@pytest.mark.parametrize(("channels", "length"), [(1, 32), (3, 32), (6, 100)])
def test_a_few_windows_get_the_same_features_all_kernels_at_once(channels, length):
    """A streaming check's handful of windows takes the all-kernels-at-once path; its
    features are those of the per-kernel loop, exactly."""
    rng = np.random.default_rng(3)
    rocket = MiniRocket(num_features=2000, random_state=1).fit(
        rng.normal(size=(30, channels, length)).cumsum(axis=2))
    windows = rng.normal(size=(5, channels, length)).cumsum(axis=2)
    for _ in range(2):  # and again after fitting anew
        rocket.small_batch = 16
        few = rocket.transform(windows)
        rocket.small_batch = 0  # everything through the per-kernel loop
        np.testing.assert_array_equal(few, rocket.transform(windows))
        rocket.random_state = 2
        rocket.fit(rng.normal(size=(30, channels, length)).cumsum(axis=2))


def test_ridge_separates_classes_and_picks_an_alpha_from_the_grid():
    rng = np.random.default_rng(3)
    centres = rng.normal(size=(3, 30)) * 3
    y = np.repeat(["a", "b", "c"], 20)
    features = centres[np.repeat(np.arange(3), 20)] + rng.normal(size=(60, 30))
    ridge = RidgeClassifierLOO().fit(features, y)
    assert ridge.alpha_ in ridge.alphas
    assert (ridge.predict(features) == y).mean() == 1.0
    test = centres[[0, 1, 2]] + rng.normal(size=(3, 30)) * 0.5
    assert list(ridge.predict(test)) == ["a", "b", "c"]


def test_ridge_solution_solves_the_regularised_normal_equations():
    rng = np.random.default_rng(5)
    features = rng.normal(size=(40, 8))
    y = np.where(features[:, 0] > 0, "p", "n")
    ridge = RidgeClassifierLOO(alphas=np.array([2.0])).fit(features, y)
    z = (features - ridge.mean_) / ridge.scale_
    targets = np.where(y[:, None] == ridge.classes_[None, :], 1.0, -1.0)
    centred = targets - targets.mean(axis=0)
    np.testing.assert_allclose((z.T @ z + 2.0 * np.eye(8)) @ ridge.coef_, z.T @ centred,
                               atol=1e-8)


@pytest.mark.parametrize("rows, features", [(60, 200), (80, 10)])
def test_leaving_groups_out_gives_what_refitting_without_them_gives(rows, features):
    """Both sides of the dual/primal switch: each group's decision values equal those
    of a ridge refitted without the group (same standardisation and alpha), and they
    differ from the fit that saw it."""
    rng = np.random.default_rng(8)
    data = rng.normal(size=(rows, features))
    y = rng.choice(["a", "b", "c"], rows)
    data[y == "a", :3] += 1.5
    groups = np.arange(rows) // 4
    ridge = RidgeClassifierLOO().fit(data, y)
    left_out = ridge.leave_groups_out(data, y, groups)
    z = (data - ridge.mean_) / ridge.scale_
    for group in (0, 7, groups[-1]):
        out = groups == group
        refit = RidgeClassifierLOO(alphas=np.array([ridge.alpha_]), standardise=False).fit(
            z[~out], y[~out])
        np.testing.assert_allclose(left_out[out], refit.decision_function(z[out]), atol=1e-9)
    assert np.abs(left_out - ridge.decision_function(data)).max() > 0.05
