"""Manifest of the built-in exporters (implementation: :mod:`corrkit.export`).

An exporter is called as ``fn(result, path, **params) -> list[Path]`` with ``result`` a
:class:`corrkit.export.MatchBundle` and ``path`` a folder. Every exported index is in the mesh
files' own vertex order and every text file states its direction and index base in a header.
"""

from corrkit.registry import Param, PluginSpec

_PREFIX = Param("prefix", "str", None, "file-name prefix (none: '<source>--<target>')", optional=True)

MANIFEST = [
    PluginSpec(
        kind="exporter", name="maps", label="Point-to-point maps (both directions)",
        description="Target -> source and source -> target maps as text (header: direction, index base) "
                    "and .npy (0-based); the reverse map uses the nearest preimage where the map is not onto.",
        target="corrkit.export:export_maps",
        params=(Param("one_based", "bool", False, "write 1-based indices in the text files (.npy stays 0-based)"),
                _PREFIX),
    ),
    PluginSpec(
        kind="exporter", name="fmap", label="Functional map C",
        description="C (k_N x k_M, source coefficients to target coefficients) as .npy and text.",
        target="corrkit.export:export_fmap", params=(_PREFIX,),
    ),
    PluginSpec(
        kind="exporter", name="ply", label="Coloured meshes (PLY)",
        description="Both meshes as binary PLY through pymeshlab, in the files' vertex order, the source "
                    "coloured by position and the target by the colour of its matched source vertex.",
        target="corrkit.export:export_ply", params=(_PREFIX,),
    ),
    PluginSpec(
        kind="exporter", name="landmarks", label="Landmarks (.txt, .pp)",
        description="Landmark pairs as a 0-based text file and as two MeshLab PickPoints files.",
        target="corrkit.export:export_landmarks", params=(_PREFIX,),
    ),
    PluginSpec(
        kind="exporter", name="metrics", label="Per-step metrics (CSV, PNG)",
        description="One CSV row per refinement step of every run (k, time, energy, coverage, Dirichlet "
                    "smoothness, mean geodesic error with ground truth) and one PNG plot per metric.",
        target="corrkit.export:export_metrics",
        params=(Param("x", "choice", "k", "x-axis of the plots: basis size k or iteration", choices=("k", "step")),
                Param("plots", "bool", True, "also write the PNG plots (needs matplotlib)"), _PREFIX),
    ),
    PluginSpec(
        kind="exporter", name="session", label="Session (JSON)",
        description="Mesh paths with SHA-256 hashes, landmarks, plugin names and parameters, the final map, C, "
                    "the metrics and the corrkit version; opening it restores everything.",
        target="corrkit.export:export_session", params=(_PREFIX,),
    ),
]
