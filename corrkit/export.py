"""Exports of a matching result: the one implementation behind the app's Export
menu, ``corrkit match --export/--session`` and ``corrkit export``.

Conventions (as everywhere in corrkit, see :mod:`corrkit.maps`): M = source, N = target, and the
pointwise map ``p2p[j]`` is the source vertex matched to target vertex j (cleaned indices in
memory). **Every index written to a file refers to the mesh files' own vertex order** (translated
with ``Shape.clean_to_file`` / ``file_to_clean``), and every text file states its direction and its
index base (0 or 1) in a ``#`` header.

What is written (``prefix`` = ``<source>--<target>``):

- ``prefix_target_to_source.txt/.npy``: one line per target file vertex, its source vertex;
  ``prefix_source_to_target.txt/.npy``: one line per source file vertex, a target vertex mapped to
  it (the nearest preimage where none maps to it exactly, see :func:`inverse_p2p`);
- ``prefix_fmap.npy/.txt``: ``C`` (k_N x k_M), source coefficients to target coefficients;
- ``prefix_source.ply``/``prefix_target.ply`` (through pymeshlab): both meshes with vertex
  colours, the source coloured by position and the target by the colour of its matched source
  vertex; vertex j of each PLY is vertex j of its original file, so the maps index the PLYs too;
- ``prefix_landmarks.txt`` (0-based pairs) and ``prefix_source.pp``/``prefix_target.pp`` (MeshLab);
- ``prefix_metrics.csv`` (one row per refinement step of every run) and ``prefix_<metric>.png``;
- ``prefix_session.json``: see :func:`write_session`.

Exporter plugins (``plugins/exporters.py``) call the ``export_*`` functions with the signature
``fn(result, path, **params) -> list[Path]``, ``result`` a :class:`MatchBundle`, ``path`` a folder.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import CorrkitError
from .metrics import (  # noqa: F401  (re-exported: the metrics CSV and plots are exports too)
    METRIC_FIELDS,
    METRIC_TITLES,
    GeodesicErrorEvaluator,
    plots_available,
    read_metrics_csv,
    runs_of,
    step_metrics,
    write_metric_plots,
    write_metrics_csv,
)
from .session import (  # noqa: F401  (re-exported: sessions are one of the exports)
    SessionData,
    SessionError,
    bundle_from_session,
    read_session,
    session_dict,
    write_session,
)

if TYPE_CHECKING:
    from .pipeline import MatchResult
    from .shape import Shape


class ExportError(CorrkitError):
    """An export cannot be written."""


# ---------------------------------------------------------------------------------------------
# The result handed to exporters
# ---------------------------------------------------------------------------------------------


@dataclass
class MatchBundle:
    """Everything the exporters and session files need about one matching result.

    ``p2p`` is over the target's *cleaned* vertices (``p2p[j]`` = cleaned source vertex); the
    exporters translate it to file order. ``landmarks`` are ``(l, 2)`` 0-based **file** indices
    ``[source, target]``. ``metrics`` holds one dict per refinement step (keys of
    :data:`METRIC_FIELDS`), for every run so far. ``source_colors`` (``(m, 3)`` in [0, 1], cleaned
    vertices) defaults to :func:`position_colors`.
    """

    source: Any
    target: Any
    p2p: np.ndarray | None = None
    C: np.ndarray | None = None
    landmarks: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    landmark_names: list[str] = field(default_factory=list)
    initialiser: str = "fmap"
    init_params: dict[str, Any] = field(default_factory=dict)
    refiner: str = ""
    refine_params: dict[str, Any] = field(default_factory=dict)
    metrics: list[dict[str, Any]] = field(default_factory=list)
    source_colors: np.ndarray | None = None
    #: The ground-truth files: one map file, or the source's and the target's ``.vts`` (() without);
    #: a path or None is taken too.
    ground_truth: tuple[Path, ...] = ()
    keep_largest_component: bool = False
    #: The ``min_component`` the meshes were loaded with (None: the default); the session records it
    #: so that re-opening it drops the same pieces and the map keeps its meaning.
    min_component: float | None = None
    #: The ``cloud_normals`` setting the map was made with (:mod:`corrkit.cloud_normals`; None: not
    #: recorded). A session of a pair with a point cloud records it, so that re-opening it re-matches
    #: the way the map was made.
    cloud_normals: str | None = None

    def __post_init__(self):
        self.landmarks = np.asarray(self.landmarks, dtype=np.int64).reshape(-1, 2)
        self.ground_truth = ground_truth_paths(self.ground_truth)
        if self.p2p is not None:
            self.p2p = np.asarray(self.p2p, dtype=np.int64)
            if len(self.p2p) != self.target.n_vertices:
                raise ExportError(f"the map has {len(self.p2p)} entries for {self.target.n_vertices} target vertices")

    @property
    def prefix(self) -> str:
        """Default file-name prefix: ``<source name>--<target name>``."""
        return f"{self.source.name}--{self.target.name}"

    def unique_landmark_names(self) -> list[str]:
        """One distinct name per landmark: the given names, with empty or repeated ones numbered."""
        names = [str(n).strip() for n in self.landmark_names][: len(self.landmarks)]
        names += [""] * (len(self.landmarks) - len(names))
        used: set[str] = set()
        out = []
        for k, n in enumerate(names):
            if not n or n in used:
                n = f"{k + 1}"
                while n in used:
                    n += "'"
            used.add(n)
            out.append(n)
        return out

    def require_map(self) -> np.ndarray:
        """The map, or an :class:`ExportError` saying there is none yet."""
        if self.p2p is None:
            raise ExportError("there is no map to export yet", fix="Run the matching first.")
        return self.p2p

    def p2p_file(self) -> np.ndarray:
        """Target -> source map over the target *file's* vertices, source *file* indices (0-based)."""
        from .mapio import p2p_to_file_order

        return p2p_to_file_order(self.require_map(), self.source, self.target)

    def reverse_p2p_file(self) -> np.ndarray:
        """Source -> target map over the source file's vertices, target file indices (0-based)."""
        inv = inverse_p2p(self.require_map(), self.source.vertices)[self.source.file_to_clean]
        out = np.where(inv >= 0, self.target.clean_to_file[np.maximum(inv, 0)], -1)
        removed = getattr(self.source, "removed", None)
        if removed is not None and len(removed) == len(out):
            out[removed] = -1
        return out

    def colors(self) -> np.ndarray:
        """Source vertex colours ``(m, 3)`` (cleaned vertices)."""
        if self.source_colors is None:
            self.source_colors = position_colors(self.source.vertices)
        return np.asarray(self.source_colors, dtype=np.float64)


