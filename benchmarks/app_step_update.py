"""UI-thread time of one refinement-step update in the app, at about 5k vertices (not a test).

Run: ``python benchmarks/app_step_update.py [--vertices 5000] [--steps 40]`` (no display needed:
Qt offscreen, Open3D EGL).

A torus of about 5k vertices is matched against a permuted, stretched copy with exact ground
truth, in a real main window (:func:`corrkit_app.build.build_app`). IFM* (``ifm`` with
``samples=500``, ``k_step=1``) runs on the pipeline's worker thread; for every step the GUI thread

- ``apply``: takes the step result (the run controller's step handler): ``SessionModel.set_map``, which
  recolours the target (colour upload to Open3D), the legend, the plot point and the panel labels;
- ``render``: then renders the views that asked for a frame (the target; the source keeps its
  colours). In the app this frame comes from the coalescing timer a moment later; here it is
  rendered right after the step so that it can be timed.

``total`` = apply + render is the UI-thread cost per step; everything else (the refiner step,
the dense map, the metrics) runs on the worker. The baseline printed for the ratios is one plain
frame of one view (``MeshView.render_now`` with nothing changed), measured in the same process.
Times depend on the load of the machine: the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def write_pair(folder: Path, n: int) -> tuple[Path, Path, Path]:
    """A torus of about ``n`` vertices, its permuted stretched copy and the exact ground truth."""
    from app_fixtures import _write_off, torus

    minor = int(round(np.sqrt(n / 2)))
    V, F = torus(2 * minor, minor)
    perm = np.random.default_rng(1).permutation(len(V))
    inv = np.argsort(perm)
    src, tgt, gt = folder / "bench_src.off", folder / "bench_tgt.off", folder / "bench_gt.txt"
    _write_off(src, V, F)
    _write_off(tgt, V[perm] * np.array([1.15, 1.0, 1.0]), inv[F])
    np.savetxt(gt, perm, fmt="%d", header="index-base: 0", comments="# ")
    return src, tgt, gt


def ms(values) -> str:
    """median / mean / max in milliseconds."""
    v = [1000 * x for x in values]
    return f"{statistics.median(v):7.1f} {statistics.mean(v):7.1f} {max(v):7.1f}"


def main(argv: list[str] | None = None) -> None:
    """Run the measurement and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=40, help="refinement steps (k from 30 to 30 + steps)")
    args = ap.parse_args(argv)

    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication([])
    tmp = Path(tempfile.mkdtemp(prefix="corrkit-bench-"))
    os.environ.setdefault("CORRKIT_CACHE_DIR", str(tmp / "cache"))
    os.environ["CORRKIT_AUTOSAVE_DIR"] = str(tmp / "autosave")
    from corrkit_app.build import build_app

    src, tgt, gt = write_pair(tmp, args.vertices)
    win = build_app(interactive=False, eigen_k=0, autosave=False)
    win.resize(1600, 800)
    win.show()
    win.open_pair(src, tgt, gt=[gt])
    while win.loading:
        app.processEvents()
        time.sleep(0.005)
    app.processEvents()
    n = win.model.target.n_vertices
    wb = win.workbench
    ctl = wb.controller

    # baseline: a plain frame of one view, nothing changed
    view = win.views[1]
    view.render_now()
    base = []
    for _ in range(20):
        t0 = time.perf_counter()
        view.render_now()
        base.append(time.perf_counter() - t0)

    renders: list[float] = []

    frames: list[int] = []

    def render_after_step(_res) -> None:
        # what the coalescing timer does next: a frame for every view that asked for one (the
        # target; the source keeps its colours and is not redrawn)
        t0 = time.perf_counter()
        pending = [v for v in win.views if v.pending]
        for v in pending:
            v.render_now()
        frames.append(len(pending))
        renders.append(time.perf_counter() - t0)

    ctl.events.step_applied.connect(render_after_step)
    # break "apply" down: the map (recolour, legend) and the plot point
    parts: dict[str, list[float]] = {"set_map": [], "plot point": []}

    def timed(name, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                parts[name].append(time.perf_counter() - t0)
        return wrapper

    win.model.set_map = timed("set_map", win.model.set_map)
    wb.plot.add_point = timed("plot point", wb.plot.add_point)
    assert wb.panel.refiner_chooser.select("ifm*")
    form = wb.panel.refiner_chooser.form()
    form.set_values({"samples": 500, "k_step": 1, "k_max": 30 + args.steps})
    t_run = time.perf_counter()
    wb.run()
    while not wb.idle:
        app.processEvents()
        time.sleep(0.001)
    t_run = time.perf_counter() - t_run
    total = ctl.ui_seconds  # the whole step slot, which includes the frame rendered from step_applied
    steps = len(total)
    apply = [t - r for t, r in zip(total, renders, strict=True)]
    worker = [r["seconds"] for r in ctl.history]
    b = statistics.median(base)
    print(f"step updates at {n} target vertices ({win.model.source.n_vertices} source), {steps} steps of IFM* "
          f"(samples=500, k 30..{30 + args.steps}); run took {t_run:.1f} s wall")
    print(f"{'UI thread per step':28s}  median    mean     max  (ms)   ratio to one frame (median)")
    print(f"{'  apply (set_map, plot)':28s}{ms(apply)}   {statistics.median(apply) / b:8.2f}x")
    for name, vals in parts.items():
        if vals:
            print(f"{'    of which ' + name:28s}{ms(vals)}   {statistics.median(vals) / b:8.2f}x")
    print(f"{'  render (views redrawn)':28s}{ms(renders)}   {statistics.median(renders) / b:8.2f}x"
          f"   ({statistics.mean(frames):.1f} views per step)")
    print(f"{'  total':28s}{ms(total)}   {statistics.median(total) / b:8.2f}x")
    print(f"{'baseline: one view frame':28s}{ms(base)}")
    print(f"{'worker: refiner step':28s}{ms(worker)}   (not on the UI thread)")
    err = ctl.last.metrics["mean_error"]
    print(f"final mean geodesic error {err:.4f}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores "
          "(other processes compete for them); Mesa software rendering, 800x600 per view")
    win.close()


if __name__ == "__main__":
    main()
