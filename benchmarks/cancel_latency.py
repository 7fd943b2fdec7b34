"""How long a Cancel takes to stop the initial map (descriptors + hypothesis search), at FAUST_r size.

For each training pair: one full initial map (no cancel) records when each stage starts (the
progress of :func:`corrkit.cancel.cancellable`) and its duration T. Then, on fresh shapes each time
(no cached descriptors or operators), once per stage: a worker thread computes the initial map
inside the block, and :data:`AFTER` seconds after that stage starts the cancel event is set.
Recorded: the latency from the event to the worker's CancelledError, against the time the
uncancelled map still had to go from there (what a Cancel cost before: the worker finished the
map). Timings are load-dependent: compare the two within one run, and see the load printed.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 CORRKIT_DATASETS=/work/shared/datasets \\
        python benchmarks/cancel_latency.py --pairs 3:17 10:42 --out benchmarks/results/cancel_latency.jsonl
"""

from __future__ import annotations

import argparse
import json
import os
import threading
import time
import warnings
from pathlib import Path

import numpy as np

AFTER = 0.1  # seconds into the stage at which the cancel arrives


def _load(i: int):
    from corrkit.shape import Shape

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        shape = Shape.load(Path(os.environ["CORRKIT_DATASETS"]) / "faust_r" / f"tr_reg_{i:03d}.off")
    shape.eigenbasis(100)  # from the disk cache: the run's eigenbases are precomputed before it starts
    return shape


def trial(a: int, b: int, cancel_stage: str | None) -> dict:
    """One initial map of pair ``(a, b)``, cancelled :data:`AFTER` s into stage ``cancel_stage`` (None: never)."""
    from corrkit.cancel import cancellable
    from corrkit.errors import CancelledError
    from corrkit.pipeline import initial_map

    source, target = _load(a), _load(b)
    stop, out, stages, set_at, checks = threading.Event(), {}, [], [], []
    t0 = time.perf_counter()

    def cancelled() -> bool:  # called at every checkpoint: their spacing bounds the latency
        checks.append(time.perf_counter())
        return stop.is_set()

    def fire() -> None:
        set_at.append(time.perf_counter())
        stop.set()

    def progress(text: str, _fraction: float) -> None:
        stages.append((time.perf_counter() - t0, text))
        if text == cancel_stage:
            threading.Timer(AFTER, fire).start()

    def work():
        try:
            with cancellable(cancelled, progress):
                initial_map(source, target)
            out["end"] = "finished"
        except CancelledError:
            out["end"] = "cancelled"
        out["stopped"] = time.perf_counter()

    thread = threading.Thread(target=work)
    thread.start()
    thread.join()
    row = {"pair": [a, b], "cancel_stage": cancel_stage, "end": out["end"], "seconds": out["stopped"] - t0,
           "stages": stages, "checkpoints": len(checks),
           "max_gap": float(np.diff([t0, *checks, out["stopped"]]).max())}
    if set_at:
        row["latency"] = max(out["stopped"] - set_at[0], 0.0)
        row["cancel_at"] = set_at[0] - t0
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", nargs="+", default=["3:17", "10:42"], help="training pairs a:b (shapes 0-79)")
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/cancel_latency.jsonl"))
    args = p.parse_args()
    pairs = [tuple(int(x) for x in s.split(":")) for s in args.pairs]
    assert all(max(pair) < 80 for pair in pairs), "training shapes only"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    print(f"load: {os.getloadavg()}")
    rows = []
    with args.out.open("a") as f:
        for a, b in pairs:
            full = trial(a, b, None)
            rows.append(full)
            f.write(json.dumps({**full, "load": os.getloadavg()[0]}) + "\n")
            f.flush()
            print(f"{a}->{b} uncancelled: {full['seconds']:.2f}s, {full['checkpoints']} checkpoints, longest gap "
                  f"{full['max_gap']:.3f}s; stages at "
                  + ", ".join(f"{s:.2f}s {text}" for s, text in full["stages"]))
            for at, stage in full["stages"]:
                row = trial(a, b, stage)
                if "cancel_at" in row:  # what the uncancelled map still had to do from there
                    row["remaining"] = max(full["seconds"] - (at + AFTER), 0.0)
                rows.append(row)
                f.write(json.dumps({**row, "load": os.getloadavg()[0]}) + "\n")
                f.flush()
                print(f"  cancel {AFTER}s into '{stage}': {row['end']} after {row.get('latency', float('nan')):.3f}s "
                      f"(uncancelled: {row.get('remaining', float('nan')):.2f}s more)")
    done = [r for r in rows if r["end"] == "cancelled"]
    lat = np.array([r["latency"] for r in done])
    rem = np.array([r["remaining"] for r in done])
    gaps = [r["max_gap"] for r in rows if r["cancel_stage"] is None]
    print(f"longest gap between checkpoints (uncancelled maps): {max(gaps):.3f}s")
    trials = [r for r in rows if r["cancel_stage"] is not None]
    print(f"{len(done)} of {len(trials)} cancelled; latency median {np.median(lat):.3f}s, max {lat.max():.3f}s; "
          f"the uncancelled map's remaining time median {np.median(rem):.2f}s, max {rem.max():.2f}s; "
          f"load {os.getloadavg()}")


if __name__ == "__main__":
    main()
