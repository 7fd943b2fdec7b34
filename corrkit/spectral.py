"""Laplace-Beltrami eigenbases: solver, sign convention and an on-disk cache."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

CACHE_VERSION = "eig-v1"


def fix_signs(evecs: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """Deterministic signs: each column gets a positive mass-weighted third moment.

    Columns whose third moment vanishes (odd-symmetric functions) fall back to making the entry of
    largest magnitude positive. Operates in place and returns ``evecs``.
    """
    third = (mass[:, None] * evecs**3).sum(axis=0)
    scale = np.abs(evecs).max(axis=0) ** 3 * mass.sum()
    use_third = np.abs(third) > 1e-6 * np.maximum(scale, 1e-300)
    peak = evecs[np.abs(evecs).argmax(axis=0), np.arange(evecs.shape[1])]
    signs = np.where(use_third, np.sign(third), np.sign(peak))
    signs[signs == 0] = 1.0
    evecs *= signs
    return evecs


#: Factorisations of ``W - sigma A`` for the shift-invert Lanczos solve, fastest first.
EIGEN_SOLVERS = ("cholespy", "superlu")
# Below this size SuperLU was as fast or faster (docs/scale_eigensolvers.md: 0.68x at 5k, 1.18x at 20k).
CHOLESPY_MIN_VERTICES = 10_000


def available_eigen_solver(preferred: str | None = None, n_vertices: int | None = None) -> str:
    """The factorisation used by :func:`laplacian_eigenbasis`.

    ``preferred`` (or the environment variable ``CORRKIT_EIGEN_SOLVER``) picks one of
    :data:`EIGEN_SOLVERS`; by default (``auto``) the sparse Cholesky of ``cholespy`` (the optional
    ``scale`` extra) for meshes of at least :data:`CHOLESPY_MIN_VERTICES` vertices when it is
    installed (1.2-1.75x faster at 20k-150k in ``benchmarks/eigensolvers.py``), else scipy's SuperLU
    with a symmetric ordering.
    """
    choice = preferred or os.environ.get("CORRKIT_EIGEN_SOLVER") or "auto"
    if choice not in ("auto", *EIGEN_SOLVERS):
        raise ValueError(f"unknown eigen solver {choice!r} (known: auto, {', '.join(EIGEN_SOLVERS)})")
    if choice == "auto" and n_vertices is not None and n_vertices < CHOLESPY_MIN_VERTICES:
        return "superlu"
    if choice in ("auto", "cholespy"):
        try:
            import cholespy  # noqa: F401
        except ImportError:
            return "superlu"
        return "cholespy"
    return choice


def _cholespy_inverse(M: sp.spmatrix) -> sla.LinearOperator:
    """``M^{-1}`` as a linear operator from a sparse Cholesky factorisation (cholespy, CPU)."""
    import cholespy

    C = sp.coo_matrix(M)
    n = C.shape[0]
    solver = cholespy.CholeskySolverD(n, C.row.astype(np.int32), C.col.astype(np.int32),
                                      C.data.astype(np.float64), cholespy.MatrixType.COO)

    def solve(b: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(b, dtype=np.float64)
        x = np.empty_like(b)
        solver.solve(b, x)
        return x

    probe = solve(np.ones(n))  # a failed factorisation shows up as non-finite solutions
    if not np.isfinite(probe).all():
        raise np.linalg.LinAlgError("cholespy factorisation is not usable (matrix not positive definite?)")
    return sla.LinearOperator((n, n), matvec=solve, matmat=solve, dtype=np.float64)


def spd_lu(M: sp.spmatrix):
    """Sparse LU (SuperLU) of a symmetric positive definite matrix: symmetric ordering, no pivoting.

    5-45% faster than the default COLAMD ordering with pivoting (benchmarks/eigensolvers.py; the
    IFM heat smoother at 5k: 17 -> 13 ms). Raises RuntimeError if the factorisation fails.
    """
    return sla.splu(sp.csc_matrix(M), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                    options={"SymmetricMode": True})


def _superlu_inverse(M: sp.spmatrix) -> sla.LinearOperator | None:
    """``M^{-1}`` by SuperLU with a symmetric ordering and no pivoting (``M`` is positive definite).

    5-45% faster than the COLAMD ordering with pivoting that ``eigsh(sigma=...)`` uses by itself
    (benchmarks/eigensolvers.py); None if this factorisation fails.
    """
    try:
        lu = spd_lu(M)
    except RuntimeError:
        return None
    n = M.shape[0]
    return sla.LinearOperator((n, n), matvec=lu.solve, matmat=lu.solve, dtype=np.float64)


def laplacian_eigenbasis(
    W: sp.spmatrix, A: sp.spmatrix, k: int, solver: str | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` smallest eigenpairs of ``W phi = lambda A phi``.

    Uses shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) around a small negative shift, so the
    singular ``W`` is never factorised as is. ``W - sigma A`` is factorised by ``solver`` (see
    :func:`available_eigen_solver`: cholespy's sparse Cholesky for large meshes when installed, falling back
    to scipy's SuperLU if it is missing or the factorisation fails). Returns ``(evals, evecs)``:
    ``evals`` ascending, shape ``(k,)``, the first clipped to 0; ``evecs`` shape ``(n, k)``,
    A-orthonormal (``evecs.T @ A @ evecs = I``) with :func:`fix_signs` applied. Deterministic.
    """
    n = W.shape[0]
    k = int(k)
    if k < 1:
        raise ValueError("k must be positive")
    if k >= n - 1:
        evals, evecs = _dense_eigh(W, A)
        evals, evecs = evals[:k], evecs[:, :k]
    else:
        mass = A.diagonal()
        scale = float(np.median(W.diagonal() / mass))
        sigma = -1e-6 * max(scale, 1e-12)
        v0 = np.ones(n) + 1e-3 * np.cos(np.arange(n))  # fixed start vector: reproducible runs
        Wc, Ac = W.tocsc(), A.tocsc()
        opinv = None
        if available_eigen_solver(solver, n) == "cholespy":
            try:
                opinv = _cholespy_inverse(Wc - sigma * Ac)
            except (np.linalg.LinAlgError, RuntimeError, ValueError):
                opinv = None  # SuperLU below
        if opinv is None:
            opinv = _superlu_inverse(Wc - sigma * Ac)  # None: scipy's own SuperLU inside eigsh
        evals, evecs = sla.eigsh(Wc, k=k, M=Ac, sigma=sigma, which="LM", v0=v0, OPinv=opinv)
        order = np.argsort(evals)
        evals, evecs = evals[order], evecs[:, order]
    mass = A.diagonal()
    # Re-orthonormalise against A (eigsh's vectors are A-orthonormal to ~1e-10 already).
    gram = evecs.T @ (mass[:, None] * evecs)
    chol = np.linalg.cholesky(gram)
    evecs = np.linalg.solve(chol, evecs.T).T
    evals = np.maximum(evals, 0.0)
    evals[0] = 0.0 if abs(evals[0]) < 1e-8 * max(abs(evals[-1]), 1.0) else evals[0]
    return evals, fix_signs(evecs, mass)


