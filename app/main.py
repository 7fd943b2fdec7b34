"""``corrkit-app``: the desktop program's command line.

Arguments are parsed before Qt or Open3D is imported, so ``corrkit-app --help`` is instant.
``--screenshot OUT.png`` loads, renders both views at the home camera, writes the PNG and exits;
it needs no display (Qt's offscreen platform, Open3D's EGL context).
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (no heavy imports)."""
    from corrkit.cli_match import add_min_component_argument  # argparse only

    p = argparse.ArgumentParser(
        prog="corrkit-app",
        description="Explore dense correspondences between two shapes and place landmarks.",
        epilog="Indices in every file are 0-based in the mesh files' own vertex order "
        "(.vts files: 1-based). Landmarks and the view are autosaved per pair under "
        "$CORRKIT_AUTOSAVE_DIR or ~/.local/state/corrkit/autosave.",
    )
    p.add_argument("source", nargs="?", help="source mesh (OFF, PLY, OBJ, STL) or point cloud "
                   "(PLY or OBJ without faces, XYZ, PTS, PCD)")
    p.add_argument("target", nargs="?", help="target mesh or point cloud (the same formats)")
    p.add_argument("--map", help="pointwise map file: one line per target vertex (see corrkit.mapio)")
    p.add_argument(
        "--landmarks",
        nargs="+",
        metavar="FILE",
        help="landmark pair file (.txt), or the source and target MeshLab .pp files",
    )
    p.add_argument(
        "--gt", nargs="+", metavar="FILE", help="ground truth: a map file, or the source and target .vts files"
    )
    p.add_argument("--sample", action="store_true", help="open the bundled sample pair")
    p.add_argument("--screenshot", metavar="OUT.png", help="render both views to OUT.png and exit (no display needed)")
    p.add_argument(
        "--run",
        metavar="REFINER",
        help="after loading, run the pipeline with this refiner (a plugin name such as ifm, zoomout, mwp, or "
        "the variant ifm*); with --screenshot, the picture shows the finished run and its plot",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="with --run: a refiner parameter (repeatable); init.NAME=VALUE sets an initialiser parameter",
    )
    p.add_argument("--colors", choices=("correspondence", "confidence", "error", "plain"), default=None,
                   help="with --screenshot: the colour mode shown (confidence and error need a map; error needs --gt)")
    p.add_argument("--suggest", action="store_true",
                   help="with --screenshot: mark the first suggested landmark (needs a map: --run or --map)")
    p.add_argument("--size", default="1600x700", help="screenshot size WIDTHxHEIGHT (default 1600x700)")
    p.add_argument(
        "--eigen",
        type=int,
        default=None,
        metavar="K",
        help="eigenpairs to precompute in the background after loading (default 100; 0 = none)",
    )
    p.add_argument("--keep-largest", action="store_true",
                   help="keep only the largest connected component of each shape, as corrkit match does")
    add_min_component_argument(p)
    p.add_argument("--no-autosave", action="store_true", help="neither restore nor write the autosave")
    p.add_argument("--debug", action="store_true", help="print tracebacks")
    return p


#: Bounds of ``--size`` (pixels): 8192 x 8192 is a 256 MB picture, and each view renders its half.
MIN_SIZE, MAX_SIZE = (200, 150), (8192, 8192)


def _cleaning(args) -> dict:
    """The component options for :meth:`.main_window.MainWindow.open_pair`: the load banner's advice for
    debris and several large pieces names ``--keep-largest`` and ``--min-component``."""
    return {"keep_largest_component": args.keep_largest, "min_component": args.min_component}


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise SystemExit(f"corrkit-app: error: --size must look like 1600x700, got {text[:40]!r}") from None
    if not (MIN_SIZE[0] <= w <= MAX_SIZE[0] and MIN_SIZE[1] <= h <= MAX_SIZE[1]):
        raise SystemExit(f"corrkit-app: error: --size {w}x{h} is outside {MIN_SIZE[0]}x{MIN_SIZE[1]} to "
                         f"{MAX_SIZE[0]}x{MAX_SIZE[1]} pixels; give e.g. --size 1600x700")
    return w, h


