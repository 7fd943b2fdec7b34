"""Issue 16 study: what the left-right 'flips' of the hypothesis search do, region by region (training only).

Body regions are read off training shape 0 (standing, x = left-right, y = up, z = front) through the
FAUST template rows (.vts) and carried to every shape by its own rows. For a map of a pair, each
ground-truth line (a template row) gets the region of its true source point; the table counts where
the map sends it (the region of the image) and the mean error against the ground truth and the
mirrored ground truth per region. A mirror sends left to right and keeps front and back; a
180-degree turn about the vertical axis sends left to right and front to back.

    python benchmarks/auto_flip_regions.py [PAIRS like 38-69,7-23 ...]
"""

from __future__ import annotations

import sys
from functools import cache

import numpy as np
from auto_common import Scorer, dataset, load_shape, name
from scipy.spatial import cKDTree

from corrkit.hypotheses import DescriptorFit
from corrkit.sampled_pair import SampledPair, coarse_zoomout
from corrkit.threads import blas_threads, set_thread_budget

VARIANT = {"w_desc": 1.0, "w_lap": 1e-2, "w_comm": 1.0, "w_orient": 1.0}
# the six training flips of the search and the correct hypothesis's signs (auto_study_r1.jsonl)
CASES = {(38, 69): ([1, -1, 1, 1, 1, 1], [1, 1, -1, -1, 1, 1]), (7, 23): ([1, 1, 1, 1, 1, 1], [1, 1, -1, -1, 1, 1]),
         (6, 24): ([1, 1, -1, 1, 1, 1], [1, 1, 1, -1, 1, 1]), (6, 79): ([1, -1, 1, 1, 1, 1], [1, 1, -1, -1, -1, 1]),
         (3, 15): ([1, 1, -1, 1, 1, 1], [1, 1, 1, -1, -1, 1]), (1, 50): ([1, 1, 1, -1, -1, 1], [1, 1, -1, 1, 1, 1])}


@cache
def row_labels() -> np.ndarray:
    """Region name of every template row, from shape 0's coordinates."""
    X = load_shape(0).vertices[dataset().vts(name(0))]
    x, y, z = X[:, 0] - 0.225, X[:, 1], X[:, 2]
    side = np.where(x > 0, "L", "R")  # the subject's left is +x (seen from the front, the viewer's right)
    fb = np.where(z > 0.085, "front", "back")
    lab = np.empty(len(X), dtype=object)
    for r in range(len(X)):
        if y[r] > 0.83:
            lab[r] = "head " + ("face" if z[r] > 0.125 else "back")
        elif abs(x[r]) > 0.115 and y[r] < 0.78:
            lab[r] = "arm " + side[r]
        elif y[r] < 0.07:
            lab[r] = f"foot {side[r]} " + ("toes" if z[r] > 0.06 else "heel")
        elif y[r] < 0.45:
            lab[r] = f"leg {side[r]} " + ("front" if z[r] > 0.06 else "back")
        else:
            lab[r] = f"torso {side[r]} {fb[r]}"
    return lab


@cache
def turned_rows() -> np.ndarray:
    """Template row of the 180-degree turn (about the vertical axis) of every row, on shape 0.

    The mirror image of the row (the .sym.vts rows), reflected front to back through the middle of the
    body part at that height: the mean depth of the rows within 2.5 cm in (x, y).
    """
    d = dataset()
    V = load_shape(0).vertices
    rows, sym = d.vts(name(0)), d.vts(name(0), symmetric=True)
    X = V[rows]
    tree = cKDTree(X[:, :2])
    Xm = V[sym]
    zc = np.array([X[nb, 2].mean() for nb in tree.query_ball_point(Xm[:, :2], 0.025)])
    T = Xm.copy()
    T[:, 2] = 2 * zc - Xm[:, 2]
    return cKDTree(X).query(T)[1]


@cache
def vertex_labels(i: int) -> np.ndarray:
    """Region of every vertex of shape ``i``: that of its nearest template row's vertex."""
    V = load_shape(i).vertices
    rows = dataset().vts(name(i))
    return row_labels()[cKDTree(V[rows]).query(V)[1]]


def region_table(i: int, j: int, p2p: np.ndarray, sc: Scorer) -> list[tuple[str, int, float, float, float, str]]:
    """Per region of the true source point: count, mean error against the ground truth, the mirrored and the
    turned ground truth, and the most frequent image regions."""
    lab_rows = row_labels()
    vs = dataset().vts(name(i))
    # the template row of each ground-truth line: gs = vts_i[row]
    rows = np.arange(len(vs))
    img = vertex_labels(i)[p2p[sc.gt]]
    err = sc.D[sc.gs, p2p[sc.gt]] * sc.scale
    err_s = sc.D[sc.gs, p2p[sc.gt_sym]] * sc.scale
    # the turned ground truth: row r of the source goes to the target's turned row
    vt = dataset().vts(name(j))
    err_t = sc.D[vs, p2p[vt[turned_rows()]]] * sc.scale
    out = []
    for reg in sorted(set(lab_rows)):
        m = lab_rows[rows] == reg
        vals, counts = np.unique(img[m], return_counts=True)
        ranked = sorted(zip(vals, counts, strict=True), key=lambda t: -t[1])[:2]
        top = ", ".join(f"{v} {c / m.sum():.0%}" for v, c in ranked)
        out.append((reg, int(m.sum()), float(err[m].mean()), float(err_s[m].mean()), float(err_t[m].mean()), top))
    return out


def coarse_map(M, N, fit, signs) -> np.ndarray:
    C0 = fit.solve(np.array(signs, float), prior_k=6, w_prior=10.0, **VARIANT)
    pair = SampledPair.build(M, N, 50, 500, 0)
    C, _ = coarse_zoomout(pair, C0, 50, 5)
    return pair.dense(C)


def main() -> None:
    set_thread_budget(1)
    cases = CASES
    if len(sys.argv) > 1:
        want = [tuple(int(a) for a in s.split("-")) for s in sys.argv[1:]]
        cases = {p: CASES[p] for p in want}
    for (i, j), (wrong, right) in cases.items():
        M, N = load_shape(i), load_shape(j)
        sc = Scorer(i, j)
        with blas_threads(1):
            fit = DescriptorFit.build(M, N)
            for tag, signs in (("selected (wrong)", wrong), ("correct", right)):
                p = coarse_map(M, N, fit, signs)
                tab = region_table(i, j, p, sc)
                tot = [sum(t[1] * t[c] for t in tab) / sum(t[1] for t in tab) for c in (2, 3, 4)]
                print(f"\n{i}-{j} {tag} signs {signs}: error {tot[0] * 1e3:.0f}, mirrored {tot[1] * 1e3:.0f}, "
                      f"turned {tot[2] * 1e3:.0f}")
                print(f"  {'region':<18} {'n':>5} {'err':>5} {'mirr':>5} {'turn':>5}  image")
                for reg, n, e, es, et, top in tab:
                    print(f"  {reg:<18} {n:5d} {e * 1e3:5.0f} {es * 1e3:5.0f} {et * 1e3:5.0f}  {top}")


if __name__ == "__main__":
    main()