#: Colour of target vertices without a counterpart (``-1`` in the map) in exports and the app.
UNMATCHED_GREY = (0.55, 0.55, 0.55)


def grey_where(colors: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """``colors`` ``(n, 3)`` with :data:`UNMATCHED_GREY` where the bool ``mask`` ``(n,)`` is True (vertices
    with no counterpart); returned as given without a mask or where it is all False."""
    if mask is None or not np.any(mask):
        return colors
    out = np.array(colors, dtype=np.float64, copy=True)
    out[np.asarray(mask, dtype=bool)] = UNMATCHED_GREY
    return out


def grey_unmatched(colors: np.ndarray, p2p: np.ndarray | None) -> np.ndarray:
    """Target ``colors`` ``(n, 3)`` with :data:`UNMATCHED_GREY` where ``p2p`` is ``-1`` (a partial
    map's target vertices with no counterpart); returned as given without a map or without ``-1``."""
    if p2p is None:
        return colors
    p2p = np.asarray(p2p)
    if len(p2p) != len(colors):
        return colors
    return grey_where(colors, p2p < 0)


def pull_back_colors(source_colors: np.ndarray, p2p: np.ndarray) -> np.ndarray:
    """Target colours ``(n, 3)``: each target vertex ``j`` takes the colour of its source vertex
    ``p2p[j]``, and :data:`UNMATCHED_GREY` where ``p2p[j]`` is ``-1``."""
    p2p = np.asarray(p2p, dtype=np.int64)
    return grey_unmatched(np.asarray(source_colors)[np.maximum(p2p, 0)], p2p)


def inverse_p2p(p2p: np.ndarray, source_vertices: np.ndarray) -> np.ndarray:
    """A source -> target map ``(m,)`` from a target -> source map ``p2p (n,)``.

    Source vertex ``i`` gets the smallest target vertex mapped to it; a source vertex nothing maps
    to gets the preimage of the hit source vertex nearest to it (Euclidean), so the result is
    defined everywhere and is the exact inverse of a bijection. Target vertices marked ``-1``
    (no counterpart) are ignored; if none is matched, every entry is ``-1``.
    """
    from scipy.spatial import cKDTree

    p2p = np.asarray(p2p, dtype=np.int64)
    V = np.asarray(source_vertices, dtype=np.float64)
    inv = np.full(len(V), -1, dtype=np.int64)
    rev = np.arange(len(p2p))[::-1]
    rev = rev[p2p[rev] >= 0]
    inv[p2p[rev]] = rev  # later writes win: the smallest target index is kept
    missing = np.flatnonzero(inv < 0)
    if len(missing) and len(missing) < len(V):
        hit = np.flatnonzero(inv >= 0)
        _, k = cKDTree(V[hit]).query(V[missing])
        inv[missing] = inv[hit[k]]
    return inv


def position_colors(vertices: np.ndarray) -> np.ndarray:
    """Smooth per-vertex colours ``(n, 3)`` in [0.12, 0.95] from the principal-axis coordinates.

    The three principal coordinates (1st-99th percentile scaled to [0, 1]) drive red, green and
    blue, so nearby points have similar colours and a correct map shows the same colours on both
    shapes.
    """
    V = np.asarray(vertices, dtype=np.float64)
    c = V - V.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    coords = c @ vt.T
    lo, hi = np.percentile(coords, [1, 99], axis=0)
    return 0.12 + 0.83 * np.clip((coords - lo) / np.maximum(hi - lo, 1e-12), 0, 1)


# ---------------------------------------------------------------------------------------------
# Exporters
# ---------------------------------------------------------------------------------------------


def _folder(path: str | os.PathLike) -> Path:
    from .atomicio import make_folder

    return make_folder(path, "export folder")


def _name(result: MatchBundle, prefix: str | None) -> str:
    return prefix or result.prefix


def export_maps(result: MatchBundle, path: str | os.PathLike, one_based: bool = False,
                prefix: str | None = None) -> list[Path]:
    """Both pointwise maps as text (header: direction and index base) and ``.npy`` (0-based)."""
    from .mapio import write_p2p

    folder, name = _folder(path), _name(result, prefix)
    s, t = result.source.name, result.target.name
    fwd, rev = result.p2p_file(), result.reverse_p2p_file()
    out = []
    for stem, arr, src_name, tgt_name in ((f"{name}_target_to_source", fwd, s, t),
                                          (f"{name}_source_to_target", rev, t, s)):
        # write_p2p's header reads "line j gives the <target_name> vertex j's matched vertex of <source_name>".
        out.append(write_p2p(folder / f"{stem}.txt", arr, one_based=one_based, source_name=src_name,
                             target_name=tgt_name))
        out.append(write_p2p(folder / f"{stem}.npy", arr))
    return out


def export_fmap(result: MatchBundle, path: str | os.PathLike, prefix: str | None = None) -> list[Path]:
    """The functional map ``C`` as ``.npy`` and as text with a header."""
    from .mapio import write_fmap

    if result.C is None:
        raise ExportError("there is no functional map to export yet", fix="Run the matching first.")
    folder, name = _folder(path), _name(result, prefix)
    C = np.asarray(result.C, dtype=np.float64)
    return [write_fmap(folder / f"{name}_fmap.npy", C), write_fmap(folder / f"{name}_fmap.txt", C)]


def _file_positions(shape) -> np.ndarray:
    """Vertex positions in the file's own order (re-read when the file is there, else stand-ins)."""
    if shape.path is not None and Path(shape.path).exists():
        try:
            import pymeshlab

            ms = pymeshlab.MeshSet()
            ms.load_new_mesh(str(shape.path))
            V = np.asarray(ms.current_mesh().vertex_matrix(), dtype=np.float64)
            if len(V) == shape.n_file_vertices:
                return V
        except Exception:  # noqa: BLE001 - fall back to the cleaned positions
            pass
    return shape.vertices[shape.file_to_clean]


def write_colored_ply(path: str | os.PathLike, shape: Shape, colors_clean: np.ndarray) -> Path:
    """Write ``shape`` as a binary PLY with vertex colours, in the file's vertex order (pymeshlab).

    ``colors_clean`` is ``(n, 3)`` in [0, 1] over the cleaned vertices; file vertex j gets the
    colour of its cleaned stand-in. Faces are the cleaned faces, renumbered to file indices.
    """
    import pymeshlab

    path = Path(path)
    V = _file_positions(shape)
    F = shape.clean_to_file[shape.faces].astype(np.int32)
    rgb = np.clip(np.asarray(colors_clean, dtype=np.float64)[shape.file_to_clean], 0, 1)
    rgba = np.hstack([rgb, np.ones((len(rgb), 1))])
    from .atomicio import atomic_path

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F, v_color_matrix=rgba), shape.name)
    with atomic_path(path) as tmp:  # pymeshlab writes in place: a temporary name, then the rename
        try:
            ms.save_current_mesh(str(tmp), binary=True, save_vertex_color=True, save_vertex_normal=False,
                                 save_face_color=False, save_wedge_texcoord=False, save_wedge_normal=False)
        except Exception as exc:  # noqa: BLE001 - pymeshlab raises its own error type
            raise ExportError(f"cannot write the PLY file ({exc})", path=path,
                              fix="Check the folder is writable and the disk is not full.") from None
    return path


