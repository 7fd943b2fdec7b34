"""Issue 16, round 7: replay rules for the search's last stage on the records of auto_failset.py.

Each rule picks one of a pair's distinct coarse candidates from ground-truth-free values only
(stage-1 rank, scores, the finalists' dense measurements); the table gives its mean coarse error,
pairs above 50, and the failures it repairs (+) and right pairs it breaks (−) against the product's
rule (replayed: 3 finalists, ``tw2000``, weight 2; checked against the recorded selection: lines
190-400 of results/auto_failset.jsonl were recorded while the refined twist, ``r_tw``, was the
product's rule, so there the check matches that rule instead; see docs/studies/auto_search.md).

    python benchmarks/auto_failset_report.py results/auto_failset.jsonl results/auto_failset_study120.jsonl
"""

from __future__ import annotations

import argparse
import json

import numpy as np

FAIL = 0.05


def kind(c: dict) -> str:
    """'ok', 'turn' (nearer the mirrored ground truth, a left-right swap) or 'scrambled'."""
    if c["e"] <= FAIL:
        return "ok"
    return "turn" if c["s"] < c["e"] and c["s"] < 0.15 else "scrambled"


def twist_pick(cands: list[dict], key: str = "tw2000", finalists: int = 3, weight: float = 2.0,
               extra=None) -> int:
    """The product's twist re-ranking (``corrkit.hypotheses.twist_rerank``) with measurement ``key``.

    ``extra(c, fin)`` (optional) adds a term to a finalist's value (``fin``: the finalists)."""
    fin = cands[:finalists]
    if len(fin) < 2:
        return 0
    tw = np.array([c[key] for c in fin])
    med = max(float(np.median(tw)), 1e-12)
    val = [c["stage1"] + weight * t / med + (extra(c, fin) if extra else 0.0) for c, t in zip(fin, tw, strict=True)]
    return int(np.argmin(val))


def guard_pick(cands: list[dict], test, **kw) -> int:
    """The twist pick, but a finalist for which ``test(c, first)`` is true is left out (``first``: the
    stage-1 best, never left out)."""
    fin = [c for n, c in enumerate(cands[: kw.get("finalists", 3)]) if n == 0 or not test(c, cands[0])]
    sub = twist_pick(fin, **kw)
    return cands.index(fin[sub])


def rules() -> dict:
    """Name -> function(cands) -> index."""
    out = {"product (3 finalists, tw2000, w 2)": lambda c: twist_pick(c),
           "stage 1 only (no twist)": lambda c: 0}
    for f in (2, 4, 5):
        out[f"{f} finalists"] = lambda c, f=f: twist_pick(c, finalists=f)
    for w in (1.0, 4.0):
        out[f"weight {w:g}"] = lambda c, w=w: twist_pick(c, weight=w)
    out["tw1000 (3 finalists, w 2)"] = lambda c: twist_pick(c, key="tw1000")
    for f in (4, 5):
        out[f"tw1000, {f} finalists"] = lambda c, f=f: twist_pick(c, key="tw1000", finalists=f)
    for w in (0.5, 1.0, 1.5, 2.0, 4.0):
        out[f"refined twist r_tw, w {w:g}"] = lambda c, w=w: twist_pick(c, key="r_tw", weight=w)
    out["weight 0.5"] = lambda c: twist_pick(c, weight=0.5)
    out["weight 1.5"] = lambda c: twist_pick(c, weight=1.5)
    for t in (0.03, 0.05):
        out[f"guard stage1 > (1+{t}) first, r_tw w 2"] = lambda c, t=t: guard_pick(
            c, lambda x, f, t=t: x["stage1"] > (1 + t) * f["stage1"], key="r_tw")
        out[f"guard stage1 > (1+{t}) first, w 1"] = lambda c, t=t: guard_pick(
            c, lambda x, f, t=t: x["stage1"] > (1 + t) * f["stage1"], weight=1.0)
    for w in (1.0, 2.0, 3.0, 4.0):
        out[f"tw2000 + r_tw, w {w:g}"] = lambda c, w=w: twist_pick(c, key="tw_sum", weight=w)
        out[f"tw2000 + tw1000 + r_tw, w {w:g}"] = lambda c, w=w: twist_pick(c, key="tw_sum3", weight=w)
    for f in (4, 5):
        out[f"tw2000 + r_tw, {f} finalists, w 2"] = lambda c, f=f: twist_pick(c, key="tw_sum", finalists=f)
    for f in (4, 5):
        out[f"r_tw, {f} finalists"] = lambda c, f=f: twist_pick(c, key="r_tw", finalists=f)
    for w in (0.5, 1, 2, 4):
        out[f"+ r_emb/median, w {w}"] = lambda c, w=w: twist_pick(
            c, extra=lambda x, fin, w=w: w * x["r_emb"] / np.median([y["r_emb"] for y in fin]))
    for w in (1, 2, 4, 8):
        out[f"+ w (1 - r_cov/max), w {w}"] = lambda c, w=w: twist_pick(
            c, extra=lambda x, fin, w=w: w * (1 - x["r_cov"] / max(y["r_cov"] for y in fin)))
        out[f"+ w (1 - cov2000/max), w {w}"] = lambda c, w=w: twist_pick(
            c, extra=lambda x, fin, w=w: w * (1 - x["cov2000"] / max(y["cov2000"] for y in fin)))
        out[f"+ w rev2000 / median, w {w / 4}"] = lambda c, w=w: twist_pick(
            c, extra=lambda x, fin, w=w: w / 4 * x["rev2000"] / np.median([y["rev2000"] for y in fin]))
    for t in (0.03, 0.05, 0.1, 0.2):
        out[f"guard: stage1 > (1+{t}) first"] = lambda c, t=t: guard_pick(
            c, lambda x, f, t=t: x["stage1"] > (1 + t) * f["stage1"])
    for d in (0.02, 0.04, 0.06):
        out[f"guard: cov2000 < first - {d}"] = lambda c, d=d: guard_pick(
            c, lambda x, f, d=d: x["cov2000"] < f["cov2000"] - d)
        out[f"guard: r_cov < first - {d}"] = lambda c, d=d: guard_pick(
            c, lambda x, f, d=d: x["r_cov"] < f["r_cov"] - d)
    for d in (0.02, 0.04, 0.08):
        out[f"guard: rev2000 > first + {d}"] = lambda c, d=d: guard_pick(
            c, lambda x, f, d=d: x["rev2000"] > f["rev2000"] + d)
        out[f"guard: orientation < first - {d}"] = lambda c, d=d: guard_pick(
            c, lambda x, f, d=d: x["orientation"] < f["orientation"] - d)
    for r in (1.1, 1.2, 1.5):
        out[f"guard: r_emb > {r} first"] = lambda c, r=r: guard_pick(
            c, lambda x, f, r=r: x["r_emb"] > r * f["r_emb"])
        out[f"guard: wks_band > {r} first"] = lambda c, r=r: guard_pick(
            c, lambda x, f, r=r: x["wks_band"] > r * f["wks_band"])
    out["oracle among 3 finalists"] = lambda c: int(np.argmin([x["e"] for x in c[:3]]))
    out["oracle among 5 finalists"] = lambda c: int(np.argmin([x["e"] for x in c[:5]]))
    return out


