"""The window's file commands: open, load, save and drop, each behind a dialog or a drop.

:class:`FileCommands` asks for files through :class:`~.dialogs.Dialogs`, reads them through the
:class:`~.loading.Loader` and writes landmark files. Every public method is guarded: a user error
becomes a dialog and the session stays as it was.
"""

from __future__ import annotations

from pathlib import Path

from corrkit.errors import CorrkitError, LandmarkError, MapError

from .dialogs import MESH_FILTER, guarded
from .files import SHAPE_EXTENSIONS, classify_drop, looks_one_based, map_looks_one_based, write_landmark_file
from .interaction import SOURCE, TARGET


class FileCommands:
    """File > … and drag-and-drop for one :class:`~.main_window.MainWindow`."""

    def __init__(self, window):
        self.window = window
        self.model = window.model
        self.loader = window.loader
        self.dialogs = window.dialogs
        self._drop_mesh: Path | None = None

    def show_error(self, text: str, details: str = "") -> None:
        """Report an error through the window."""
        self.window.show_error(text, details)

    def _status(self, text: str) -> None:
        self.window.status(text)

    def _require_pair(self) -> None:
        if not self.model.has_pair:
            raise CorrkitError("no shapes are loaded", fix="Open a pair first (File > Open pair).")

    def start_dir(self) -> str:
        """Where file dialogs start: the folder of the loaded source mesh."""
        return self.loader.start_dir()

    # --- opening ------------------------------------------------------------------------------------
    @guarded
    def ask_open_pair(self) -> None:
        """File > Open pair: choose the source, then the target."""
        s = self.dialogs.open_file("Open source mesh or point cloud", self.start_dir(), MESH_FILTER)
        if not s:
            return
        t = self.dialogs.open_file("Open target mesh or point cloud", str(Path(s).parent), MESH_FILTER)
        if t:
            self.window.open_pair(s, t)

    @guarded
    def open_sample(self) -> None:
        """Open the bundled sample pair (with its ground truth and landmarks)."""
        from .files import sample_pair

        s, t, gt, lm = sample_pair()
        self.window.open_pair(s, t, gt=[gt] if gt else None, landmarks=[lm] if lm else None)

    @guarded
    def ask_load_map(self) -> None:
        """File > Load map."""
        self._require_pair()
        p = self.dialogs.open_file("Load map", self.start_dir(), "Maps (*.txt *.map *.npy *.p2p);;All files (*)")
        if p:
            self.load_map(p)

    @guarded
    def load_map(self, path) -> None:
        """Read a pointwise map (file vertex order) and show it; one refused as 0-based that reads as
        1-based (:func:`.files.map_looks_one_based`) is offered to be read so, as a landmark file is."""
        try:
            self.loader.load_map(path)
        except MapError as exc:
            m = self.model
            if not map_looks_one_based(path, m.source, m.target) or not self.dialogs.yes_no(
                    f"{Path(path).name} does not fit these meshes as a 0-based map ({exc.problem}), but it looks "
                    f"1-based: no index is 0 and the largest is the source's vertex count ({m.source.n_file_vertices})."
                    " Read it as 1-based?", default_yes=True):
                raise
            self.loader.load_map(path, one_based=True)

    @guarded
    def ask_load_gt(self) -> None:
        """File > Load ground truth (one map file or two .vts files)."""
        self._require_pair()
        paths = self.dialogs.open_files(
            "Load ground truth: a map file, or the source and target .vts files",
            self.start_dir(),
            "Ground truth (*.vts *.txt *.map *.npy);;All files (*)",
        )
        if paths:
            self.load_ground_truth(paths)

    @guarded
    def load_ground_truth(self, paths) -> None:
        """Read ground truth (one map file, or the source and target ``.vts`` files)."""
        self.loader.load_ground_truth(paths)

    @guarded
    def ask_load_landmarks(self) -> None:
        """File > Load landmarks (a pair .txt, or two .pp files)."""
        self._require_pair()
        paths = self.dialogs.open_files(
            "Load landmarks: one pair file, or the two MeshLab .pp files",
            self.start_dir(),
            "Landmarks (*.txt *.pp);;All files (*)",
        )
        if paths:
            self.load_landmarks(paths)

    @guarded
    def load_landmarks(self, paths) -> None:
        """Replace the landmarks by those in a pair file or two ``.pp`` files (undoable).

        A pair file refused as 0-based that reads as 1-based (:func:`.files.looks_one_based`) is
        offered to be read so: the app has no ``--landmarks-one-based`` switch.
        """
        try:
            self.loader.load_landmarks(paths)
        except LandmarkError as exc:
            m = self.model
            if len(paths) != 1 or not looks_one_based(paths[0], m.source, m.target):
                raise
            n_s, n_t = m.source.n_file_vertices, m.target.n_file_vertices
            if not self.dialogs.yes_no(
                    f"{Path(paths[0]).name} does not fit these meshes as a 0-based file ({exc.problem}), but it "
                    f"looks 1-based: no index is 0 and the largest reaches the vertex count ({n_s} source, {n_t} "
                    "target vertices). Read it as 1-based?", default_yes=True):
                raise
            self.loader.load_landmarks(paths, one_based=True)

    # --- saving -------------------------------------------------------------------------------------
    @guarded
    def save_landmarks_default(self) -> bool:
        """File > Save: to the last landmark file, else ask."""
        if self.model.landmark_path is not None and self.model.landmark_path.suffix.lower() != ".pp":
            return bool(self.save_landmarks(self.model.landmark_path))
        return bool(self.ask_save_landmarks())

    @guarded
    def ask_save_landmarks(self) -> bool:
        """File > Save landmarks as (pair .txt)."""
        self._require_pair()
        m = self.model
        default = m.landmark_path or (Path(self.start_dir() or ".") / f"{m.source.name}--{m.target.name}_landmarks.txt")
        p = self.dialogs.save_file("Save landmarks", str(default), "Landmark pairs (*.txt)")
        return bool(p) and bool(self.save_landmarks(p))

    @guarded
    def save_landmarks(self, path) -> bool:
        """Write the landmarks as a pair text file: 0-based file indices, except into the 1-based file
        they were read from, which stays 1-based (a tool that reads it so would otherwise be one off)."""
        self._require_pair()
        m = self.model
        pairs, names = m.landmark_arrays()
        one_based = m.landmark_one_based and m.landmark_path is not None and _same_file(Path(path), m.landmark_path)
        try:
            write_landmark_file(path, pairs, names, one_based=one_based)
        except OSError as exc:
            raise LandmarkError(f"cannot write the landmark file ({exc.strerror})", path=path) from None
        m.mark_saved(Path(path), one_based=one_based)
        self.window.write_autosave()
        base = " (1-based, as the file was)" if one_based else ""
        self._status(f"{len(pairs)} landmarks saved to {path}{base}.")
        return True

    @guarded
    def ask_save_landmarks_pp(self) -> bool:
        """File > Export landmarks as two MeshLab .pp files (asks for both names)."""
        self._require_pair()
        m = self.model
        paths = []
        for shape, label in ((m.source, "source"), (m.target, "target")):
            default = (shape.path.parent if shape.path else Path(".")) / f"{shape.name}_picked_points.pp"
            p = self.dialogs.save_file(f"Save the {label}'s PickPoints file", str(default), "MeshLab PickPoints (*.pp)")
            if not p:
                return False
            paths.append(p)
        return bool(self.save_landmarks_pp(*paths))

    @guarded
    def save_landmarks_pp(self, source_pp, target_pp) -> bool:
        """Write the landmarks as two MeshLab ``.pp`` files, paired by name."""
        from corrkit.pickpoints import write_pp_pair

        self._require_pair()
        m = self.model
        pairs, names = m.landmark_arrays()
        try:
            write_pp_pair(source_pp, target_pp, pairs, names, m.source, m.target)
        except OSError as exc:
            raise LandmarkError(f"cannot write the PickPoints file ({exc.strerror})", path=source_pp) from None
        m.mark_saved(None)
        self.window.write_autosave()
        self._status(f"{len(pairs)} landmarks saved to {Path(source_pp).name} and {Path(target_pp).name}.")
        return True

    @guarded
    def ask_screenshot(self) -> None:
        """File > Save screenshot."""
        p = self.dialogs.save_file("Save screenshot", str(Path(self.start_dir() or ".") / "corrkit.png"), "PNG (*.png)")
        if p:
            self.window.save_screenshot(p)

    # --- drops --------------------------------------------------------------------------------------
    @guarded
    def handle_dropped(self, paths: list[Path], side: int | None = None) -> None:
        """Open whatever was dropped: two meshes (source first), one mesh onto a view, a map, landmarks, .vts."""
        kinds = classify_drop([Path(p) for p in paths])
        if kinds["other"]:
            raise CorrkitError(
                f"cannot open {kinds['other'][0].name}: unknown file type",
                fix=f"Drop meshes or point clouds ({', '.join(SHAPE_EXTENSIONS)}), maps, landmark files (.txt, .pp) "
                    "or .vts files.",
            )
        meshes = kinds["meshes"]
        if len(meshes) > 2:
            raise CorrkitError("drop at most two meshes (source and target)")
        if len(meshes) == 2:
            self.window.open_pair(meshes[0], meshes[1], map=(kinds["maps"] or [None])[0],
                                  landmarks=kinds["landmarks"] or None, gt=kinds["vts"] or None)
            return
        if len(meshes) == 1:
            if self.model.has_pair and side is not None:
                s, t = self.model.source.path, self.model.target.path
                self.window.open_pair(meshes[0] if side == SOURCE else s, meshes[0] if side == TARGET else t)
            elif self._drop_mesh is not None:
                first, self._drop_mesh = self._drop_mesh, None
                self.window.open_pair(first, meshes[0])
            else:
                self._drop_mesh = meshes[0]
                self._status(f"Source {meshes[0].name} noted; now drop the target mesh.")
            return
        if kinds["maps"]:
            self.load_map(kinds["maps"][0])
        if kinds["vts"]:
            self.load_ground_truth(kinds["vts"])
        if kinds["landmarks"]:
            self.load_landmarks(kinds["landmarks"])


def _same_file(a: Path, b: Path) -> bool:
    """True if ``a`` and ``b`` name one file (either may not exist yet)."""
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return a == b
