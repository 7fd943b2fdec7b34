"""Issue 16 study: ground-truth-free scores that might tell the search's left-right swaps from the right map.

For every training pair (auto_common.train_pair_set, shapes 0-79; the seven pairs the search gets
wrong first), the product's search (corrkit.hypotheses.search_hypotheses, defaults) is run and every
distinct coarse candidate gets, besides its search scores, candidate scores computed on the same
500 samples:

- ``geo``: relative geodesic distortion (Dijkstra along the mesh edges between all samples, each
  shape's distances divided by their mean): mean ``|d_N(a, b) - d_M(q_a, q_b)|``;
- ``geo_local``: the same over sample pairs closer than 0.25 (relative) on the target;
- ``wks_lo``, ``wks_mid``, ``wks_hi``, ``hks_lo``, ``hks_hi``: descriptor residuals of the matched
  samples (WKS on 100 eigenpairs, 60 energies on the source's log range, in thirds; HKS small and
  large times), relative to random pairs;
- the fit's energies (``E_*``, :meth:`corrkit.hypotheses.DescriptorFit.energies`).

and, for the study only, its error and mirrored error on every 5th ground-truth line. One JSON line
per pair; resumable.

    python benchmarks/auto_flip_scores.py OUT.jsonl [--limit N]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, load_shape, open_resumable, subject, train_pair_set
from scipy.sparse.csgraph import dijkstra

from corrkit.descriptors import wks
from corrkit.hypotheses import DescriptorFit, SampledPair, search_hypotheses
from corrkit.map_scores import edge_graph
from corrkit.threads import blas_threads, set_thread_budget

VARIANT = {"w_desc": 1.0, "w_lap": 1e-2, "w_comm": 1.0, "w_orient": 1.0}
FAILS = [(38, 69), (7, 23), (7, 46), (6, 24), (6, 79), (3, 15), (1, 50)]


def sample_geodesics(shape, idx: np.ndarray) -> np.ndarray:
    """Relative geodesic distances among the samples ``idx`` (divided by their mean)."""
    D = dijkstra(edge_graph(shape), directed=False, indices=idx)[:, idx]
    D = np.where(np.isfinite(D), D, np.nanmax(np.where(np.isfinite(D), D, np.nan)))
    return D / D.mean()


def descriptor_bands(M, N, pair: SampledPair, k: int = 100) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Sampled WKS / HKS bands of both shapes, energies (times) shared from the source's spectrum."""
    eM, pM = M.eigenbasis(k)
    eN, pN = N.eigenbasis(k)
    lam = eM[eM > 1e-9]
    bounds = (float(np.log(lam.min())), float(np.log(lam.max())))
    wM = wks(eM, pM[pair.idx_M], 60, bounds=bounds)
    wN = wks(eN, pN[pair.idx_N], 60, bounds=bounds)
    out = {"wks_lo": (wM[:, :20], wN[:, :20]), "wks_mid": (wM[:, 20:40], wN[:, 20:40]),
           "wks_hi": (wM[:, 40:], wN[:, 40:])}
    times = np.geomspace(4 * np.log(10) / lam.max(), 4 * np.log(10) / lam.min(), 40)
    fM = np.exp(-np.outer(times, eM))
    fM /= fM.sum(axis=1, keepdims=True)
    fN = np.exp(-np.outer(times, eN))
    fN /= fN.sum(axis=1, keepdims=True)
    hM, hN = (pM[pair.idx_M] ** 2) @ fM.T, (pN[pair.idx_N] ** 2) @ fN.T
    out["hks_hi"] = (hM[:, :13], hN[:, :13])  # small times: fine scale
    out["hks_lo"] = (hM[:, 27:], hN[:, 27:])
    return out


def desc_residual(dM: np.ndarray, dN: np.ndarray, q: np.ndarray) -> float:
    """Mean squared descriptor difference of matched samples over that of random pairs (columns scaled)."""
    s = np.sqrt((dN**2).mean(axis=0) + (dM**2).mean(axis=0)) + 1e-300
    a, b = dN / s, dM / s
    ref = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1).mean() if len(a) < 600 else 1.0
    return float(((a - b[q]) ** 2).sum(-1).mean() / ref)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--no-geo", action="store_true", help="skip the geodesic scores (the slow part)")
    args = ap.parse_args()
    set_thread_budget(1)
    rest = [p for p in train_pair_set() if p not in FAILS]
    # cross-subject pairs first: the search's failures are all there
    cross = [p for p in rest if subject(p[0]) != subject(p[1])]
    pairs = FAILS + cross + [p for p in rest if p not in cross]
    pairs = pairs[: args.limit]
    done, out = open_resumable(args.out)
    for n, (i, j) in enumerate(pairs):
        if (i, j) in done:
            continue
        t0 = time.perf_counter()
        M, N = load_shape(i), load_shape(j)
        sc = Scorer(i, j)
        with blas_threads(1):
            fit = DescriptorFit.build(M, N)
            best, cands, _ = search_hypotheses(M, N, fit, VARIANT)
            pair = SampledPair.build(M, N, 50, 500, 0)  # the search's samples (same seed)
            t = time.perf_counter()
            if not args.no_geo:
                GM, GN = sample_geodesics(M, pair.idx_M), sample_geodesics(N, pair.idx_N)
                local = GN < 0.25
            t_geo = time.perf_counter() - t
            bands = descriptor_bands(M, N, pair)
            rows, seen = [], {}
            for c in cands:
                key = c.q.tobytes()
                if key not in seen:
                    q = c.q
                    s = {}
                    if not args.no_geo:
                        dist = np.abs(GN - GM[np.ix_(q, q)])
                        s = {"geo": float(dist.mean()), "geo_local": float(dist[local].mean())}
                    s.update({b: desc_residual(dM, dN, q) for b, (dM, dN) in bands.items()})
                    s.update({f"E_{a}": v for a, v in fit.energies(c.C).items()})
                    s["e"], s["s"] = sc.lines_error(pair, c.C, 5)
                    seen[key] = s
                rows.append({**c.summary(), **seen[key]})
        rec = {"pair": [i, j], "cross": subject(i) != subject(j), "selected": best, "t_geo": t_geo,
               "candidates": rows}
        out.write(json.dumps(rec) + "\n")
        out.flush()
        sel = rows[best]
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} sel {sel['label']} e {sel['e'] * 1e3:.0f} "
              f"best {min(r['e'] for r in rows) * 1e3:.0f} geo {t_geo:.2f}s ({time.perf_counter() - t0:.1f}s)",
              file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
