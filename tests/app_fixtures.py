"""Fixtures for the desktop-app tests (``tests/test_app_*.py``).

- Qt runs on the offscreen platform; Open3D renders through EGL (or GLX under xvfb-run).
- :func:`o3d_pool` documents and warms the session-wide Visualizer pool: views take renderers from
  :mod:`corrkit_app.renderer`'s pool and give them back on close, and none is ever destroyed,
  because under EGL destroying one Visualizer blanks every other.
- :func:`dialogs` replaces the ``QMessageBox`` statics so that no test blocks on a dialog.
- Nothing here imports Qt or Open3D at import time, so core-only test runs stay light.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

ARTIFACTS = Path(__file__).parent / "artifacts"


@dataclass
class MeshPair:
    """A small torus and a permuted, stretched copy, with the exact ground truth."""

    source: Path
    target: Path
    gt: Path
    vts: tuple[Path, Path]
    perm: np.ndarray  # target vertex j is source vertex perm[j] (file order)
    folder: Path


def _write_off(path: Path, V: np.ndarray, F: np.ndarray) -> None:
    lines = ["OFF", f"{len(V)} {len(F)} 0"]
    lines += [f"{x!r} {y!r} {z!r}" for x, y, z in np.asarray(V, dtype=float).tolist()]
    lines += [f"3 {a} {b} {c}" for a, b, c in np.asarray(F).tolist()]
    path.write_text("\n".join(lines) + "\n")


def torus(n_major: int = 40, n_minor: int = 20, R: float = 1.0, r: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    """A regular torus grid: vertices ``(n_major * n_minor, 3)`` and consistently oriented faces."""
    u = np.linspace(0, 2 * np.pi, n_major, endpoint=False)
    v = np.linspace(0, 2 * np.pi, n_minor, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    V = np.stack([(R + r * np.cos(vv)) * np.cos(uu), (R + r * np.cos(vv)) * np.sin(uu), r * np.sin(vv)], axis=-1)
    V = V.reshape(-1, 3)
    idx = np.arange(n_major * n_minor).reshape(n_major, n_minor)
    a = idx
    b = np.roll(idx, -1, axis=0)
    c = np.roll(idx, -1, axis=1)
    d = np.roll(b, -1, axis=1)
    F = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return V, F


@pytest.fixture(scope="session")
def mesh_pair(tmp_path_factory) -> MeshPair:
    """Source torus, target = the same torus with vertices permuted and stretched along x."""
    folder = tmp_path_factory.mktemp("meshes")
    V, F = torus()
    rng = np.random.default_rng(7)
    perm = rng.permutation(len(V))
    inv = np.argsort(perm)
    Vt = V[perm] * np.array([1.25, 1.0, 1.0])
    Ft = inv[F]
    src, tgt = folder / "torus_src.off", folder / "torus_tgt.off"
    _write_off(src, V, F)
    _write_off(tgt, Vt, Ft)
    gt = folder / "torus_gt.txt"
    np.savetxt(gt, perm, fmt="%d", header="index-base: 0", comments="# ")
    # .vts: every 3rd target vertex, 1-based; line k of both files is the same point.
    tv = np.arange(0, len(V), 3)
    vs, vt = folder / "torus_src.vts", folder / "torus_tgt.vts"
    np.savetxt(vs, perm[tv] + 1, fmt="%d")
    np.savetxt(vt, tv + 1, fmt="%d")
    return MeshPair(src, tgt, gt, (vs, vt), perm, folder)


@pytest.fixture(scope="session")
def o3d_pool():
    """The process-wide pool of offscreen Visualizers (two warmed up, never destroyed)."""
    from corrkit_app import renderer

    warm = [renderer.acquire(), renderer.acquire()]
    for r in warm:
        renderer.release(r)
    yield renderer
    # Deliberately no teardown: destroying a Visualizer under EGL blanks the others.


@pytest.fixture
def app_env(tmp_path, monkeypatch):
    """Autosave and eigenbasis cache in the test's own folder."""
    monkeypatch.setenv("CORRKIT_AUTOSAVE_DIR", str(tmp_path / "autosave"))
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path


@pytest.fixture
def app_model(mesh_pair, app_env):
    """A Qt-free ``AppModel`` (no eigenbasis precompute, no automatic re-match) and its call queue."""
    from corrkit_app.app_model import AppModel
    from corrkit_app.dispatch import CallQueue

    q = CallQueue()
    app = AppModel(q, eigen_k=0, auto_rematch=False)
    yield app, q
    app.shutdown()


