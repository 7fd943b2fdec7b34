"""Latency of a landmark edit in the app: from the click to the updated colours on screen (not a test).

Run: ``python benchmarks/app_rematch_latency.py [--sizes 5000,50000] [--edits 6]`` (no display needed:
Qt offscreen, Open3D EGL). Needs ``CORRKIT_DATASETS`` (FAUST_r).

A real main window (:func:`corrkit_app.build.build_app`, re-matching after edits on, the pipeline
panel's defaults: fmap + IFM, with IFM* on 500 samples as the first stage) opens FAUST_r 080 -> 081
with the benchmark's 5 ground-truth landmarks; at 50k the target is 081 remeshed to about 50,000
vertices (``benchmarks/scale.py``'s remeshing, cached outside the repository; its ground truth is
each ``.vts`` point's nearest remeshed vertex). One re-match first prepares the pair (eigenbases
from the disk cache or a child process, descriptor operators, geodesic solvers, samples): that is
the *cold* time, and the baseline of the ratios. Then a sequence of edits, as a user makes them in
landmark mode: add a pair (click on the source, then on the target), move a landmark's target
(Move on target, then a click), delete one. For each edit:

- ``first``: from the click that completes the edit to the frame that shows the first new map's
  colours in the target view (IFM*);
- ``full``: to the frame that shows the full method's map;
- ``cpu_first``: the CPU seconds this process used from the click to that frame (all its threads;
  on a loaded machine a rough estimate of ``first`` with a core to itself, since the re-match runs
  on one BLAS thread and the GUI thread mostly waits);
- the worker's share of ``first`` (:class:`corrkit.rematch.PairSession`: initial map plus IFM*
  with its dense map, ``RematchResult.timings["since_edit"]``); the rest is the app's (handing
  the map to the GUI thread, the colours' upload, the frame, and waiting for the GIL and the CPU
  while the full method continues on the worker).

The clicks go through the window's pick handler (the views' ray cast costs ~30 us, see
``app_frame_time.py``); the re-match runs on the app's worker thread with every core (2 here).
Medians are printed; on a shared machine the times are noisy: compare the ratios within one run.
With ``--out FILE`` every edit and every size's summary is appended to ``FILE`` as a JSON line when
measured (a cut-off run keeps what it measured).

``--ab N`` measures each size N times in each of two settings, alternating in one process: ``before``,
the re-match as it was before the fast stage got its own thread count (the initial map and IFM*
on every core, ``PairSession.fast_threads = None``, and the full method starting as soon as the
first map is handed over, ``corrkit_app.correction.HANDOVER_SECONDS = 0``), and ``after``, the
app's defaults; the records carry ``variant``. The maps are the same in both (tests/test_rematch.py).
``--ab-what`` names what ``before`` changes, comma-separated: ``threads`` (the above, the
default), ``energy`` (every refiner state's energy computed when the state is made, as before it
became lazy; :class:`corrkit.maps.RefineState`, a re-match never reads it; the maps are the same,
tests/test_ifm.py) and ``markers`` (the views' landmark markers sent to the renderer and their
labels ray-cast at every change, as before they waited for the next frame; the click that
completes an edit set them two or three times before the re-match started).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from rematch_latency import EXTRA_ROWS, faust_pair  # noqa: E402  (the pair and the edits of the core's benchmark)


def pair_files(size: int, folder: Path) -> dict:
    """Mesh paths, .vts rows (file indices) and the 5-landmark pair file for one size."""
    from corrkit.datasets import LANDMARK_ROWS

    src, tgt, vs, vt = faust_pair(size)
    rows = np.array(LANDMARK_ROWS)
    lm = folder / f"landmarks_{size}.txt"
    np.savetxt(lm, np.stack([vs[rows], vt[rows]], axis=1), fmt="%d", header="index-base: 0", comments="# ")
    return {"source": src, "target": tgt, "vs": vs, "vt": vt, "landmarks": lm}


def wait(app, condition, timeout: float = 1800.0) -> float:
    """Process events until ``condition()``; returns the time it became true (perf_counter)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError("the app did not get there in time")
        app.processEvents()
        time.sleep(0.001)
    return time.perf_counter()


