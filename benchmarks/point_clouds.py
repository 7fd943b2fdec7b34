"""Point clouds and the robust Laplacian on FAUST_r: IFM (default, 5 landmarks) per shape kind.

Variants (both shapes of a pair of the same kind):

- ``mesh``: the mesh with the cotangent Laplacian (the default);
- ``mesh_robust``: the mesh with the robust Laplacian (Sharp & Crane 2020);
- ``vertices``: the mesh's vertices as a point cloud (robust point-cloud Laplacian, PCA normals; with
  ``--cloud-normals`` choose, the product's default, matched with the noise gate's normals and the PCA
  of 12 and the map of higher confidence kept, :mod:`corrkit.cloud_normals`);
- ``vertices_normals``: the same cloud with the mesh's vertex normals given (as a file's normals);
- ``resampled``: 5000 random surface points per shape (a different sample on each shape, seed
  1000 + shape), Gaussian noise of 0.5 % of sqrt(area); ground truth = nearest original vertex.

Errors are geodesic errors on the *original source mesh* (heat method, as for meshes), in units of
sqrt(area): a matched source point counts as its nearest original vertex, so all variants share one
metric. Eigenbases are computed without the disk cache, once per shape, and timed; the pair times
are the initial map and the refinement, one thread (``--threads 1``).

    python benchmarks/point_clouds.py --pairs test --variants mesh,vertices,resampled,mesh_robust \
        --out benchmarks/results/point_clouds_test.jsonl

Resumes: pairs already in ``--out`` are skipped. A pair whose match fails (e.g. a degenerate
initial map on one shape kind) is recorded with ``"error"`` (the exception's type and message)
instead of its errors, and the run goes on with the next one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402

VARIANTS = ("mesh", "mesh_robust", "vertices", "vertices_normals", "resampled")


class Shapes:
    """Each shape of each variant made once, with its ground-truth rows and its eigenbasis time."""

    def __init__(self, k: int):
        self.k = k
        self.cache: dict[tuple[str, int], tuple] = {}

    def get(self, variant: str, i: int):
        """``(shape, original vertex of every cleaned vertex (n,), eigenbasis seconds, laplacian seconds)``."""
        key = (variant, i)
        if key in self.cache:
            return self.cache[key]
        from corrkit.derive import resample_surface, vertex_cloud
        from corrkit.shape import Shape

        mesh = ic.load_shape(i)
        name = f"{variant}_{i:03d}"
        if variant == "mesh":
            shape, orig = Shape(mesh.vertices, mesh.faces, name), np.arange(mesh.n_vertices)
        elif variant == "mesh_robust":
            shape, orig = Shape(mesh.vertices, mesh.faces, name, laplacian="robust"), np.arange(mesh.n_vertices)
        elif variant == "vertices":
            shape, orig = Shape(vertex_cloud(mesh.vertices), None, name), np.arange(mesh.n_vertices)
        elif variant == "vertices_normals":
            from corrkit.geometry import vertex_normals

            shape = Shape(vertex_cloud(mesh.vertices), None, name, normals=vertex_normals(mesh.vertices, mesh.faces))
            orig = np.arange(mesh.n_vertices)
        elif variant == "resampled":
            P, nearest = resample_surface(mesh.vertices, mesh.faces, 5000, 0.005, seed=1000 + i)
            shape, orig = Shape(P, None, name), nearest
        else:
            raise ValueError(variant)
        t = time.perf_counter()
        shape.laplacian  # noqa: B018
        t_lap = time.perf_counter() - t
        t = time.perf_counter()
        from corrkit.threads import blas_threads

        with blas_threads(1):
            shape.eigenbasis(self.k, use_cache=False)
        t_eig = time.perf_counter() - t
        if len(self.cache) > 48:
            self.cache.pop(next(iter(self.cache)))
        self.cache[key] = (shape, orig, t_eig, t_lap)
        return self.cache[key]


def correspondence_lines(i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
    """For every original vertex of target j, a source vertex of i that is the same point (ground truth)."""
    src, tgt = ic.gt_rows(i), ic.gt_rows(j)
    n = ic.load_shape(j).n_vertices
    out = -np.ones(n, dtype=np.int64)
    out[tgt[::-1]] = src[::-1]  # the first line wins
    return out


def landmarks_for(i: int, j: int, orig_M: np.ndarray, orig_N: np.ndarray, S, T) -> np.ndarray:
    """The pair's 5 landmarks on these shapes: the point nearest to each landmark vertex."""
    from scipy.spatial import cKDTree

    lm = ic.landmarks(i, j)
    VM, VN = ic.load_shape(i).vertices, ic.load_shape(j).vertices
    if len(orig_M) == len(VM) and (orig_M == np.arange(len(VM))).all():
        a = lm[:, 0]
    else:
        a = cKDTree(S.vertices).query(VM[lm[:, 0]])[1]
    if len(orig_N) == len(VN) and (orig_N == np.arange(len(VN))).all():
        b = lm[:, 1]
    else:
        b = cKDTree(T.vertices).query(VN[lm[:, 1]])[1]
    return np.stack([a, b], axis=1).astype(np.int64)


