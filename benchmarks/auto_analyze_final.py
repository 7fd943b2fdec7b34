"""Analyse auto_finalists_ifm JSON lines: which score of the refined finalists picks the right one."""

import json
import sys

import numpy as np

recs = [json.loads(line) for f in sys.argv[1:] for line in open(f)]
print(len(recs), "pairs")
orc = np.array([min(x["e"] for x in r["finalists"]) for r in recs])
print(f"oracle among finalists: mean {orc.mean() * 1e3:.1f}, > 50: {(orc > 0.05).sum()}")
first = np.array([r["finalists"][0]["e"] for r in recs])
print(f"coarse rule's first choice, refined: mean {first.mean() * 1e3:.1f}, > 50: {(first > 0.05).sum()}")
for key, sgn in (("smooth", 1), ("energy", 1), ("coverage", -1)):
    for top in (2, 3):
        sel = []
        fails = []
        for r in recs:
            F = r["finalists"][:top]
            c = min(F, key=lambda x: sgn * x[key])
            sel.append(c["e"])
            if c["e"] > 0.05:
                fails.append((r["pair"], round(c["e"] * 1e3), round(c["s"] * 1e3)))
        sel = np.array(sel)
        print(f"{key:<9} top {top}: mean {sel.mean() * 1e3:.1f}, > 50: {(sel > 0.05).sum()} {fails}")
