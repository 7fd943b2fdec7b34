"""Issue 16, round 13 (esc13): replay cheaper escalation rules over ``auto_escalation_cheap.py``'s records.

A rule is a sequence of *steps*, each a source with a variant of its inner search and how many of its
maps are probed, and an optional early stop:

- ``R<variant>:<n>``: the reverse search (target -> source, no check of its own), its best ``n``
  distinct finalists in the product's order, ``C0`` transposed, each probed forward;
- ``H<variant>:<n>``: the search on the HKS fit; ``n = 2``: with its own confidence check (the winner,
  and the runner-up when the winner is below 0.8: the product), ``n = 1``: the winner only (its check
  limited to one finalist);
- variants ``h32`` (the product's 32 sign hypotheses, twist stage on), ``h8``, ``h8nt`` (8, no twist);
- ``stop s``: after each probe, nothing more is probed once a probed map beats the kept one by more
  than the margin and its confidence is at least ``s`` (the HKS check is one step: not cut inside).

Every probed map then competes like the product's (the most confident wins, an extra one only when
more confident than the kept map by more than ``MARGIN``; ties: the earlier). The added CPU of a pair
is what the steps run cost: each inner search once (``search_cpu``, without its probes), its probes'
CPU, the HKS fit (``hks_fit_cpu``) when an HKS step runs. Not counted (the same for every rule, small):
the coarse refinement of the new candidates on the search's samples.

The product's rule (``Rh32:3 Hh32:2``, no stop) is replayed first and checked against the round-12
records the pairs come from (the same confidence values; the same map kept). Per rule: the product's
rescues it keeps, its new losses (right with the product, wrong with the rule), the extra rescues,
failures (> 50), mean error and the added CPU (median, max). Training shapes only.

    python benchmarks/auto_escalation_cheap_report.py results/esc13/auto_esc_cheap.jsonl \\
        --out results/esc13/auto_esc_cheap_report.md
"""

from __future__ import annotations

import argparse
import json
import statistics
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from auto_common import RESULTS
from auto_escalation_cheap import SOURCES
from auto_escalation_sources_report import choose

FAIL = 0.05  # a map fails above 50 x 10^-3 sqrt(area)
MARGIN = 0.02  # corrkit.escalation.ESCALATE_MARGIN
BELOW = 0.7  # corrkit.escalation.ESCALATE_BELOW
VARIANTS = ("h32", "h8", "h8nt")


@dataclass(frozen=True)
class Rule:
    """Steps ``(source, variant, n)`` in order (``source`` ``"reverse"`` or ``"hks"``) and an early stop."""

    steps: tuple[tuple[str, str, int], ...]
    stop: float | None = None

    @property
    def name(self) -> str:
        s = " ".join(f"{'R' if src == 'reverse' else 'H'}{v}:{n}" for src, v, n in self.steps)
        return s + (f" stop {self.stop:g}" if self.stop is not None else "")


PRODUCT = Rule((("reverse", "h32", 3), ("hks", "h32", 2)))


def probes_of(rec: dict, source: str, variant: str, n: int) -> list[dict]:
    """The maps one step probes, in order (``n`` of the reverse finalists; the HKS check's ``n`` = 1 or all)."""
    return rec[source][variant]["probes"][:n]


def replay(rec: dict, rule: Rule, trace: list | None = None) -> tuple[dict, float, int]:
    """``(kept map, added CPU seconds, probes run)`` of ``rule`` on one record (a probe dict with ``e``).

    ``trace``: a list receiving ``(source, confidence)`` of each map that competes, in order, as the
    product's ``record["escalation"]`` lists them (the HKS step: its check's value, the largest).
    """
    kept = rec["kept"]
    if kept["conf"] >= BELOW:
        return kept, 0.0, 0
    best, top, cpu, count = kept, kept["conf"] + MARGIN, 0.0, 0

    def done() -> bool:
        return rule.stop is not None and best is not kept and best["conf"] >= rule.stop

    for source, variant, n in rule.steps:
        if done():
            break
        cpu += rec[source][variant]["search_cpu"] + (rec["hks_fit_cpu"] if source == "hks" else 0.0)
        maps = probes_of(rec, source, variant, n)
        if source == "hks":  # the check is one step: all its probes run, its most confident map competes
            cpu += sum(p["cpu"] for p in maps)
            count += len(maps)
            maps = [max(maps, key=lambda p: p["conf"])]  # max(): the first of equal values, as the check
        for p in maps:
            if done():
                break
            if source == "reverse":
                cpu += p["cpu"]
                count += 1
            if trace is not None:
                trace.append(("alternative" if source == "hks" else source, p["conf"]))
            if p["conf"] > top:
                best, top = p, p["conf"]
    return best, cpu, count


