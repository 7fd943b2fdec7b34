"""Issue 16, round 10: replay confidence-based selection rules on ``auto_confidence_select.py`` records.

Every rule ends with one IFM* map per pair (the records hold the IFM* maps of the first finalists):

- ``product``: the search's choice (finalist 0);
- ``ifm-best KEY n``: the IFM* maps of the first ``n`` finalists, the most confident by ``KEY`` wins;
- ``rescue KEY tau``: the winner's IFM* map; when its ``KEY`` is below ``tau`` the runner-up is
  refined too and the more confident of the two (by ``KEY``) is kept;
- ``coarse-best KEY n``: the finalist whose dense coarse map is the most confident (before any
  IFM*), then its IFM* map.

``KEY`` is a measurement of ``auto_confidence_select.measure`` where larger means more confident
(``conf``, ``conf_share``, ``cheap``) or, prefixed by ``-``, one where smaller does (``-fold``,
``-fold_raw``, ``-distortion``). Columns: mean IFM* error, pairs above 50, repaired (+) and broken
(-) against the product, how often the rule refines more than the winner, and the mean added
seconds (the extra IFM* runs and the confidence calls, as measured; the preparation of the
confidence is counted once per pair when the rule needs it).

    python benchmarks/auto_confidence_report.py results/auto10/auto_conf_fresh11.jsonl [--pairs]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

FAIL = 0.05
KEYS = ("conf", "conf_share", "cheap", "-fold", "-fold_raw", "-distortion", "-commute", "-residual")


def value(m: dict, key: str) -> float:
    """Confidence value (larger = more confident) of measurement block ``m`` by ``key``."""
    return -m[key[1:]] if key.startswith("-") else m[key]


def conf_seconds(m: dict, key: str) -> float:
    """Seconds of the confidence measurement ``key`` of one map (the cheap terms, plus the geodesic term if used)."""
    return m["t_cheap"] + (0.0 if key in ("cheap", "-fold", "-fold_raw", "-commute", "-residual") else m["t_dist"])


def needs_prepare(key: str) -> bool:
    return key in ("conf", "conf_share", "-distortion")


def rule_product(r: dict) -> tuple[int, bool, float]:
    return 0, False, 0.0


def rule_ifm_best(key: str, n: int):
    def pick(r: dict) -> tuple[int, bool, float]:
        fs = [f for f in r["finalists"][:n] if "ifm" in f]
        vals = [value(f["ifm"], key) for f in fs]
        secs = sum(f["ifm"]["seconds"] for f in fs[1:]) + sum(conf_seconds(f["ifm"], key) for f in fs)
        secs += r["prepare_seconds"] if needs_prepare(key) else 0.0
        return int(np.argmax(vals)), len(fs) > 1, secs
    return pick


def rule_rescue(key: str, tau: float):
    def pick(r: dict) -> tuple[int, bool, float]:
        fs = r["finalists"]
        f0 = fs[0]["ifm"]
        secs = conf_seconds(f0, key) + (r["prepare_seconds"] if needs_prepare(key) else 0.0)
        if len(fs) < 2 or "ifm" not in fs[1] or value(f0, key) >= tau:
            return 0, False, secs
        f1 = fs[1]["ifm"]
        secs += f1["seconds"] + conf_seconds(f1, key)
        return (1 if value(f1, key) > value(f0, key) else 0), True, secs
    return pick


def rule_coarse_best(key: str, n: int):
    def pick(r: dict) -> tuple[int, bool, float]:
        fs = [f for f in r["finalists"][:n] if "ifm" in f]  # the chosen one must have its IFM* map
        vals = [value(f["coarse"], key) for f in fs]
        secs = sum(conf_seconds(f["coarse"], key) for f in fs) + (r["prepare_seconds"] if needs_prepare(key) else 0.0)
        return int(np.argmax(vals)), False, secs
    return pick


def evaluate(recs: list[dict], rule) -> dict:
    """Errors, failures, repaired/broken against the product, triggers and added seconds of ``rule``."""
    errs, base, trig, secs, changed = [], [], 0, [], []
    for r in recs:
        idx, t, s = rule(r)
        e = r["finalists"][idx]["ifm"]["e"]
        e0 = r["finalists"][0]["ifm"]["e"]
        errs.append(e)
        base.append(e0)
        trig += t
        secs.append(s)
        if (e > FAIL) != (e0 > FAIL):
            changed.append((tuple(r["pair"]), e0, e))
    errs, base = np.array(errs), np.array(base)
    return {"mean": 1e3 * errs.mean(), "fails": int((errs > FAIL).sum()),
            "plus": int(((base > FAIL) & (errs <= FAIL)).sum()), "minus": int(((base <= FAIL) & (errs > FAIL)).sum()),
            "triggers": trig, "seconds": float(np.mean(secs)), "changed": changed}


def rules(taus: list[float], keys: tuple[str, ...] = KEYS, refined: int = 3) -> dict:
    """The rules of the module docstring for the measurements ``keys`` the records hold."""
    out = {"product": rule_product}
    for key in keys:
        for n in range(2, refined + 1):
            out[f"ifm-best {key} {n}"] = rule_ifm_best(key, n)
        out[f"coarse-best {key} {refined}"] = rule_coarse_best(key, refined)
    for key in [k for k in ("conf", "cheap") if k in keys]:
        for tau in taus:
            out[f"rescue {key} {tau:g}"] = rule_rescue(key, tau)
    return out


def load(paths: list[str]) -> list[dict]:
    """The records of ``paths`` (each pair once, the first occurrence), with IFM* of at least the winner."""
    seen, recs = set(), []
    for p in paths:
        for line in open(p):
            if line.strip():
                r = json.loads(line)
                if tuple(r["pair"]) not in seen and "ifm" in r["finalists"][0]:
                    seen.add(tuple(r["pair"]))
                    recs.append(r)
    return recs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("records", nargs="+")
    ap.add_argument("--pairs", action="store_true", help="list the pairs each rule repairs or breaks")
    ap.add_argument("--taus", default="0.7,0.75,0.8,0.85,0.9")
    ap.add_argument("--only", help="only rules whose name contains this")
    args = ap.parse_args()
    recs = load(args.records)
    cross = sum(r["cross"] for r in recs)
    print(f"{len(recs)} pairs ({cross} across subjects); IFM* errors x 1e-3; fails > 50\n")
    print("| rule | mean IFM* | > 50 | + / − vs product | triggers | added s (mean) |")
    print("|---|---|---|---|---|---|")
    held = recs[0]["finalists"][0]["ifm"]
    keys = tuple(k for k in KEYS if k.lstrip("-") in held)
    refined = min(sum("ifm" in f for f in r["finalists"]) for r in recs)
    for name, rule in rules([float(t) for t in args.taus.split(",")], keys, max(refined, 2)).items():
        if args.only and args.only not in name:
            continue
        m = evaluate(recs, rule)
        print(f"| {name} | {m['mean']:.1f} | {m['fails']} | +{m['plus']} −{m['minus']} | {m['triggers']} | "
              f"{m['seconds']:.2f} |")
        if args.pairs and m["changed"]:
            print("|  | " + ", ".join(f"{i}-{j} {a * 1e3:.0f}→{b * 1e3:.0f}" for (i, j), a, b in m["changed"])
                  + " | | | | |")
    fs = [f for r in recs for f in r["finalists"] if "ifm" in f]
    right = np.array([f["ifm"]["e"] <= FAIL for f in fs])
    print(f"\nIFM* maps of all refined finalists: {right.sum()} right, {(~right).sum()} wrong")
    print("| measure | median right | median wrong | AUROC (right more confident) |")
    print("|---|---|---|---|")
    for key in keys:
        v = np.array([value(f["ifm"], key) for f in fs])
        a, b = v[right], v[~right]
        auc = float((a[:, None] > b[None, :]).mean() + 0.5 * (a[:, None] == b[None, :]).mean()) if len(a) and len(b) \
            else float("nan")
        print(f"| {key} | {np.median(a):.4f} | {np.median(b) if len(b) else float('nan'):.4f} | {auc:.3f} |")


if __name__ == "__main__":
    main()
