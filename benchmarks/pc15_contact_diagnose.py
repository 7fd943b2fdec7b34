"""Round 15: which shortcut edges remain in vertex clouds whose limbs touch, and what their normals do.

For each FAUST_r training shape (``--shapes``), the product's vertex-cloud Laplacian (estimated,
globally oriented normals, tilt and agreement filter, agreement weights) is built, and each of its
edges is labelled a *true shortcut* when the mesh geodesic between its ends exceeds 3 x its length
(``SHORTCUT``, as pcpair10 and pc12). Per shape, one JSON line: the number of edges and shortcuts,
their share of ``W``'s weight without and with the agreement weights, how many shortcuts are direct
neighbour pairs kept by the filter (the rest are joined by a third point's one ring), the quantiles
of their normals' dot product and tilt, how many shortcut ends have an estimated normal whose sign
disagrees with the mesh's vertex normal, the dot product of the two ends' *mesh* normals (do the two
sheets face each other?), and where the shortcuts are: the pairs of body regions they join. Regions
are the nearest of the 5 landmarks (geodesic on the mesh; ``LANDMARK_NAMES``).

    python benchmarks/pc15_contact_diagnose.py --shapes 7,17,27,67,57,66,76,36,6,50,14,1 \
        --out benchmarks/results/pc15/contact_diagnose.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402

SHORTCUT = 3.0


def region_labels(i: int, evaluator) -> np.ndarray:
    """``(n,)`` index of the landmark (of ``ic.LANDMARK_ROWS``) nearest to each vertex of shape ``i``."""
    lm = ic.gt_rows(i)[np.array(ic.LANDMARK_ROWS)]
    return np.argmin(evaluator.distances(i)[lm], axis=0)


def q(x: np.ndarray) -> list[float]:
    return [round(float(v), 3) for v in np.quantile(x, (0.1, 0.5, 0.9))] if len(x) else []


def diagnose(i: int, evaluator) -> dict:
    from corrkit.derive import vertex_cloud
    from corrkit.geometry import vertex_normals
    from corrkit.pointcloud import knn, shape_point_cloud_laplacians, surface_neighbours
    from corrkit.shape import Shape

    mesh = ic.load_shape(i)
    cloud = Shape(vertex_cloud(mesh.vertices), None, f"v{i}")
    P, N = cloud.vertices, cloud.normals
    W, _, Wm = shape_point_cloud_laplacians(P, N)
    T = sp.triu(Wm, 1).tocoo()
    a, b, w0 = T.row, T.col, -T.data
    w1 = -np.asarray(W[a, b]).ravel()
    d = np.linalg.norm(P[a] - P[b], axis=1)
    D = evaluator.distances(i)
    true = D[a, b] > SHORTCUT * d
    e = (P[b] - P[a]) / d[:, None]
    tilt = np.maximum(np.abs((e * N[a]).sum(1)), np.abs((e * N[b]).sum(1)))
    dot = (N[a] * N[b]).sum(1)
    Nm = vertex_normals(mesh.vertices, mesh.faces)
    wrong = (N * Nm).sum(1) < 0
    mesh_dot = (Nm[a] * Nm[b]).sum(1)
    _, idx, keep = surface_neighbours(P, N, 30)
    keep &= np.einsum("nd,nkd->nk", N, N[idx]) >= 0.0
    n = len(P)
    direct = sp.csr_matrix((np.ones(keep.sum()), (np.repeat(np.arange(n), 30)[keep.ravel()], idx[keep])), shape=(n, n))
    direct = direct + direct.T
    is_direct = np.asarray(direct[a, b]).ravel() > 0
    # true shortcuts among the 30-nearest pairs (what the before-construction oracle cut)
    dist30, idx30 = knn(P, 30)
    knn_true = D[np.arange(n)[:, None], idx30] > SHORTCUT * dist30
    knn_true_kept = knn_true & keep
    lab = region_labels(i, evaluator)
    t = true
    pairs, counts = np.unique(np.sort(np.stack([lab[a[t]], lab[b[t]]], 1), axis=1), axis=0, return_counts=True)
    ends = np.unique(np.concatenate([a[t], b[t]]))
    return {
        "shape": i, "n": n, "edges": int(len(a)), "shortcuts": int(t.sum()),
        "shortcut_weight_share_unweighted": float(w0[t].sum() / w0.sum()),
        "shortcut_weight_share_weighted": float(w1[t].sum() / w1.sum()),
        "shortcut_mean_factor": float((w1[t] / w0[t]).mean()) if t.any() else None,
        "other_mean_factor": float((w1[~t] / w0[~t]).mean()),
        "shortcut_zero_weight": int((w1[t] <= 0).sum()),
        "shortcut_direct": int((t & is_direct).sum()),
        "shortcut_ends": int(len(ends)),
        "shortcut_ends_wrong_sign": int(wrong[ends].sum()), "wrong_sign_all": int(wrong.sum()),
        "shortcut_dot_q": q(dot[t]), "other_dot_q": q(dot[~t]),
        "shortcut_tilt_q": q(tilt[t]), "other_tilt_q": q(tilt[~t]),
        "shortcut_mesh_dot_q": q(mesh_dot[t]),
        "shortcut_len_over_spacing_q": q(d[t] / np.median(d)),
        "shortcut_geodesic_over_len_q": q(D[a[t], b[t]] / d[t]),
        "knn30_true": int(knn_true.sum()), "knn30_true_kept_by_filter": int(knn_true_kept.sum()),
        "regions": {f"{int(p[0])}-{int(p[1])}": int(c) for p, c in zip(pairs, counts, strict=True)},
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--shapes", default="7,17,27,67,57,66,76,36,6,50,14,1")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    ev = ic.Evaluator()
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: r["shape"])
    for i in (int(s) for s in args.shapes.split(",")):
        if i in done:
            continue
        rec = diagnose(i, ev)
        with out.open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
