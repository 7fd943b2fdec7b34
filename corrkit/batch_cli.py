"""``corrkit batch``: the sub-command's options and body (the work is in :mod:`corrkit.batch`).

Imports nothing heavy at parse time, so ``corrkit --help`` stays instant.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from typing import Any

DESCRIPTION = (
    "Match many pairs of a collection (a folder of meshes, a glob, or a text file of paths) as a Dask task "
    "graph: each shape's per-shape work is computed once and shared by its pairs. Maps are written as "
    "OUT/SOURCE__TARGET.txt in 'corrkit match' format; a re-run skips finished pairs; OUT/summary.json and "
    "OUT/summary.csv hold per-pair metrics, timings, workers and failures. Exit status 1 when any pair failed."
)


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Mount ``batch`` on the ``corrkit`` sub-parsers."""
    from .cli_match import add_cloud_normals_argument, add_min_component_argument

    b = sub.add_parser("batch", help="match the pairs of a shape collection (locally or on a Dask cluster)",
                       description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    b.epilog_kinds = ("initialiser", "refiner")
    b.add_argument("collection", help="folder of meshes, glob pattern (quoted), or text file with one mesh path "
                   "per line")
    which = b.add_mutually_exclusive_group(required=True)
    which.add_argument("--pairs", metavar="FILE", help="pair list: 'SOURCE TARGET' per line (names or numbers)")
    which.add_argument("--all-pairs", action="store_true",
                       help="every unordered pair in name order; the first name is the source")
    which.add_argument("--to-template", metavar="NAME", help="every other shape to this one, which is the "
                       "target: SHAPE__NAME.txt gives the shape's vertex for each template vertex")
    b.add_argument("--out", metavar="DIR", required=True, help="output folder (created if missing)")
    b.add_argument("--landmarks-dir", metavar="DIR", help="landmark files named SOURCE__TARGET.txt, one per pair")
    b.add_argument("--landmarks-one-based", action="store_true", help="the landmark files are 1-based")
    b.add_argument("--gt-dir", metavar="DIR", help="ground-truth maps named SOURCE__TARGET.txt (default: "
                   "corres/NAME.vts beside the meshes, when present)")
    b.add_argument("--gt-one-based", action="store_true", help="the ground-truth maps are 1-based")
    b.add_argument("--no-eval", action="store_true", help="skip the geodesic error (it needs each source "
                   "shape's all-pairs geodesics)")
    b.add_argument("--init", default="fmap", help="initialiser plugin (default fmap)")
    b.add_argument("--refine", default="zoomout", help="refiner plugin (default zoomout)")
    b.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="plugin parameter (repeatable); prefix init. for the initialiser")
    b.add_argument("--one-based", action="store_true", help="write 1-based indices (default 0-based)")
    b.add_argument("--keep-largest", action="store_true", help="keep only each mesh's largest component")
    add_min_component_argument(b)
    add_cloud_normals_argument(b)
    b.add_argument("--export", action="store_true", help="also write every other product of each pair (C, PLY, "
                   "landmarks, metrics, session) into OUT/SOURCE__TARGET/")
    b.add_argument("--scheduler", default="processes", metavar="processes|local|tcp://HOST:PORT",
                   help="processes: a local cluster of worker processes (default); local: one worker in this "
                   "process; an address: an existing Dask scheduler whose workers see the mesh paths")
    b.add_argument("--workers", type=int, help="local worker processes (default: cores / threads per worker)")
    b.add_argument("--threads-per-worker", type=int, metavar="T",
                   help="BLAS and corrkit threads of each task (default 1 with processes)")
    b.add_argument("--no-cache", action="store_true", help="bypass the disk caches of eigenbases and geodesics")
    b.add_argument("--force", action="store_true", help="recompute pairs that are already finished")
    b.add_argument("--quiet", action="store_true", help="no progress bar")
    b.add_argument("--debug", action="store_true", help="show tracebacks")
    return b


