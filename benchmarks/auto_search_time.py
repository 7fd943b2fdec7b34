"""Issue 16: the time the hypothesis search adds to the initial map of a 5k-vertex pair.

    python benchmarks/auto_search_time.py [--pair 4,15] [--repeats 5] [--band]

In one process, on one thread (corrkit.threads): the eigenbases are computed first (not timed), then
``descriptor_fmap`` with ``search=off`` and with ``search=on`` alternate ``--repeats`` times on the
same FAUST_r training pair. Prints the median of each, the added seconds (median of the per-repeat
differences), the ratio, and the search's own stages (its sign fits and its coarse refinements).
Wall-clock and process CPU seconds are both shown: on a shared, oversubscribed machine the CPU
seconds of this single-threaded process are the closer estimate of the wall time on an idle one.
``--band`` also times ``search=on`` without the WKS band tie-break (``WKS_BAND_TOLERANCE = 0``) in
the same loop, for the band's own cost; ``--twist`` likewise without the twist re-ranking
(``TWIST_WEIGHT = 0``). ``--confidence`` also times ``search=on`` with the confidence stage
(``confidence_finalists=2``: the winner refined by IFM* and scored, the runner-up too when the
winner's confidence is below ``CONFIDENCE_THRESHOLD``) and with the runner-up always refined (the
worst case, threshold 1), against ``search=on`` without it in the same loop.
"""

import argparse
import os
import statistics
import time

from corrkit.datasets import load_dataset
from corrkit.initial import descriptor_fmap
from corrkit.threads import blas_threads, set_thread_budget


def search_seconds_without(M, N, constant: str) -> float:
    """Seconds of ``search=on`` with ``corrkit.hypotheses.<constant>`` set to 0 (that stage off)."""
    import corrkit.hypotheses as hyp

    saved = getattr(hyp, constant)
    setattr(hyp, constant, 0.0)
    try:
        t = time.perf_counter()
        descriptor_fmap(M, N, None, search="on")
        return time.perf_counter() - t
    finally:
        setattr(hyp, constant, saved)


ap = argparse.ArgumentParser()
ap.add_argument("--pair", default="4,15")
ap.add_argument("--repeats", type=int, default=5)
ap.add_argument("--band", action="store_true")
ap.add_argument("--twist", action="store_true", help="also time search=on without the twist re-ranking")
ap.add_argument("--confidence", action="store_true", help="also time search=on with the confidence stage")
args = ap.parse_args()
set_thread_budget(1)
i, j = (int(x) for x in args.pair.split(","))
assert max(i, j) < 80, "training shapes only"
data = load_dataset("faust_r")
M, N = data.load(f"tr_reg_{i:03d}"), data.load(f"tr_reg_{j:03d}")
for s in (M, N):
    s.eigenbasis(100)
print(f"load average at start: {os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)")
off, on, cpu_off, cpu_on, stages, noband, notwist = [], [], [], [], [], [], []
conf_on, conf_always, conf_cpu, conf_records = [], [], [], []
with blas_threads(1):
    descriptor_fmap(M, N, None, search="off")  # descriptors and operators cached per shape afterwards
    for _ in range(args.repeats):
        t, c = time.perf_counter(), time.process_time()
        descriptor_fmap(M, N, None, search="off", confidence_finalists=0)
        off.append(time.perf_counter() - t)
        cpu_off.append(time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        init = descriptor_fmap(M, N, None, search="on", confidence_finalists=0)
        on.append(time.perf_counter() - t)
        cpu_on.append(time.process_time() - c)
        stages.append(init.info["search"]["timings"])
        if args.band:
            noband.append(search_seconds_without(M, N, "WKS_BAND_TOLERANCE"))
        if args.twist:
            notwist.append(search_seconds_without(M, N, "TWIST_WEIGHT"))
        if args.confidence:
            import corrkit.hypotheses as hyp

            t, c = time.perf_counter(), time.process_time()
            rec = descriptor_fmap(M, N, None, search="on", confidence_finalists=2).info["search"]
            conf_on.append(time.perf_counter() - t)
            conf_cpu.append(time.process_time() - c)
            conf_records.append(rec["confidence"])
            saved, hyp.CONFIDENCE_THRESHOLD = hyp.CONFIDENCE_THRESHOLD, 1.0
            try:
                t = time.perf_counter()
                descriptor_fmap(M, N, None, search="on", confidence_finalists=2)
                conf_always.append(time.perf_counter() - t)
            finally:
                hyp.CONFIDENCE_THRESHOLD = saved
added = [b - a for a, b in zip(off, on, strict=True)]
if noband:
    band_cost = [b - a for a, b in zip(noband, on, strict=True)]
    print(f"search=on without the WKS band: median {statistics.median(noband):.2f} s; the band adds "
          f"{statistics.median(band_cost):.3f} s (median of the per-repeat differences)")
if notwist:
    twist_cost = [b - a for a, b in zip(notwist, on, strict=True)]
    print(f"search=on without the twist re-ranking: median {statistics.median(notwist):.2f} s; the twist adds "
          f"{statistics.median(twist_cost):.3f} s (median of the per-repeat differences)")
print(f"pair {i}-{j} ({M.n_vertices}, {N.n_vertices} vertices), {args.repeats} repeats, 1 thread")
print(f"search=off  median {statistics.median(off):.2f} s")
print(f"search=on   median {statistics.median(on):.2f} s  (ratio {statistics.median(on) / statistics.median(off):.2f})")
print(f"added       median {statistics.median(added):.2f} s  (min {min(added):.2f}, max {max(added):.2f})")
cpu_added = [b - a for a, b in zip(cpu_off, cpu_on, strict=True)]
print(f"CPU seconds: search=off median {statistics.median(cpu_off):.2f}, search=on {statistics.median(cpu_on):.2f}, "
      f"added {statistics.median(cpu_added):.2f}")
for key in stages[0]:
    print(f"  {key:<8} median {statistics.median(s[key] for s in stages):.2f} s")
if conf_on:
    stage = [b - a for a, b in zip(on, conf_on, strict=True)]
    worst = [b - a for a, b in zip(on, conf_always, strict=True)]
    total = [b - a for a, b in zip(off, conf_on, strict=True)]
    total_worst = [b - a for a, b in zip(off, conf_always, strict=True)]
    print(f"confidence stage: search=on with it median {statistics.median(conf_on):.2f} s; the stage adds "
          f"{statistics.median(stage):.2f} s (runner-up always refined: {statistics.median(worst):.2f} s); "
          f"the runner-up was refined in {sum(r['rescue'] for r in conf_records)} of {len(conf_records)} repeats "
          f"(winner's confidence {conf_records[0]['confidence'][0]:.3f})")
    print(f"added by the whole search with the stage: median {statistics.median(total):.2f} s wall, "
          f"{statistics.median([b - a for a, b in zip(cpu_off, conf_cpu, strict=True)]):.2f} CPU s; "
          f"runner-up always refined: {statistics.median(total_worst):.2f} s wall")
