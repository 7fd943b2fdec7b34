"""Round 15: vertex clouds matched with a variant of the estimated normals (a study; not the product).

Runs ``benchmarks/point_clouds.py`` (``--variants vertices``) with
:func:`corrkit.orientation.estimate_normals` replaced:

- ``signoracle``: the product's normals, each sign set by the mesh's vertex normal (ground truth:
  the ceiling of any sign repair; the directions stay the PCA ones);
- ``pcaK`` (e.g. ``pca6``): the product's estimation and orientation with ``K`` nearest points
  instead of 12 (no ground truth); ``pcaKoJ`` (e.g. ``pca6o12``): directions by PCA of ``K``, signs
  by the product's orientation over ``J`` neighbours (:func:`oriented`);
- ``mixA`` (e.g. ``mix10``): the PCA of 12's directions, except where the PCA of 6 differs by over
  ``A`` degrees (near contacts, and where the surface bends sharply): there the PCA of 6's; signs by
  the product's orientation over 12 (no ground truth);
- ``refitK`` (e.g. ``refit6``): the PCA of ``K``'s normals (the product's chain over ``K``), then each
  direction fitted again by PCA of the point and its ``K`` nearest among the 30 nearest that the
  product's tilt and agreement filters keep for those normals (neighbours across a contact that
  face the other way drop out); signs by the product's chain over 12 (no ground truth);
- ``irlsS`` (e.g. ``irls0.25``): directions by a plane fit through each point, iteratively
  reweighted (Gaussian in the height off the plane, width ``S`` x the point's spacing): neighbours
  on another sheet across a contact lose their weight; then the product's orientation
  (:func:`oriented`; no ground truth);
- ``signoracle6``: the PCA of 6's normals, each sign set by the mesh's vertex normal (ground truth);
- ``meshnormals``: the mesh's vertex normals, directions and signs (ground truth), through the
  estimated-normal path (agreement filter, guard and weights), unlike ``vertices_normals``.

    python benchmarks/pc15_normal_variants.py signoracle --only 50-67,50-57 --variants vertices \
        --partial off --out benchmarks/results/pc15/signoracle.jsonl

Every other argument is ``point_clouds.py``'s. The records carry ``normal_variant``.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import point_clouds  # noqa: E402


def _key(P: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(P, dtype=np.float64).tobytes()).hexdigest()


def pca_directions(P: np.ndarray, k: int) -> np.ndarray:
    """Unoriented unit normals ``(n, 3)`` by the product's PCA of each point and its ``k`` nearest."""
    from corrkit.pointcloud import knn

    nb = np.concatenate([P[:, None, :], P[knn(P, k)[1]]], axis=1)
    nb -= nb.mean(axis=1, keepdims=True)
    return np.linalg.eigh(np.einsum("nki,nkj->nij", nb, nb))[1][:, :, 0]


def mixed_directions(P: np.ndarray, degrees: float) -> np.ndarray:
    """The PCA of 12's unit directions, replaced by the PCA of 6's where the two differ by over ``degrees``."""
    wide, narrow = pca_directions(P, 12), pca_directions(P, 6)
    far = np.abs(np.einsum("nd,nd->n", wide, narrow)) < np.cos(np.radians(degrees))
    return np.where(far[:, None], narrow, wide)


def refit_directions(P: np.ndarray, N: np.ndarray, k: int) -> np.ndarray:
    """Unit directions ``(n, 3)``: PCA of each point and its ``k`` nearest among the 30 nearest that the
    tilt filter and the agreement filter (dot >= 0) keep for the oriented normals ``N``."""
    from corrkit.pointcloud import surface_neighbours

    dist, idx, keep = surface_neighbours(P, N, 30)
    keep &= np.einsum("nd,nkd->nk", N, N[idx]) >= 0.0
    rank = np.cumsum(keep, axis=1)
    use = keep & (rank <= k)
    few = use.sum(axis=1) < 3  # too few kept: the first k, as before
    use[few] = False
    use[few, :k] = True
    X = np.concatenate([np.zeros((len(P), 1, 3)), P[idx] - P[:, None, :]], axis=1)
    w = np.concatenate([np.ones((len(P), 1)), use.astype(float)], axis=1)
    c = (w[..., None] * X).sum(1) / w.sum(1)[:, None]
    Y = (X - c[:, None, :]) * np.sqrt(w)[..., None]
    return np.linalg.eigh(np.einsum("nki,nkj->nij", Y, Y))[1][:, :, 0]


