"""Latency of a re-match after a landmark edit: from the edit to the updated dense map and colours.

The app's path (:class:`corrkit.rematch.PairSession`, eigenbases cached): a session is prepared
once per pair and matched with 5 ground-truth landmarks; then a sequence of edits (add a landmark,
move one to another ground-truth point, delete one, ...) is timed, each from the call of
``rematch`` to the first (IFM*) dense map, plus the correspondence colours the views show
(:func:`corrkit.export.position_colors` pulled back through the map) and, separately, the
confidence colours' values (:meth:`PairSession.confidence`; ``prepare()`` has solved the target's
anchor rows, so a call solves only the source's rows of anchor images not seen before; the first
edit's call is printed apart). The baseline, in the same process, is the whole pipeline for the
same landmarks without the session's caches (``run_match`` on fresh shapes whose eigenbases come
from the disk cache): the speed-up is that ratio.

Each edit's CPU seconds (``time.process_time``: every thread of the process) are recorded with
its wall time. ``--fast-threads 1,2`` times every edit once per thread count of the fast stage
(``PairSession.fast_threads``; the order alternates from edit to edit), in the same process and
on the same session, so their ratio is fair on a loaded machine; the maps must be identical.

``--ab-caches`` times every edit on two sessions (shapes loaded twice), alternating the order:
``before`` recomputes the work no edit changes as every edit did before it was cached (the
landmark-free descriptor columns per shape, the Meyer frames, the fingerprint probes, the
equality check before ``allclose`` of each descriptor block;
:func:`bypassed_caches`), ``after`` reuses it. The maps must be identical. (The prepare and
first-match figures printed are the last session's.)

Pairs: FAUST_r 080 -> 081 (5k vertices each), and 080 (5k) -> 081 remeshed to 50k vertices (the
target of ``benchmarks/scale.py``, by Loop subdivision and quadric decimation, cached outside the
repository); ``--both-large`` also remeshes the source. Ground truth of a remeshed shape: each
``.vts`` point moved to the nearest remeshed vertex.

    python benchmarks/rematch_latency.py --sizes 5000,50000 --edits 6 --threads 2 --fast-threads 1,2 \\
        --json benchmarks/results/rematch_latency.json

Timings on a shared machine are noisy: compare the ratio within one run.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from corrkit.datasets import LANDMARK_ROWS, read_vts, resolve_dataset  # noqa: E402

SOURCE, TARGET = "tr_reg_080", "tr_reg_081"
EXTRA_ROWS = (2500, 1200, 3800, 600, 4200, 1900, 3100, 250)  # .vts rows the edits add or move to


def _shape(path: Path):
    import warnings

    from corrkit.errors import ShapeWarning
    from corrkit.shape import Shape

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShapeWarning)
        return Shape.load(path)


def faust_pair(size: int, both_large: bool = False):
    """FAUST_r 080 -> 081 at ``size`` target vertices (above 6,000: remeshed, and the source too with
    ``both_large``): ``(source path, target path, gt rows of source (file idx), gt rows of target (file idx))``."""
    from scale import ground_truth_lines, remeshed

    data = resolve_dataset("faust_r")
    src, tgt = data / f"{SOURCE}.off", data / f"{TARGET}.off"
    vs, vt = read_vts(data / "corres" / f"{SOURCE}.vts"), read_vts(data / "corres" / f"{TARGET}.vts")
    if size > 6000:
        big_t = remeshed(tgt, size)
        vt, tgt = ground_truth_lines(tgt, big_t, vt), big_t
        if both_large:
            big_s = remeshed(src, size)
            vs, src = ground_truth_lines(src, big_s, vs), big_s
    return src, tgt, vs, vt


def _edits(count: int) -> list[list[int]]:
    """Landmark row lists after each edit, starting from the 5 benchmark rows."""
    rows = list(LANDMARK_ROWS)
    out, extra = [], list(EXTRA_ROWS)
    for i in range(count):
        kind = i % 3
        if kind == 0 or len(rows) <= 3:  # add
            rows = [*rows, extra.pop(0) if extra else 100 + i]
        elif kind == 1:  # move the last one to another point
            rows = [*rows[:-1], extra.pop(0) if extra else 200 + i]
        else:  # delete the second
            rows = [rows[0], *rows[2:]]
        out.append(list(rows))
    return out


@contextlib.contextmanager
def bypassed_caches(active: bool = True):
    """Inside: the work no landmark edit changes is recomputed, as before it was cached (``--ab-caches``).

    The landmark-free descriptor columns per shape, the Meyer frames and the fingerprint probes
    are computed as the code did before those caches (the same functions, the same values), and
    each descriptor block's global columns are compared by ``np.allclose`` alone.
    """
    from corrkit import descriptors, fmap, initial, wavelet_loop
    from corrkit.wavelets import meyer_frame

    saved = (wavelet_loop.cached_frame, descriptors._global_kernels, fmap._probes, initial._same_columns)
    if active:
        wavelet_loop.cached_frame = lambda ev, n: meyer_frame(ev, n, float(ev[-1]))
        descriptors._global_kernels = lambda shape, kernels, ev, vecs, n, sub: kernels(ev, vecs, n)[:, ::sub]
        fmap._probes = fmap._probes.__wrapped__
        initial._same_columns = lambda cols, base: bool(np.allclose(cols, base))
    try:
        yield
    finally:
        wavelet_loop.cached_frame, descriptors._global_kernels, fmap._probes, initial._same_columns = saved


def measure(size: int, edits: int, threads: int, both_large: bool, samples: int,
            fast_threads: list[int] | None = None, ab_caches: bool = False) -> list[dict]:
    """One row per fast-stage thread count (and cache setting): the prepare, each edit's timings and the medians."""
    from corrkit.export import position_colors
    from corrkit.pipeline import run_match
    from corrkit.rematch import FAST_THREADS, PairSession

    fast_threads = fast_threads or [FAST_THREADS]
    src_path, tgt_path, vs, vt = faust_pair(size, both_large)
    source, target = _shape(src_path), _shape(tgt_path)

    def landmarks(rows, s=source, t=target):
        return np.stack([s.file_to_clean[vs[rows]], t.file_to_clean[vt[rows]]], axis=1)

    variants = ("before", "after") if ab_caches else ("",)
    # With --ab-caches each variant has a session on shapes of its own (loaded from the same files),
    # so each meets every edit for the first time (the per-landmark caches of one session would
    # otherwise favour whichever ran second).
    sessions = {v: PairSession(source if i == 0 else _shape(src_path), target if i == 0 else _shape(tgt_path),
                               fast_params={"samples": samples}, threads=threads) for i, v in enumerate(variants)}
    for v, session in sessions.items():
        with bypassed_caches(v == "before"):
            t = time.perf_counter()
            prep = session.prepare()
            prep["total"] = time.perf_counter() - t
            t = time.perf_counter()
            (first,) = session.rematch(landmarks(list(LANDMARK_ROWS)))
            first_seconds = time.perf_counter() - t
    src_colors = position_colors(source.vertices)
    settings = [(ft, v) for ft in fast_threads for v in variants]
    records: dict[tuple[int, str], list[dict]] = {st: [] for st in settings}
    for i, rows in enumerate(_edits(edits)):
        lm = landmarks(rows)
        maps = []
        for ft, variant in settings if i % 2 == 0 else settings[::-1]:
            session = sessions[variant]
            session.fast_threads = ft
            t, c = time.perf_counter(), time.process_time()
            with bypassed_caches(variant == "before"):
                (result,) = session.rematch(lm)
            colors = src_colors[result.p2p]
            t_map, c_map = time.perf_counter() - t, time.process_time() - c
            t2 = time.perf_counter()
            conf = session.confidence(result)
            t_conf = time.perf_counter() - t2
            assert np.array_equal(result.p2p[lm[:, 1]], lm[:, 0]) and colors.shape == (target.n_vertices, 3)
            maps.append((result.p2p, result.C))
            records[(ft, variant)].append({"landmarks": len(rows), "map_and_colours": t_map,
                                           "cpu_map_and_colours": c_map, "initial_map": result.timings["initial_map"],
                                           "refinement": result.timings["refinement"], "confidence": t_conf,
                                           "mean_confidence": float(conf.mean()), "load": os.getloadavg()[0]})
            label = f"{ft} {variant}" if variant else f"{ft}"
            print(f"  {size}, fast_threads {label}: {len(rows)} landmarks: map + colours {t_map:.2f} s "
                  f"({c_map:.2f} CPU s; initial map {result.timings['initial_map']:.2f}, IFM* "
                  f"{result.timings['refinement']:.2f}), confidence {t_conf:.2f} s", flush=True)
        assert all(np.array_equal(maps[0][0], p) and np.array_equal(maps[0][1], C) for p, C in maps[1:]), \
            "the thread count or the caches changed the map"
    # The baseline: the same pipeline on fresh shapes (eigenbases from the disk cache, nothing else reused).
    fresh_s, fresh_t = _shape(src_path), _shape(tgt_path)
    lm = landmarks(_edits(edits)[-1], fresh_s, fresh_t)
    t = time.perf_counter()
    run_match(fresh_s, fresh_t, lm, refiner="ifm", refine_params={"samples": samples}, threads=threads)
    cold = time.perf_counter() - t
    out = []
    for (ft, variant), recs in records.items():
        med = float(np.median([r["map_and_colours"] for r in recs]))
        out.append({"size": size, "fast_threads": ft, "caches": variant, "n_source": source.n_vertices,
                    "n_target": target.n_vertices,
                    "prepare": prep, "first_match": first_seconds, "edits": recs, "median_map_and_colours": med,
                    "median_cpu_map_and_colours": float(np.median([r["cpu_map_and_colours"] for r in recs])),
                    "median_confidence": float(np.median([r["confidence"] for r in recs])),
                    "first_edit_confidence": recs[0]["confidence"],
                    "median_initial_map": float(np.median([r["initial_map"] for r in recs])),
                    "median_refinement": float(np.median([r["refinement"] for r in recs])),
                    "cold_pipeline": cold, "speedup": cold / med})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="5000,50000")
    ap.add_argument("--edits", type=int, default=6)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--fast-threads", default=None, help="thread counts of the fast stage to compare, e.g. 1,2 "
                    "(default: PairSession's)")
    ap.add_argument("--ab-caches", action="store_true", help="time each edit with the edit-independent caches "
                    "emptied first (before) and kept (after), alternating")
    ap.add_argument("--both-large", action="store_true", help="remesh the source to the size too")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(args.threads)
    load0 = os.getloadavg()[0]
    fast = [int(x) for x in args.fast_threads.split(",")] if args.fast_threads else None
    rows = []
    for size in args.sizes.split(","):
        rows += measure(int(size), args.edits, args.threads, args.both_large, args.samples, fast, args.ab_caches)
        if args.json:  # after each size, so a cut-off run keeps what it measured
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({"rows": rows, "load": [load0, os.getloadavg()[0]],
                                             "threads": args.threads}, indent=1))
    load1 = os.getloadavg()[0]
    print("| source n | target n | fast threads | caches | prepare s (once) | edit -> map + colours, median s | "
          "CPU s | initial map s | IFM* s | confidence s | whole pipeline s (same process) | speed-up |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n_source']} | {r['n_target']} | {r['fast_threads']} | {r['caches'] or '-'} | "
              f"{r['prepare']['total']:.2f} | "
              f"**{r['median_map_and_colours']:.2f}** | {r['median_cpu_map_and_colours']:.2f} | "
              f"{r['median_initial_map']:.2f} | {r['median_refinement']:.2f} | {r['median_confidence']:.2f} | "
              f"{r['cold_pipeline']:.2f} | {r['speedup']:.1f}x |")
    for r in rows:
        print(f"{r['n_target']} target vertices, fast threads {r['fast_threads']} {r['caches']}: prepare "
              + ", ".join(f"{k} {v:.2f} s" for k, v in r["prepare"].items())
              + f"; the first edit's confidence {r['first_edit_confidence']:.2f} s "
              f"(median {r['median_confidence']:.2f})")
    print(f"\nLoad average (1 min) at start / end: {load0:.1f} / {load1:.1f} on {os.cpu_count()} cores; "
          f"--threads {args.threads}.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