#: The eigenpairs a Run of the sample pair asks for (fmap + ifm or zoomout, any k_max up to 100).
SAMPLE_EIGENPAIRS = 100


@pytest.fixture(scope="session")
def sample_eigen_files(tmp_path_factory) -> Path:
    """The disk-cache folder holding the sample pair's :data:`SAMPLE_EIGENPAIRS` eigenpairs, solved once."""
    from corrkit.samples import sample_pair
    from corrkit.shape import Shape

    folder = tmp_path_factory.mktemp("sample_eigen")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CORRKIT_CACHE_DIR", str(folder))
        mp.delenv("CORRKIT_NO_CACHE", raising=False)
        files = sample_pair()
        for name in ("source", "target"):
            Shape.load(files[name]).eigenbasis(SAMPLE_EIGENPAIRS)
    return folder / "eigen"


@pytest.fixture
def warm_sample_cache(app_env, sample_eigen_files) -> None:
    """This test's cache holds the sample pair's eigenbases, as after a first Run: the app reads them
    instead of solving them in a child process (a Python start and 1.8 CPU s a test). A cache hit gives
    the solver's numbers bit for bit (the same k, the same layout), so for tests about the window nothing
    else changes. Not for tests of the precomputation itself, which need a cold cache."""
    import shutil

    shutil.copytree(sample_eigen_files, app_env / "cache" / "eigen", dirs_exist_ok=True)


@dataclass
class DialogRecorder:
    """Records QMessageBox calls; ``answers`` are returned by ``question`` in order (then ``default``)."""

    calls: list[tuple[str, str]] = field(default_factory=list)
    answers: list = field(default_factory=list)
    default: object = None

    def kinds(self) -> list[str]:
        """The kinds of dialogs shown, in order."""
        return [k for k, _ in self.calls]


@pytest.fixture
def dialogs(monkeypatch, qapp) -> DialogRecorder:
    """Patch QMessageBox so that tests never block; record what would have been shown."""
    from PySide6.QtWidgets import QMessageBox

    rec = DialogRecorder(default=QMessageBox.StandardButton.Discard)

    def make(kind):
        def fake(parent, title, text, *args, **kwargs):
            rec.calls.append((kind, text))
            if kind == "question":
                return rec.answers.pop(0) if rec.answers else rec.default
            return QMessageBox.StandardButton.Ok

        return staticmethod(fake)

    for kind in ("critical", "warning", "information", "question"):
        monkeypatch.setattr(QMessageBox, kind, make(kind))
    return rec


@pytest.fixture
def make_window(qtbot, app_env, dialogs, o3d_pool):
    """Factory of shown main windows (interactive, no eigen precomputation); closed at teardown.

    Re-matching after landmark edits is off unless a test asks for it (``auto_rematch=True``):
    the other tests edit landmarks to test other things, and a background re-match would change
    the map under them.
    """
    from PySide6.QtWidgets import QMessageBox

    from corrkit_app.build import build_app

    made = []

    def make(**kwargs):
        kwargs.setdefault("eigen_k", 0)
        kwargs.setdefault("auto_rematch", False)
        w = build_app(interactive=True, **kwargs)
        w.resize(1300, 700)
        w.show()
        qtbot.waitExposed(w)
        made.append(w)
        return w

    yield make
    dialogs.answers.clear()
    dialogs.default = QMessageBox.StandardButton.Discard
    for w in made:
        if w.isVisible():
            w.close()
        w.deleteLater()
    qtbot.wait(10)  # deleteLater runs in the event loop
    from corrkit_app import gc_pin

    gc_pin.uninstall()  # this test's garbage collected here, on the GUI thread; the next window pins again


@pytest.fixture
def window(make_window):
    """One shown main window."""
    return make_window()


def open_and_wait(qtbot, window, *args, timeout: int = 60000, **kwargs) -> None:
    """Start loading a pair and wait until it is applied (or failed)."""
    window.open_pair(*args, **kwargs)
    qtbot.waitUntil(lambda: not window.loading, timeout=timeout)
    qtbot.wait(20)


