"""Issue 16, round 12: the time the escalation adds to the initial map of a pair that escalates.

    python benchmarks/auto_escalation_time.py [--pair 47,60] [--repeats 3]

In one process, on one thread: the eigenbases are computed first (not timed), then ``descriptor_fmap``
(the search without landmarks) with the escalation off (``escalate_below=0``) and on (the default)
alternate ``--repeats`` times on a FAUST_r training pair whose kept confidence is below the threshold
(47-60: 0.555 on the seed-14 fresh pairs). Prints medians of wall and process CPU seconds, the added
seconds and the escalation's own timing (``info["search"]["timings"]["escalation"]``).
"""

import argparse
import os
import statistics
import time

from corrkit.datasets import load_dataset
from corrkit.initial import descriptor_fmap
from corrkit.threads import blas_threads, set_thread_budget

ap = argparse.ArgumentParser()
ap.add_argument("--pair", default="47,60")
ap.add_argument("--repeats", type=int, default=3)
args = ap.parse_args()
set_thread_budget(1)
i, j = (int(x) for x in args.pair.split(","))
assert max(i, j) < 80, "training shapes only"
data = load_dataset("faust_r")
M, N = data.load(f"tr_reg_{i:03d}"), data.load(f"tr_reg_{j:03d}")
for s in (M, N):
    s.eigenbasis(100)
print(f"pair {i}-{j} ({M.n_vertices} and {N.n_vertices} vertices); load average at start: "
      f"{os.getloadavg()[0]:.1f} ({os.cpu_count()} cores)")
wall = {"off": [], "on": []}
cpu = {"off": [], "on": []}
stage = []
with blas_threads(1):
    descriptor_fmap(M, N, None, search="off")  # descriptors and operators cached per shape afterwards
    descriptor_fmap(M, N, None, search="off", descriptor="hks")  # the alternative's descriptors too
    for _ in range(args.repeats):
        for name, below in (("off", 0.0), ("on", None)):
            kw = {} if below is None else {"escalate_below": below}
            t, c = time.perf_counter(), time.process_time()
            init = descriptor_fmap(M, N, None, **kw)
            wall[name].append(time.perf_counter() - t)
            cpu[name].append(time.process_time() - c)
            if name == "on":
                stage.append(init.info["search"]["timings"].get("escalation", 0.0))
                esc = init.info["search"]["confidence"].get("escalation")
print(f"load average at end: {os.getloadavg()[0]:.1f}")
for name in ("off", "on"):
    print(f"escalation {name}: wall {statistics.median(wall[name]):.2f} s, CPU {statistics.median(cpu[name]):.2f} s")
print(f"added: wall {statistics.median(b - a for a, b in zip(wall['off'], wall['on'], strict=True)):.2f} s, "
      f"CPU {statistics.median(b - a for a, b in zip(cpu['off'], cpu['on'], strict=True)):.2f} s; "
      f"the escalation's own timing {statistics.median(stage):.2f} s wall")
print(f"escalation record: {esc}")
