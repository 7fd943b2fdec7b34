"""Frame time and pick latency of the app's offscreen Open3D views (not a test).

Run: ``python benchmarks/app_frame_time.py`` (no display needed: Qt offscreen, Open3D EGL).

For tori of about 5k and 50k vertices it measures, at the app's fixed render size (800x600):

- ``render``: one frame through :class:`corrkit_app.renderer.Renderer` (camera push, render,
  read-back), orbiting between frames;
- ``view frame``: the same through :class:`corrkit_app.view.MeshView.render_now` (adds the QImage
  wrap, landmark label visibility and the repaint request);
- ``recolour``: new vertex colours plus a frame;
- ``pick``: a click's ray cast (first one includes building the RaycastingScene), then the median
  of later picks; and the linked-pair drag frame (two views rendered per mouse move).

Ratios are printed against the 5k run made in the same process.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def torus_with(n_target: int):
    """A torus grid with about ``n_target`` vertices (aspect 2:1)."""
    from app_fixtures import torus

    minor = int(round(np.sqrt(n_target / 2)))
    return torus(2 * minor, minor)


def median_ms(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` in milliseconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def measure(n: int, app) -> dict:
    """All figures for one mesh size."""
    from corrkit_app.view import MeshView

    from corrkit.export import position_colors

    V, F = torus_with(n)
    cols = position_colors(V)
    view = MeshView("bench")
    view.resize(800, 600)
    view.show()
    app.processEvents()
    view.set_shape(V, F, cols)
    view.set_markers(np.arange(0, len(V), len(V) // 10)[:10], np.tile([[1.0, 0, 0]], (10, 1)), np.ones(10))
    view.set_labels([(int(v), str(k), np.array([1.0, 0, 0])) for k, v in enumerate(range(0, len(V), len(V) // 10))])
    view.render_now()  # warm-up (first upload of the geometry)
    out = {"vertices": len(V)}

    def orbit_render():
        view.camera.orbit(7, 3)
        view.renderer.render(view.camera)

    def orbit_view():
        view.camera.orbit(7, 3)
        view.render_now()

    out["render"] = median_ms(orbit_render, 30)
    out["view frame"] = median_ms(orbit_view, 30)
    rng = np.random.default_rng(0)

    def recolour():
        view.renderer.set_colors(cols[rng.permutation(len(V))])
        view.renderer.render(view.camera)

    out["recolour"] = median_ms(recolour, 10)
    view.camera.reset()
    picker_pixels = rng.uniform([300, 200], [500, 400], size=(200, 2))
    from corrkit_app.picking import Picker

    view.picker = Picker(V, F)  # fresh: the first pick builds the RaycastingScene
    t0 = time.perf_counter()
    view.pick_pixel(400, 300)
    out["first pick"] = 1000 * (time.perf_counter() - t0)
    it = iter(picker_pixels)
    out["pick"] = median_ms(lambda: view.pick_pixel(*next(it)), 150)
    out["linked drag frame"] = 2 * out["view frame"]
    view.release()
    view.close()
    return out


def main() -> None:
    """Print a table of the figures."""
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication([])
    import pymeshlab  # noqa: F401 - same libraries loaded as in the app

    rows = [measure(n, app) for n in (5_000, 50_000)]
    base = rows[0]
    keys = ["render", "view frame", "recolour", "first pick", "pick", "linked drag frame"]
    print(f"{'':18s}" + "".join(f"{r['vertices']:>12d} v" for r in rows) + "   ratio 50k/5k")
    for k in keys:
        unit = "ms"
        vals = "".join(f"{r[k]:>11.3f}{unit}" for r in rows)
        print(f"{k:18s}{vals}   {rows[1][k] / base[k]:10.2f}x")
    print("(median wall times; render size 800x600; 'pick' = camera ray + RaycastingScene cast + nearest corner)")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(load average during the run: {load:.1f} on {os.cpu_count()} cores; Mesa software rendering)")


if __name__ == "__main__":
    main()
