"""Where the test suite spends its time: per-test wall and CPU seconds, written as each test ends.

A pytest plugin and its report (tidy17). ``--durations`` prints only at the end of a run, and on a
shared machine a full run may not end in the time one has; this writes a line per test at once, so a
cut-off run keeps what it measured. CPU seconds (``time.process_time``: every thread of the pytest
process, not its subprocesses or Dask worker processes: the app's eigensolver child, a batch's
workers) hardly change with the machine's load, where wall seconds grow with it; the load average is
written beside them.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 PYTHONPATH=benchmarks SUITE_TIMES=times.tsv \\
        QT_QPA_PLATFORM=offscreen python3 -m pytest -q -p suite_times tests
    python benchmarks/suite_times.py times.tsv --top 30
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from pathlib import Path

_started: dict[str, tuple[float, float]] = {}


def pytest_runtest_protocol(item, nextitem):  # noqa: ARG001 - pytest's hook signature
    _started[item.nodeid] = (time.perf_counter(), time.process_time())


def pytest_runtest_logfinish(nodeid, location):  # noqa: ARG001 - pytest's hook signature
    wall0, cpu0 = _started.pop(nodeid, (None, None))
    if wall0 is None:
        return
    out = os.environ.get("SUITE_TIMES", "suite_times.tsv")
    with open(out, "a") as fh:
        fh.write(f"{time.perf_counter() - wall0:.3f}\t{time.process_time() - cpu0:.3f}\t"
                 f"{os.getloadavg()[0]:.1f}\t{nodeid}\n")


def read_times(path: str | Path) -> list[tuple[float, float, float, str]]:
    """``(wall, cpu, load, node id)`` of every line of a times file."""
    rows = []
    for line in Path(path).read_text().splitlines():
        wall, cpu, load, node = line.split("\t", 3)
        rows.append((float(wall), float(cpu), float(load), node))
    return rows


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("times", help="the file the plugin wrote")
    ap.add_argument("--top", type=int, default=30, help="how many tests and files to list")
    args = ap.parse_args(argv)
    rows = read_times(args.times)
    print(f"{len(rows)} tests, {sum(r[0] for r in rows):.0f} s wall, {sum(r[1] for r in rows):.0f} s CPU")
    print("\nslowest tests by CPU seconds (wall, load average)")
    for wall, cpu, load, node in sorted(rows, key=lambda r: -r[1])[:args.top]:
        print(f"{cpu:7.2f}  {wall:7.2f}  {load:5.1f}  {node}")
    files: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0])
    for wall, cpu, _, node in rows:
        f = files[node.split("::")[0]]
        f[0], f[1], f[2] = f[0] + wall, f[1] + cpu, f[2] + 1
    print("\nfiles by CPU seconds (wall, tests)")
    for name, (wall, cpu, n) in sorted(files.items(), key=lambda kv: -kv[1][1])[:args.top]:
        print(f"{cpu:7.1f}  {wall:7.1f}  {int(n):4d}  {name}")


if __name__ == "__main__":
    main()
