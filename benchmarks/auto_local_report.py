"""Rule tables of ``auto_local_scores.py`` records (issue 16 study, training pairs only).

Every rule starts from the product's rank (corrkit.hypotheses.coarse_rank: embedding + Laplacian
residuals over their medians, orientation gate, WKS band tie-break within 5 %) and changes it with
one local score ``X`` (see auto_local_scores.py), *before* the band tie-break:

- ``add w``: ``+ w X / median(X)``;
- ``gate t``: candidates with ``X > t`` rank after the others (if any candidate is below ``t``);
- ``rel f``: candidates with ``X > f * min(X)`` over the candidates within 20 % of the best rank
  rank after the others;
- ``tie t``: the band tie-break with ``X`` instead of the mean band residual, within ``t``;
- ``tie2 t``: within ``t`` of the best rank, the lowest ``band / max + X / max`` (over those candidates);
- ``cyc``: (reverse search) ``+ w * min_j (cyc_ij + rank_j / 10)`` over the reverse candidates.

Per rule: mean coarse error, pairs above 50, failures repaired (+) and right pairs broken (-)
against the product's selection.

    python benchmarks/auto_local_report.py OUT.jsonl
"""

from __future__ import annotations

import json
import sys

import numpy as np

from corrkit.hypotheses import MIN_ORIENTATION, WKS_BAND, WKS_BAND_FLOOR, WKS_BAND_TOLERANCE  # noqa: F401

FAIL = 0.05


def base_rank(cands: list[dict]) -> np.ndarray:
    """The product's rank without the band tie-break (coarse_rank's first part)."""
    emb = np.array([c["embedding"] for c in cands])
    lap = np.array([c["laplacian"] for c in cands])
    ori = np.array([c["orientation"] for c in cands])
    v = emb / np.median(emb) + lap / np.median(lap)
    ok = ori >= MIN_ORIENTATION
    if ok.any():
        v = np.where(ok, v, v + np.abs(v).max() + 1.0)
    return v


def tie_break(cands: list[dict], v: np.ndarray, tol: float = WKS_BAND_TOLERANCE, key: str = "wks_band") -> int:
    """The band tie-break of coarse_rank on the rank ``v`` (by the score ``key``); returns the selected index."""
    band = np.array([c[key] for c in cands])
    if tol > 0 and band[int(np.argmin(v))] >= WKS_BAND_FLOOR:
        v_min = float(v.min())
        near = v <= v_min * (1 + tol)
        v = np.where(near, v_min * (1 + tol * band / max(float(band[near].max()), 1e-300)), v)
    return int(np.argmin(v))


def pick(rec: dict, rule: str | None = None, key: str | None = None, par: float = 0.0) -> int:
    """Index of the candidate a rule selects (module docstring)."""
    c = rec["candidates"]
    v = base_rank(c)
    if rule is None:
        return tie_break(c, v)
    if rule == "cyc":
        rs = np.array(rec["rev_scores"])
        cy = np.array([x["cyc_rev"] for x in c])
        v = v + par * (cy + (rs - rs.min())[None, :] / 10).min(axis=1)
        return tie_break(c, v)
    if rule == "tie":
        return tie_break(c, v, par, key)
    if rule == "tie2":
        near = v <= v.min() * (1 + par)
        band = np.array([cc["wks_band"] for cc in c])
        x = np.array([cc[key] for cc in c])
        both = band / band[near].max() + x / max(float(x[near].max()), 1e-300)
        return int(np.argmin(np.where(near, both, np.inf)))
    x = np.array([cc[key] for cc in c])
    big = np.abs(v).max() + 1.0
    if rule == "add":
        v = v + par * x / max(float(np.median(x)), 1e-12)
    elif rule == "gate":
        bad = x > par
        if (~bad).any():
            v = np.where(bad, v + big, v)
    elif rule == "rel":
        near = v <= v.min() * 1.2
        bad = x > par * max(float(x[near].min()), 1e-12)
        v = np.where(bad & near, v + big, v)
    return tie_break(c, v)


