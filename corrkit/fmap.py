"""Estimating an initial functional map from descriptors (a quadratic problem solved exactly).

``C`` is ``(k, k)`` and maps source (M) coefficients to target (N) coefficients. The energy is

    w_desc  * ||C B_M - B_N||^2                       (descriptor preservation)
  + w_lap   * ||C Lambda_M - Lambda_N C||^2            (Laplacian commutativity)
  + w_comm  * sum_p ||C D_M^p - D_N^p C||^2            (descriptor commutativity, Nogneng &
                                                       Ovsjanikov 2017)
  + w_orient* sum_p ||C O_M^p - O_N^p C||^2            (orientation preservation, Ren et al. 2018)

with ``B = Phi^+ F`` the descriptor coefficients, ``D^p = Phi^+ diag(f_p) Phi`` and
``O^p = Phi^+ O_{f_p} Phi`` where ``O_f h = <n x grad f, grad h>``. Every term is quadratic in
``vec(C)``, so the minimiser solves one ``k^2 x k^2`` linear system, built without forming
Kronecker products of the operators themselves.
"""

from __future__ import annotations

import functools
import weakref

import numpy as np
import scipy.sparse as sp


def gradient_operator(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """Per-face gradient of piecewise-linear functions, a sparse ``(3 f, n)`` matrix.

    Row block ``3 t + c`` holds component ``c`` of the gradient on face ``t``; see
    :func:`corrkit.geometry.gradient_operator`, which also returns the face areas.
    """
    from .geometry import gradient_operator as _gradient

    return _gradient(V, F)[0]


def orientation_setup(V: np.ndarray, F: np.ndarray, evecs: np.ndarray) -> dict[str, np.ndarray]:
    """The parts of :func:`orientation_operators` that do not depend on the descriptors (reusable)."""
    V = np.asarray(V, float)
    nf = len(F)
    G = gradient_operator(V, F)
    n_face = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    area = 0.5 * np.linalg.norm(n_face, axis=1)
    unit = n_face / np.maximum(2 * area, 1e-300)[:, None]
    grad_phi = (G @ evecs).reshape(nf, 3, -1)  # (f, 3, k)
    face_phi = evecs[F].mean(axis=1) * area[:, None]  # (f, k): Phi^T A-weighted face average
    return {"G": G, "unit": unit, "grad_phi": grad_phi, "face_phi": face_phi}


def shape_orientation_setup(shape, evecs: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`orientation_setup` of a :class:`~corrkit.shape.Shape`'s unit-area shape, mesh or point cloud.

    On a point cloud the gradient samples are the points: :func:`corrkit.pointcloud.tangent_gradient`
    in the planes of :attr:`~corrkit.shape.Shape.normals` (read from the file or estimated), the
    rotation ``n x grad f`` uses those normals and the point areas (:attr:`~corrkit.shape.Shape.mass`)
    weight the projection.
    """
    if not shape.is_point_cloud:
        return orientation_setup(shape.unit_vertices, shape.faces, evecs)
    from .pointcloud import tangent_gradient

    G = tangent_gradient(shape.unit_vertices, shape.normals)
    grad_phi = (G @ evecs).reshape(shape.n_vertices, 3, -1)
    return {"G": G, "unit": shape.normals, "grad_phi": grad_phi, "face_phi": evecs * shape.mass[:, None]}


def orientation_operators(
    V: np.ndarray, F: np.ndarray, evecs: np.ndarray, descriptors: np.ndarray, setup: dict | None = None,
) -> np.ndarray:
    """Spectral orientation operators ``Phi^+ O_f Phi`` for every descriptor column ``f``.

    ``O_f h = <n x grad f, grad h>`` per face, averaged to vertices with area weights, and
    projected with ``Phi^+ = Phi^T A`` (the mass cancels the averaging). ``evecs`` is ``(n, k)``,
    ``descriptors`` ``(n, p)``; returns ``(p, k, k)``. Flipping all face orientations flips the sign.
    ``setup``: :func:`orientation_setup` of the same mesh and basis, if already computed.
    """
    st = setup if setup is not None else orientation_setup(V, F, evecs)
    G, unit, grad_phi, face_phi = st["G"], st["unit"], st["grad_phi"], st["face_phi"]
    nf = len(unit)  # gradient samples: the faces, or the points of a cloud (shape_orientation_setup)
    grad_f = (G @ descriptors).reshape(nf, 3, -1)  # (f, 3, p)
    # n x grad f, laid out (f, p, 3) for the batched product below (np.cross with axes was slow here)
    rot_t = np.empty((nf, grad_f.shape[2], 3))
    ux, uy, uz = unit[:, 0, None], unit[:, 1, None], unit[:, 2, None]
    gx, gy, gz = grad_f[:, 0], grad_f[:, 1], grad_f[:, 2]
    rot_t[:, :, 0] = uy * gz - uz * gy
    rot_t[:, :, 1] = uz * gx - ux * gz
    rot_t[:, :, 2] = ux * gy - uy * gx
    del grad_f, gx, gy, gz  # (f, 3, p): 720 MB at 150k vertices
    # out[p, a, b] = sum_t face_phi[t, a] * D[t, p, b],  D[t, p, b] = sum_c rot[t, c, p] * grad_phi[t, c, b].
    # D is formed for blocks of faces by a batched (p x 3) @ (3 x k) product, and each block's sum over
    # t is one GEMM: per-descriptor loops over all faces were memory-bound (32 s at 150k vertices;
    # measured: the batched product is 3.5x faster than broadcasting the three terms).
    from .cancel import checkpoint
    from .threads import blas_threads, threads_for_product

    p, k = descriptors.shape[1], evecs.shape[1]
    acc = np.zeros((k, p * k))
    block = max(16, int(4_000_000 // max(p * k, 1)))
    with blas_threads(threads_for_product(k, p * k, nf)):
        for start in range(0, nf, block):
            checkpoint()  # the initial map's slowest part: a Cancel stops here (corrkit.cancel)
            sl = slice(start, start + block)
            D = np.matmul(rot_t[sl], grad_phi[sl])  # (b, p, k)
            acc += face_phi[sl].T @ D.reshape(len(D), p * k)
    return np.ascontiguousarray(acc.reshape(k, p, k).transpose(1, 0, 2))


def multiplication_operators(evecs: np.ndarray, mass: np.ndarray, descriptors: np.ndarray) -> np.ndarray:
    """Spectral multiplication operators ``Phi^T A diag(f) Phi`` for every column; ``(p, k, k)``."""
    from .cancel import checkpoint
    from .threads import blas_threads, threads_for_product

    weighted = evecs * mass[:, None]
    p, k = descriptors.shape[1], evecs.shape[1]
    out = np.empty((p, k, k))
    with blas_threads(threads_for_product(k * p, k, len(evecs))):
        for i in range(p):
            checkpoint()  # a Cancel of the initial map stops here too (corrkit.cancel)
            out[i] = (weighted * descriptors[:, i, None]).T @ evecs
    return out


@functools.lru_cache(maxsize=8)
def _probes(n: int) -> np.ndarray:
    """Two fixed random vectors of length ``n`` (seeded), whose dot products fingerprint a column.

    Read-only and cached: every :func:`cached_operators` call of an edit asks for the same ones.
    """
    probes = np.random.default_rng(20240613).standard_normal((2, n))
    probes.flags.writeable = False
    return probes


def _fingerprint(rows: np.ndarray, probes: np.ndarray) -> tuple:
    """A key per row of ``rows (p, n)``: its exact dot products with the probes and its sum of squares.

    Each is a dot product of one row on its own, so a row gets the same key whatever else is in
    ``rows`` (a differently rounded key would only cost a recomputation); different rows colliding
    on all three values would need a measure-zero coincidence.
    """
    return tuple((float(r @ probes[0]), float(r @ probes[1]), float(r @ r)) for r in rows)


_OPERATOR_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: Per-column operators kept per shape by :func:`cached_operators` (most recently used).
OPERATOR_CACHE_ENTRIES = 4096


def cached_operators(shape, kind: str, evecs: np.ndarray, descriptors: np.ndarray) -> np.ndarray:
    """:func:`multiplication_operators` (``kind="multiplication"``) or :func:`orientation_operators`
    (``"orientation"``) of ``shape``, ``(p, k, k)``, reusing the columns computed before.

    Each column's operator depends only on the shape, the basis and that column, so it is cached
    per :class:`~corrkit.shape.Shape` object, keyed by fingerprints of the basis and of the column:
    re-fitting an initial map after a landmark edit computes only the new landmarks' columns. The
    columns not cached are computed in one call on their own sub-matrix (all of ``descriptors``
    when none is cached, exactly the uncached call).
    """
    from collections import OrderedDict

    entry = _OPERATOR_CACHE.get(shape)
    if entry is None:
        entry = _OPERATOR_CACHE[shape] = OrderedDict()
    probes = _probes(len(evecs))
    basis = (kind, evecs.shape, _fingerprint(np.ascontiguousarray(evecs.T), probes))
    columns = np.ascontiguousarray(descriptors.T)
    keys = [(basis, key) for key in _fingerprint(columns, probes)]
    missing = [i for i, key in enumerate(keys) if key not in entry]
    if missing:
        sub = descriptors if len(missing) == len(keys) else descriptors[:, missing]
        if kind == "multiplication":
            ops = multiplication_operators(evecs, shape.mass, sub)
        elif kind == "orientation":
            setup = entry.get(("setup", basis))
            if setup is None:
                # the unit-area shape's operators, like every other term of the fit
                setup = entry[("setup", basis)] = shape_orientation_setup(shape, evecs)
            ops = orientation_operators(shape.unit_vertices, shape.faces, evecs, sub, setup)
        else:
            raise ValueError(f"unknown operator kind {kind!r}")
        if len(missing) == len(keys):
            out = ops
        for i, op in zip(missing, ops, strict=True):
            entry[keys[i]] = op
    if not missing or len(missing) < len(keys):
        out = np.stack([entry[key] for key in keys])
    for key in keys:
        entry.move_to_end(key)
    if kind == "orientation":
        entry.move_to_end(("setup", basis))
    while len(entry) > max(OPERATOR_CACHE_ENTRIES, len(keys) + 1):
        entry.popitem(last=False)
    return out


def _commutator_normal(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Normal matrix of ``sum_p ||C X_p - Y_p C||_F^2`` in column-major ``vec(C)``.

    ``vec(C X - Y C) = (X^T (x) I - I (x) Y) vec(C)``, so the normal matrix is
    ``sum_p (X X^T) (x) I + I (x) (Y^T Y) - X (x) Y - X^T (x) Y^T``.
    """
    p, k = X.shape[0], X.shape[1]
    eye = np.eye(k)
    zx = X.transpose(0, 2, 1).reshape(p * k, k)  # rows (p, b), columns a: X[p, a, b]
    zy = Y.reshape(p * k, k)  # rows (p, b), columns a: Y[p, b, a]
    xx = zx.T @ zx  # sum_p X_p X_p^T
    yy = zy.T @ zy  # sum_p Y_p^T Y_p
    # sum_p kron(X_p, Y_p)[a*k + c, b*k + d] = sum_p X_p[a, b] Y_p[c, d], as one matrix product
    outer = X.reshape(p, k * k).T @ Y.reshape(p, k * k)  # [(a, b), (c, d)]
    cross = outer.reshape(k, k, k, k).transpose(0, 2, 1, 3).reshape(k * k, k * k)
    H = np.kron(xx, eye) + np.kron(eye, yy) - cross - cross.T
    return H


def functional_map_system(
    evals_M: np.ndarray,
    evals_N: np.ndarray,
    coef_M: np.ndarray,
    coef_N: np.ndarray,
    comm_M: np.ndarray | None = None,
    comm_N: np.ndarray | None = None,
    orient_M: np.ndarray | None = None,
    orient_N: np.ndarray | None = None,
    w_desc: float = 1.0,
    w_lap: float = 1e-2,
    w_comm: float = 1.0,
    w_orient: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Normal equations ``(H (k^2, k^2), rhs (k^2,))`` of the energy of the module docstring.

    The minimiser is ``vec(C) = H^-1 rhs`` in column-major order (index ``row + k * col``); see
    :func:`fit_functional_map` for the arguments. A small ridge (1e-10 of the mean diagonal) keeps
    ``H`` definite.
    """
    k = coef_M.shape[0]
    scale = max(float(evals_N[:k].max()), 1e-12)
    lm, ln = evals_M[:k] / scale, evals_N[:k] / scale
    # column-major vec: index = row + k * col, entry C[row, col]
    H = w_desc * np.kron(coef_M @ coef_M.T, np.eye(k))
    rhs = w_desc * (coef_N @ coef_M.T).reshape(-1, order="F")
    lap = (lm[None, :] - ln[:, None]) ** 2  # C[i, j] * (lambda_M_j - lambda_N_i)
    H[np.diag_indices_from(H)] += w_lap * lap.reshape(-1, order="F")
    if comm_M is not None and w_comm > 0:
        H += w_comm * _commutator_normal(comm_M, comm_N)
    if orient_M is not None and w_orient > 0:
        H += w_orient * _commutator_normal(orient_M, orient_N)
    H[np.diag_indices_from(H)] += 1e-10 * max(np.trace(H) / len(H), 1e-12)
    return H, rhs


def fit_functional_map(
    evals_M: np.ndarray,
    evals_N: np.ndarray,
    coef_M: np.ndarray,
    coef_N: np.ndarray,
    comm_M: np.ndarray | None = None,
    comm_N: np.ndarray | None = None,
    orient_M: np.ndarray | None = None,
    orient_N: np.ndarray | None = None,
    w_desc: float = 1.0,
    w_lap: float = 1e-2,
    w_comm: float = 1.0,
    w_orient: float = 1.0,
) -> np.ndarray:
    """Minimise the quadratic energy of the module docstring exactly; returns ``C`` ``(k, k)``.

    ``coef_M``/``coef_N`` are ``(k, p)`` descriptor coefficients; ``comm_*`` and ``orient_*`` are
    ``(p', k, k)`` operator stacks (or None to skip the term). The eigenvalues must be those of
    the unit-area shapes (:meth:`corrkit.shape.Shape.eigenbasis`), so the two spectra compare
    whatever units the meshes come in; they are scaled by the largest target eigenvalue so
    ``w_lap`` weighs the term relative to the largest eigenvalue in use.
    """
    k = coef_M.shape[0]
    H, rhs = functional_map_system(evals_M, evals_N, coef_M, coef_N, comm_M, comm_N, orient_M, orient_N,
                                   w_desc, w_lap, w_comm, w_orient)
    vecC = np.linalg.solve(H, rhs)
    return vecC.reshape(k, k, order="F")