def open_sample_for_ifm(qtbot, window, k_max: int = 40) -> dict:
    """Open the bundled sample pair with its ground truth and landmarks, and choose a short IFM run
    (``k_max``: the tests are about the window, not the map). Returns the sample's files."""
    from corrkit.samples import sample_pair

    files = sample_pair()
    open_and_wait(qtbot, window, files["source"], files["target"], gt=[files["gt"]], landmarks=[files["landmarks"]])
    panel = window.workbench.panel
    assert panel.refiner_chooser.select("ifm")
    chosen = panel.refiner_chooser.current()
    chosen.form.set_values({**chosen.overrides, "k_max": k_max})
    return files


def screen_colours(img, window, side: int, vertices) -> np.ndarray:
    """RGB in [0, 1] of ``img`` (a grab of the window's central widget) where each vertex of view
    ``side`` (0 source, 1 target) is drawn."""
    view, central = window.views[side], window.centralWidget()
    out = []
    for v in vertices:
        c = img.pixelColor(view.mapTo(central, view.vertex_widget_pos(int(v)).toPoint()))
        out.append((c.redF(), c.greenF(), c.blueF()))
    return np.array(out)


def front_vertex(view) -> int:
    """A vertex near the image centre that ray casting picks at and around its projection."""
    cand = view.visible_vertices()
    px, _ = view.camera.project(view.vertices[cand])
    centre = np.array([view.camera.width / 2, view.camera.height / 2])
    order = np.argsort(np.linalg.norm(px - centre, axis=1))
    offsets = [(0, 0), (-2, 0), (2, 0), (0, -2), (0, 2)]
    for k in order[:400]:
        if all(view.pick_pixel(px[k, 0] + dx, px[k, 1] + dy) == cand[k] for dx, dy in offsets):
            return int(cand[k])
    raise AssertionError("no pickable vertex found")


def click_vertex(qtbot, view, v: int) -> None:
    """Left-click where vertex ``v`` appears in ``view``."""
    from PySide6.QtCore import Qt

    pos = view.vertex_widget_pos(v)
    qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=pos.toPoint())


def click_on_vertex(qtbot, view, v: int) -> int:
    """Left-click on a widget pixel where ``view`` picks vertex ``v`` (or, if none near its projection
    does, the vertex nearest to it); returns the vertex the pixel picks. For vertices on a mesh border,
    where the rounded projection may fall just outside the surface."""
    from PySide6.QtCore import QPoint, QPointF, Qt

    pos = view.vertex_widget_pos(v)
    best, best_d = None, np.inf
    for dx in range(-3, 4):
        for dy in range(-3, 4):
            p = QPoint(round(pos.x()) + dx, round(pos.y()) + dy)
            img = view.widget_to_image(QPointF(p))
            hit = None if img is None else view.pick_pixel(*img)
            if hit is None:
                continue
            d = np.linalg.norm(view.vertices[hit] - view.vertices[v]) + 1e-9 * (abs(dx) + abs(dy))
            if d < best_d:
                best, best_d = (p, hit), d
    assert best is not None, "no pixel near the vertex picks the surface"
    qtbot.mouseClick(view, Qt.MouseButton.LeftButton, pos=best[0])
    return int(best[1])


@pytest.fixture(autouse=True)
def _garbage_collection_given_back():
    """After every test: automatic garbage collection is on again if a window pinned it to the GUI
    thread (a test that builds its own window may leave it pinned; later tests run no event loop)."""
    yield
    pinned = sys.modules.get("corrkit_app.gc_pin")
    if pinned is not None and pinned.installed():
        pinned.uninstall()


@pytest.fixture(scope="session")
def clean_clouds(tmp_path_factory):
    """A torus vertex cloud and a permuted, stretched copy, as ``.xyz`` files: clean clouds (the noise
    gate gives them the PCA of 6), so ``cloud_normals=choose`` runs two matches on them."""
    from corrkit.orientation import CLEAN_NEIGHBOURS, gate_neighbours

    folder = tmp_path_factory.mktemp("clean_clouds")
    V, _ = torus(40, 20)
    W = V[np.random.default_rng(3).permutation(len(V))] * np.array([1.25, 1.0, 1.0])
    assert gate_neighbours(V) == CLEAN_NEIGHBOURS and gate_neighbours(W) == CLEAN_NEIGHBOURS
    for name, P in (("src.xyz", V), ("tgt.xyz", W)):
        np.savetxt(folder / name, P)
    return folder / "src.xyz", folder / "tgt.xyz"
