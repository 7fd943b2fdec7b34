"""Laplace-Beltrami eigenbases: solver, sign convention and an on-disk cache."""

from __future__ import annotations

import hashlib
import os
import stat
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

#: Part of every mesh's content key, so entries of another layout are never read as this one's.
#: v2: the cache holds the eigenpairs of the unit-area shape (:meth:`corrkit.shape.Shape.eigenbasis`);
#: v1 held those in the mesh's own units.
CACHE_VERSION = "eig-v2-unit-area"


def sign_convention(evecs: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """The sign (+1 or -1) per column that :func:`fix_signs` multiplies it by; ``(k,)``."""
    third = (mass[:, None] * evecs**3).sum(axis=0)
    scale = np.abs(evecs).max(axis=0) ** 3 * mass.sum()
    use_third = np.abs(third) > 1e-6 * np.maximum(scale, 1e-300)
    peak = evecs[np.abs(evecs).argmax(axis=0), np.arange(evecs.shape[1])]
    signs = np.where(use_third, np.sign(third), np.sign(peak))
    signs[signs == 0] = 1.0
    return signs


def fix_signs(evecs: np.ndarray, mass: np.ndarray) -> np.ndarray:
    """Deterministic signs: each column gets a positive mass-weighted third moment.

    Columns whose third moment vanishes (odd-symmetric functions) fall back to making the entry of
    largest magnitude positive. Operates in place and returns ``evecs``.
    """
    evecs *= sign_convention(evecs, mass)
    return evecs


#: Factorisations of ``W - sigma A`` for the shift-invert Lanczos solve, fastest first.
EIGEN_SOLVERS = ("cholespy", "superlu")
# Below this size SuperLU was as fast or faster (docs/studies/scale_eigensolvers.md: 0.68x at 5k, 1.18x at 20k).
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


def spd_lu(M: sp.spmatrix) -> sla.SuperLU:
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
    """Directory of the eigenbasis cache: ``eigen`` under ``CORRKIT_CACHE_DIR`` (default
    ``$XDG_CACHE_HOME/corrkit``, else ``~/.cache/corrkit``).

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


#: Tolerances of the checks of a cache entry (see :func:`check_eigenbasis`).
CACHE_ORTHO_TOL = 1e-6
CACHE_RESIDUAL_TOL = 1e-6
#: Columns checked for A-orthonormality in each entry read (the first, the last and random ones).
CACHE_SPOT_COLUMNS = 8


def check_eigenbasis(evals: np.ndarray, evecs: np.ndarray, mass: np.ndarray, stiffness: sp.spmatrix | None = None,
                     seed: int = 0) -> str | None:
    """What is wrong with an eigenbasis read back from disk, or None if it passes the cheap checks.

    Checks: shapes, finite values, eigenvalues non-negative and ascending (to ``1e-8`` of the
    largest), A-orthonormality of :data:`CACHE_SPOT_COLUMNS` columns against all the others
    (``|phi_i^T A phi_j - delta_ij| < 1e-6``), the sign convention of :func:`fix_signs`, and, with the
    stiffness ``W``, the eigen-equation of every column in the A^-1 norm,
    ``||W phi_j - lambda_j A phi_j||_{A^-1} < 1e-6 lambda_max`` -- the check that catches columns
    permuted or rotated within the basis, which orthonormality cannot see. ``O(nnz(W) k + n k)``.
    """
    n, k = len(mass), len(evals)
    if evals.ndim != 1 or evecs.shape != (n, k) or k == 0:
        return f"shapes {evals.shape} and {evecs.shape} do not fit {n} vertices"
    if evals.dtype.kind != "f" or evecs.dtype.kind != "f":
        return "values are not floating point"
    if not (np.isfinite(evals).all() and np.isfinite(evecs).all()):
        return "NaN or infinite values"
    scale = max(float(np.abs(evals).max()), 1e-300)
    if evals.min() < -1e-8 * scale:
        return "negative eigenvalues"
    if (np.diff(evals) < -1e-8 * scale).any():
        return "eigenvalues out of order"
    rng = np.random.default_rng(seed)
    spots = np.unique(np.r_[0, k - 1, rng.choice(k, size=min(k, max(CACHE_SPOT_COLUMNS - 2, 0)), replace=False)])
    weighted = mass[:, None] * evecs[:, spots]
    gram = weighted.T @ evecs  # (spots, k)
    expected = np.zeros_like(gram)
    expected[np.arange(len(spots)), spots] = 1.0
    if np.abs(gram - expected).max() > CACHE_ORTHO_TOL:
        return "eigenvectors are not A-orthonormal"
    if (sign_convention(evecs, mass) < 0).any():
        return "eigenvector signs do not follow the convention"
    if stiffness is not None:
        inv_mass = 1.0 / np.maximum(mass, 1e-300)
        for start in range(0, k, 32):
            cols = slice(start, min(start + 32, k))
            block = evecs[:, cols]
            r = stiffness @ block - (mass[:, None] * block) * evals[cols]
            res = np.sqrt((inv_mass[:, None] * r**2).sum(axis=0))
            if (res > CACHE_RESIDUAL_TOL * scale).any():
                j = start + int(np.argmax(res))
                return f"column {j} does not solve W phi = lambda A phi (permuted or rotated eigenvectors)"
    return None


def _clean_cache_folder(directory: Path) -> None:
    """Remove temporary files of killed writers (see :func:`corrkit.atomicio.clean_stale_temps`)."""
    from .atomicio import clean_stale_temps

    clean_stale_temps(directory)


def load_cached(key: str, k: int, n: int, mass: np.ndarray,
                stiffness: sp.spmatrix | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """A cached eigenbasis with at least ``k`` pairs for mesh ``key``, truncated to ``k``.

    An entry that is not a regular file, is larger than its shape needs, is unreadable, or fails
    :func:`check_eigenbasis` (with ``stiffness`` ``W``, the eigen-equation too) is deleted and
    ignored (it will be recomputed), never trusted.
    """
    directory = cache_dir()
    if directory is None or not directory.is_dir():
        return None
    _clean_cache_folder(directory)
    for kk, p in _entries(directory, key):
        if kk < k:
            continue
        problem = None
        try:
            st = os.lstat(p)
            if not stat.S_ISREG(st.st_mode):
                problem = "not a regular file"
            elif st.st_size > 8 * kk * (n + 1) + 65536:
                problem = "larger than its shape needs"
            else:
                with np.load(p, allow_pickle=False) as data:
                    evals, evecs = data["evals"], data["evecs"]
                if evals.shape != (kk,) or evecs.shape != (n, kk):
                    problem = "wrong shapes"
                else:
                    evals, evecs = evals[:k], evecs[:, :k]
                    seed = int(hashlib.sha256(key.encode()).hexdigest()[:8], 16)
                    problem = check_eigenbasis(evals, evecs, mass, stiffness, seed=seed)
            if problem is None:
                return evals.astype(np.float64), np.ascontiguousarray(evecs, dtype=np.float64)
        except Exception:  # noqa: BLE001 - any damage: recompute
            pass
        try:
            if os.path.isdir(p) and not os.path.islink(p):
                os.rmdir(p)
            else:
                p.unlink()
        except OSError:
            pass
    return None


def store_cached(key: str, evals: np.ndarray, evecs: np.ndarray) -> None:
    """Write an eigenbasis atomically (:mod:`corrkit.atomicio`); failures are ignored (it is a cache)."""
    from .atomicio import atomic_write
    from .errors import CorrkitError

    directory = cache_dir()
    if directory is None:
        return
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with atomic_write(directory / f"{key}_k{len(evals)}.npz", "wb") as fh:
            np.savez(fh, evals=evals, evecs=evecs)
    except (OSError, CorrkitError):
        pass
