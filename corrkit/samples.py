"""The bundled sample pair: one flat sheet bent two ways, triangulated differently, exact ground truth.

A developable surface keeps geodesic distances when it is bent along a curve parametrised by arc
length, so both meshes are exact isometric images of one planar domain. The domain is an
asymmetric quadrilateral (no intrinsic symmetry). Each vertex keeps its planar coordinates ``(u, v)``,
so the ground truth is exact: a target vertex corresponds to the source point with the same
``(u, v)``; the map file gives the source vertex nearest to it in the plane.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SAMPLE_DIR = Path(__file__).resolve().parent.parent / "samples"
DOMAIN = np.array([[0.0, 0.0], [2.0, 0.0], [1.75, 1.0], [0.15, 0.8]])


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Points strictly inside a convex counter-clockwise polygon."""
    ok = np.ones(len(points), bool)
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        edge, rel = b - a, points - a
        ok &= edge[0] * rel[:, 1] - edge[1] * rel[:, 0] > 1e-9
    return ok


def planar_domain_mesh(spacing: float, jitter: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Delaunay triangulation of the domain: boundary samples plus jittered interior grid points.

    Returns ``(uv (n, 2), faces (f, 3))`` with counter-clockwise faces.
    """
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    boundary = []
    for a, b in zip(DOMAIN, np.roll(DOMAIN, -1, axis=0), strict=True):
        count = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        t = np.arange(count) / count
        boundary.append(a + t[:, None] * (b - a))
    boundary = np.concatenate(boundary)
    xs = np.arange(spacing / 2, 2.0, spacing)
    ys = np.arange(spacing / 2, 1.0, spacing * np.sqrt(3) / 2)
    grid = np.array([(x + (i % 2) * spacing / 2, y) for i, y in enumerate(ys) for x in xs])
    grid += rng.uniform(-jitter, jitter, grid.shape) * spacing
    inner = grid[_inside(grid, DOMAIN)]
    # keep interior points away from the boundary so no sliver triangles appear
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(boundary).query(inner)
    uv = np.concatenate([boundary, inner[dist > 0.45 * spacing]])
    tri = Delaunay(uv).simplices
    e1, e2 = uv[tri[:, 1]] - uv[tri[:, 0]], uv[tri[:, 2]] - uv[tri[:, 0]]
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    tri[cross < 0] = tri[cross < 0][:, [0, 2, 1]]
    return uv, tri[np.abs(cross) > 1e-12 * spacing**2]


def bend(uv: np.ndarray, amplitude: float, waves: float) -> np.ndarray:
    """Isometric embedding: the ``u`` axis follows a planar curve of unit speed, ``v`` stays straight.

    The curve's turning angle is ``amplitude * sin(2 pi waves u / 2)``; positions come from exact
    integration of ``(cos theta, sin theta)`` on a fine grid (error below 1e-9).
    """
    s = np.linspace(0.0, 2.0, 200001)
    theta = amplitude * np.sin(np.pi * waves * s)
    ds = s[1] - s[0]
    cx = np.concatenate([[0.0], np.cumsum(0.5 * (np.cos(theta[1:]) + np.cos(theta[:-1])) * ds)])
    cz = np.concatenate([[0.0], np.cumsum(0.5 * (np.sin(theta[1:]) + np.sin(theta[:-1])) * ds)])
    x = np.interp(uv[:, 0], s, cx)
    z = np.interp(uv[:, 0], s, cz)
    return np.stack([x, uv[:, 1], z], axis=1)


def make_sample_pair(directory: str | Path = SAMPLE_DIR) -> dict[str, Path]:
    """Write ``strip_source.off``, ``strip_target.off``, ``strip_gt.txt`` and ``strip_landmarks.txt``.

    The source has ~1,600 vertices, the target ~2,300 with a different, jittered triangulation and
    a different bending. The ground truth lists, for every target vertex (0-based, file order),
    the source vertex nearest in the planar domain.
    """
    from scipy.spatial import cKDTree

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    uv_s, f_s = planar_domain_mesh(0.042, 0.15, seed=1)
    uv_t, f_t = planar_domain_mesh(0.035, 0.3, seed=2)
    v_s = bend(uv_s, 0.9, 1.0)
    v_t = bend(uv_t, 1.3, 1.5)
    # shuffle the target's vertex order so that no method can rely on index coincidences
    perm = np.random.default_rng(3).permutation(len(uv_t))
    inv = np.argsort(perm)
    uv_t, v_t, f_t = uv_t[perm], v_t[perm], inv[f_t]
    paths = {"source": directory / "strip_source.off", "target": directory / "strip_target.off",
             "gt": directory / "strip_gt.txt", "landmarks": directory / "strip_landmarks.txt"}
    from .atomicio import atomic_write

    for path, V, F in ((paths["source"], v_s, f_s), (paths["target"], v_t, f_t)):
        with atomic_write(path, "w") as fh:
            fh.write(f"OFF\n{len(V)} {len(F)} 0\n")
            np.savetxt(fh, V, fmt="%.9f")
            np.savetxt(fh, np.hstack([np.full((len(F), 1), 3), F]), fmt="%d")
    gt = cKDTree(uv_s).query(uv_t)[1]
    from .mapio import write_p2p

    write_p2p(paths["gt"], gt, source_name="strip_source", target_name="strip_target")
    corners = np.array([[0.1, 0.1], [1.9, 0.1], [1.65, 0.9], [0.25, 0.72], [1.0, 0.5]])
    pairs = np.stack([cKDTree(uv_s).query(corners)[1], cKDTree(uv_t).query(corners)[1]], axis=1)
    from .landmarks import write_landmarks

    write_landmarks(paths["landmarks"], pairs, ["corner (0,0)", "corner (2,0)", "corner (1.75,1)",
                                                "corner (0.15,0.8)", "middle"])
    return paths


def sample_pair() -> dict[str, Path]:
    """Paths of the bundled sample (``source``, ``target``, ``gt``, ``landmarks``), made if missing."""
    paths = {"source": SAMPLE_DIR / "strip_source.off", "target": SAMPLE_DIR / "strip_target.off",
             "gt": SAMPLE_DIR / "strip_gt.txt", "landmarks": SAMPLE_DIR / "strip_landmarks.txt"}
    if not all(p.exists() for p in paths.values()):
        paths = make_sample_pair(SAMPLE_DIR)
    return paths


if __name__ == "__main__":  # pragma: no cover
    for key, value in make_sample_pair().items():
        print(key, value)
