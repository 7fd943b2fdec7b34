"""Sparse stabilised Sinkhorn filter: support, marginals, a dense reference, and a toy matching."""

from __future__ import annotations

import numpy as np
import pytest

from corrkit.maps import knn_search, nearest_neighbors
from corrkit.sinkhorn import fast_sinkhorn_filter, knn_blas, knn_support, sinkhorn


def _grid(side: int = 30) -> np.ndarray:
    return np.stack(np.meshgrid(np.arange(float(side)), np.arange(float(side))), -1).reshape(-1, 2)


@pytest.mark.parametrize("q,p,d,k", [(700, 900, 40, 10), (50, 1000, 3, 40), (100, 7, 4, 10), (301, 300, 5, 1)])
def test_blocked_float32_knn_equals_reference_knn(q, p, d, k):
    rng = np.random.default_rng(q)
    X, Y = rng.normal(size=(q, d)), rng.normal(size=(p, d))
    i1, d1 = knn_search(X, Y, k)
    i2, d2 = knn_blas(X, Y, k, chunk=37)
    assert np.array_equal(i1, i2)
    assert np.allclose(d1, d2, rtol=1e-10, atol=1e-12)


def test_support_is_the_brute_force_knn_and_covers_all_columns():
    rng = np.random.default_rng(0)
    X, Y = rng.normal(size=(200, 7)), rng.normal(size=(150, 7))
    s = knn_support(X, Y, 6, reverse="off")
    D = ((X[:, None, :] - Y[None, :, :]) ** 2).sum(-1)
    for j in range(0, 200, 17):
        got = set(s.cols[s.rows == j].tolist())
        assert got == set(np.argsort(D[j])[:6].tolist())
    assert np.allclose(s.cost, D[s.rows, s.cols])
    full = knn_support(X, Y, 6, reverse="uncovered")
    assert (full.col_counts > 0).all() and (full.row_counts >= 6).all()
    sym = knn_support(X, Y, 6, reverse="full")
    assert (sym.col_counts >= 6).all()
    assert np.all(np.diff(sym.rows * 150 + sym.cols) > 0)  # sorted, no duplicates


def test_plan_marginals_match_weighted_marginals():
    rng = np.random.default_rng(1)
    X, Y = rng.normal(size=(300, 5)), rng.normal(size=(250, 5))
    a, b = rng.uniform(0.5, 2.0, 300), rng.uniform(0.5, 2.0, 250)
    res = sinkhorn(knn_support(X, Y, 12, "full"), a, b, epsilon=0.5, n_iter=5000, tol=1e-10)
    P = res.plan()
    rows, cols = np.asarray(P.sum(1)).ravel(), np.asarray(P.sum(0)).ravel()
    assert np.abs(cols - b / b.sum()).sum() < 1e-12  # exact after every column update
    assert np.abs(rows - a / a.sum()).sum() < 1e-10
    assert res.marginal_error == pytest.approx(np.abs(rows - a / a.sum()).sum(), abs=1e-12)
    assert res.iterations < 5000


def test_one_sided_support_keeps_exact_columns_and_near_rows():
    # A support from the target side only (plus uncovered columns) need not admit a plan with the
    # exact marginals; Sinkhorn then converges to the nearest scaling (row error stalls, small).
    rng = np.random.default_rng(1)
    X, Y = rng.normal(size=(300, 5)), rng.normal(size=(250, 5))
    res = sinkhorn(knn_support(X, Y, 12, "uncovered"), epsilon=0.5, n_iter=2000, tol=1e-10)
    P = res.plan()
    assert np.abs(np.asarray(P.sum(0)).ravel() - 1 / 250).sum() < 1e-12
    assert res.marginal_error < 1e-2


def test_matches_a_dense_standard_domain_reference():
    rng = np.random.default_rng(2)
    X, Y = rng.normal(size=(60, 3)), rng.normal(size=(50, 3))
    s = knn_support(X, Y, 8, "full")
    res = sinkhorn(s, epsilon=0.7, n_iter=40)
    K = np.zeros((60, 50))
    K[s.rows, s.cols] = np.exp(-s.cost / res.epsilon)
    a, b = np.full(60, 1 / 60), np.full(50, 1 / 50)
    v = np.ones(50)
    for _ in range(40):
        u = a / (K @ v)
        v = b / (K.T @ u)
    assert np.allclose(res.plan().toarray(), u[:, None] * K * v[None, :], rtol=1e-10, atol=1e-15)