def all_rules() -> list[Rule]:
    """The rules replayed: every order of the two sources (or one alone), variant, count and stop."""
    rev = [("reverse", v, n) for v in VARIANTS for n in (1, 2, 3)]
    hks = [("hks", v, n) for v in VARIANTS for n in (1, 2)]
    seqs = ([(r,) for r in rev] + [(h,) for h in hks] + [(r, h) for r in rev for h in hks]
            + [(h, r) for r in rev for h in hks])
    return [Rule(s, stop) for s in seqs for stop in (None, 0.7, 0.75, 0.8)]


def round12_records() -> dict[tuple[int, int], dict]:
    """The round-12 record of each pair, from the first file holding it (the study's pair order)."""
    out: dict[tuple[int, int], dict] = {}
    for name in SOURCES:
        for line in (RESULTS / name).read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                out.setdefault(tuple(r["pair"]), r)
    return out


def check_product(recs: list[dict]) -> list[str]:
    """Lines comparing the product's replay with the round-12 records of the same pairs.

    Where every confidence equals the round-12 record's bit for bit (the same machine's floating
    point), the replay must keep the same map (error equal): otherwise this raises, a replay bug.
    Elsewhere (another machine's last bits, which a scrambled map's refinement amplifies) the kept
    maps are compared by class (right / failed) and the differences listed.
    """
    old = round12_records()
    exact, same_class, lines = 0, 0, []
    for r in recs:
        o = old[tuple(r["pair"])]
        new_conf = [r["kept"]["conf"]] + [p["conf"] for p in r["reverse"]["h32"]["probes"]] + [
            max(p["conf"] for p in r["hks"]["h32"]["probes"])]
        old_conf = [o["kept"]["conf"]] + [p["conf"] for p in o["reverse"][:3]] + [o["hks"][0]["conf"]]
        mine, _, _ = replay(r, PRODUCT)
        theirs = choose(o, ("reverse", "hks"), BELOW, MARGIN)
        if new_conf == old_conf:
            exact += 1
            if mine["e"] != theirs["e"]:
                raise SystemExit(f"replay bug on {r['pair']}: {mine['e']} against round 12's {theirs['e']}")
        if (mine["e"] > FAIL) == (theirs["e"] > FAIL):
            same_class += 1
        else:
            diff = max(abs(x - y) for x, y in zip(new_conf, old_conf, strict=True))
            lines.append(f"  - {r['pair'][0]}-{r['pair'][1]}: replay {mine['e'] * 1e3:.0f} ({mine['conf']:.3f}), "
                         f"round 12 {theirs['e'] * 1e3:.0f} ({theirs['conf']:.3f}); largest confidence "
                         f"difference {diff:.1e}")
    return [f"product replay check against the round-12 records: {exact} of {len(recs)} pairs with every "
            f"confidence bit for bit equal (the same map kept on all of them); the kept map of the same class "
            f"(right / > 50) on {same_class} of {len(recs)}"] + lines


def summary(recs: list[dict], rule: Rule, product_e: np.ndarray, base_e: np.ndarray) -> dict:
    """One rule's figures over the records (see the module docstring)."""
    out = [replay(r, rule) for r in recs]
    e = np.array([m["e"] for m, _, _ in out])
    cpu = [c for r, (_, c, _) in zip(recs, out, strict=True) if r["kept"]["conf"] < BELOW]  # escalating pairs
    rescues = (base_e > FAIL) & (product_e <= FAIL)
    return {"rule": rule, "kept_rescues": int((rescues & (e <= FAIL)).sum()), "rescues": int(rescues.sum()),
            "losses": int(((product_e <= FAIL) & (e > FAIL)).sum()),
            "extra": int(((product_e > FAIL) & (e <= FAIL)).sum()),
            "broken": int(((base_e <= FAIL) & (e > FAIL)).sum()), "fail": int((e > FAIL).sum()),
            "mean": float(e.mean()), "median_cpu": statistics.median(cpu), "max_cpu": max(cpu),
            "mean_cpu": float(np.mean(cpu)), "probes": float(np.mean([n for _, _, n in out])), "e": e}


