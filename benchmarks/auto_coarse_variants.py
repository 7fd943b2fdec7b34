"""Issue 16, round 9: other coarse refinements inside the hypothesis search (training shapes only).

The search refines each of its 33 hypotheses by ZoomOut on 500 farthest-point samples (k 30 -> 50,
adjoint nearest neighbour target -> source). Round 8 found right basins left at 54-62 and scrambled
maps ranked first. This script swaps the coarse refinement for one of

- ``nn``: the product's (``corrkit.hypotheses.refine_candidates``), as a check of the replay;
- ``bij`` / ``bij2`` (dense least squares / normal equations with shared refinements, the same
  maps): a two-sided ZoomOut: at each step the target -> source nearest neighbours ``q`` and the
  source -> target nearest neighbours ``p`` in the same spectral embedding (``Phi_N`` against
  ``Phi_M C^T``) and ``C`` fitted to both by one least-squares problem
  ``[Phi_N; Phi_N[p]] C = [Phi_M[q]; Phi_M]`` (the bijectivity coupling of Ren et al., SGP 2021, in
  its simplest form: a map and its inverse must agree on one ``C``);
- ``sink``: ZoomOut whose pointwise step is an entropic transport plan with uniform marginals
  between the two sample sets' embeddings (Sinkhorn, as in Pai et al., CVPR 2021), ``C`` fitted to
  the plan's soft map ``n P Phi_M``; ``eps`` is ``--sink-eps`` times the median squared
  nearest-neighbour distance of the step;

and keeps everything else (scores on the adjoint nearest-neighbour map of the final ``C``, stage-1
rank, twist re-ranking on 2000 samples). Per pair and variant: every candidate's coarse error ``e``
(every 5th ground-truth line), its stage-1 rank, the selection, and the coarse stage's time.

Pairs: ``--from-records`` the failures of the replayed product rule in the recorded round-7/8 files
plus ``--successes`` random recorded successes (seed ``--seed``); or ``--fresh N`` random training
pairs (seed ``--seed``) excluding every recorded pair (``--exclude`` files).

    python benchmarks/auto_coarse_variants.py results/auto_coarse_variants.jsonl --from-records \\
        results/auto_failset.jsonl results/auto_failset_study120.jsonl results/auto_failset_fresh8.jsonl
    python benchmarks/auto_coarse_variants.py results/auto_coarse_fresh9.jsonl --fresh 150 --seed 9 \\
        --exclude results/auto_failset.jsonl results/auto_failset_study120.jsonl results/auto_failset_fresh8.jsonl
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time

import numpy as np
from auto_common import RESULTS, Scorer, geodesics, open_resumable, pending_pairs, subject
from auto_failset import failset_pairs
from auto_failset_report import twist_pick
from auto_local_scores import VARIANT

from corrkit import hypotheses as H
from corrkit.map_scores import DescriptorBand, SampleGeometry, ranking_scores
from corrkit.maps import nearest_neighbors
from corrkit.threads import blas_threads, set_thread_budget


def steps(k0: int, k_end: int, k_step: int) -> list[int]:
    """The basis sizes of the coarse ZoomOut after ``k0`` (as corrkit.hypotheses.coarse_zoomout)."""
    return list(range(k0 + k_step, k_end, k_step)) + ([k_end] if k_end > k0 else [])


def bij_zoomout(pair: H.SampledPair, C: np.ndarray, k_end: int, k_step: int) -> np.ndarray:
    """Two-sided coarse ZoomOut from ``C``; returns ``C_end``."""
    k0 = min(C.shape)
    C = np.asarray(C, float)[:k0, :k0]
    for k in steps(k0, k_end, k_step):
        kc = min(C.shape)
        X = pair.phi_N[:, :kc]
        Y = pair.phi_M[:, :kc] @ C.T
        q = nearest_neighbors(X, Y, threads=1)  # target sample -> source sample
        p = nearest_neighbors(Y, X, threads=1)  # source sample -> target sample
        A = np.vstack([pair.phi_N[:, :k], pair.phi_N[p, :k]])
        B = np.vstack([pair.phi_M[q, :k], pair.phi_M[:, :k]])
        C = np.linalg.lstsq(A, B, rcond=None)[0]
    return C


def match_both(pair: H.SampledPair, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both sampled nearest-neighbour maps of ``C``: ``q`` (target -> source, as ``pair.match``) and
    ``p`` (source -> target), in the same embedding (``Phi_N`` against ``Phi_M C^T``), from one
    float32 product (the indices equal two ``nearest_neighbors`` calls on 132k checked queries)."""
    kN, kM = C.shape
    X = np.ascontiguousarray(pair.phi_N[:, :kN], dtype=np.float32)
    Y = np.ascontiguousarray(pair.phi_M[:, :kM] @ C.T, dtype=np.float32)
    G = X @ Y.T  # |x - y|^2 = |x|^2 + |y|^2 - 2 x.y
    G *= -2.0
    q = np.argmin(G + np.einsum("ij,ij->i", Y, Y)[None, :], axis=1)
    p = np.argmin(G + np.einsum("ij,ij->i", X, X)[:, None], axis=0)
    return q, p