def irls_directions(P: np.ndarray, k: int = 12, width: float = 0.25, rounds: int = 5) -> np.ndarray:
    """Unoriented unit normals ``(n, 3)``: PCA of the ``k`` nearest, then ``rounds`` weighted plane fits
    through each point, weights ``exp(-(d / dbar)^2) exp(-(h / (width s))^2)`` (``d`` distance, ``dbar``
    its mean over the neighbours, ``h`` height off the current plane, ``s`` the mean distance to the 6
    nearest)."""
    from corrkit.pointcloud import knn

    dist, idx = knn(P, k)
    s = dist[:, :6].mean(axis=1)
    X = P[idx] - P[:, None, :]
    near = np.exp(-(dist / dist.mean(axis=1, keepdims=True)) ** 2)
    nb = np.concatenate([np.zeros((len(P), 1, 3)), X], axis=1)
    nb -= nb.mean(axis=1, keepdims=True)
    N = np.linalg.eigh(np.einsum("nki,nkj->nij", nb, nb))[1][:, :, 0]  # the product's PCA
    for _ in range(rounds):
        h = np.einsum("nkd,nd->nk", X, N)
        w = near * np.exp(-(h / (width * s[:, None])) ** 2)
        cov = np.einsum("nk,nki,nkj->nij", w, X, X)  # planes through the point itself
        N = np.linalg.eigh(cov)[1][:, :, 0]
    return N


def oriented(P: np.ndarray, directions: np.ndarray, k: int = 12) -> np.ndarray:
    """``directions`` signed as :func:`corrkit.orientation.estimate_normals` signs its PCA directions
    (:func:`corrkit.orientation.signed_normals`)."""
    from corrkit.orientation import signed_normals
    from corrkit.pointcloud import knn

    _, idx = knn(P, k)
    return signed_normals(P, directions, idx, k)


def use_variant(name: str) -> None:
    """Replace corrkit.orientation.estimate_normals for this process by the variant ``name``."""
    from corrkit import orientation
    from corrkit.geometry import vertex_normals

    original = orientation.estimate_normals
    mesh_normals: dict[str, np.ndarray] = {}
    for i in range(100):
        mesh = ic.load_shape(i)
        mesh_normals[_key(mesh.vertices)] = (i, vertex_normals(mesh.vertices, mesh.faces))

    def variant(P: np.ndarray, k: int = 12) -> np.ndarray:
        if name == "meshnormals":
            return mesh_normals[_key(P)][1].copy()
        if name.startswith("irls"):
            return oriented(P, irls_directions(np.asarray(P, dtype=np.float64), k, float(name[4:])), k)
        if name == "signoracle6":
            N6 = original(P, 6)
            return N6 * np.where((N6 * mesh_normals[_key(P)][1]).sum(1) < 0, -1.0, 1.0)[:, None]
        if name.startswith("refit"):
            return oriented(np.asarray(P, dtype=np.float64), refit_directions(np.asarray(P, dtype=np.float64),
                                                                               original(P, int(name[5:])),
                                                                               int(name[5:])), 12)
        if name.startswith("mix"):
            return oriented(np.asarray(P, dtype=np.float64), mixed_directions(np.asarray(P, dtype=np.float64),
                                                                               float(name[3:])), 12)
        if name.startswith("pca") and "o" in name:
            pca, over = (int(x) for x in name[3:].split("o"))
            return oriented(np.asarray(P, dtype=np.float64), pca_directions(np.asarray(P, dtype=np.float64), pca), over)
        if name.startswith("pca"):
            return original(P, int(name[3:]))
        N = original(P, k)
        if name == "signoracle":
            _, Nm = mesh_normals[_key(P)]
            return N * np.where((N * Nm).sum(1) < 0, -1.0, 1.0)[:, None]
        raise ValueError(name)

    orientation.estimate_normals = variant


def main() -> None:
    name, rest = sys.argv[1], sys.argv[2:]
    use_variant(name)
    original_run_pair = point_clouds.run_pair

    def run_pair(*a, **kw):
        rec = original_run_pair(*a, **kw)
        rec["normal_variant"] = name
        return rec

    point_clouds.run_pair = run_pair
    point_clouds.main(rest)


if __name__ == "__main__":
    main()
