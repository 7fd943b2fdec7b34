"""Issue 16, round 13 (esc13): the product's escalation against the replay of its rule, and bit-identity above it.

- ``replay``: on recorded escalating training pairs of ``auto_escalation_cheap.py`` (this machine's
  records), the product's initial map (``descriptor_fmap``, the default search) is run and its
  ``record["escalation"]`` (sources and confidences in order) compared with the replay of ``--rule``
  (``auto_escalation_cheap_report.py``'s rule names; default: the product's constants) on the record:
  they must be equal (confidence to 1e-12), and so the kept map.
- ``save`` / ``compare``: on the first ``--count`` pairs of ``auto12/auto_esc_fresh14.jsonl`` whose kept
  confidence is at least 0.7 (they do not escalate), the default initial map's ``C``, ``p2p`` and
  search record are saved to ``--file`` (before a change), or compared bit for bit with the saved ones
  (after it), and the map with the escalation on equals the one with it off.

    python benchmarks/auto_escalation_cheap_check.py replay results/esc13/auto_esc_cheap.jsonl --pairs 47-60,1-15
    python benchmarks/auto_escalation_cheap_check.py save --file /tmp/esc_before.npz --count 3
    python benchmarks/auto_escalation_cheap_check.py compare --file /tmp/esc_before.npz --count 3
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
from auto_common import RESULTS, load_shape
from auto_escalation_cheap_report import Rule, replay

from corrkit.initial import descriptor_fmap
from corrkit.threads import blas_threads, set_thread_budget


def parse_rule(text: str) -> Rule:
    """A rule from its name, e.g. ``'Rh8:1 Hh32:2 stop 0.7'``."""
    words = text.split()
    stop = float(words[words.index("stop") + 1]) if "stop" in words else None
    return Rule(tuple(("reverse" if w[0] == "R" else "hks", w[1:].split(":")[0], int(w.split(":")[1]))
                      for w in words if w[0] in "RH"), stop)


def product_rule() -> Rule:
    """The rule the product's constants describe (corrkit.escalation)."""
    from corrkit import escalation as E

    hyp = getattr(E, "ESCALATE_HYPOTHESES", 32)  # round 12's product: the search's own 32
    names = {"reverse": f"Rh{hyp}:{E.ESCALATE_REVERSE}",
             "alternative": f"Hh{hyp}:{getattr(E, 'ESCALATE_ALTERNATIVE_FINALISTS', 2)}"}
    stop = getattr(E, "ESCALATE_STOP", None)
    stop = f" stop {stop:g}" if stop is not None else ""
    return parse_rule(" ".join(names[s] for s in E.ESCALATE_SOURCES) + stop)


def initial(i: int, j: int, **kw):
    M, N = load_shape(i), load_shape(j)
    with blas_threads(1):
        for s in (M, N):
            s.eigenbasis(100)
        return descriptor_fmap(M, N, None, **kw)


def check_replay(record: str, pairs: list[tuple[int, int]], rule: Rule) -> int:
    path = RESULTS / record if "/" not in record else record
    recs = {tuple(r["pair"]): r for r in map(json.loads, open(path).read().splitlines()) if r}
    bad = 0
    for i, j in pairs:
        rec = recs[(i, j)]
        trace: list = []
        kept, _, _ = replay(rec, rule, trace)
        esc = initial(i, j).info["search"]["confidence"]["escalation"]
        product = list(zip(esc["sources"], esc["confidence"], strict=True))
        same = (len(product) == len(trace) and all(a == c and abs(b - d) <= 1e-12
                                                   for (a, b), (c, d) in zip(product, trace, strict=True)))
        same_kept = (kept is rec["kept"]) == (not esc["changed"])
        if esc["changed"]:
            chosen = esc["confidence"][esc["candidates"].index(esc["selected"])]
            same_kept = same_kept and abs(chosen - kept["conf"]) <= 1e-12
        print(f"{i}-{j} ({rule.name}): product {[(s, round(v, 4)) for s, v in product]}, changed {esc['changed']}; "
              f"replay {[(s, round(v, 4)) for s, v in trace]}, kept {kept['e'] * 1e3:.0f}: "
              f"{'equal' if same and same_kept else 'DIFFERENT'}")
        bad += not (same and same_kept)
    return bad


def non_escalating(count: int) -> list[tuple[int, int]]:
    recs = [json.loads(x) for x in (RESULTS / "auto12/auto_esc_fresh14.jsonl").read_text().splitlines() if x]
    return [tuple(r["pair"]) for r in recs if r["kept"]["conf"] >= 0.7][:count]


def save_or_compare(action: str, file: str, count: int) -> int:
    saved = dict(np.load(file, allow_pickle=False)) if action == "compare" else {}
    out, bad = {}, 0
    for i, j in non_escalating(count):
        on, off = initial(i, j), initial(i, j, escalate_below=0.0)
        text = json.dumps(on.info["search"]["candidates"]) + json.dumps(on.info["search"]["confidence"])
        same_off = np.array_equal(on.C, off.C) and np.array_equal(on.p2p, off.p2p)
        key = f"{i}_{j}"
        out |= {key + "_C": on.C, key + "_p2p": on.p2p, key + "_record": np.array(text)}
        kept = max(on.info["search"]["confidence"]["confidence"])
        line = f"{i}-{j}: kept confidence {kept:.3f}; on == off: {same_off}"
        if action == "compare":
            same = (np.array_equal(saved[key + "_C"], on.C) and np.array_equal(saved[key + "_p2p"], on.p2p)
                    and str(saved[key + "_record"]) == text)
            line += f"; C, p2p and search record equal to the saved ones: {same}"
            bad += not same
        bad += not same_off
        print(line)
    if action == "save":
        np.savez(file, **out)
    return bad


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("action", choices=("replay", "save", "compare"))
    ap.add_argument("record", nargs="?")
    ap.add_argument("--pairs", default="47-60,1-15,1-12")
    ap.add_argument("--rule", help="default: the product's constants")
    ap.add_argument("--file")
    ap.add_argument("--count", type=int, default=3)
    args = ap.parse_args()
    set_thread_budget(1)
    if args.action == "replay":
        rule = parse_rule(args.rule) if args.rule else product_rule()
        pairs = [tuple(int(x) for x in p.split("-")) for p in args.pairs.split(",")]
        sys.exit(1 if check_replay(args.record, pairs, rule) else 0)
    sys.exit(1 if save_or_compare(args.action, args.file, args.count) else 0)


if __name__ == "__main__":
    main()