def export_ply(result: MatchBundle, path: str | os.PathLike, prefix: str | None = None) -> list[Path]:
    """Both meshes as PLY with the correspondence colours (target colour = its match's colour)."""
    folder, name = _folder(path), _name(result, prefix)
    cols = result.colors()
    p2p = result.require_map()
    return [write_colored_ply(folder / f"{name}_source.ply", result.source, cols),
            write_colored_ply(folder / f"{name}_target.ply", result.target, pull_back_colors(cols, p2p))]


def export_landmarks(result: MatchBundle, path: str | os.PathLike, prefix: str | None = None) -> list[Path]:
    """Landmarks as a pair file (0-based file indices, names as comments) and two MeshLab ``.pp`` files."""
    from .landmarks import write_landmarks
    from .pickpoints import write_pp_pair

    folder, name = _folder(path), _name(result, prefix)
    names = result.unique_landmark_names()
    txt = write_landmarks(folder / f"{name}_landmarks.txt", result.landmarks, names)
    sp, tp = write_pp_pair(folder / f"{name}_source.pp", folder / f"{name}_target.pp", result.landmarks, names,
                           result.source, result.target)
    return [txt, sp, tp]


def export_metrics(result: MatchBundle, path: str | os.PathLike, x: str = "k", prefix: str | None = None,
                   plots: bool = True) -> list[Path]:
    """The per-step metrics of every run as CSV, and (``plots``) one PNG per metric.

    Without matplotlib the plots are skipped with a warning (the CSV holds the same numbers), so
    ``corrkit match --export`` works on a core install; :func:`write_metric_plots` itself raises.
    """
    if not result.metrics:
        raise ExportError("there are no per-step metrics to export", fix="Run the refinement first.")
    folder, name = _folder(path), _name(result, prefix)
    out = [write_metrics_csv(folder / f"{name}_metrics.csv", result.metrics)]
    if plots and not plots_available():
        warnings.warn("metric plots skipped: matplotlib is not installed (pip install matplotlib); "
                      "the metrics CSV has the same numbers", stacklevel=2)
    elif plots:
        out += write_metric_plots(folder, result.metrics, name, x=x)
    return out