def _log(out: Path | None, record: dict) -> None:
    """Append one JSON line to ``out`` (if given)."""
    if out is not None:
        with open(out, "a") as f:
            f.write(json.dumps(record) + "\n")


def set_variant(variant: str, what: str = "threads") -> None:
    """``before`` with what ``what`` lists (comma-separated, see the module docstring), or ``after``: the app's
    defaults."""
    import corrkit_app.correction as correction
    from corrkit.maps import RefineState
    from corrkit.rematch import FAST_THREADS
    from corrkit_app.view import MeshView

    parts = set(what.split(",")) if variant == "before" else set()
    _DEFAULTS.setdefault("state_init", RefineState.__init__)
    _DEFAULTS.setdefault("set_markers", MeshView.set_markers)
    _DEFAULTS.setdefault("set_labels", MeshView.set_labels)
    RefineState.__init__ = _eager_energy if "energy" in parts else _DEFAULTS["state_init"]
    MeshView.set_markers = _eager_markers if "markers" in parts else _DEFAULTS["set_markers"]
    MeshView.set_labels = _eager_labels if "markers" in parts else _DEFAULTS["set_labels"]
    correction.HANDOVER_SECONDS = 0.0 if "threads" in parts else _DEFAULTS["handover"]
    _DEFAULTS["fast_threads"] = None if "threads" in parts else FAST_THREADS


def _eager_energy(self, *args, **kwargs) -> None:
    _DEFAULTS["state_init"](self, *args, **kwargs)
    self.energy  # noqa: B018 - computed now, where the refiner makes the state


def _eager_markers(self, vertices, colors, scales) -> None:
    _DEFAULTS["set_markers"](self, vertices, colors, scales)
    self._apply_markers()  # to the renderer now


def _eager_labels(self, labels) -> None:
    self._labels = list(labels)
    self._update_label_positions()  # ray cast now
    self.update()


_DEFAULTS: dict = {}