def row(s: dict) -> str:
    return (f"| {s['rule'].name} | {s['kept_rescues']}/{s['rescues']} | {s['losses']} | {s['extra']} | "
            f"{s['broken']} | {s['fail']} | {s['mean'] * 1e3:.1f} | {s['median_cpu']:.2f} | {s['max_cpu']:.2f} | "
            f"{s['mean_cpu']:.2f} | {s['probes']:.1f} |")


HEADER = ("| rule | product's rescues kept | new losses | extra rescues | right kept maps broken | > 50 | mean "
          "| added CPU median | max | mean | probes |\n|---|---|---|---|---|---|---|---|---|---|---|")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("record")
    ap.add_argument("--out", help="also write the report (markdown) here")
    ap.add_argument("--top", type=int, default=25, help="cheapest rules without a loss to list")
    ap.add_argument("--pairs", help="list the pairs a rule changes against the product, e.g. 'Rh8nt:3 Hh8:1 stop 0.7'")
    args = ap.parse_args()
    path = RESULTS / args.record if "/" not in args.record else Path(args.record)
    recs = [json.loads(x) for x in open(path) if x.strip()]
    below = sum(r["kept"]["conf"] < BELOW for r in recs)
    lines = [f"{len(recs)} training pairs escalating in round 12's records, {below} of them here (kept confidence "
             f"below {BELOW}); errors x 10^-3 sqrt(area); CPU seconds added by the escalation on those {below} "
             f"(replayed from the probes' and searches' records)", ""]
    lines += check_product(recs)
    base_e = np.array([r["kept"]["e"] for r in recs])
    product = summary(recs, PRODUCT, np.zeros(len(recs)), base_e)
    product_e = product["e"]
    product = summary(recs, PRODUCT, product_e, base_e)
    lines += ["", f"kept maps before the escalation: {int((base_e > FAIL).sum())} failures, mean "
              f"{base_e.mean() * 1e3:.1f}; the product: {product['fail']} failures, mean {product['mean'] * 1e3:.1f}, "
              f"{product['rescues']} rescues, {product['broken']} right kept maps broken", ""]
    stats = [summary(recs, r, product_e, base_e) for r in all_rules()]
    safe = sorted((s for s in stats if s["losses"] == 0), key=lambda s: (s["median_cpu"], s["mean_cpu"]))
    lines += ["## The product", "", HEADER, row(product), "",
              f"## The {min(args.top, len(safe))} cheapest of {len(safe)} rules without a new loss "
              f"(of {len(stats)}; by median, then mean added CPU)", "", HEADER] + [row(s) for s in safe[: args.top]]
    # the cheapest rule of each shape (sources in order, stop or not), whatever its losses: what each saving costs
    lines += ["", "## The cheapest rule of each shape (sources in order, early stop or not), losses or not", "", HEADER]
    shapes: dict[tuple, dict] = {}
    for s in sorted(stats, key=lambda s: (s["median_cpu"], s["mean_cpu"])):
        key = (tuple(src for src, _, _ in s["rule"].steps), s["rule"].stop is not None)
        shapes.setdefault(key, s)
    lines += [row(s) for s in shapes.values()]
    if args.pairs:
        words = args.pairs.split()
        stop = float(words[words.index("stop") + 1]) if "stop" in words else None
        steps = tuple(("reverse" if w[0] == "R" else "hks", w[1:].split(":")[0], int(w.split(":")[1]))
                      for w in words if w[0] in "RH")
        rule = Rule(steps, stop)
        lines += ["", f"## Pairs of {rule.name} against the product", ""]
        for r, pe in zip(recs, product_e, strict=True):
            m, cpu, n = replay(r, rule)
            k = r["kept"]
            lines.append(f"- {r['pair'][0]}-{r['pair'][1]}: kept {k['e'] * 1e3:.0f} ({k['conf']:.3f}); product "
                         f"{pe * 1e3:.0f}; rule {m['e'] * 1e3:.0f} ({m['conf']:.3f}), {n} probes, {cpu:.2f} CPU s"
                         + ("  <- differs" if (pe > FAIL) != (m["e"] > FAIL) else ""))
    text = "\n".join(lines)
    print(text)
    if args.out:
        out = RESULTS / args.out if "/" not in args.out else args.out
        with open(out, "w") as f:
            f.write(f"# {path.name}: cheaper escalation rules replayed (benchmarks/auto_escalation_cheap_report.py)"
                    + "\n\n" + text + "\n")


if __name__ == "__main__":
    main()
