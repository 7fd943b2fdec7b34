"""Issue 16 study: local scores (orientation reversal, stretch) and a reverse search against the turns.

The search's remaining failures are 180-degree turns about the vertical axis: torso and legs
turned, the feet mirrored, the map twisted at the ankles (docs/studies/auto_search.md). The global
orientation score (fraction of samples keeping the orientation) cannot see them: about 15-25 % of
the samples of a right map are reversed by noise, as many as the turn's feet. This study measures,
for every distinct coarse candidate of the product's search (corrkit.hypotheses.search_hypotheses,
defaults) on the 120 training pairs (auto_common.train_pair_set, shapes 0-79 only):

- ``rev_r``: fraction of target samples where the map reverses orientation, from the least-squares
  2x2 map on the ``r`` nearest samples (r = 6 is ``1 - orientation``; r = 12, 20 average the noise);
- ``lcc``: the largest connected set of reversed samples (6-NN graph of the target samples), as a
  fraction of the samples;
- ``maj``: fraction of samples whose 12-neighbourhood (with itself) is mostly reversed;
- ``patch_P``: fraction of samples in patches (P farthest-point patches of the target samples)
  that are mostly reversed;
- ``st_pXX``: percentile XX of the stretch of the 6-NN edges (image length on the source over
  length on the target, divided by its median), ``st_f3``: fraction of edges stretched over 3x;
- ``aniso_p95``: percentile 95 of the local 2x2 map's singular value ratio;
- ``wb_*``: where the WKS band residual of the product (corrkit.map_scores.band_residual)
  concentrates: percentiles of the per-sample residual and the worst patches' means;
- with ``--reverse``: the search run target -> source as well, and ``cyc``: for every forward
  candidate the mean Euclidean distance (over sqrt(area)) between each target sample and its round
  trip through each of the reverse search's first 5 candidates (in ``cyc_rev``), with the reverse
  ranks (``rev_scores``).

The coarse errors (``e``, every 5th ground-truth line) are taken from the records of
``auto_flip_scores.py`` (results/auto_flip_scores.jsonl), matched by candidate and checked by the
embedding residual, so no geodesics are loaded. One JSON line per pair; resumable.

    python benchmarks/auto_local_scores.py OUT.jsonl [--limit N] [--reverse]
    python benchmarks/auto_local_scores.py OUT.jsonl --report
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from auto_common import RESULTS, open_resumable, pending_pairs, subject, train_pair_set
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from corrkit.geometry import farthest_point_sampling
from corrkit.hypotheses import WKS_BAND, DescriptorFit, distinct_best, search_hypotheses
from corrkit.map_scores import DescriptorBand, SampleGeometry
from corrkit.sampled_pair import SampledPair
from corrkit.threads import blas_threads, set_thread_budget

VARIANT = {"w_desc": 1.0, "w_lap": 1e-2, "w_comm": 1.0, "w_orient": 1.0}
FAILS = [(38, 69), (7, 23), (7, 46), (6, 24), (6, 79), (3, 15), (1, 50)]


def local_maps(geom: SampleGeometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per target sample: determinant and singular values ``(s, 2)`` of the least-squares 2x2 map."""
    img = geom.pos_M[q[geom.nbrs_N]] - geom.pos_M[q][:, None, :]
    img2 = np.einsum("ird,ied->ire", img, geom.frame_M[q])
    G = np.einsum("ire,irf->ief", img2, geom.off_N)  # img2^T off
    S = np.einsum("ire,irf->ief", geom.off_N, geom.off_N)
    A = G @ np.linalg.inv(S + 1e-12 * np.eye(2))
    return np.linalg.det(A), np.linalg.svd(A, compute_uv=False)