def measure(app, size: int, edits: int, folder: Path, out: Path | None = None, variant: str = "after",
            what: str = "threads") -> dict:
    """Cold re-match and per-edit latencies at one size (each edit logged to ``out`` as it is measured)."""
    import corrkit_app.correction as correction
    from corrkit_app.build import build_app

    _DEFAULTS.setdefault("handover", correction.HANDOVER_SECONDS)
    set_variant(variant, what)

    files = pair_files(size, folder)
    win = build_app(interactive=False, eigen_k=0, autosave=False, auto_rematch=True)
    win.resize(1400, 800)
    win.show()
    win.open_pair(files["source"], files["target"], landmarks=[files["landmarks"]])
    wait(app, lambda: not win.loading)
    m, c, tv = win.model, win.app.correction, win.views[1]
    stages: dict[str, object] = {}
    session_for = c._session_for

    def with_variant(settings):
        session = session_for(settings)
        session.fast_threads = _DEFAULTS["fast_threads"]
        return session

    c._session_for = with_variant

    def on_stage(job, stage):
        stages[stage] = job  # marked; the time is taken when the frame with its colours is drawn

    c.events.stage.connect(on_stage)

    def shown(stage: str) -> float:
        # the stage's map applied (its colours go to the view at once) and the view's next frame drawn
        return wait(app, lambda: stage in stages and not tv.pending)

    t = time.perf_counter()
    win.correction_ui.rematch_now()
    cold_first = shown("fast") - t
    cold_full = shown("full") - t
    _log(out, {"kind": "cold", "variant": variant, "size": size, "n_target": m.target.n_vertices, "first": cold_first,
               "full": cold_full, "load": os.getloadavg()[0]})
    vs, vt = files["vs"], files["vt"]
    src_clean, tgt_clean = m.source.file_to_clean, m.target.file_to_clean
    win.set_landmark_mode(True)
    extra = list(EXTRA_ROWS)
    records = []
    for i in range(edits):
        stages.clear()
        kind = ("add", "move", "delete")[i % 3] if len(m.landmarks) > 3 else "add"
        if kind == "add":
            row = extra.pop(0)
            win.on_pick(0, int(src_clean[vs[row]]))
            t, cpu0 = time.perf_counter(), time.process_time()
            win.on_pick(1, int(tgt_clean[vt[row]]))
        elif kind == "move":
            row = extra.pop(0)
            m.select(m.landmarks[-1].uid)
            win.interaction.set_move(1)
            t, cpu0 = time.perf_counter(), time.process_time()
            win.on_pick(1, int(tgt_clean[vt[row]]))
        else:
            m.select(m.landmarks[1].uid)
            t, cpu0 = time.perf_counter(), time.process_time()
            win.delete_selected_landmark()
        first = shown("fast") - t
        cpu_first = time.process_time() - cpu0
        full = shown("full") - t
        pairs = np.stack([m.landmark_clean(0), m.landmark_clean(1)], axis=1)
        assert (m.p2p[pairs[:, 1]] == pairs[:, 0]).all(), "a landmark does not hold"
        # the job that showed the maps (last_job is set a moment later, when its task has finished)
        fast = stages["fast"].timings.get("fast", {})
        worker = fast.get("since_edit", float("nan"))
        records.append({"edit": kind, "landmarks": len(m.landmarks), "first": first, "full": full,
                        "worker_first": worker, "worker_initial_map": fast.get("initial_map"),
                        "worker_refinement": fast.get("refinement"), "cpu_first": cpu_first})
        _log(out, {"kind": "edit", "variant": variant, "size": size, "n_target": m.target.n_vertices, **records[-1],
                   "load": os.getloadavg()[0]})
        print(f"  {size}: {kind:6s} ({len(m.landmarks)} landmarks): colours of the first map after {first:.2f} s "
              f"(worker {worker:.2f} s), of the full method's after {full:.2f} s", flush=True)
    summary = {"variant": variant, "size": size, "n_source": m.source.n_vertices, "n_target": m.target.n_vertices,
               "cold_first": cold_first, "cold_full": cold_full,
               "median_first": statistics.median(r["first"] for r in records),
               "median_full": statistics.median(r["full"] for r in records),
               "median_worker_first": statistics.median(r["worker_first"] for r in records),
               "median_cpu_first": statistics.median(r["cpu_first"] for r in records), "edits": records}
    _log(out, {"kind": "summary", "ab_what": what, **{k: v for k, v in summary.items() if k != "edits"},
               "threads": os.environ.get("OPENBLAS_NUM_THREADS"), "load": os.getloadavg()[0]})
    win.interactive = False
    win.close()
    return summary


def main(argv: list[str] | None = None) -> int:
    """Measure and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="5000,50000", help="target sizes (5000: FAUST_r 081 itself)")
    ap.add_argument("--edits", type=int, default=6)
    ap.add_argument("--out", type=Path, default=None, help="append JSON lines here as they are measured")
    ap.add_argument("--ab", type=int, default=0, help="N rounds of the 'before' and 'after' settings, alternating")
    ap.add_argument("--ab-what", default="threads",
                    help="what 'before' changes, comma-separated: threads (default), energy, markers")
    args = ap.parse_args(argv)
    variants = ["before", "after"] * args.ab or ["after"]
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication([])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for size in (int(s) for s in args.sizes.split(",")):
            for variant in variants:
                rows.append(measure(app, size, args.edits, Path(tmp), args.out, variant, args.ab_what))
    print(f"\n{'target vertices':>16s} {'variant':>8s} {'cold first':>11s} {'cold full':>10s} {'first (median)':>15s} "
          f"{'of it worker':>13s} {'CPU s':>6s} {'full (median)':>14s} {'cold/first':>11s}")
    for r in rows:
        print(f"{r['n_target']:>16d} {r['variant']:>8s} {r['cold_first']:>10.2f}s {r['cold_full']:>9.2f}s "
              f"{r['median_first']:>14.2f}s {r['median_worker_first']:>12.2f}s {r['median_cpu_first']:>6.2f} "
              f"{r['median_full']:>13.2f}s "
              f"{r['cold_first'] / r['median_first']:>10.1f}x")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(seconds from the click to the frame with the new colours; load average {load:.1f} on "
          f"{os.cpu_count()} cores: a shared machine, compare ratios within this run)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