def run(args: argparse.Namespace) -> int:
    """The body of ``corrkit batch``; returns the exit status (1 if any pair failed)."""
    from .batch import match_collection
    from .cli import route_parameters
    from .registry import registry

    reg = registry()
    init_params, refine_params = route_parameters(args.set, reg.get("initialiser", args.init),
                                                  reg.get("refiner", args.refine))
    pairs: Any = "all" if args.all_pairs else args.pairs
    stop = _StopRequest()
    previous = {signum: signal.getsignal(signum) for signum in (signal.SIGTERM, signal.SIGINT)}
    for signum in previous:  # SIGTERM like Ctrl-C: the summary is written, finished maps are kept
        signal.signal(signum, stop.handle)
    try:
        summary = match_collection(
            args.collection, args.out, None if args.to_template else pairs, template=args.to_template,
            init=args.init, init_params=init_params, refine=args.refine, refine_params=refine_params,
            landmarks_dir=args.landmarks_dir, landmarks_one_based=args.landmarks_one_based, gt_dir=args.gt_dir,
            gt_one_based=args.gt_one_based, evaluate=not args.no_eval, export=args.export,
            one_based=args.one_based, keep_largest=args.keep_largest, min_component=args.min_component,
            cloud_normals=args.cloud_normals, scheduler=args.scheduler,
            workers=args.workers, threads_per_worker=args.threads_per_worker, use_cache=not args.no_cache,
            force=args.force, progress=not args.quiet, stop=stop.flag)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if stop.flag.is_set():  # the interrupt was lost, the flag stopped the batch: the signal's own exit
        raise stop.interrupt()
    return report(summary, args.out)


class _StopRequest:
    """SIGTERM and SIGINT stop the batch, even when the first ``KeyboardInterrupt`` is lost.

    Python swallows an exception raised in a ``__del__`` ("Exception ignored in"): a signal that lands
    while the Dask client releases a future there was lost, and the batch ran on to the end (exit 0,
    seen under load). The handler therefore also sets the batch's stop flag
    (:func:`corrkit.batch.match_collection`'s ``stop``).
    """

    def __init__(self) -> None:
        self.flag = threading.Event()
        self.signum: int | None = None

    def interrupt(self) -> KeyboardInterrupt:
        """The exception for the signal received: ``Terminated`` for SIGTERM (exit 143), else Ctrl-C's (130)."""
        from .errors import Terminated

        return Terminated() if self.signum == signal.SIGTERM else KeyboardInterrupt()

    def handle(self, signum, frame) -> None:
        """The signal handler: set the flag, then interrupt where the main thread is."""
        self.signum = signum
        self.flag.set()
        raise self.interrupt()


def report(summary: dict[str, Any], out: str) -> int:
    """Print the closing lines of a batch; 1 if any pair failed, else 0."""
    c = summary["counts"]
    rate = summary.get("pairs_per_minute")
    speed = f", {rate:.1f} pairs/min" if rate else ""
    print(f"corrkit: batch of {c['pairs']} pairs: {c['done']} done, {c['skipped']} skipped (finished before), "
          f"{c['failed']} failed{speed}; summary in {out}/summary.json")
    errors = [r["metrics"]["mean_error"] for r in summary["pairs"]
              if r["status"] in ("done", "skipped") and (r.get("metrics") or {}).get("mean_error") is not None]
    if errors:
        from statistics import mean, median

        print(f"corrkit: mean geodesic error over {len(errors)} pairs {mean(errors):.4f} (x sqrt(source area)), "
              f"median over pairs {median(errors):.4f}")
    for f in summary["failures"][:10]:
        print(f"corrkit: failed {f['source']} -> {f['target']}: {f['message']}", file=sys.stderr)
    if len(summary["failures"]) > 10:
        print(f"corrkit: ... and {len(summary['failures']) - 10} more failures (see summary.csv)", file=sys.stderr)
    return 1 if c["failed"] else 0