def test_log_domain_never_overflows():
    rng = np.random.default_rng(3)
    Y = 1e6 * rng.normal(size=(120, 4))
    X = Y[rng.permutation(120)] + 1e4 * rng.normal(size=(120, 4))
    p2p, res = fast_sinkhorn_filter(X, Y, k=10, epsilon=1e-4, n_iter=30, return_result=True)
    assert np.isfinite(res.u).all() and np.isfinite(res.v).all() and np.isfinite(res.marginal_error)
    assert p2p.min() >= 0 and p2p.max() < 120


def _dense_log_domain(support, epsilon: float, n_iter: int):
    """Reference: dense log-domain Sinkhorn iterations (uniform marginals) by scipy's logsumexp."""
    from scipy.special import logsumexp

    s = support
    L = np.full((s.n, s.m), -np.inf)
    L[s.rows, s.cols] = -s.cost / epsilon
    covered = s.col_counts > 0
    loga, logb = np.log(np.full(s.n, 1 / s.n)), np.log(np.full(covered.sum(), 1 / covered.sum()))
    v = np.zeros(s.m)
    for _ in range(n_iter):
        u = loga - logsumexp(L + v[None, :], axis=1)
        v[covered] = logb - logsumexp(L[:, covered] + u[:, None], axis=0)
    return u, v, covered


def test_stabilised_iterations_equal_the_log_domain_where_a_plain_kernel_overflows():
    # Two source outliers reached only by the reverse search: their kernel entries underflow to 0
    # (cost gap >> eps), so their scalings must reach e^{~2000}; absorption and the log-domain
    # fallback must give the same iterates as dense log-sum-exp.
    rng = np.random.default_rng(3)
    X = rng.normal(size=(200, 3))
    Y = np.vstack([X[rng.permutation(200)[:150]] + 0.05 * rng.normal(size=(150, 3)), [[30.0, 0, 0], [0, -40.0, 0]]])
    s = knn_support(X, Y, 5, "uncovered")
    res = sinkhorn(s, epsilon=0.05, n_iter=30)
    u, v, covered = _dense_log_domain(s, res.epsilon, 30)
    assert np.abs(v).max() > 1000  # e^v would overflow a float64 kernel-domain scaling
    np.testing.assert_allclose(res.u, u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.v[covered], v[covered], rtol=0, atol=1e-9)
    assert np.isneginf(res.v[~covered]).all()


def test_stabilised_iterations_equal_the_log_domain_on_a_random_support():
    rng = np.random.default_rng(7)
    X, Y = rng.normal(size=(150, 6)), 1.5 * rng.normal(size=(170, 6))
    s = knn_support(X, Y, 8, "uncovered")
    for epsilon in (1e-3, 0.01, 0.5):
        res = sinkhorn(s, epsilon=epsilon, n_iter=25)
        u, v, covered = _dense_log_domain(s, res.epsilon, 25)
        np.testing.assert_allclose(res.u, u, rtol=0, atol=1e-8 * max(1.0, np.abs(u).max()))
        np.testing.assert_allclose(res.v[covered], v[covered], rtol=0, atol=1e-8 * max(1.0, np.abs(v).max()))


def test_zero_iterations_is_nearest_neighbour_and_exact_permutation_is_recovered():
    rng = np.random.default_rng(4)
    Y = rng.normal(size=(400, 10))
    perm = rng.permutation(400)
    X = Y[perm] + 1e-3 * rng.normal(size=(400, 10))
    assert np.array_equal(fast_sinkhorn_filter(X, Y, n_iter=0), nearest_neighbors(X, Y))
    assert np.array_equal(fast_sinkhorn_filter(X, Y, k=10, epsilon=0.1, n_iter=50), perm)


