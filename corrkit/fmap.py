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

import numpy as np
import scipy.sparse as sp


def gradient_operator(V: np.ndarray, F: np.ndarray) -> sp.csr_matrix:
    """Per-face gradient of piecewise-linear functions, a sparse ``(3 f, n)`` matrix.

    Row block ``3 t + c`` holds component ``c`` of the gradient on face ``t``; see
    :func:`corrkit.geometry.gradient_operator`, which also returns the face areas.
    """
    from .geometry import gradient_operator as _gradient

    return _gradient(V, F)[0]


def orientation_operators(
    V: np.ndarray, F: np.ndarray, evecs: np.ndarray, descriptors: np.ndarray
) -> np.ndarray:
    """Spectral orientation operators ``Phi^+ O_f Phi`` for every descriptor column ``f``.

    ``O_f h = <n x grad f, grad h>`` per face, averaged to vertices with area weights, and
    projected with ``Phi^+ = Phi^T A`` (the mass cancels the averaging). ``evecs`` is ``(n, k)``,
    ``descriptors`` ``(n, p)``; returns ``(p, k, k)``. Flipping all face orientations flips the sign.
    """
    V = np.asarray(V, float)
    G = gradient_operator(V, F)
    n_face = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    area = 0.5 * np.linalg.norm(n_face, axis=1)
    unit = n_face / np.maximum(2 * area, 1e-300)[:, None]
    face_phi = evecs[F].mean(axis=1) * area[:, None]  # (f, k): Phi^T A-weighted face average
    return orientation_stack(unit, G, face_phi, evecs, descriptors)


def shape_orientation_operators(shape, evecs: np.ndarray, descriptors: np.ndarray) -> np.ndarray:
    """:func:`orientation_operators` of a :class:`~corrkit.shape.Shape`, mesh or point cloud.

    On a point cloud the gradients are :func:`corrkit.pointcloud.tangent_gradient` in the planes
    of :attr:`~corrkit.shape.Shape.normals` (read from the file or estimated) and the rotation
    ``n x grad f`` uses those normals; the point areas weight the projection.
    """
    if not shape.is_point_cloud:
        return orientation_operators(shape.vertices, shape.faces, evecs, descriptors)
    from .pointcloud import tangent_gradient

    G = tangent_gradient(shape.vertices, shape.normals)
    point_phi = evecs * shape.laplacian[1].diagonal()[:, None]
    return orientation_stack(shape.normals, G, point_phi, evecs, descriptors)


def orientation_stack(unit: np.ndarray, G: sp.spmatrix, weighted_phi: np.ndarray, evecs: np.ndarray,
                      descriptors: np.ndarray) -> np.ndarray:
    """``out[p, a, b] = sum_t weighted_phi[t, a] <unit_t x grad f_p(t), grad phi_b(t)>``, ``(p, k, k)``.

    ``t`` runs over the gradient samples (faces of a mesh, points of a cloud): ``unit (s, 3)`` are
    their unit normals, ``G (3 s, n)`` the gradient operator, ``weighted_phi (s, k)`` the basis
    at the samples times their areas.
    """
    nf = len(unit)
    grad_phi = (G @ evecs).reshape(nf, 3, -1)  # (f, 3, k)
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
    from .threads import blas_threads, threads_for_product

    p, k = descriptors.shape[1], evecs.shape[1]
    acc = np.zeros((k, p * k))
    block = max(16, int(4_000_000 // max(p * k, 1)))
    with blas_threads(threads_for_product(k, p * k, nf)):
        for start in range(0, nf, block):
            sl = slice(start, start + block)
            D = np.matmul(rot_t[sl], grad_phi[sl])  # (b, p, k)
            acc += weighted_phi[sl].T @ D.reshape(len(D), p * k)
    return np.ascontiguousarray(acc.reshape(k, p, k).transpose(1, 0, 2))


def multiplication_operators(evecs: np.ndarray, mass: np.ndarray, descriptors: np.ndarray) -> np.ndarray:
    """Spectral multiplication operators ``Phi^T A diag(f) Phi`` for every column; ``(p, k, k)``."""
    from .threads import blas_threads, threads_for_product

    weighted = evecs * mass[:, None]
    p, k = descriptors.shape[1], evecs.shape[1]
    out = np.empty((p, k, k))
    with blas_threads(threads_for_product(k * p, k, len(evecs))):
        for i in range(p):
            out[i] = (weighted * descriptors[:, i, None]).T @ evecs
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
    ``(p', k, k)`` operator stacks (or None to skip the term). Eigenvalues are scaled by the
    largest target eigenvalue so ``w_lap`` does not depend on the shapes' size.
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
    vecC = np.linalg.solve(H, rhs)
    return vecC.reshape(k, k, order="F")
