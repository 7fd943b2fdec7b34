"""Frame time and pick latency of the app's offscreen Open3D views (not a test).

Run: ``python benchmarks/app_frame_time.py`` (no display needed: Qt offscreen, Open3D EGL).

The views render at their own size (:mod:`corrkit_app.renderer`: a pooled Visualizer close to the
pane's size, the image cropped from the middle of its frame). For tori of about 5k and 50k
vertices and two pane sizes (a view of a 1000x650 window, about 200x540, and of a 1600x900 window,
about 400x800), it measures:

- ``view frame``: one frame through :meth:`corrkit_app.view.MeshView.render_now` at the pane's size
  (camera push, render, read-back, crop, QImage, label visibility), orbiting between frames;
- ``recolour``: new vertex colours plus a frame;
- ``pick``: a click's ray cast (the first one builds the RaycastingScene), then the median of
  later picks; and the linked-pair drag frame (two views rendered per mouse move).

For comparison, in the same process: ``fixed 800x600`` renders the 800x600 image the views used to
render whatever their size (then scaled into the pane), and ``screen-size crop`` renders the
pane's image from one 1920x1200 Visualizer (the obvious alternative to the pool: the read-back
of the whole window makes it slower). Ratios are against the 5k view frame at the small pane.
``--out FILE`` appends each size's figures to ``FILE`` as a JSON line when measured.
"""

from __future__ import annotations

import argparse
import json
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


PANES = ((200, 540), (400, 800))


def measure(n: int, app) -> dict:
    """All figures for one mesh size."""
    from corrkit.export import position_colors
    from corrkit_app.camera import OrbitCamera
    from corrkit_app.renderer import Renderer
    from corrkit_app.view import MeshView

    V, F = torus_with(n)
    cols = position_colors(V)
    out = {"vertices": len(V)}
    view = MeshView("bench")
    rng = np.random.default_rng(0)
    for w, h in PANES:
        view.resize(w, h)
        view.show()
        app.processEvents()
        view.fit_renderer()
        if view.vertices is None:
            view.set_shape(V, F, cols)
            marked = np.arange(0, len(V), len(V) // 10)[:10]
            view.set_markers(marked, np.tile([[1.0, 0, 0]], (10, 1)), np.ones(10))
            view.set_labels([(int(v), str(k), np.array([1.0, 0, 0])) for k, v in enumerate(marked)])
        view.render_now()  # warm-up (first upload of the geometry)
        assert view.frame.shape[:2] == (h, w), view.frame.shape

        def orbit_view():
            view.camera.orbit(7, 3)
            view.render_now()

        out[f"view frame {w}x{h}"] = median_ms(orbit_view, 30)
        out[f"linked drag frame {w}x{h}"] = 2 * out[f"view frame {w}x{h}"]

        def recolour():
            view.set_colors(cols[rng.permutation(len(V))])
            view.render_now()

        out[f"recolour {w}x{h}"] = median_ms(recolour, 10)
    # the alternatives, same meshes and pane images
    for name, size in (("fixed 800x600", (800, 600)), ("screen-size crop", (1920, 1200))):
        r = Renderer(*size)
        r.set_mesh(V, F, cols)
        panes = [(800, 600)] if name.startswith("fixed") else PANES
        for w, h in panes:
            cam = OrbitCamera()
            cam.fit(V)
            cam.set_image(w, h, *r.principal_point(w, h))
            r.render(cam)

            def frame(cam=cam, r=r):
                cam.orbit(7, 3)
                r.render(cam)

            out[f"{name} {w}x{h}" if not name.startswith("fixed") else name] = median_ms(frame, 20)
        _keep.append(r)  # never destroyed (under EGL that would blank the others)
    view.camera.reset()
    from corrkit_app.picking import Picker

    view.picker = Picker(V, F)  # fresh: the first pick builds the RaycastingScene
    cx, cy = view.camera.width / 2, view.camera.height / 2
    t0 = time.perf_counter()
    view.pick_pixel(cx, cy)
    out["first pick"] = 1000 * (time.perf_counter() - t0)
    it = iter(rng.uniform([cx - 100, cy - 100], [cx + 100, cy + 100], size=(200, 2)))
    out["pick"] = median_ms(lambda: view.pick_pixel(*next(it)), 150)
    view.release()
    view.close()
    return out


_keep: list = []


def main(argv: list[str] | None = None) -> None:
    """Print a table of the figures (and append them to ``--out`` as JSON lines)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="append one JSON line per mesh size here")
    args = ap.parse_args(argv)
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication([])
    import pymeshlab  # noqa: F401 - same libraries loaded as in the app

    rows = []
    for n in (5_000, 50_000):
        rows.append(measure(n, app))
        if args.out is not None:
            with open(args.out, "a") as f:
                f.write(json.dumps({**rows[-1], "load": os.getloadavg()[0]}) + "\n")
    base = rows[0][f"view frame {PANES[0][0]}x{PANES[0][1]}"]
    keys = [k for k in rows[0] if k != "vertices"]
    print(f"{'':30s}" + "".join(f"{r['vertices']:>12d} v" for r in rows) + "   ratios to the 5k small-pane frame")
    for k in keys:
        vals = "".join(f"{r[k]:>11.2f}ms" for r in rows)
        ratios = "  ".join(f"{r[k] / base:6.2f}x" for r in rows)
        print(f"{k:30s}{vals}   {ratios}")
    print("(median wall times; 'pick' = camera ray + RaycastingScene cast + nearest corner)")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"(load average during the run: {load:.1f} on {os.cpu_count()} cores; Mesa software rendering; "
          "a shared machine: compare ratios within this run)")


if __name__ == "__main__":
    main()