def test_beats_nearest_neighbour_on_bijectivity_at_equal_accuracy():
    # Target = a permuted noisy copy of a grid: NN collides (many-to-one), the balanced plan spreads.
    rng = np.random.default_rng(0)
    Y = _grid(30)
    perm = rng.permutation(len(Y))
    X = Y[perm] + rng.normal(scale=0.35, size=Y.shape)
    nn = nearest_neighbors(X, Y)
    fsf = fast_sinkhorn_filter(X, Y, k=10, epsilon=0.1, n_iter=50)

    def distinct(p):
        return len(np.unique(p)) / len(Y)

    def error(p):
        return float(np.linalg.norm(Y[p] - Y[perm], axis=1).mean())

    assert distinct(fsf) > distinct(nn) + 0.1  # measured: 0.98 against 0.80
    assert error(fsf) <= error(nn)  # measured: 0.13 against 0.29 grid spacings
    assert (fsf == perm).mean() >= (nn == perm).mean()


def test_deterministic():
    rng = np.random.default_rng(5)
    X, Y = rng.normal(size=(500, 20)), rng.normal(size=(450, 20))
    assert np.array_equal(fast_sinkhorn_filter(X, Y), fast_sinkhorn_filter(X, Y))


def test_knn_among_all_candidates_is_the_full_knn_and_a_subset_stays_within_it():
    from corrkit.sinkhorn import knn_among

    rng = np.random.default_rng(3)
    X, Y = rng.normal(size=(200, 23)), rng.normal(size=(300, 23))
    everything = np.tile(np.arange(300), (200, 1))
    idx, d2 = knn_among(X, Y, everything, 7)
    ref_idx, ref_d2 = knn_search(X, Y, 7)
    np.testing.assert_array_equal(idx, ref_idx)
    np.testing.assert_allclose(d2, ref_d2, rtol=1e-12)
    subset = np.stack([rng.choice(300, 40, replace=False) for _ in range(200)])
    idx, d2 = knn_among(X, Y, subset, 5)
    for j in range(200):  # exactly the 5 nearest of the row's own candidates, exact distances
        cand = subset[j]
        dist = ((X[j] - Y[cand]) ** 2).sum(axis=1)
        np.testing.assert_array_equal(idx[j], cand[np.argsort(dist)[:5]])
        np.testing.assert_allclose(d2[j], np.sort(dist)[:5], rtol=1e-12)


def test_support_with_complete_candidates_equals_the_global_support():
    rng = np.random.default_rng(4)
    X, Y = rng.normal(size=(120, 8)), rng.normal(size=(150, 8))
    full = knn_support(X, Y, 6, "uncovered")
    cand = (np.tile(np.arange(150), (120, 1)), np.tile(np.arange(120), (150, 1)))
    local = knn_support(X, Y, 6, "uncovered", cand)
    np.testing.assert_array_equal(full.rows, local.rows)
    np.testing.assert_array_equal(full.cols, local.cols)
    np.testing.assert_allclose(full.cost, local.cost, rtol=1e-12)


def test_support_assembly_is_sorted_unique_and_its_column_order_is_a_stable_sort():
    rng = np.random.default_rng(9)
    X, Y = rng.normal(size=(300, 6)), rng.normal(size=(260, 6))
    with_repeats = (rng.integers(0, 260, size=(300, 15)), rng.integers(0, 300, size=(260, 15)))
    distinct = (np.stack([rng.choice(260, 15, replace=False) for _ in range(300)]),
                np.stack([rng.choice(300, 15, replace=False) for _ in range(260)]))
    for candidates in (None, with_repeats, distinct):
        for reverse in ("off", "uncovered", "full"):
            s = knn_support(X, Y, 6, reverse, candidates)
            keys = s.rows * s.m + s.cols
            assert np.all(np.diff(keys) > 0)  # sorted by (row, col), no repeated entry
            np.testing.assert_allclose(s.cost, ((X[s.rows] - Y[s.cols]) ** 2).sum(1), rtol=1e-12)
            np.testing.assert_array_equal(s.col_order, np.argsort(s.cols, kind="stable"))
