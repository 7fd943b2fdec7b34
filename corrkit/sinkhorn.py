"""Fast Sinkhorn filter: entropic matrix scaling on a sparse k-nearest-neighbour kernel.

Implements the pointwise-map recovery of Pai et al., "Fast Sinkhorn Filters: Using Matrix Scaling
for Non-Rigid Shape Correspondence with Functional Maps", CVPR 2021, as used by Liu et al. 2022
(Algorithm 1, line 5) to solve Eq. (11).

Given embeddings ``X`` (n x d, one row per *target* vertex) and ``Y`` (m x d, one row per
*source* vertex), the kernel ``K[j, i] = exp(-||X_j - Y_i||^2 / eps)`` is kept only on a sparse
support: the ``k`` nearest source rows of every target row (chunked BLAS, no dense n x m array),
plus, for source rows that no target row reached (or for every source row with
``reverse="full"``), their ``k`` nearest target rows. Sinkhorn's iterations ``u = log a - LSE_i(log
K + v)``, ``v = log b - LSE_j(log K + u)`` run as sparse products on a stabilised kernel (the
scalings are absorbed into log-domain potentials before they leave ``e^{+-50}``, and any update
whose sums would underflow is done by log-sum-exp, so nothing overflows), for a fixed number
of iterations or until the row marginals match within ``tol`` (the column marginals are exact
after every iteration). The pointwise map is read off the scaled plan ``P = diag(e^u) K
diag(e^v)``: ``p2p[j] = argmax_i P[j, i]`` (the source vertex of target vertex j, corrkit's
convention).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

#: Candidates that restrict a pointwise search: ``(fwd, rev)``, see :func:`knn_support`.
Candidates = tuple[np.ndarray, np.ndarray | Callable[[np.ndarray], np.ndarray]]

@dataclass
class SparseCost:
    """A sparse cost matrix on the kNN support, entries sorted by (row, col).

    ``rows`` index targets (n), ``cols`` sources (m); ``cost`` holds squared embedding distances.
    """

    rows: np.ndarray
    cols: np.ndarray
    cost: np.ndarray
    n: int
    m: int

    def __post_init__(self):
        self.row_counts = np.bincount(self.rows, minlength=self.n)
        self.row_starts = np.concatenate([[0], np.cumsum(self.row_counts)[:-1]])
        # Entries in column-major order, rows ascending within a column (a stable sort by column),
        # by scipy's O(nnz) CSR -> CSC conversion of the entry numbers.
        numbers = sp.csr_matrix((np.arange(len(self.cols), dtype=np.float64), self.cols,
                                 np.concatenate([[0], np.cumsum(self.row_counts)])), shape=(self.n, self.m))
        self.col_order = numbers.tocsc().data.astype(np.int64)
        self.col_counts = np.bincount(self.cols, minlength=self.m)
        self.col_starts = np.concatenate([[0], np.cumsum(self.col_counts)[:-1]])

    @property
    def nnz(self) -> int:
        """Number of stored entries."""
        return len(self.cost)


def knn_blas(
    query: np.ndarray, data: np.ndarray, k: int, chunk: int | None = None, threads: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest rows of ``data (p, d)`` for each row of ``query (q, d)``, by chunked float32 BLAS.

    Same contract as :func:`corrkit.maps.knn_search` (``(indices (q, k) int64, squared distances
    (q, k) float64)``, sorted by distance) but faster: scores ``|y|^2 - 2 x.y`` in float32, and a
    block pre-selection: the columns are cut into blocks of about ``sqrt(p / k)`` (interleaved:
    block b holds columns b, b + nb, ...); the ``k``
    nearest rows lie in the ``k`` blocks with the smallest minima (a block holding one of the k
    nearest has its minimum below the k-th distance, and at most k-1 other blocks can), so only
    those ``k`` blocks are partitioned. The returned distances are recomputed exactly in float64.
    Ranking in float32 may swap near-ties (relative gap ~1e-6).
    """
    from .threads import in_row_blocks, threads_for_product

    q, p = len(query), len(data)
    k = int(min(k, p))
    X = np.ascontiguousarray(query, dtype=np.float64)
    Y = np.ascontiguousarray(data, dtype=np.float64)
    X32, Y32 = X.astype(np.float32), Y.astype(np.float32)
    B = max(1, int(np.sqrt(p / max(k, 1))))
    nb = -(-p // B)
    sq = np.full(nb * B, np.inf, dtype=np.float32)
    sq[:p] = np.einsum("ij,ij->i", Y32, Y32)
    Yp = np.zeros((nb * B, Y.shape[1]), dtype=np.float32)
    Yp[:p] = Y32
    if chunk is None:
        chunk = max(1, int(4_000_000 // max(nb * B, 1)))
    idx = np.empty((q, k), dtype=np.int64)
    nthreads = threads if threads is not None else threads_for_product(q, p, X.shape[1])
    kb = min(k, nb)

    def rows(first: int, last: int) -> None:
        for start in range(first, last, chunk):
            stop = min(start + chunk, last)
            c = stop - start
            S = X32[start:stop] @ Yp.T
            S *= -2.0
            S += sq
            Sb = S.reshape(c, B, nb)  # block b holds the columns b, b + nb, b + 2 nb, ...
            bmin = Sb.min(axis=1)
            if kb < nb:
                blocks = np.argpartition(bmin, kb - 1, axis=1)[:, :kb]
            else:
                blocks = np.broadcast_to(np.arange(nb), (c, nb))
            cand = Sb[np.arange(c)[:, None, None], np.arange(B)[None, :, None], blocks[:, None, :]].reshape(c, -1)
            cand_idx = (blocks[:, None, :] + nb * np.arange(B)[None, :, None]).reshape(c, -1)
            if k < cand.shape[1]:
                part = np.argpartition(cand, k - 1, axis=1)[:, :k]
            else:
                part = np.broadcast_to(np.arange(cand.shape[1]), (c, cand.shape[1]))
            vals = np.take_along_axis(cand, part, axis=1)
            order = np.argsort(vals, axis=1, kind="stable")
            idx[start:stop] = np.take_along_axis(np.take_along_axis(cand_idx, part, axis=1), order, axis=1)

    in_row_blocks(q, rows, nthreads)
    return _exact_sorted(X, Y, idx)


def _exact_sorted(query: np.ndarray, data: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``idx (q, k)`` re-sorted by exact float64 squared distances, and those distances.

    In row blocks of about 2 MB: the whole ``(q, k, d)`` difference array would be gigabytes at
    150k rows, and cache-sized blocks are faster (measured 25 -> 14 ms at 5k x 10 x 103).
    """
    from .threads import in_row_blocks, thread_budget_size

    dist = np.empty(idx.shape)
    step = max(1, int(250_000 // max(idx.shape[1] * query.shape[1], 1)))

    def rows(first: int, last: int) -> None:
        for start in range(first, last, step):
            stop = min(start + step, last)
            diff = data[idx[start:stop]]
            diff -= query[start:stop, None, :]
            dist[start:stop] = np.einsum("qkd,qkd->qk", diff, diff)

    in_row_blocks(len(query), rows, thread_budget_size() if idx.size * query.shape[1] > 1e6 else 1)
    order = np.argsort(dist, axis=1, kind="stable")
    return np.take_along_axis(idx, order, axis=1), np.take_along_axis(dist, order, axis=1)


def knn_among(query: np.ndarray, data: np.ndarray, candidates: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest rows of ``data`` for each row of ``query``, searched among ``candidates (q, c)`` only.

    Same return contract as :func:`knn_blas` (indices into ``data`` and exact float64 squared
    distances, sorted; ranked in float32 like it). Cost ``O(q c d)``, in row chunks, instead of
    ``O(q p d)``.
    """
    from .threads import in_row_blocks, thread_budget_size

    query = np.asarray(query, dtype=np.float64)
    data = np.asarray(data, dtype=np.float64)
    candidates = np.asarray(candidates, dtype=np.int64)
    k = int(min(k, candidates.shape[1]))
    q32, d32 = query.astype(np.float32), data.astype(np.float32)
    sq = np.einsum("ij,ij->i", d32, d32)
    idx = np.empty((len(query), k), dtype=np.int64)
    # ~2 MB gathered float32 blocks (~150 rows at 32 x 103): the gather dominates; keep it in cache.
    step = max(1, int(500_000 // max(candidates.shape[1] * query.shape[1], 1)))

    def rows(first: int, last: int) -> None:
        for start in range(first, last, step):
            stop = min(start + step, last)
            cand = candidates[start:stop]
            score = np.matmul(np.take(d32, cand, axis=0), q32[start:stop, :, None])[..., 0]
            score *= -2.0
            score += sq[cand]
            part = np.argpartition(score, k - 1, axis=1)[:, :k] if k < score.shape[1] else np.argsort(score, axis=1)
            idx[start:stop] = np.take_along_axis(cand, part, axis=1)

    in_row_blocks(len(query), rows, thread_budget_size() if candidates.size * query.shape[1] > 1e6 else 1)
    return _exact_sorted(query, data, idx)


def knn_support(
    X: np.ndarray, Y: np.ndarray, k: int = 10, reverse: str = "uncovered",
    candidates: Candidates | None = None,
) -> SparseCost:
    """Sparse squared-distance support between target rows ``X (n, d)`` and source rows ``Y (m, d)``.

    Every target row gets its ``k`` nearest source rows (:func:`knn_blas`). With
    ``reverse="uncovered"`` (default) every source row that no target row reached gets its ``k``
    nearest target rows, so all rows and columns have entries; ``"full"`` adds that for every
    source row (a symmetric support); ``"off"`` adds nothing. ``candidates = (fwd (n, c), rev (m, c))``
    restricts each target row's search to ``fwd`` source rows and each source row's to ``rev``
    target rows (:func:`knn_among`): a local search when the candidates come from a good guess.
    ``rev`` may be a function of the source rows that need a reverse search, returning their
    ``(len(need), c)`` candidates, so only those are computed.
    """
    if reverse not in ("off", "uncovered", "full"):
        raise ValueError(f"unknown reverse mode {reverse!r}")
    X = np.asarray(X, dtype=np.float64)
    Y = np.asarray(Y, dtype=np.float64)
    n, m = len(X), len(Y)
    if candidates is None:
        idx, d2 = knn_blas(X, Y, k)
    else:
        idx, d2 = knn_among(X, Y, candidates[0], k)
    rev = None  # (rows, cols, costs) of the reverse entries
    if reverse != "off":
        if reverse == "full":
            need = np.arange(m)
        else:
            hit = np.zeros(m, dtype=bool)
            hit[idx.ravel()] = True
            need = np.flatnonzero(~hit)
        if len(need):
            if candidates is None:
                ridx, rd2 = knn_blas(Y[need], X, k)
            else:
                cand = candidates[1](need) if callable(candidates[1]) else candidates[1][need]
                ridx, rd2 = knn_among(Y[need], X, cand, k)
            rev = (ridx.ravel(), np.repeat(need, ridx.shape[1]), rd2.ravel())
    if reverse != "full":
        merged = _merge_sorted_support(idx, d2, rev, m)
        if merged is not None:
            return SparseCost(merged[0] // m, merged[0] % m, merged[1], n, m)
    r, c, w = np.repeat(np.arange(n), idx.shape[1]), idx.ravel(), d2.ravel()
    if rev is not None:
        r, c, w = (np.concatenate(pair) for pair in zip((r, c, w), rev, strict=True))
    key = r * m + c
    key, first = np.unique(key, return_index=True)  # sorted by (row, col), duplicates dropped
    return SparseCost(key // m, key % m, w[first], n, m)


def _merge_sorted_support(idx, d2, rev, m: int):
    """``(keys, costs)`` sorted by ``key = row * m + col``, without a global sort; None if duplicates.

    The forward entries come row by row (``idx (n, k)``, costs ``d2``), so sorting each row's
    columns sorts them; the reverse entries ``rev = (rows, cols, costs)`` or None (columns no row
    reached, so never a forward entry) are few and are merged in. Equal to the ``np.unique``
    assembly whenever no (row, col) pair repeats.
    """
    n, k = idx.shape
    order = np.argsort(idx, axis=1, kind="stable")
    cols = np.take_along_axis(idx, order, axis=1)
    if k > 1 and (cols[:, 1:] == cols[:, :-1]).any():  # repeated candidates: let np.unique drop them
        return None
    keys = (np.arange(n)[:, None] * m + cols).ravel()
    costs = np.take_along_axis(d2, order, axis=1).ravel()
    if rev is not None:
        rkeys = rev[0] * m + rev[1]
        rorder = np.argsort(rkeys, kind="stable")
        rkeys, rcosts = rkeys[rorder], rev[2][rorder]
        if len(rkeys) > 1 and (rkeys[1:] == rkeys[:-1]).any():
            return None
        at = np.searchsorted(keys, rkeys)
        keys, costs = np.insert(keys, at, rkeys), np.insert(costs, at, rcosts)
    return keys, costs


def _segment_lse(vals: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Log-sum-exp of consecutive segments (every segment non-empty)."""
    mx = np.maximum.reduceat(vals, starts)
    s = np.add.reduceat(np.exp(vals - np.repeat(mx, counts)), starts)
    return mx + np.log(s)


@dataclass
class SinkhornResult:
    """Log scalings of a sparse Sinkhorn run: plan ``P[j, i] = exp(u_j + logK_ji + v_i)``."""

    support: SparseCost
    log_kernel: np.ndarray
    u: np.ndarray
    v: np.ndarray
    iterations: int
    marginal_error: float
    epsilon: float

    def plan(self) -> sp.csr_matrix:
        """The scaled plan as an ``(n, m)`` CSR matrix (target x source)."""
        s = self.support
        vals = np.exp(self.u[s.rows] + self.log_kernel + self.v[s.cols])
        return sp.csr_matrix((vals, (s.rows, s.cols)), shape=(s.n, s.m))

    def p2p(self) -> np.ndarray:
        """``argmax_i P[j, i]`` for every target row j, ``(n,)`` int64 (ties: smallest source index)."""
        s = self.support
        score = self.log_kernel + self.v[s.cols]  # u_j is constant along a row
        mx = np.maximum.reduceat(score, s.row_starts)
        at_max = np.flatnonzero(score >= np.repeat(mx, s.row_counts))
        r = s.rows[at_max]
        first = at_max[np.concatenate([[True], r[1:] != r[:-1]])]
        return s.cols[first].astype(np.int64)


def _normalised(w: np.ndarray | None, size: int) -> np.ndarray:
    if w is None:
        return np.full(size, 1.0 / size)
    w = np.asarray(w, dtype=np.float64).ravel()
    if w.shape != (size,) or (w <= 0).any():
        raise ValueError("marginal weights must be positive, one per row/column")
    return w / w.sum()


_TINY = 1e-200  # a kernel row/column sum below this is treated in the log domain (no subnormals)
_ABSORB = 50.0  # absorb the scalings into the kernel once |log alpha| or |log beta| exceeds this


def sinkhorn(
    support: SparseCost,
    a: np.ndarray | None = None,
    b: np.ndarray | None = None,
    epsilon: float = 0.1,
    relative: bool = True,
    n_iter: int = 50,
    tol: float = 0.0,
    check_every: int = 5,
) -> SinkhornResult:
    """Stabilised Sinkhorn scaling of ``exp(-cost / eps)`` on a sparse support.

    ``a (n,)`` and ``b (m,)`` are the target and source marginals (default uniform; normalised to
    sum 1). Source columns without entries are dropped from ``b`` (renormalised). With ``relative``
    (default), ``eps = epsilon * mean(cost)``, a scale-free choice; otherwise ``eps = epsilon``.
    Stops after ``n_iter`` iterations or when the L1 error of the row marginals is below ``tol``
    (checked every ``check_every`` iterations; ``tol = 0`` runs all iterations).

    The iterates are those of the log-domain updates ``u = log a - LSE_i(log K + v)``, ``v = log b
    - LSE_j(log K + u)`` from ``v = 0``, computed as sparse products: the plan is kept as
    ``diag(alpha) K~ diag(beta)`` with ``K~ = exp(log K + f + g)``; the potentials ``(f, g)`` absorb
    ``log alpha``/``log beta`` whenever those leave ``[-50, 50]``, and an update whose kernel sums
    would underflow is done exactly in the log domain instead (absorption, Schmitzer 2019). So
    nothing overflows or underflows, at the cost of two sparse products per iteration.
    """
    s = support
    if (s.row_counts == 0).any():
        raise ValueError("every target row needs at least one kernel entry")
    a = _normalised(a, s.n)
    b = _normalised(b, s.m)
    covered = s.col_counts > 0
    if not covered.all():
        b = np.where(covered, b, 0.0)
        b /= b.sum()
    scale = float(np.mean(s.cost)) if relative else 1.0
    eps = float(epsilon) * (scale if scale > 0 else 1.0)
    if eps <= 0:
        raise ValueError("epsilon must be positive")
    logK = -s.cost / eps
    loga = np.log(a)
    with np.errstate(divide="ignore"):
        logb = np.log(b)
    cstarts, ccounts = s.col_starts[covered], s.col_counts[covered]
    logK_c = logK[s.col_order]
    rows_c = s.rows[s.col_order]
    b_c = b[covered]

    def log_rows(v: np.ndarray) -> np.ndarray:
        return loga - _segment_lse(logK + v[s.cols], s.row_starts, s.row_counts)

    def log_cols(u: np.ndarray) -> np.ndarray:
        v = np.zeros(s.m)
        v[covered] = logb[covered] - _segment_lse(logK_c + u[rows_c], cstarts, ccounts)
        return v

    row_ptr = np.concatenate([[0], np.cumsum(s.row_counts)])
    col_ptr = np.concatenate([[0], np.cumsum(s.col_counts)])
    Kr = sp.csr_matrix((np.empty(s.nnz), s.cols, row_ptr), shape=(s.n, s.m))
    Kc = sp.csr_matrix((np.empty(s.nnz), rows_c, col_ptr), shape=(s.m, s.n))  # K~ transposed

    def restart(f: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Potentials ``(f, g)`` with unit scalings: ``K~ = exp(log K + f + g)`` recomputed."""
        data = np.exp(logK + f[s.rows] + g[s.cols])
        Kr.data[:] = data
        Kc.data[:] = data[s.col_order]
        return f, g, np.ones(s.n), np.ones(s.m)

    # Potentials (f, g) with alpha = beta = 1 represent u = f, v = g; f = -row max keeps every
    # row's largest kernel entry at 1 (v = 0 is the log-domain start).
    f, g, alpha, beta = restart(-np.maximum.reduceat(logK, s.row_starts), np.zeros(s.m))
    err = float("nan")
    it = 0
    for it in range(1, int(n_iter) + 1):
        rs = Kr @ beta
        if rs.min() > _TINY:
            alpha = a / rs
        else:
            f, g, alpha, beta = restart(log_rows(g + np.log(beta)), g + np.log(beta))
        cs = (Kc @ alpha)[covered]
        if cs.min() > _TINY:
            beta[covered] = b_c / cs
        else:
            f, g, alpha, beta = restart(f + np.log(alpha), log_cols(f + np.log(alpha)))
        if max(alpha.max(), beta.max(), 1.0 / alpha.min(), 1.0 / beta[covered].min()) > np.exp(_ABSORB):
            f, g, alpha, beta = restart(f + np.log(alpha), g + np.log(beta))
        if tol > 0 and (it % check_every == 0 or it == n_iter):
            err = float(np.abs(alpha * (Kr @ beta) - a).sum())
            if err < tol:
                break
    if not np.isfinite(err):
        err = float(np.abs(alpha * (Kr @ beta) - a).sum())
    u = f + np.log(alpha)
    v = g + np.log(beta)
    v[~covered] = -np.inf
    return SinkhornResult(s, logK, u, v, it, err, eps)


def fast_sinkhorn_filter(
    X: np.ndarray,
    Y: np.ndarray,
    k: int = 10,
    epsilon: float = 0.1,
    n_iter: int = 50,
    tol: float = 0.0,
    a: np.ndarray | None = None,
    b: np.ndarray | None = None,
    reverse: str = "uncovered",
    return_result: bool = False,
    candidates: Candidates | None = None,
) -> np.ndarray | tuple[np.ndarray, SinkhornResult]:
    """Pointwise map from target rows ``X (n, d)`` to source rows ``Y (m, d)`` by a sparse Sinkhorn plan.

    Returns ``p2p (n,)`` with ``p2p[j]`` the source row matched to target row j (and the
    :class:`SinkhornResult` if ``return_result``). ``a``/``b`` are the target/source marginals
    (e.g. vertex areas), ``epsilon`` is relative to the mean kernel cost (see :func:`sinkhorn`).
    With ``n_iter = 0`` this is plain nearest neighbour. ``candidates``: see :func:`knn_support`.
    """
    support = knn_support(X, Y, k, reverse, candidates)
    res = sinkhorn(support, a, b, epsilon, True, n_iter, tol)
    p2p = res.p2p()
    return (p2p, res) if return_result else p2p
