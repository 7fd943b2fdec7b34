"""Small analytic meshes for tests (generated, never loaded from the datasets)."""

from __future__ import annotations

import numpy as np


def icosphere(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere by subdividing an icosahedron; ``(V, F)`` with outward faces."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.create_sphere(subdiv=subdivisions)
    m = ms.current_mesh()
    V = np.array(m.vertex_matrix(), float)
    V /= np.linalg.norm(V, axis=1, keepdims=True)
    return V, np.array(m.face_matrix(), np.int64)


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform points on the unit sphere (a point cloud, ``(n, 3)``)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], axis=1)


def grid(nx: int, ny: int, width: float = 1.0, height: float = 1.0, jitter: float = 0.0, seed: int = 0):
    """A triangulated flat rectangle ``[0, width] x [0, height]`` in the z = 0 plane."""
    xs, ys = np.linspace(0, width, nx), np.linspace(0, height, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    if jitter:
        rng = np.random.default_rng(seed)
        inner = (X.ravel() > 0) & (X.ravel() < width) & (Y.ravel() > 0) & (Y.ravel() < height)
        V[inner, :2] += rng.uniform(-jitter, jitter, (inner.sum(), 2)) * min(width / nx, height / ny)
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return V, F


def bumpy_torus(n_major: int = 40, n_minor: int = 20, seed: int = 0):
    """A torus with an asymmetric bump, so it has no intrinsic symmetry."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n_major, endpoint=False),
                       np.linspace(0, 2 * np.pi, n_minor, endpoint=False), indexing="ij")
    r = 0.35 + 0.12 * np.exp(-((u - 1.0) ** 2 + (v - 0.5) ** 2)) + 0.05 * np.exp(-((u - 3.5) ** 2) * 4)
    R = 1.0 + 0.2 * np.cos(u - 0.3) * (u < 2.5)
    V = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)], -1).reshape(-1, 3)
    idx = np.arange(n_major * n_minor).reshape(n_major, n_minor)
    a = idx
    b = np.roll(idx, -1, axis=0)
    c = np.roll(np.roll(idx, -1, axis=0), -1, axis=1)
    d = np.roll(idx, -1, axis=1)
    F = np.concatenate([np.stack([a.ravel(), b.ravel(), c.ravel()], 1), np.stack([a.ravel(), c.ravel(), d.ravel()], 1)])
    return V, F


def write_off(path, V, F) -> None:
    """Write an ASCII OFF file."""
    with open(path, "w") as fh:
        fh.write(f"OFF\n{len(V)} {len(F)} 0\n")
        for v in V:
            fh.write(" ".join(repr(float(x)) for x in v) + "\n")
        for f in F:
            fh.write(f"{len(f)} " + " ".join(str(int(i)) for i in f) + "\n")


def permuted_copy(V, F, seed: int = 0):
    """``(V2, F2, perm)`` with ``V2[j] = V[perm[j]]``: the same mesh in another vertex order."""
    perm = np.random.default_rng(seed).permutation(len(V))
    inv = np.argsort(perm)
    return V[perm], inv[F], perm
