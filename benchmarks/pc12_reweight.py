"""Down-weighting a vertex cloud's Laplacian edges after its construction (round 12, training).

pcpair10 cut shortcut candidates *before* the local Delaunay one rings were built: cutting a random
30 % or 60 % of the true shortcuts did nothing (80.2, 80.6 against 83.1), probably because the one
rings then triangulate with the next neighbours across the contact. Here the product's Laplacian
``W`` is built as it is and its off-diagonal entries are scaled afterwards (the diagonal re-set to
the rows' sums, the mass matrix kept), so nothing can reconnect. The heat geodesics of IFM's
landmark term use the scaled ``W`` too (their tangent gradients are the product's).

Variants (``--variants``):

- ``one``: every factor 1 (reproduces the product's match);
- ``oracle``: the entries of true shortcuts set to 0 (an edge of ``W`` whose mesh geodesic is
  over 3 x its length: uses the mesh, an oracle);
- ``oracleS``: a fixed pseudo-random share S of them (a hash of the edge): does a partial cut help in proportion here?
- ``softA``: every entry scaled by ``max(n_i . n_j, 0) ** A`` with the cloud's estimated, oriented
  normals, times ``(1 - tilt^2)`` (tilt: the larger sine of the edge against the two tangent
  planes); no ground truth.

    python benchmarks/pc12_reweight.py --only 50-67,14-66 --variants oracle,oracle0.5 \
        --out benchmarks/results/pc12/reweight.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import OrderedDict
from functools import cached_property
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import point_clouds as pc  # noqa: E402

from corrkit.shape import Shape  # noqa: E402

SHORTCUT = 3.0  # mesh geodesic over this many times the edge's length: a true shortcut


def reweighted(W: sp.spmatrix, factor) -> sp.csr_matrix:
    """``W`` with each off-diagonal entry ``(i, j)`` times ``factor(i, j)`` (arrays); the diagonal
    changes by what the row's off-diagonal entries lose (the product's rows need not sum to 0 exactly:
    its one rings' triangle soup leaves a few rows off by up to a third, and they are kept as they are)."""
    C = sp.coo_matrix(W)
    off = C.row != C.col
    r, c = C.row[off], C.col[off]
    change = sp.csr_matrix((C.data[off] * (factor(r, c) - 1.0), (r, c)), shape=W.shape)
    return (sp.csr_matrix(W) + change - sp.diags(np.asarray(change.sum(axis=1)).ravel())).tocsr()


class ReweightedCloud(Shape):
    """A point-cloud Shape whose Laplacian is ``base``'s with its edges scaled by ``factor``."""

    def __init__(self, base: Shape, factor, tag: str):
        super().__init__(base.vertices, None, base.name, normals=base._given_normals)
        self.__dict__["normals"] = base.normals
        self.base, self.factor, self.tag = base, factor, tag

    @cached_property
    def content_key(self) -> str:
        """The base shape's key and the variant."""
        return f"{self.base.content_key}-reweight-{self.tag}"

    @cached_property
    def laplacian(self) -> tuple[sp.csr_matrix, sp.spmatrix]:
        """The base Laplacian, edges scaled; IFM's landmark geodesics are built on it too."""
        from corrkit import constraints
        from corrkit.pointcloud import PointCloudGeodesics

        W0, A = self.base.laplacian
        W = reweighted(W0, self.factor)
        constraints._geodesic_cache[self] = {"solver": PointCloudGeodesics(self.vertices, self.normals, W, A),
                                             "rows": OrderedDict()}
        return W, A


def factor_for(variant: str, i: int, shape: Shape, evaluator):
    """The edge factor of ``variant`` on shape ``i``'s cloud, and a count of what it changes."""
    P = shape.vertices
    if variant == "one":
        return lambda r, c: np.ones(len(r))
    if variant.startswith("oracle"):
        share = float(variant[6:]) if len(variant) > 6 else 1.0
        D = evaluator.distances(i)

        def f(r, c):
            bad = D[r, c] > SHORTCUT * np.linalg.norm(P[r] - P[c], axis=1)
            key = (np.minimum(r, c) * len(P) + np.maximum(r, c)).astype(np.uint64)  # both directions alike
            u = ((key * np.uint64(2654435761)) % np.uint64(2 ** 32)).astype(np.float64) / 2 ** 32  # a fixed draw
            return np.where(bad & (u < share), 0.0, 1.0)
        return f
    if variant.startswith("soft"):
        a = float(variant[4:])
        from corrkit.pointcloud import unit_normals

        N = unit_normals(shape.normals)

        def f(r, c):
            E = P[c] - P[r]
            E /= np.maximum(np.linalg.norm(E, axis=1, keepdims=True), 1e-300)
            tilt = np.maximum(np.abs((E * N[r]).sum(1)), np.abs((E * N[c]).sum(1)))
            return np.maximum((N[r] * N[c]).sum(1), 0.0) ** a * (1.0 - tilt ** 2)
        return f
    raise ValueError(variant)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=None, help="pairs 'i-j,...'")
    ap.add_argument("--pairs", default=None, help="'train:N' (benchmarks/point_clouds.py's random training pairs)")
    ap.add_argument("--variants", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.pipeline import eigenpairs_needed, run_match
    from corrkit.registry import registry
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    reg = registry()
    ispec, rspec = reg.get("initialiser", "fmap"), reg.get("refiner", "ifm")
    k = eigenpairs_needed(ispec, ispec.resolve({}), rspec, rspec.resolve({}))
    shapes = pc.Shapes(k)
    evaluator = ic.Evaluator()
    pairs = ([tuple(int(x) for x in p.split("-")) for p in args.only.split(",")] if args.only
             else ic.train_pairs(int(args.pairs.split(":")[1])))
    done = ic.recorded_keys(Path(args.out), lambda r: (r["variant"], r["source"], r["target"]))
    for i, j in pairs:
        Sb, Tb = shapes.get("vertices", i)[0], shapes.get("vertices", j)[0]
        for variant in args.variants.split(","):
            if (variant, i, j) in done:  # resumes
                continue
            S = ReweightedCloud(Sb, factor_for(variant, i, Sb, evaluator), variant)
            T = ReweightedCloud(Tb, factor_for(variant, j, Tb, evaluator), variant)
            lm = pc.landmarks_for(i, j, np.arange(S.n_vertices), np.arange(T.n_vertices), S, T)
            result = run_match(S, T, lm, "fmap", {"partial": "off"}, "ifm", {"partial": "off"}, threads=1)
            truth = pc.correspondence_lines(i, j)
            ok = truth >= 0
            err = evaluator.distances(i)[truth[ok], result.p2p[ok]] / np.sqrt(ic.load_shape(i).area)
            rec = {"variant": variant, "source": i, "target": j, "mean": float(err.mean())}
            with Path(args.out).open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(f"{variant:10s} {i:03d}->{j:03d} mean {1000 * rec['mean']:6.1f}", flush=True)


if __name__ == "__main__":
    main()