def _dense_eigh(W: sp.spmatrix, A: sp.spmatrix) -> tuple[np.ndarray, np.ndarray]:
    import scipy.linalg

    return scipy.linalg.eigh(W.toarray(), A.toarray())


def mesh_key(V: np.ndarray, F: np.ndarray, operator: str = "") -> str:
    """Content hash of a mesh (positions and triangles), used as the cache key.

    ``operator`` names a Laplacian other than the cotangent one (e.g. ``robust``), so that each
    operator's eigenbasis has its own entry; the cotangent key is unchanged by it.
    """
    h = hashlib.sha256()
    h.update(CACHE_VERSION.encode())
    if operator:
        h.update(operator.encode())
    for arr in (np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64)):
        h.update(str(arr.shape).encode())
        h.update(arr.tobytes())
    return h.hexdigest()[:32]


def cache_dir() -> Path | None:
    """Directory of the eigenbasis cache (``CORRKIT_CACHE_DIR``, default ``~/.cache/corrkit``).

    Returns None when caching is disabled with ``CORRKIT_NO_CACHE=1``.
    """
    if os.environ.get("CORRKIT_NO_CACHE", "") not in ("", "0"):
        return None
    root = os.environ.get("CORRKIT_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "corrkit"
    )
    return Path(root) / "eigen"


def _entries(directory: Path, key: str) -> list[tuple[int, Path]]:
    found = []
    for p in directory.glob(f"{key}_k*.npz"):
        try:
            found.append((int(p.stem.rsplit("_k", 1)[1]), p))
        except ValueError:
            continue
    return sorted(found)


def load_cached(key: str, k: int, n: int, mass: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """A cached eigenbasis with at least ``k`` pairs for mesh ``key``, truncated to ``k``.

    A file that is unreadable, of the wrong shape, non-finite or not A-orthonormal is deleted and
    ignored (it will be recomputed), never trusted.
    """
    directory = cache_dir()
    if directory is None or not directory.is_dir():
        return None
    for kk, p in _entries(directory, key):
        if kk < k:
            continue
        try:
            with np.load(p, allow_pickle=False) as data:
                evals, evecs = data["evals"], data["evecs"]
            ok = (
                evals.shape == (kk,)
                and evecs.shape == (n, kk)
                and np.isfinite(evals).all()
                and np.isfinite(evecs).all()
            )
            if ok:
                ev = evecs[:, :k]
                gram = ev.T @ (mass[:, None] * ev)
                ok = np.abs(gram - np.eye(k)).max() < 1e-6
            if ok:
                return evals[:k].copy(), np.ascontiguousarray(evecs[:, :k])
        except Exception:
            pass
        try:
            p.unlink()
        except OSError:
            pass
    return None


def store_cached(key: str, evals: np.ndarray, evecs: np.ndarray) -> None:
    """Write an eigenbasis atomically (temporary file, then rename); failures are ignored."""
    directory = cache_dir()
    if directory is None:
        return
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, evals=evals, evecs=evecs)
        os.replace(tmp, directory / f"{key}_k{len(evals)}.npz")
    except OSError:
        try:
            os.unlink(tmp)  # type: ignore[possibly-undefined]
        except (OSError, UnboundLocalError):
            pass