def export_session(result: MatchBundle, path: str | os.PathLike, prefix: str | None = None) -> list[Path]:
    """The session file ``prefix_session.json`` in folder ``path`` (see :func:`write_session`)."""
    folder, name = _folder(path), _name(result, prefix)
    return [write_session(folder / f"{name}_session.json", result)]


def _has_data(name: str, result: MatchBundle) -> bool:
    """False for a built-in export whose data the result lacks (no C, landmarks or metrics)."""
    return {"fmap": result.C is not None, "landmarks": len(result.landmarks) > 0,
            "metrics": bool(result.metrics)}.get(name, True)


def run_exporters(result: MatchBundle, path: str | os.PathLike, names: Sequence[str] | None = None,
                  params: Mapping[str, Mapping[str, Any]] | None = None) -> list[Path]:
    """Run exporter plugins from the registry into folder ``path``; returns the files written.

    ``names`` None runs every registered exporter, skipping those whose data the result lacks (a
    run without landmarks writes no landmark files); named exporters always run (and fail clearly
    without their data). ``params`` maps an exporter name to its parameters (checked against its
    declaration), e.g. ``{"maps": {"one_based": True}}``.
    """
    from .registry import registry

    result.require_map()
    reg = registry()
    params = dict(params or {})
    if names is None:
        specs = [s for s in reg.of_kind("exporter") if _has_data(s.name, result)]
    else:
        specs = [reg.get("exporter", n) for n in names]
    out: list[Path] = []
    for spec in specs:
        values = {k: v for k, v in params.get(spec.name, {}).items()}
        out += list(spec.load()(result, path, **spec.resolve(values)))
    return out