def run_pair(variant: str, i: int, j: int, shapes: Shapes, evaluator, refiner: str, params: dict,
             init_params: dict | None = None) -> dict:
    from corrkit.pipeline import run_match

    S, orig_M, eig_M, lap_M = shapes.get(variant, i)
    T, orig_N, eig_N, lap_N = shapes.get(variant, j)
    lm = landmarks_for(i, j, orig_M, orig_N, S, T)
    t = time.perf_counter()
    result = run_match(S, T, lm, "fmap", init_params, refiner, params, threads=1, cloud_normals=_CLOUD_NORMALS[0])
    total = time.perf_counter() - t
    truth = correspondence_lines(i, j)[orig_N]  # source original vertex of every target point
    ok = truth >= 0
    D = evaluator.distances(i)
    err = D[truth[ok], orig_M[result.p2p[ok]]] / np.sqrt(ic.load_shape(i).area)
    from corrkit import pointcloud

    return {
        "variant": variant, "source": i, "target": j, "refiner": refiner,
        "given_normal_dot": pointcloud.GIVEN_NORMAL_AGREEMENT,
        "estimated_normal_dot": pointcloud.ESTIMATED_NORMAL_AGREEMENT,
        "normal_orientation": pointcloud.NORMAL_ORIENTATION, "noise_limit": _noise_limit(),
        "agreement_weights": pointcloud.AGREEMENT_WEIGHTS,
        "tangent_variant": _TANGENT[0],
        "partial": params.get("partial", "auto"),
        "mean": float(err.mean()),
        "median": float(np.median(err)), "n_source": S.n_vertices, "n_target": T.n_vertices,
        "eigenbasis_s": [eig_M, eig_N], "laplacian_s": [lap_M, lap_N],
        "initial_map_s": result.timings["initial_map"], "refinement_s": result.timings["refinement"],
        "match_s": total, "cloud_normals": result.cloud_normals,
    }


_NOISE_LIMIT = [float("inf")]
_TANGENT = ["default"]
_CLOUD_NORMALS: list[str | None] = [None]  # --cloud-normals (None: the product's default, choose)


def _noise_limit() -> float:
    """The ``--noise-limit`` of this run (inf, the product: the dipole step is never skipped)."""
    return _NOISE_LIMIT[0]