def fmap_both(pair: H.SampledPair, gram_N: np.ndarray, q: np.ndarray, p: np.ndarray, k: int) -> np.ndarray:
    """``argmin_C ||Phi_N C - Phi_M[q]||^2 + ||Phi_N[p] C - Phi_M||^2`` (``k x k``) by its normal
    equations; ``gram_N = Phi_N^T Phi_N`` of the target samples."""
    from scipy.linalg import cho_factor, cho_solve

    A = pair.phi_N[p, :k]
    G = gram_N[:k, :k] + A.T @ A
    rhs = pair.phi_N[:, :k].T @ pair.phi_M[q, :k] + A.T @ pair.phi_M[:, :k]
    return cho_solve(cho_factor(G, check_finite=False), rhs, check_finite=False)


def refine_two_sided(pair: H.SampledPair, geom, cands: list[H.Candidate], k_end: int, k_step: int, band) -> None:
    """``corrkit.hypotheses.refine_candidates`` with the two-sided step (``bij2``; it was the product's
    default at commit 5139b7d): candidates whose two maps coincide share the rest of the refinement,
    the scores are taken on ``pair.match`` of the last ``C``."""
    gram_N = pair.R_N.T @ pair.R_N
    k0 = min(min(c.C0.shape) for c in cands)
    Cs = [np.asarray(c.C0, float)[:k0, :k0] for c in cands]
    qs = [match_both(pair, C) for C in Cs]
    for k in steps(k0, k_end, k_step):
        groups: dict[bytes, list[int]] = {}
        for i, (q, p) in enumerate(qs):
            groups.setdefault(q.tobytes() + p.tobytes(), []).append(i)
        for idx in groups.values():
            C = fmap_both(pair, gram_N, *qs[idx[0]], k)
            qp = match_both(pair, C)
            for i in idx:
                Cs[i], qs[i] = C, qp
    scored: dict[bytes, dict] = {}
    final: dict[int, np.ndarray] = {}
    for c, C in zip(cands, Cs, strict=True):
        q = final.setdefault(id(C), pair.match(C))
        key = q.tobytes()
        if key not in scored:
            scored[key] = ranking_scores(pair, geom, C, q, None, band)
        c.C, c.q, c.scores = C, q, dict(scored[key])


def sinkhorn_plan(D: np.ndarray, eps: float, iters: int = 30) -> np.ndarray:
    """Entropic transport plan with uniform marginals for the cost ``D (n, m)`` (rows: target)."""
    n, m = D.shape
    K = np.exp(-np.minimum((D - D.min()) / eps, 700.0))
    u, v = np.ones(n), np.ones(m)
    for _ in range(iters):
        u = (1.0 / n) / np.maximum(K @ v, 1e-300)
        v = (1.0 / m) / np.maximum(K.T @ u, 1e-300)
    return u[:, None] * K * v[None, :]


def sink_zoomout(pair: H.SampledPair, C: np.ndarray, k_end: int, k_step: int, eps_factor: float = 1.0,
                 iters: int = 30, hard: bool = False) -> np.ndarray:
    """Coarse ZoomOut with a Sinkhorn pointwise step; returns ``C_end``.

    ``hard``: the plan's largest entry per target sample instead of its soft map."""
    k0 = min(C.shape)
    C = np.asarray(C, float)[:k0, :k0]
    for k in steps(k0, k_end, k_step):
        kc = min(C.shape)
        X = pair.phi_N[:, :kc]
        Y = pair.phi_M[:, :kc] @ C.T
        D = np.maximum((X * X).sum(1)[:, None] + (Y * Y).sum(1)[None, :] - 2.0 * X @ Y.T, 0.0)
        eps = eps_factor * max(float(np.median(D.min(axis=1))), 1e-12)
        P = sinkhorn_plan(D, eps, iters)
        from scipy.linalg import solve_triangular

        if hard:
            soft = pair.phi_M[P.argmax(axis=1), :k]
        else:
            soft = (P / np.maximum(P.sum(1, keepdims=True), 1e-300)) @ pair.phi_M[:, :k]

        C = solve_triangular(pair.R_N[:k, :k], pair.Q_N[:, :k].T @ soft, check_finite=False)
    return C