def export_all(result: MatchBundle, path: str | os.PathLike, one_based: bool = False, x: str = "k",
               prefix: str | None = None) -> list[Path]:
    """Every registered export into folder ``path`` (parts without data skipped); see :func:`run_exporters`."""
    common = {"prefix": prefix} if prefix else {}
    from .registry import registry

    params = {s.name: dict(common) for s in registry().of_kind("exporter") if any(p.name == "prefix" for p in s.params)}
    params.setdefault("maps", {})["one_based"] = one_based
    params.setdefault("metrics", {})["x"] = x
    return run_exporters(result, path, params=params)





def ground_truth_paths(value: str | os.PathLike | Sequence[str | os.PathLike] | None) -> tuple[Path, ...]:
    """Ground-truth files as a tuple of paths: None is none, one path is a map file, two are ``.vts`` files."""
    if value is None:
        return ()
    if isinstance(value, (str, os.PathLike)):
        return (Path(value),)
    return tuple(Path(p) for p in value)


def bundle_from_match(result: MatchResult, landmarks_file: np.ndarray | None = None, landmark_names: Sequence[str] = (),
                      init: str = "fmap", init_params: Mapping[str, Any] | None = None, refiner: str = "",
                      refine_params: Mapping[str, Any] | None = None, metrics: Sequence[Mapping] = (),
                      ground_truth: str | os.PathLike | Sequence[str | os.PathLike] | None = None,
                      keep_largest_component: bool = False, min_component: float | None = None,
                      cloud_normals: str | None = None) -> MatchBundle:
    """A :class:`MatchBundle` from a :class:`corrkit.pipeline.MatchResult` (parameters resolved)."""
    from .registry import registry

    reg = registry()
    ivals = reg.get("initialiser", init).resolve(init_params)
    rvals = reg.get("refiner", refiner).resolve(refine_params) if refiner else dict(refine_params or {})
    lms = np.zeros((0, 2), np.int64) if landmarks_file is None else np.asarray(landmarks_file, np.int64)
    return MatchBundle(result.source, result.target, result.p2p, result.final.C, lms, list(landmark_names), init,
                       ivals, refiner, rvals, [dict(m) for m in metrics],
                       ground_truth=ground_truth_paths(ground_truth),
                       keep_largest_component=keep_largest_component, min_component=min_component,
                       cloud_normals=cloud_normals)
