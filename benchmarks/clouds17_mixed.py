"""Mixed partial pairs (a plane-cut mesh against a vertex cloud, both ways) on FAUST_r training shapes (round 17).

Shape ``i`` is cut by a horizontal plane to 70 % of its area (the legs removed, as
benchmarks/user16_mixed_partial.py); its partner is shape ``i + 1``. Two directions:

- ``part->cloud``: the cut mesh as source, the partner's vertex cloud as target (``partial=source``);
- ``cloud->part``: the partner's vertex cloud as source, the cut mesh as target (``partial=target``);
- ``part->mesh`` / ``mesh->part``: the same with the partner's mesh (the control);
- ``pcloud->mesh``: the cut's vertex cloud as source, the partner's mesh as target (``--partial-cloud``).

Each cloud run is made with ``cloud_normals`` ``gate`` and ``pca12`` (what ``choose`` compares; its
pick is the run of higher ``probe_confidence``, printed). Landmarks: those of the benchmark's 5 that
the cut kept. IFM with the defaults, one thread. Per run: the mean geodesic error on the kept part
(x 1e-3 sqrt(area) of the full mesh the errors are measured on, every 5th ``.vts`` row with a
counterpart) of the start (the initial map) and of the final map, the start's name, the confidence.
``--variant`` names a code variant in the records (the script measures whatever corrkit is imported):
``main`` patches the start to have no side terms with a cloud (the product's behaviour); ``side``
(side terms on clouds, from their one-ring triangles) and ``nomirror`` (the same without the mirror
hypothesis on clouds, ``CLOUD_SKIPS``) were measured with this branch's commit 3ea6ed1, whose
corrkit/partial_init.py and partial_select.py had them; they lost (docs/studies/clouds17.md) and were
reverted, so with today's corrkit every variant measures the product. ``nomirror`` copies ``side``'s
record wherever side's start was not the mirror image (then the same map; not with 2 landmarks).

    python benchmarks/clouds17_mixed.py --shapes 2,6,10 --out benchmarks/results/clouds17/mixed.jsonl
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402

DIRECTIONS = ("part->cloud", "cloud->part", "part->mesh", "mesh->part", "pcloud->mesh")


def cut_pair(i: int):
    """``(M, cut Shape, kept, inverse index)`` of shape ``i`` cut to 70 % (legs removed)."""
    from corrkit.derive import cut_by_plane
    from corrkit.shape import Shape

    M = ic.load_shape(i)
    V, F, kept = cut_by_plane(M.vertices, M.faces, 0.7, direction=np.array([0.0, -1.0, 0.0]))
    inv = -np.ones(M.n_vertices, np.int64)
    inv[kept] = np.arange(len(kept))
    return M, Shape(V, F, f"cut_{i:03d}"), kept, inv


def errors(p: np.ndarray, D: np.ndarray, to_full: np.ndarray | None, valid: np.ndarray) -> float:
    """Mean of ``D[row, to_full[p[row]]]`` over the rows where ``valid`` and ``p >= 0``."""
    ok = valid & (p >= 0)
    cols = p[ok] if to_full is None else to_full[p[ok]]
    return float(D[np.flatnonzero(ok), cols].mean())


def run_one(i: int, direction: str, normals: str, variant: str) -> dict:
    """One run; the record."""
    from corrkit.evaluation import geodesic_solver
    from corrkit.map_scores import probe_confidence
    from corrkit.pipeline import run_match
    from corrkit.shape import Shape

    j = i + 1
    M, part, kept, inv = cut_pair(i)
    N = ic.load_shape(j)
    lm = ic.landmarks(i, j)
    keep = inv[lm[:, 0]] >= 0
    lm_part, lm_other = inv[lm[keep, 0]], lm[keep, 1]
    vs, vt = ic.gt_rows(i), ic.gt_rows(j)
    rows = np.arange(0, len(vs), 5)
    on_part = inv[vs[rows]] >= 0
    if direction in ("part->cloud", "part->mesh", "pcloud->mesh"):
        source = part if direction != "pcloud->mesh" else Shape(part.vertices, None, f"pcloud_{i:03d}")
        target = Shape(N.vertices, None, f"cloud_{j:03d}") if direction == "part->cloud" else N
        landmarks, params = np.stack([lm_part, lm_other], axis=1), {"partial": "source"}
        D = geodesic_solver(M).distances(vs[rows]) / np.sqrt(M.area)
        at, to_full = vt[rows], kept  # the map at these target rows gives part vertices

        def err(p):
            return errors(p[at], D, to_full, on_part)
    else:
        source = Shape(N.vertices, None, f"cloud_{j:03d}") if direction == "cloud->part" else N
        target = part
        landmarks, params = np.stack([lm_other, lm_part], axis=1), {"partial": "target"}
        D = geodesic_solver(N).distances(vt[rows]) / np.sqrt(N.area)
        at = np.where(on_part, inv[vs[rows]], 0)

        def err(p):
            return errors(p[at], D, None, on_part)
    t = time.perf_counter()
    r = run_match(source, target, landmarks, "fmap", params, "ifm", {}, threads=1, cloud_normals=normals)
    rec = {"i": i, "j": j, "direction": direction, "normals": normals, "variant": variant,
           "landmarks": int(len(landmarks)), "start": str(r.init.info.get("start", "")),
           "start_error": round(1000 * err(r.init.p2p), 1), "error": round(1000 * err(r.p2p), 1),
           "confidence": round(float(probe_confidence(r.source, r.target, r.p2p)), 4),
           "kept_normals": r.cloud_normals, "seconds": round(time.perf_counter() - t, 1)}
    return rec


def emulate_no_cloud_side_terms() -> None:
    """The partial start as before round 17: no side terms when a point cloud is in the pair (the
    variant ``main``; side_weight 0 in the coordinates, no side agreement in the start's score)."""
    from corrkit import partial_init, partial_select

    coords, scorer_init = partial_init.landmark_coordinates, partial_select.MapDistortion.__init__

    def landmark_coordinates(part, full, X_P, X_F, lm_part, lm_full, side_weight=partial_init.SIDE_WEIGHT,
                             *rest, **kwargs):
        if part.is_point_cloud or full.is_point_cloud:
            side_weight = 0.0
        return coords(part, full, X_P, X_F, lm_part, lm_full, side_weight, *rest, **kwargs)

    def init(self, part, full, *args, **kwargs):
        scorer_init(self, part, full, *args, **kwargs)
        if part.is_point_cloud or full.is_point_cloud:
            self.sines = None

    partial_init.landmark_coordinates = landmark_coordinates
    partial_select.MapDistortion.__init__ = init


def main(argv: list[str] | None = None) -> None:
    warnings.simplefilter("ignore")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", default="10,20,30", help="comma-separated training shapes i (partner i + 1)")
    ap.add_argument("--directions", default="part->cloud,cloud->part,part->mesh,mesh->part")
    ap.add_argument("--variant", default="main", help="a name for the records; 'main' patches the start to have "
                    "no side terms with a cloud; 'side' empties CLOUD_SKIPS (commit 3ea6ed1 only; see the docstring)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    if args.variant in ("main", "side"):
        from corrkit import partial_init

        partial_init.CLOUD_SKIPS = ()  # "side": the side terms with the mirror hypothesis on clouds
    if args.variant == "main":
        emulate_no_cloud_side_terms()
    shapes = [int(a) for a in args.shapes.split(",")]
    if not all(0 <= i < 79 for i in shapes):
        raise SystemExit("training shapes only: 0..78 (the partner is i + 1)")
    done = ic.recorded_keys(args.out, lambda r: (r["i"], r["direction"], r["normals"], r["variant"]))
    side = {}  # the "side" records: the other variants equal them where the start was not the mirror image
    if args.out and Path(args.out).is_file():
        import json

        for line in Path(args.out).read_text().splitlines():
            r = json.loads(line) if line.strip() else {}
            if r.get("variant") == "side" and "error" in r:
                side[(r["i"], r["direction"], r["normals"])] = r
    for i in shapes:
        _M, _part, _kept, inv = cut_pair(i)
        if args.variant != "main" and (inv[ic.landmarks(i, i + 1)[:, 0]] >= 0).sum() < 2:
            # under 2 landmarks the start is the partial functional map fit: no side terms, the variant is main
            print(f"{i}: fewer than 2 landmarks on the cut; the {args.variant} runs equal main's", flush=True)
            continue
        for direction in args.directions.split(","):
            for normals in (("gate", "pca12") if "cloud" in direction else ("pca12",)):
                if (i, direction, normals, args.variant) in done:
                    continue
                known = side.get((i, direction, normals))
                same = known and "mirror" not in known["start"] and known["landmarks"] != 2  # (2: branches)
                if args.variant not in ("main", "side") and same:
                    # the hypotheses left out (CLOUD_SKIPS) were not chosen: the same start, the same map
                    ic.emit_record({**known, "variant": args.variant, "copied_from": "side"}, args.out)
                    continue
                try:
                    rec = run_one(i, direction, normals, args.variant)
                except Exception as exc:  # noqa: BLE001 - a failed run is a result here
                    rec = {"i": i, "direction": direction, "normals": normals, "variant": args.variant,
                           "failed": str(exc)[:160]}
                ic.emit_record(rec, args.out)


if __name__ == "__main__":
    main()
