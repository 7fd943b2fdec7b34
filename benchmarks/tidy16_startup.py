"""What ``corrkit --help``, ``corrkit-app --help``, ``corrkit plugins`` and the app's start import, and
how long the first Open3D import takes, all in one fresh process (tidy16).

    PYTHONPATH=. python benchmarks/tidy16_startup.py

The CLI steps, then the app's start in its own order (app/main.py: arguments, then Qt, then the core
and Open3D): each step's seconds and the heavy packages in ``sys.modules`` after it. Run it once per
process: every import is cached after the first.
"""

from __future__ import annotations

import contextlib
import io
import sys
import time

HEAVY = ("open3d", "PySide6", "scipy", "numpy", "pymeshlab", "dask", "distributed", "matplotlib", "potpourri3d",
         "igl", "sklearn", "torch")


def heavy_loaded() -> list[str]:
    """The heavy top-level packages imported so far."""
    return sorted({name.split(".")[0] for name in sys.modules} & set(HEAVY))


def step(label: str, fn) -> None:
    t = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):
        fn()
    print(f"{label:<42} {time.perf_counter() - t:7.3f} s   heavy after: {', '.join(heavy_loaded()) or '-'}")


def cli_help() -> None:
    from corrkit.cli import main

    main(["--help"])


def app_help() -> None:
    from corrkit_app.main import build_parser

    build_parser().parse_args(["--help"])


def cli_plugins() -> None:
    from corrkit.cli import main

    main(["plugins"])


def qt() -> None:
    from PySide6.QtWidgets import QApplication  # noqa: F401


def app_build_module() -> None:
    from corrkit_app.build import build_app  # noqa: F401


def open3d() -> None:
    import open3d as o3d  # noqa: F401


if __name__ == "__main__":
    step("corrkit --help", cli_help)
    step("corrkit-app --help", app_help)
    step("corrkit plugins (every declaration)", cli_plugins)
    step("app start: PySide6.QtWidgets", qt)
    step("app start: corrkit_app.build (the window)", app_build_module)
    step("first import open3d", open3d)