def band_scores(band: DescriptorBand, patches: dict[int, np.ndarray], q: np.ndarray) -> dict[str, float]:
    """Where the WKS band residual concentrates: per-sample residuals ``d_a`` (over the band's random-pair
    reference), their 75th / 90th percentiles, the mean of the worst quarter, and per patch of P: the
    largest patch mean and the mean of the worst quarter of the patches."""
    d = ((band.d_N - band.d_M[q]) ** 2).sum(axis=1) / band.ref
    out = {"wb_p75": float(np.percentile(d, 75)), "wb_p90": float(np.percentile(d, 90)),
           "wb_top25": float(np.sort(d)[-len(d) // 4:].mean())}
    for P, lab in patches.items():
        m = np.bincount(lab, weights=d, minlength=P) / np.maximum(np.bincount(lab, minlength=P), 1)
        out[f"wb_pmax_{P}"] = float(m.max())
        out[f"wb_ptop_{P}"] = float(np.sort(m)[-max(P // 4, 1):].mean())
    return out


def local_scores(pair: SampledPair, geoms: dict[int, SampleGeometry], patches: dict[int, np.ndarray],
                 q: np.ndarray, band: DescriptorBand | None = None) -> dict[str, float]:
    """The local scores of the module docstring for the sampled map ``q``."""
    out = band_scores(band, patches, q) if band is not None else {}
    for r, g in geoms.items():
        det, sv = local_maps(g, q)
        rev = det < 0
        out[f"rev_{r}"] = float(rev.mean())
        if r == 6:
            n = len(rev)
            nb = g.nbrs_N
            rows = np.repeat(np.arange(n), nb.shape[1])
            keep = rev[rows] & rev[nb.ravel()]
            adj = coo_matrix((np.ones(keep.sum()), (rows[keep], nb.ravel()[keep])), shape=(n, n))
            _, lab = connected_components(adj, directed=False)
            sizes = np.bincount(lab[rev], minlength=lab.max() + 1) if rev.any() else np.zeros(1)
            out["lcc"] = float(sizes.max() / n)
            out["aniso_p95"] = float(np.percentile(sv[:, 0] / np.maximum(sv[:, 1], 1e-12), 95))
            # edge stretch: image length over length, over its median
            pos_N = pair.target.vertices[pair.idx_N]
            a, b = rows, nb.ravel()
            lt = np.linalg.norm(pos_N[a] - pos_N[b], axis=1)
            ls = np.linalg.norm(g.pos_M[q[a]] - g.pos_M[q[b]], axis=1)
            s = ls / np.maximum(lt, 1e-12)
            s = s / max(float(np.median(s)), 1e-12)
            for p in (90, 95, 99):
                out[f"st_p{p}"] = float(np.percentile(s, p))
            out["st_f3"] = float((s > 3).mean())
        if r == 12:
            nb = np.concatenate([np.arange(len(rev))[:, None], g.nbrs_N], axis=1)
            out["maj"] = float((rev[nb].mean(axis=1) > 0.5).mean())
            rev6 = local_maps(geoms[6], q)[0] < 0
            for P, lab in patches.items():
                frac = np.bincount(lab, weights=rev6, minlength=P) / np.maximum(np.bincount(lab, minlength=P), 1)
                out[f"patch_{P}"] = float((frac[lab] > 0.5).mean())
    return out


def round_trips(fwd: SampledPair, rev: SampledPair, q_f: np.ndarray, q_r: np.ndarray) -> float:
    """Mean distance (over sqrt(area) of the target) between each forward target sample and its round
    trip: forward to a source vertex, its nearest reverse-target sample, back by the reverse map."""
    src_pos = fwd.source.vertices[fwd.idx_M[q_f]]
    near = cKDTree(rev.target.vertices[rev.idx_N]).query(src_pos)[1]
    back = rev.source.vertices[rev.idx_M[q_r[near]]]
    d = np.linalg.norm(back - fwd.target.vertices[fwd.idx_N], axis=1)
    return float(d.mean() / np.sqrt(fwd.target.area))


def study_pairs(limit: int | None = None) -> list[tuple[int, int]]:
    """The 120 training pairs: the round-1 failures first, then cross- and within-subject pairs
    alternately (so a partial run has both)."""
    rest = [p for p in train_pair_set() if p not in FAILS]
    cross = [p for p in rest if subject(p[0]) != subject(p[1])]
    within = [p for p in rest if p not in cross]
    mixed = [p for pr in zip(cross[: len(within)], within, strict=False) for p in pr] + cross[len(within):]
    return (FAILS + mixed)[:limit]


def run_study(out_path: str, limit: int | None, make_scorer, show: tuple[str, ...], extra=None) -> None:
    """For every study pair: the product's search, and ``make_scorer(M, N, pair)(q) -> dict`` on every
    distinct coarse candidate (``pair`` = the search's samples); errors ``e``, ``s`` from
    results/auto_flip_scores.jsonl (checked by the embedding residual). ``extra(M, N, pair, cands,
    rec)``, if given, may add to the pair's record ``rec`` (its rows are ``rec["candidates"]``). One
    JSON line per pair."""
    set_thread_budget(1)
    old = {tuple(r["pair"]): r for r in map(json.loads, open(RESULTS / "auto_flip_scores.jsonl")) if r}
    pairs = study_pairs(limit)
    done, out = open_resumable(out_path)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        with blas_threads(1):
            best, cands, _ = search_hypotheses(M, N, DescriptorFit.build(M, N), VARIANT)
            pair = SampledPair.build(M, N, 50, 500, 0)  # the search's samples (same seed)
            score = make_scorer(M, N, pair)
            rows, seen = [], {}
            for c, o in zip(cands, old[(i, j)]["candidates"], strict=True):
                assert c.label == o["label"] and abs(c.scores["embedding"] - o["embedding"]) < 1e-6 * o["embedding"]
                key = c.q.tobytes()
                if key not in seen:
                    seen[key] = score(c.q)
                rows.append({**c.summary(), **seen[key], "e": o["e"], "s": o["s"]})
            rec = {"pair": [i, j], "cross": subject(i) != subject(j), "selected": best, "candidates": rows}
            if extra is not None:
                extra(M, N, pair, cands, rec)
        out.write(json.dumps(rec) + "\n")
        out.flush()
        b = int(np.argmin([r["e"] for r in rows]))

        def fmt(r: dict) -> str:
            return f"e {r['e'] * 1e3:.0f} " + " ".join(f"{k} {r[k]:.4g}" for k in show)

        print(f"[{n + 1}/{len(pairs)}] {i}-{j} sel {fmt(rows[best])} | best {fmt(rows[b])} "
              f"({time.perf_counter() - t0:.1f}s)", file=sys.stderr, flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--limit", type=int)
    ap.add_argument("--reverse", action="store_true")
    args = ap.parse_args()
    if args.report:
        from auto_local_report import report

        report(args.out)
        return
    run_study(args.out, args.limit, make_scorer, ("orientation", "wks_band"), reverse if args.reverse else None)


def make_scorer(M, N, pair):
    """The q -> local scores function of one pair."""
    geoms = {r: SampleGeometry.build(pair, neighbours=r, distances=False) for r in (6, 12, 20)}
    posN = N.vertices[pair.idx_N]
    patches = {P: cKDTree(posN[farthest_point_sampling(posN, P, 0)]).query(posN)[1] for P in (16, 32)}
    held = min(M.eigenpairs_in_memory, N.eigenpairs_in_memory)
    band = DescriptorBand.build(pair, k=min(100, max(pair.k, held)), band=WKS_BAND)
    return lambda q: local_scores(pair, geoms, patches, q, band)


def reverse(M, N, pair, cands, rec) -> None:
    """The reverse search (target -> source): its 5 best distinct candidates' ranks (``rev_scores``) and
    every forward candidate's round trip through each (``cyc_rev``)."""
    best_r, cands_r, _ = search_hypotheses(N, M, DescriptorFit.build(N, M), VARIANT)
    pair_r = SampledPair.build(N, M, 50, 500, 0)
    top = distinct_best(cands_r, 5)
    rec["rev_scores"] = [float(cands_r[t].score) for t in top]
    cyc: dict[bytes, list[float]] = {}
    for row, c in zip(rec["candidates"], cands, strict=True):
        key = c.q.tobytes()
        if key not in cyc:
            cyc[key] = [round_trips(pair, pair_r, c.q, cands_r[t].q) for t in top]
        row["cyc_rev"] = cyc[key]


if __name__ == "__main__":
    main()
