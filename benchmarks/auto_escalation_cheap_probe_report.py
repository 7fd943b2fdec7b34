"""Issue 16, round 13 (esc13): the escalation replayed with cheaper probes (``auto_escalation_cheap_probe.py``).

Per probe setting (``product``: IFM* on 500 samples up to k = 100, the others cheaper) the product's
rule is replayed with that probe's confidences: the kept map's own value (from that probe), the
reverse search's first ``n`` finalists, the HKS search's winner and, when the winner is below 0.8,
its runner-up (its check, the larger value competing), an extra map winning when more confident
than the kept one by more than 0.02; optionally HKS first, and an early stop (nothing more probed
once a map beats the kept one and clears ``stop``). The added CPU is this record's: both searches,
the HKS fit and the probes run (with a cheaper probe, the kept map's re-probe too). Outcomes are
compared with the product's (``product`` probe, no stop), which must equal the product's replay on
``auto_esc_cheap.jsonl`` (the same maps: checked). Training shapes only.

    python benchmarks/auto_escalation_cheap_probe_report.py results/esc13/auto_esc_cheap_probe.jsonl \\
        --out results/esc13/auto_esc_cheap_probe_report.md
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np
from auto_common import RESULTS
from auto_escalation_cheap_report import BELOW, FAIL, MARGIN, PRODUCT, replay

CHECK_THRESHOLD = 0.8  # corrkit.hypotheses.CONFIDENCE_THRESHOLD: the HKS check's runner-up below this


def outcome(rec: dict, probe: str, n_rev: int, hks_first: bool, stop: float | None) -> tuple[float, float]:
    """``(error of the map kept, added CPU)`` of one rule on one record."""
    if rec["kept_conf500"] >= BELOW:
        return rec["probes"]["product"]["kept"]["e"], 0.0
    p = rec["probes"][probe]
    kept = p["kept"]
    best, top = kept, kept["conf"] + MARGIN
    cpu = 0.0 if probe == "product" else kept["cpu"]  # the product has the kept map's value already
    hks = p["hks"][:1] if p["hks"][0]["conf"] >= CHECK_THRESHOLD else p["hks"]
    steps = [("hks", hks), ("reverse", p["reverse"][:n_rev])]
    for source, maps in steps if hks_first else steps[::-1]:
        if stop is not None and best is not kept and best["conf"] >= stop:
            break
        cpu += rec["reverse_search_cpu"] if source == "reverse" else rec["hks_fit_cpu"] + rec["hks_search_cpu"]
        if source == "hks":
            cpu += sum(m["cpu"] for m in maps)
            maps = [max(maps, key=lambda m: m["conf"])]
        for m in maps:
            if stop is not None and best is not kept and best["conf"] >= stop:
                break
            cpu += m["cpu"] if source == "reverse" else 0.0
            if m["conf"] > top:
                best, top = m, m["conf"]
    return best["e"], cpu


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("record")
    ap.add_argument("--out")
    args = ap.parse_args()
    path = RESULTS / args.record if "/" not in args.record else Path(args.record)
    recs = [json.loads(x) for x in open(path) if x.strip()]
    other = {tuple(r["pair"]): r for r in map(json.loads, (RESULTS / "esc13/auto_esc_cheap.jsonl").read_text()
                                              .splitlines()) if r}
    base = np.array([r["probes"]["product"]["kept"]["e"] for r in recs])
    prod = np.array([outcome(r, "product", 3, False, None)[0] for r in recs])
    same = sum(abs(a - replay(other[tuple(r["pair"])], PRODUCT)[0]["e"]) < 1e-12
               for r, a in zip(recs, prod, strict=True))
    below = [r["kept_conf500"] < BELOW for r in recs]
    lines = [f"{len(recs)} training pairs, {sum(below)} escalating; the product's outcome here equals its replay on "
             f"auto_esc_cheap.jsonl on {same} of {len(recs)}; kept maps {int((base > FAIL).sum())} failures, the "
             f"product {int((prod > FAIL).sum())}", "",
             "| probe | rule | product's rescues kept | new losses | extra rescues | right kept maps broken | > 50 "
             "| added CPU median | mean | vs the product's median |", "|---|---|---|---|---|---|---|---|---|---|"]
    rescues = (base > FAIL) & (prod <= FAIL)
    ref = None
    for probe in recs[0]["probes"]:
        for hks_first in (False, True):
            for n_rev in (3, 2, 1):
                for stop in (None, 0.75, 0.7):
                    out = [outcome(r, probe, n_rev, hks_first, stop) for r in recs]
                    e = np.array([x for x, _ in out])
                    cpu = [c for (_, c), b in zip(out, below, strict=True) if b]
                    med = statistics.median(cpu)
                    ref = med if ref is None else ref
                    name = ("H then R" if hks_first else "R then H") + f", {n_rev} reverse" + (
                        f", stop {stop:g}" if stop is not None else "")
                    kept_r = int((rescues & (e <= FAIL)).sum())
                    losses, extra = int(((prod <= FAIL) & (e > FAIL)).sum()), int(((prod > FAIL) & (e <= FAIL)).sum())
                    broken = int(((base <= FAIL) & (e > FAIL)).sum())
                    lines.append(f"| {probe} | {name} | {kept_r}/{int(rescues.sum())} | {losses} | {extra} | "
                                 f"{broken} | "
                                 f"{int((e > FAIL).sum())} | {med:.2f} | {np.mean(cpu):.2f} | {med / ref:.2f} |")
    text = "\n".join(lines)
    print(text)
    if args.out:
        out_path = RESULTS / args.out if "/" not in args.out else Path(args.out)
        out_path.write_text(f"# {path.name}: the escalation with cheaper probes "
                            "(auto_escalation_cheap_probe_report.py)\n\n" + text + "\n")


if __name__ == "__main__":
    main()
