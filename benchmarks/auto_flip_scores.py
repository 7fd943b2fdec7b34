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

    python benchmarks/auto_flip_scores.py OUT.jsonl [--limit N] [--no-geo]
    python benchmarks/auto_flip_scores.py OUT.jsonl --report     # the tables of docs/studies/auto_search.md

The report replays selection rules offline on the records: the search's rank (embedding + Laplacian
residuals over their medians, orientation gate 0.6) plus ``w`` times a candidate score over its
median; or the rule the product adopted (corrkit.hypotheses.coarse_rank): among the candidates
within a tolerance of the best rank, the lowest score wins. Per rule: the mean coarse error, the
pairs above 50, and how many of those the rule repairs (+) and breaks (-) against the search.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import Scorer, open_resumable, pending_pairs, subject, train_pair_set
from scipy.sparse.csgraph import dijkstra

from corrkit.descriptors import wks
from corrkit.hypotheses import DescriptorFit, search_hypotheses
from corrkit.map_scores import edge_graph
from corrkit.sampled_pair import SampledPair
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


def _pick(cands: list[dict], key: str | None, weight: float = 0.0, tolerance: float | None = None) -> int:
    """The candidate a rule selects (see the module docstring)."""
    emb = np.array([c["embedding"] for c in cands])
    lap = np.array([c["laplacian"] for c in cands])
    ok = np.array([c["orientation"] for c in cands]) >= 0.6
    v = emb / np.median(emb) + lap / np.median(lap)
    if key is None:
        return int(np.argmin(np.where(ok, v, v + 100)))
    score = np.array([c[key] for c in cands])
    if tolerance is not None:
        base = np.where(ok, v, v + 100)
        near = base <= base.min() * (1 + tolerance)
        return int(np.argmin(np.where(near, score, np.inf)))
    v = v + weight * score / np.median(score)
    return int(np.argmin(np.where(ok, v, v + 100)))


def report(path: str) -> None:
    """Print the rule tables (Markdown) of the records in ``path``."""
    recs = [json.loads(x) for x in open(path) if x.strip()]
    recs = [r for r in recs if "wks_mid" in r["candidates"][0]]

    def cell(rs, key, **rule) -> str:
        e = np.array([r["candidates"][_pick(r["candidates"], key, **rule)]["e"] for r in rs])
        e0 = np.array([r["candidates"][_pick(r["candidates"], None)]["e"] for r in rs])
        rep, brk = int(((e0 > 0.05) & (e <= 0.05)).sum()), int(((e0 <= 0.05) & (e > 0.05)).sum())
        return f"{e.mean() * 1e3:.1f}, {int((e > 0.05).sum())} (+{rep} −{brk})"

    n_cross = sum(r["cross"] for r in recs)
    print(f"{len(recs)} training pairs ({n_cross} across subjects); the search: {cell(recs, None)}\n")
    weights = (0.5, 1, 2, 3, 4, 6)
    print("| score added with weight w | " + " | ".join(f"w = {w}" for w in weights) + " |")
    print("|---|" + "---|" * len(weights))
    for key in ("wks_lo", "wks_mid", "wks_hi", "hks_lo", "hks_hi", "E_desc", "E_comm", "E_orient", "E_lap"):
        print(f"| `{key}` | " + " | ".join(cell(recs, key, weight=w) for w in weights) + " |")
    tols = (0.02, 0.05, 0.1, 0.2, 0.5)
    print("\n| lowest score within a tolerance of the best rank | " + " | ".join(f"{t}" for t in tols) + " |")
    print("|---|" + "---|" * len(tols))
    for key in ("wks_lo", "wks_mid", "wks_hi", "hks_hi", "E_desc"):
        print(f"| `{key}` | " + " | ".join(cell(recs, key, tolerance=t) for t in tols) + " |")
    print("\nwithin subjects / across subjects, `wks_mid` within 0.05:",
          cell([r for r in recs if not r["cross"]], "wks_mid", tolerance=0.05), "/",
          cell([r for r in recs if r["cross"]], "wks_mid", tolerance=0.05))
    print("\nselection changes of `wks_mid` within 0.05 (coarse error before -> after):")
    for r in recs:
        c = r["candidates"]
        a, b = _pick(c, None), _pick(c, "wks_mid", tolerance=0.05)
        if abs(c[a]["e"] - c[b]["e"]) > 0.003 or c[b]["e"] > 0.05:
            print(f"- {r['pair'][0]}-{r['pair'][1]}: {c[a]['e'] * 1e3:.0f} -> {c[b]['e'] * 1e3:.0f} "
                  f"(best candidate {min(x['e'] for x in c) * 1e3:.0f})")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--no-geo", action="store_true", help="skip the geodesic scores (the slow part)")
    args = ap.parse_args()
    if args.report:
        report(args.out)
        return
    set_thread_budget(1)
    rest = [p for p in train_pair_set() if p not in FAILS]
    # cross-subject pairs first: the search's failures are all there
    cross = [p for p in rest if subject(p[0]) != subject(p[1])]
    pairs = FAILS + cross + [p for p in rest if p not in cross]
    pairs = pairs[: args.limit]
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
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