def cell(recs: list[dict], *rule) -> tuple[str, list[str]]:
    """'mean, >50 (+rep -brk)' and the changed pairs of one rule."""
    e0 = np.array([r["candidates"][pick(r)]["e"] for r in recs])
    e = np.array([r["candidates"][pick(r, *rule)]["e"] for r in recs])
    rep = (e0 > FAIL) & (e <= FAIL)
    brk = (e0 <= FAIL) & (e > FAIL)
    names = [f"{r['pair'][0]}-{r['pair'][1]} {a * 1e3:.0f}->{b * 1e3:.0f}"
             for r, a, b, x, y in zip(recs, e0, e, rep, brk, strict=True) if x or y]
    return f"{e.mean() * 1e3:.1f}, {int((e > FAIL).sum())} (+{int(rep.sum())} −{int(brk.sum())})", names


KEYS = ("rev_6", "rev_12", "rev_20", "lcc", "maj", "patch_16", "patch_32", "st_p90", "st_p95", "st_p99",
        "st_f3", "aniso_p95", "wb_p75", "wb_p90", "wb_top25", "wb_pmax_16", "wb_ptop_16", "wb_pmax_32",
        "wb_ptop_32", "mc", "mc_lo", "mc_hi", "tw_p95", "tw_p99", "tw_f90", "tw_f135", "pr_raw", "pr_s10",
        "pr_s30", "pr_s10_top")


def diagnose(recs: list[dict]) -> None:
    """For the pairs whose selection fails: the local scores of the selected and of the best candidate."""
    print("failures: selected vs best candidate by ground truth")
    for r in recs:
        c = r["candidates"]
        s = pick(r)
        if c[s]["e"] <= FAIL:
            continue
        b = int(np.argmin([x["e"] for x in c]))
        v = base_rank(c)
        print(f"{r['pair']} sel {c[s]['label']} e {c[s]['e'] * 1e3:.0f} rank {v[s]:.3f} | best {c[b]['label']} "
              f"e {c[b]['e'] * 1e3:.0f} rank {v[b]:.3f}")
        for k in [k for k in KEYS if k in c[s]] + ["orientation", "wks_band"]:
            print(f"   {k:10s} {c[s][k]:.4f} {c[b][k]:.4f}")
    print("\nright pairs: distribution of the selected candidate's scores (median, p90, max)")
    ok = [r["candidates"][pick(r)] for r in recs if r["candidates"][pick(r)]["e"] <= FAIL]
    for k in [k for k in KEYS if k in ok[0]]:
        x = np.array([c[k] for c in ok])
        print(f"   {k:10s} {np.median(x):.4f} {np.percentile(x, 90):.4f} {x.max():.4f}")


def report(path: str) -> None:
    """Print the diagnosis and the rule tables of the records in ``path``."""
    recs = [json.loads(x) for x in open(path) if x.strip()]
    agree = sum(pick(r) == r["selected"] for r in recs)
    print(f"{len(recs)} training pairs ({sum(r['cross'] for r in recs)} across subjects); "
          f"replayed product rule agrees with the search on {agree}; product: {cell(recs)[0]}\n")
    diagnose(recs)
    keys = [k for k in KEYS if k in recs[0]["candidates"][0]]
    rules = [("add", k, w) for k in keys for w in (0.25, 0.5, 1, 2, 3, 4)]
    rules += [(r, k, t) for r in ("tie", "tie2") for k in keys if k.startswith(("wb_", "mc", "tw_", "pr_"))
              for t in (0.05, 0.1, 0.15, 0.2)]
    rules += [("rel", k, f) for k in ("lcc", "maj", "patch_16", "patch_32", "st_f3", "rev_12", "rev_20")
              for f in (1.5, 2, 3)]
    rules += [("gate", k, t) for k, ts in (("lcc", (0.03, 0.05, 0.08)), ("maj", (0.05, 0.1, 0.15)),
                                            ("patch_32", (0.05, 0.1, 0.15)), ("rev_20", (0.1, 0.15, 0.2)))
              for t in ts]
    if "rev_scores" in recs[0]:
        rules += [("cyc", None, w) for w in (1, 3, 10, 30)]
    print("\n| rule | score | parameter | mean, > 50 (+ repaired − broken) | changes |\n|---|---|---|---|---|")
    for rule in rules:
        txt, names = cell(recs, *rule)
        print(f"| {rule[0]} | {rule[1] or 'cycle'} | {rule[2]} | {txt} | {'; '.join(names)} |")


if __name__ == "__main__":
    report(sys.argv[1])