def run_variant(M, N, base: list[H.Candidate], pair, geom, band, name: str, args) -> tuple[int, list, dict]:
    """Refine copies of ``base`` with variant ``name``, score, rank and twist; ``(best, cands, times)``."""
    cands = [copy.deepcopy(c) for c in base]
    t = time.perf_counter()
    if name == "nn":
        H.refine_candidates(pair, geom, cands, H.SEARCH_K_END, H.SEARCH_K_STEP, None, band)
    elif name == "bij2":
        refine_two_sided(pair, geom, cands, H.SEARCH_K_END, H.SEARCH_K_STEP, band)
    else:
        scored: dict[bytes, dict] = {}
        for c in cands:
            if name == "bij":
                C = bij_zoomout(pair, c.C0, H.SEARCH_K_END, H.SEARCH_K_STEP)
            elif name == "sinkhard":
                C = sink_zoomout(pair, c.C0, H.SEARCH_K_END, H.SEARCH_K_STEP, args.sink_eps, args.sink_iters, hard=True)
            else:
                C = sink_zoomout(pair, c.C0, H.SEARCH_K_END, H.SEARCH_K_STEP, args.sink_eps, args.sink_iters)
            q = pair.match(C)
            key = q.tobytes()
            if key not in scored:
                scored[key] = ranking_scores(pair, geom, C, q, None, band)
            c.C, c.q, c.scores = C, q, dict(scored[key])
    t_coarse = time.perf_counter() - t
    H.select(cands, H.MIN_ORIENTATION)
    stage1 = np.array([c.score for c in cands])
    t = time.perf_counter()
    best = H.twist_rerank(M, N, cands, 0)
    return best, [stage1, cands], {"coarse": t_coarse, "twist": time.perf_counter() - t}


def record_pairs(paths: list[str], successes: int, seed: int) -> list[tuple[int, int]]:
    """The failures of the replayed product rule in the records, then ``successes`` random successes."""
    recs = [json.loads(x) for p in paths for x in open(RESULTS / p if "/" not in p else p) if x.strip()]
    fails = [tuple(r["pair"]) for r in recs if r["candidates"][twist_pick(r["candidates"])]["e"] > 0.05]
    ok = [tuple(r["pair"]) for r in recs if tuple(r["pair"]) not in set(fails)]
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(ok), min(successes, len(ok)), replace=False)
    return fails + [ok[i] for i in sorted(pick)]


def study_pairs(args) -> list[tuple[int, int]]:
    """The pairs of a coarse or confidence study: ``--from-records`` (:func:`record_pairs`), else
    ``--fresh`` random training pairs (seed ``--seed``) none of which is in the ``--exclude`` records;
    the first ``--limit``."""
    if args.from_records:
        pairs = record_pairs(args.from_records, args.successes, args.seed)
    else:
        exclude = {tuple(json.loads(x)["pair"]) for p in args.exclude
                   for x in open(RESULTS / p if "/" not in p else p) if x.strip()}
        pairs = failset_pairs(args.fresh, args.seed, exclude)
        assert not set(pairs) & exclude
    return pairs[: args.limit]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--from-records", nargs="*", default=None)
    ap.add_argument("--successes", type=int, default=60)
    ap.add_argument("--fresh", type=int, default=0)
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--exclude", nargs="*", default=[])
    ap.add_argument("--variants", default="nn,bij,sink")
    ap.add_argument("--sink-eps", type=float, default=1.0)
    ap.add_argument("--sink-iters", type=int, default=30)
    ap.add_argument("--limit", type=int)
    args = ap.parse_args()
    set_thread_budget(1)
    pairs = study_pairs(args)
    variants = args.variants.split(",")
    done, out = open_resumable(args.out)
    for n, i, j, t0, M, N in pending_pairs(pairs, done):
        geodesics.cache_clear()
        sc = Scorer(i, j)
        with blas_threads(1):
            fit = H.DescriptorFit.build(M, N)
            C_fit = fit.solve(**VARIANT)
            base = [H.Candidate("fit", C_fit)]
            svs = H.ordered_sign_vectors(np.diag(C_fit)[:6], 32)
            for s, C0 in zip(svs, fit.solve_signs(svs, 6, H.PRIOR_WEIGHT, **VARIANT), strict=True):
                base.append(H.Candidate("signs " + "".join("+" if x > 0 else "-" for x in s[1:]), C0, signs=s))
            pair = H.SampledPair.build(M, N, H.SEARCH_K_END, H.SEARCH_SAMPLES, 0)
            geom = SampleGeometry.build(pair, distances=False)
            held = min(M.eigenpairs_in_memory, N.eigenpairs_in_memory)
            band = DescriptorBand.build(pair, k=min(H.WKS_BAND_EIGENPAIRS, max(pair.k, held)), band=H.WKS_BAND)
            rec = {"pair": [i, j], "cross": subject(i) != subject(j)}
            for v in variants:
                best, (stage1, cands), times = run_variant(M, N, base, pair, geom, band, v, args)
                errs = [sc.lines_error(pair, c.C)[0] for c in cands]
                rec[v] = {"selected": best, "e_sel": errs[best], "e": errs, "stage1": stage1.tolist(),
                          "first": int(np.argmin(stage1)), "times": times,
                          "twist": [c.scores.get("twist") for c in cands]}
        rec["seconds"] = time.perf_counter() - t0
        out.write(json.dumps(rec) + "\n")
        out.flush()
        msg = " ".join(f"{v} {rec[v]['e_sel'] * 1e3:.0f}/{min(rec[v]['e']) * 1e3:.0f}" for v in variants)
        print(f"[{n + 1}/{len(pairs)}] {i}-{j} {msg} {rec['seconds']:.1f}s", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
