"""Nothing in the pipeline holds an n x m dense array: on a 50k-vertex pair, IFM* (farthest-point
samples, then the fast Sinkhorn dense recovery on all vertices) and the chunked nearest-neighbour
search stay far below the memory of one such array (10 GB in float32), measured with tracemalloc
(numpy reports its buffers to it). Timings are not asserted; benchmarks/scale.py measures them."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from meshes import bumpy_torus, permuted_copy

from corrkit.ifm import ifm_refiner
from corrkit.maps import InitialMap, nearest_neighbors
from corrkit.shape import Shape

N_MAJOR, N_MINOR = 250, 200  # 50,000 vertices
ONE_DENSE = 50_000 * 50_000 * 4


def _peak(fn):
    tracemalloc.start()
    try:
        out = fn()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.fixture(scope="module")
def pair():
    V, F = bumpy_torus(N_MAJOR, N_MINOR)
    V2, F2, perm = permuted_copy(V, F, seed=3)
    return Shape(V, F, "src"), Shape(V2, F2, "tgt"), perm


@pytest.fixture
def one_thread(monkeypatch):
    """Memory does not depend on threads; on 2 shared cores, one BLAS thread was 3x faster here."""
    import corrkit.threads

    monkeypatch.setattr(corrkit.threads, "available_cores", lambda: 1)


def test_ifm_star_on_a_50k_pair_never_allocates_n_by_m(pair, monkeypatch, one_thread):
    monkeypatch.setenv("CORRKIT_NO_CACHE", "1")
    source, target, perm = pair
    n, m = target.n_vertices, source.n_vertices
    assert n == m == 50_000

    def run():
        # eigenbases (ARPACK workspace), sampled iterations and the dense Sinkhorn recovery, all traced
        init = InitialMap(C=np.eye(8))
        states = list(ifm_refiner(source, target, init, k_max=12, k_step=4, samples=200))
        return states[-1].p2p

    p2p, peak = _peak(run)
    assert p2p.shape == (n,) and p2p.min() >= 0 and p2p.max() < m
    # (n + m) x k arrays and kNN supports are tens of MB; score blocks a few MB.
    assert peak < 600e6, f"peak traced memory {peak / 1e6:.0f} MB"
    assert peak < ONE_DENSE / 16


def test_nearest_neighbours_are_chunked(one_thread):
    rng = np.random.default_rng(0)
    X, Y = rng.standard_normal((50_000, 6)), rng.standard_normal((10_000, 6))
    idx, peak = _peak(lambda: nearest_neighbors(X, Y))
    # float32 inputs with an extra column (1.4 + 0.3 MB), the result (0.4 MB), one ~4 MB score block;
    # the whole 50k x 10k score matrix would be 2 GB
    assert peak < 30e6, f"peak traced memory {peak / 1e6:.0f} MB"
    probe = rng.choice(50_000, 50, replace=False)
    brute = np.argmin(((X[probe, None, :] - Y[None]) ** 2).sum(-1), axis=1)
    assert np.mean(idx[probe] == brute) >= 0.98  # float32 may swap near-ties


# --- the eigensolver's factorisation: cholespy by default when installed, SuperLU otherwise -----------


def _small():
    V, F = bumpy_torus(30, 14)
    return Shape(V, F).laplacian


def test_eigensolver_choice_and_fallback(monkeypatch):
    import sys

    from corrkit import spectral

    monkeypatch.delenv("CORRKIT_EIGEN_SOLVER", raising=False)
    with pytest.raises(ValueError, match="unknown eigen solver"):
        spectral.available_eigen_solver("arpack-magic")
    monkeypatch.setenv("CORRKIT_EIGEN_SOLVER", "superlu")
    assert spectral.available_eigen_solver() == "superlu"
    monkeypatch.delenv("CORRKIT_EIGEN_SOLVER")
    monkeypatch.setitem(sys.modules, "cholespy", None)  # as if not installed
    assert spectral.available_eigen_solver() == "superlu"
    monkeypatch.delitem(sys.modules, "cholespy")
    # Small meshes use SuperLU whatever is installed (it was as fast or faster there).
    assert spectral.available_eigen_solver(None, spectral.CHOLESPY_MIN_VERTICES - 1) == "superlu"
    W, A = _small()
    evals, evecs = spectral.laplacian_eigenbasis(W, A, 10)
    assert np.isfinite(evals).all() and abs(evals[0]) < 1e-8


def test_cholespy_and_superlu_agree(monkeypatch):
    pytest.importorskip("cholespy")
    from corrkit import spectral

    W, A = _small()
    e1, v1 = spectral.laplacian_eigenbasis(W, A, 20, solver="cholespy")
    e2, v2 = spectral.laplacian_eigenbasis(W, A, 20, solver="superlu")
    np.testing.assert_allclose(e1, e2, rtol=1e-9, atol=1e-10)
    overlap = np.abs(v1.T @ (A.diagonal()[:, None] * v2))
    assert np.allclose(overlap.max(axis=1), 1.0, atol=1e-6)  # same eigenvectors up to sign (torus: no repeats)


def test_a_failed_cholesky_falls_back_to_superlu(monkeypatch):
    pytest.importorskip("cholespy")
    from corrkit import spectral

    def broken(M):
        raise np.linalg.LinAlgError("not positive definite")

    monkeypatch.setattr(spectral, "_cholespy_inverse", broken)
    W, A = _small()
    evals, _ = spectral.laplacian_eigenbasis(W, A, 10, solver="cholespy")
    assert np.isfinite(evals).all()


def test_superlu_symmetric_factorisation_falls_back_to_scipys_own(monkeypatch):
    import scipy.sparse.linalg as sla

    from corrkit import spectral

    W, A = _small()
    ref, _ = spectral.laplacian_eigenbasis(W, A, 10, solver="superlu")
    real = sla.splu

    def picky(M, *args, **kwargs):
        if kwargs.get("permc_spec") == "MMD_AT_PLUS_A":
            raise RuntimeError("Factor is exactly singular")
        return real(M, *args, **kwargs)

    monkeypatch.setattr(sla, "splu", picky)
    evals, _ = spectral.laplacian_eigenbasis(W, A, 10, solver="superlu")
    np.testing.assert_allclose(evals, ref, rtol=1e-9, atol=1e-10)