def _check_files(args) -> str | None:
    """The first problem with a file given on the command line, as one line naming it, or None.

    Checked before Qt starts: each file must exist and be a regular file within the size limits of
    :mod:`corrkit.inputs` (a FIFO or a device would block or never end). Content errors come later,
    from the readers, in the same one-line form.
    """
    from corrkit.errors import CorrkitError
    from corrkit.inputs import check_input_file

    files = [(args.source, "source mesh", "mesh"), (args.target, "target mesh", "mesh"), (args.map, "map file", "file")]
    files += [(p, "ground-truth file", "file") for p in args.gt or []]
    files += [(p, "landmark file", "file") for p in args.landmarks or []]
    for path, what, kind in files:
        if path is None:
            continue
        try:
            check_input_file(path, what, CorrkitError, kind)
        except CorrkitError as exc:
            return str(exc)
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``corrkit-app``; returns the exit status."""
    args = build_parser().parse_args(argv)
    if (args.source is None) != (args.target is None):
        print("corrkit-app: error: give both SOURCE and TARGET, or neither", file=sys.stderr)
        return 2
    if args.sample and args.source:
        print("corrkit-app: error: --sample replaces SOURCE and TARGET; give one or the other", file=sys.stderr)
        return 2
    if args.screenshot and not (args.source or args.sample):
        print("corrkit-app: error: --screenshot needs SOURCE TARGET or --sample", file=sys.stderr)
        return 2
    if args.set and not args.run:
        print("corrkit-app: error: --set needs --run", file=sys.stderr)
        return 2
    if args.suggest and not (args.screenshot and (args.run or args.map)):
        print("corrkit-app: error: --suggest needs --screenshot and a map (--run or --map)", file=sys.stderr)
        return 2
    size = _parse_size(args.size)
    problem = _check_files(args)
    if problem:
        print(f"corrkit-app: error: {problem}", file=sys.stderr)
        return 2
    from corrkit.allocator import tune_allocator

    tune_allocator()

    headless = bool(args.screenshot)
    if headless and sys.platform.startswith("linux"):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    if (
        not headless
        and sys.platform.startswith("linux")
        and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.environ.get("QT_QPA_PLATFORM"))
    ):
        print(
            "corrkit-app: error: no display found (DISPLAY is not set). Run it on a desktop, "
            "under xvfb-run, or use --screenshot OUT.png to render without a display.",
            file=sys.stderr,
        )
        return 2

    source, target, gt, landmarks = args.source, args.target, args.gt, args.landmarks
    if args.sample:
        from corrkit.errors import CorrkitError

        from .files import sample_pair

        try:
            s, t, g, lm = sample_pair()
        except CorrkitError as exc:
            print(f"corrkit-app: error: {exc}", file=sys.stderr)
            return 1
        source, target = str(s), str(t)
        if gt is None and g is not None:
            gt = [str(g)]
        if landmarks is None and lm is not None:
            landmarks = [str(lm)]

    # Heavy imports from here on. Order matters for the TBB shared by open3d and pymeshlab
    # (see ../shared/notes/open3d-in-qt.md): Qt first, then the core (pymeshlab) and open3d.
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication(sys.argv[:1])
    app.setApplicationName("corrkit")
    from .build import build_app

    if headless:
        return _screenshot(app, args, source, target, gt, landmarks, size)

    eigen = 100 if args.eigen is None else max(0, args.eigen)
    try:
        win = build_app(interactive=True, eigen_k=eigen, autosave=not args.no_autosave)
    except RuntimeError as exc:  # no OpenGL context for Open3D
        print(f"corrkit-app: error: {exc}", file=sys.stderr)
        return 1
    _install_excepthook(win, args.debug)
    win.show()
    if source:
        if args.run:
            def start_run():
                win.loaded.disconnect(start_run)
                try:
                    _configure_run(win, args.run, args.set)
                except Exception as exc:  # noqa: BLE001 - shown, the window stays
                    win.show_error(str(exc))
                    return
                win.workbench.run()

            win.loaded.connect(start_run)
        win.open_pair(source, target, map=args.map, gt=gt, landmarks=landmarks, **_cleaning(args))
    return app.exec()


def _configure_run(win, refiner: str, sets: list[str]) -> None:
    """Select ``refiner`` (plugin name or variant key) in the pipeline panel and apply ``--set`` items."""
    from corrkit.errors import PluginError

    panel = win.workbench.panel
    if not panel.refiner_chooser.select(refiner):
        known = ", ".join(c.key for c in panel.refiner_chooser.choices)
        raise PluginError(f"no refiner called '{refiner}' (available: {known})")
    from corrkit.cli import route_parameters

    init_values, ref_values = route_parameters(sets, panel.init_chooser.current().spec,
                                               panel.refiner_chooser.current().spec)
    for chooser, values in ((panel.init_chooser, init_values), (panel.refiner_chooser, ref_values)):
        if values:
            c = chooser.current()
            chooser.form().set_values({**c.overrides, **c.form.changed_values(), **values}, reset=True)


def _install_excepthook(win, debug: bool) -> None:
    import traceback

    def hook(exc_type, exc, tb):
        text = "".join(traceback.format_exception(exc_type, exc, tb))
        print(text, file=sys.stderr)
        try:
            win.show_error(f"Unexpected error: {exc_type.__name__}: {exc}", text if debug else "")
        except Exception:  # noqa: BLE001
            pass

    sys.excepthook = hook


def _screenshot(app, args, source, target, gt, landmarks, size) -> int:
    from PySide6.QtWidgets import QToolBar

    from .build import build_app

    eigen = 0 if args.eigen is None else max(0, args.eigen)
    try:
        win = build_app(interactive=False, eigen_k=eigen, autosave=False)
    except RuntimeError as exc:  # no OpenGL context for Open3D
        print(f"corrkit-app: error: {exc}", file=sys.stderr)
        return 1
    # Only the views and the legend: the picture gets the whole window.
    win.menuBar().hide()
    win.statusBar().hide()
    win.landmark_dock.hide()
    win.workbench.dock.hide()
    for tb in win.findChildren(QToolBar):
        tb.hide()
    win.resize(*size)
    win.show()
    win.open_pair(source, target, map=args.map, gt=gt, landmarks=landmarks, **_cleaning(args))
    deadline = time.monotonic() + 600
    while (win.loading or win.busy) and time.monotonic() < deadline:
        app.processEvents()
        time.sleep(0.01)
    app.processEvents()
    errors = [text for level, text in win.messages if level == "error"]
    if errors or not win.model.has_pair:
        if not errors:
            print("corrkit-app: error: loading timed out", file=sys.stderr)
        win.close()
        return 1
    if args.run:
        wb = win.workbench
        try:
            _configure_run(win, args.run, args.set)
        except Exception as exc:  # noqa: BLE001 - a user error: one line
            print(f"corrkit-app: error: {exc}", file=sys.stderr)
            win.close()
            return 2
        if wb.run() is None:
            win.close()
            return 1
        while not wb.idle and time.monotonic() < deadline:
            app.processEvents()
            time.sleep(0.01)
        for _ in range(5):
            app.processEvents()
        if [text for level, text in win.messages if level == "error"] or wb.controller.last is None:
            print("corrkit-app: error: the run did not finish", file=sys.stderr)
            win.close()
            return 1
        if win.model.gt is not None:
            wb.plot.tabs.setCurrentIndex(0)
        print(f"corrkit-app: {win.status_label.text()}")
    if not _show_colors_and_suggestion(app, win, args, deadline):
        win.close()
        return 1
    ok = win.save_screenshot(args.screenshot)
    win.close()
    if ok:
        print(f"corrkit-app: wrote {args.screenshot}")
        return 0
    return 1


def _show_colors_and_suggestion(app, win, args, deadline: float) -> bool:
    """``--colors`` and ``--suggest`` of a screenshot: wait until both are shown; False after an error."""

    def wait(condition) -> bool:
        while not condition() and time.monotonic() < deadline:
            app.processEvents()
            time.sleep(0.01)
        return condition()

    if args.colors:
        win.set_color_mode(args.colors)
        if win.colouring.mode != args.colors:
            return False
        wait(lambda: not win.busy)
    if args.suggest:
        win.correction_ui.suggest_landmark()
        if not wait(lambda: win.interaction.suggested is not None):
            print("corrkit-app: error: no suggestion came", file=sys.stderr)
            return False
        print(f"corrkit-app: {win.status_label.text()}")
    for _ in range(5):
        app.processEvents()
    return not [text for level, text in win.messages if level == "error"]


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
