"""Tables of round 15's flip and branch runs: a variant's records against the product's, cut by cut.

    python benchmarks/plane15_report.py benchmarks/results/plane15/flips_seed87_train.jsonl \
        benchmarks/results/plane15/flips_seed87_train_branched.jsonl
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

#: A result over this error (sqrt(area)) is a failure.
FAIL = 0.1


def load(path) -> dict[tuple, dict]:
    """Records of ``path`` by ``(source, target, seed)``."""
    out = {}
    for line in Path(path).read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            out[(r["source"], r["target"], r["seed"])] = r
    return out


def compare(base: dict, variant: dict) -> dict:
    """Means, failures, better/worse (> 0.5e-3) and the largest loss over the cuts in both."""
    keys = [k for k in base if k in variant]
    a = np.array([base[k]["mean"] for k in keys]) * 1000
    b = np.array([variant[k]["mean"] for k in keys]) * 1000
    d = b - a
    picks: dict[str, int] = {}
    for k in keys:
        name = (variant[k].get("start_name") or "").replace("landmark geodesics", "").strip(" ()") or "anchors"
        picks[name] = picks.get(name, 0) + 1
    return {"cuts": len(keys), "product": float(a.mean()), "variant": float(b.mean()),
            "fail_product": int((a > 1000 * FAIL).sum()), "fail_variant": int((b > 1000 * FAIL).sum()),
            "better": int((d < -0.5).sum()), "worse": int((d > 0.5).sum()), "largest_loss": float(d.max()),
            "largest_gain": float(-d.min()), "picks": picks,
            "seconds": (float(np.mean([base[k]["seconds"] for k in keys])),
                        float(np.mean([variant[k]["seconds"] for k in keys])))}


def margin_rule(base: dict, variant: dict, margin: float) -> dict:
    """The variant's result where its best branch scores under ``margin`` x the best of the others, else
    the product's: exact from the two runs (the rule picks the variant's start or the product's)."""
    out = {}
    for k in base:
        if k not in variant:
            continue
        rows = variant[k].get("hypotheses") or []
        plain = [r["score"] for r in rows if not r["name"].startswith("branch")]
        branch = [r["score"] for r in rows if r["name"].startswith("branch")]
        take = bool(branch and plain and min(branch) < margin * min(plain))
        out[k] = dict(variant[k] if take else base[k], start_name=variant[k]["start_name"] if take else "plain")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("pairs", nargs="+", help="product file, variant file (repeated)")
    ap.add_argument("--cuts", action="store_true", help="print every cut")
    ap.add_argument("--margins", default="", help="also the margin rules (comma-separated margins)")
    args = ap.parse_args(argv)
    print("| records | cuts | product | variant | failures (> 100) | better / worse (> 0.5) | largest loss | "
          "largest gain | starts chosen | s a cut |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for base_path, var_path in zip(args.pairs[::2], args.pairs[1::2], strict=True):
        base, var = load(base_path), load(var_path)
        rows = [(Path(var_path).stem, var)]
        rows += [(f"{Path(var_path).stem}, margin {m}", margin_rule(base, var, float(m)))
                 for m in args.margins.split(",") if m]
        for name, v in rows:
            print_row(name, compare(base, v))
        if args.cuts:
            for k in base:
                if k in var:
                    print(f"    {k}: {1000 * base[k]['mean']:.1f} -> {1000 * var[k]['mean']:.1f} "
                          f"({var[k].get('start_name')})")


def print_row(name: str, c: dict) -> None:
    """One table row of :func:`compare`'s figures."""
    print(f"| {name} | {c['cuts']} | {c['product']:.1f} | {c['variant']:.1f} | "
          f"{c['fail_product']} → {c['fail_variant']} | {c['better']} / {c['worse']} | {c['largest_loss']:.1f} | "
          f"{c['largest_gain']:.1f} | {', '.join(f'{k} {v}' for k, v in sorted(c['picks'].items()))} | "
          f"{c['seconds'][0]:.0f} → {c['seconds'][1]:.0f} |")


if __name__ == "__main__":
    main()