def failure_record(variant: str, i: int, j: int, refiner: str, exc: BaseException) -> dict:
    """The record of a pair whose match raised ``exc``: the pair and ``error`` (type and message)."""
    return {"variant": variant, "source": i, "target": j, "refiner": refiner,
            "error": f"{type(exc).__name__}: {exc}".strip()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", default="test", help="'test' (80-89, 45 pairs) or 'train:N' (N random pairs of 0-79)")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--every", type=int, default=1, help="run every N-th pair only (a shared machine)")
    ap.add_argument("--refiner", default="ifm")
    ap.add_argument("--given-normal-dot", default=None,
                    help="corrkit.pointcloud.GIVEN_NORMAL_AGREEMENT for this run ('none': no filter)")
    ap.add_argument("--estimated-normal-dot", default=None,
                    help="corrkit.pointcloud.ESTIMATED_NORMAL_AGREEMENT for this run ('none': no filter)")
    ap.add_argument("--orientation", default=None, choices=("global", "outside"),
                    help="corrkit.pointcloud.NORMAL_ORIENTATION for this run (estimated normals' signs)")
    ap.add_argument("--noise-limit", default=None,
                    help="the study variant of point_cloud_noise_robust_orientation.py: skip the dipole step "
                         "of the global orientation on clouds whose noise ratio exceeds this (default: never)")
    ap.add_argument("--tangent-variant", default=None,
                    help="a variant of point_cloud_noisy_tangent_planes.py for noisy clouds (pca24, tilt90, "
                         "package...; default: the product)")
    ap.add_argument("--partial", default=None, choices=("auto", "off"),
                    help="'off': the initial map and the refiner treat every pair as complete (vertex "
                         "clouds of closed shapes can be taken for parts by 'auto')")
    ap.add_argument("--agreement-weights", default=None, choices=("on", "off"),
                    help="corrkit.pointcloud.AGREEMENT_WEIGHTS for this run (default: the product's)")
    ap.add_argument("--refiner-params", default=None,
                    help="JSON object of extra refiner parameters, e.g. '{\"topological_noise\": true}' "
                         "(recorded as refiner_params)")
    ap.add_argument("--cloud-normals", default=None, choices=("choose", "gate", "pca12"),
                    help="corrkit.cloud_normals setting of the clouds' estimated normals (default: the product's)")
    ap.add_argument("--only", default=None,
                    help="comma-separated pairs 'i-j' to run instead of --pairs (e.g. 50-67,14-66)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.pipeline import eigenpairs_needed
    from corrkit.registry import registry
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    if args.given_normal_dot is not None:
        from corrkit import pointcloud

        pointcloud.GIVEN_NORMAL_AGREEMENT = None if args.given_normal_dot == "none" else float(args.given_normal_dot)
    from corrkit import pointcloud

    if args.estimated_normal_dot is not None:
        pointcloud.ESTIMATED_NORMAL_AGREEMENT = (None if args.estimated_normal_dot == "none"
                                                 else float(args.estimated_normal_dot))
    if args.agreement_weights is not None:
        pointcloud.AGREEMENT_WEIGHTS = args.agreement_weights == "on"
    if args.orientation is not None:
        pointcloud.NORMAL_ORIENTATION = args.orientation
    if args.noise_limit is not None and float(args.noise_limit) != float("inf"):
        import point_cloud_noise_robust_orientation as noisy

        noisy.use_skip_noisy(float(args.noise_limit))
        _NOISE_LIMIT[0] = float(args.noise_limit)
    _CLOUD_NORMALS[0] = args.cloud_normals
    if args.tangent_variant is not None:
        import point_cloud_noisy_tangent_planes as tangent

        tangent.use_variant(args.tangent_variant)
        _TANGENT[0] = args.tangent_variant
    reg = registry()
    ispec, rspec = reg.get("initialiser", "fmap"), reg.get("refiner", args.refiner)
    k = eigenpairs_needed(ispec, ispec.resolve({}), rspec, rspec.resolve({}))
    if args.pairs == "test":
        pairs = ic.test_pairs_80_89()
    else:
        pairs = ic.train_pairs(int(args.pairs.split(":")[1]))
    if args.only:
        pairs = [tuple(int(x) for x in p.split("-")) for p in args.only.split(",")]
    pairs = pairs[::max(1, args.every)]
    extra_refiner = json.loads(args.refiner_params) if args.refiner_params else {}
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: (r["variant"], r["source"], r["target"]))
    shapes = Shapes(k)
    evaluator = ic.Evaluator()
    for i, j in pairs:  # pair-major: an interrupted run has every variant of the pairs it did
        for variant in args.variants.split(","):
            if (variant, i, j) in done:
                continue
            try:
                extra = {} if args.partial is None else {"partial": args.partial}
                rec = run_pair(variant, i, j, shapes, evaluator, args.refiner, {**extra, **extra_refiner},
                               dict(extra))
                rec["refiner_params"] = extra_refiner
            except Exception as exc:  # one pair's failure must not stop the study; it is recorded
                rec = failure_record(variant, i, j, args.refiner, exc)
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            if "error" in rec:
                print(f"{variant:12s} {i:03d}->{j:03d} FAILED: {rec['error']}", flush=True)
            else:
                print(f"{variant:12s} {i:03d}->{j:03d} mean {1000 * rec['mean']:6.1f} match {rec['match_s']:6.1f} s",
                      flush=True)


if __name__ == "__main__":
    main()