def table(recs: list[dict]) -> list[dict]:
    """Per rule: mean, pairs above 50, turns, scrambled, repaired, broken and the changed pairs."""
    cands = [r["candidates"] for r in recs]
    prod = [twist_pick(c) for c in cands]
    e0 = np.array([c[p]["e"] for c, p in zip(cands, prod, strict=True)])
    rows = []
    for name, rule in rules().items():
        try:
            pick = [rule(c) for c in cands]
        except KeyError:  # a rule on more finalists than the records measured (auto_failset.py --top)
            rows.append({"rule": name, "na": True})
            continue
        e = np.array([c[p]["e"] for c, p in zip(cands, pick, strict=True)])
        kinds = [kind(c[p]) for c, p in zip(cands, pick, strict=True)]
        rep, brk = (e0 > FAIL) & (e <= FAIL), (e0 <= FAIL) & (e > FAIL)
        ch = [f"{r['pair'][0]}-{r['pair'][1]} {a * 1e3:.0f}→{b * 1e3:.0f}"
              for r, a, b in zip(recs, e0, e, strict=True) if (a > FAIL) != (b > FAIL)]
        rows.append({"rule": name, "mean": e.mean() * 1e3, "fail": int((e > FAIL).sum()), "turn": kinds.count("turn"),
                     "scr": kinds.count("scrambled"), "rep": int(rep.sum()), "brk": int(brk.sum()), "ch": ch})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("paths", nargs="+", help="record files of auto_failset.py (each a column group)")
    ap.add_argument("--detail", action="store_true", help="print the product's failures with their finalists")
    args = ap.parse_args()
    sets = []
    for path in args.paths:
        recs = [json.loads(x) for x in open(path) if x.strip()]
        for r in recs:
            for c in r["candidates"]:
                if "r_tw" in c:
                    c["tw_sum"] = c["tw2000"] + c["r_tw"]
                    c["tw_sum3"] = c["tw2000"] + c["tw1000"] + c["r_tw"]
        agree = sum(r["candidates"][twist_pick(r["candidates"])]["selected"] for r in recs)
        print(f"{path}: {len(recs)} pairs ({sum(r['cross'] for r in recs)} across subjects); the replayed "
              f"product rule matches the search's selection on {agree}")
        sets.append(recs)
    if len(sets) > 1:
        sets.append([r for recs in sets for r in recs])
    tables = [table(recs) for recs in sets]
    names = [f"set {n + 1}" for n in range(len(args.paths))] + (["all"] if len(sets) > 1 else [])
    print("| rule | " + " | ".join(f"{n}: mean, > 50 (turns/scrambled), + −" for n in names) + " | changed (last) |")
    print("|---|" + "---|" * len(names) + "---|")
    for rows in zip(*tables, strict=True):
        cells = ["n/a" if r.get("na") else
                 f"{r['mean']:.1f}, **{r['fail']}** ({r['turn']}/{r['scr']}), +{r['rep']} −{r['brk']}" for r in rows]
        print(f"| {rows[0]['rule']} | " + " | ".join(cells) + f" | {'; '.join(rows[-1].get('ch', [])[:10])} |")
    recs = sets[-1]
    cands = [r["candidates"] for r in recs]
    prod = [twist_pick(c) for c in cands]
    if args.detail:
        keys = ("stage1", "e", "s", "orientation", "coverage", "wks_band", "tw2000", "tw1000", "rev2000",
                "cnt2000", "cov2000", "r_emb", "r_cov", "r_tw", "r_e")
        for r, c, p in zip(recs, cands, prod, strict=True):
            if c[p]["e"] > FAIL or min(x["e"] for x in c[:3]) > FAIL:
                print(f"\n{r['pair']} selected finalist {p} ({kind(c[p])})")
                for x in c[:5]:
                    print("  " + " ".join(f"{k} {x[k]:.4g}" for k in keys if k in x))


if __name__ == "__main__":
    main()
