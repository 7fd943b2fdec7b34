"""Which estimated normals a point cloud is matched with: the setting ``cloud_normals``.

A point cloud without normals in its file gets PCA normals (:func:`corrkit.orientation.estimate_normals`),
and they shape its Laplacian. Two neighbourhoods compete (docs/studies/cloud16.md, FAUST_r training):

- the **noise gate** (:func:`corrkit.orientation.gate_neighbours`): the PCA of 6 on a clean cloud (a
  vertex cloud: about its one ring, so limbs that touch stay apart), of 12 on a noisy one. Alone it
  flipped two of 26 training pairs;
- the **PCA of 12** on every cloud (corrkit's normals before round 16).

``choose`` (the default) matches the pair with both and keeps the map whose result has the higher
:func:`corrkit.map_scores.probe_confidence` (a tie keeps the gate's). On training: contact pairs
55.0 -> 48.4, control 16.0 -> 15.1; on the 45 test pairs 22.2 -> 17.6. It costs a second match
only where the gate gives some cloud of the pair the PCA of 6; meshes, clouds with normals from
their file and noisy clouds (the gate gives 12) are matched once, exactly as with ``pca12``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .pipeline import MatchResult
    from .shape import Shape

#: The values of the setting, with what each does (the CLI's and the app's help text).
CLOUD_NORMALS: dict[str, str] = {
    "choose": "match with the noise gate's normals and with the PCA of 12, keep the map of higher confidence "
              "(a second match only on clean clouds, where the gate gives the PCA of 6)",
    "gate": "the noise gate's normals only (PCA of 6 on a clean cloud, of 12 on a noisy one)",
    "pca12": "the PCA of 12 neighbours on every cloud (before round 16)",
}
DEFAULT_CLOUD_NORMALS = "choose"
#: One line for ``--help`` and the app's tooltip.
CLOUD_NORMALS_HELP = ("estimated normals of point clouds without normals in their file: "
                      + "; ".join(f"{k}: {v}" for k, v in CLOUD_NORMALS.items())
                      + f" (default {DEFAULT_CLOUD_NORMALS}; meshes and file normals are never changed)")


def cloud_normals_param():
    """The setting as a declared parameter (:class:`corrkit.plugin_spec.Param`, a ``choice``): the app's
    pipeline panel builds its control from it as from a plugin's parameters."""
    from .plugin_spec import Param

    return Param("cloud_normals", "choice", DEFAULT_CLOUD_NORMALS, CLOUD_NORMALS_HELP, choices=tuple(CLOUD_NORMALS))


Match = Callable[["Shape", "Shape", Callable[[Any], None] | None], "MatchResult"]


def check_cloud_normals(value: str | None) -> str:
    """``value`` if it names a setting (None: the default), else a :class:`~corrkit.errors.ParameterError`."""
    if value is None:
        return DEFAULT_CLOUD_NORMALS
    if value not in CLOUD_NORMALS:
        from .errors import ParameterError

        raise ParameterError(f"unknown cloud normals setting {value!r}: choose one of {', '.join(CLOUD_NORMALS)}")
    return value


def gate_shape(shape: Shape) -> Shape:
    """``shape`` with the noise gate's normals: itself when they are its own (a mesh, normals from the
    file, or the gate gives it the neighbourhood it has), else :meth:`~corrkit.shape.Shape.with_normal_neighbours`."""
    if not shape.normals_estimated:
        return shape
    from .orientation import gate_neighbours

    k = gate_neighbours(shape.vertices)
    return shape if k == shape.normal_neighbours else shape.with_normal_neighbours(k)


def normals_name(shape: Shape) -> str:
    """How ``shape``'s normals were made, for the result line."""
    if not shape.is_point_cloud:
        return "mesh"
    return f"PCA of {shape.normal_neighbours}" if shape.normals_estimated else "from the file"


def pair_normals_name(source: Shape, target: Shape) -> str:
    """How the pair's normals were made: one name when both agree, else the source's and the target's."""
    a, b = normals_name(source), normals_name(target)
    return a if a == b else f"source {a}, target {b}"


def normals_plan(source: Shape, target: Shape, setting: str | None
                 ) -> tuple[tuple[Shape, Shape], tuple[Shape, Shape] | None]:
    """``(first, second)``: the shapes to match under ``setting``, and the pair's own shapes (the PCA of
    12's) to match after them when ``choose`` has two maps to compare, else None (one match)."""
    setting = check_cloud_normals(setting)
    if setting == "pca12":
        return (source, target), None
    gs, gt = gate_shape(source), gate_shape(target)
    if setting == "gate" or (gs is source and gt is target):
        return (gs, gt), None
    return (gs, gt), (source, target)


def keeps_second(gate_confidence: float, wide_confidence: float) -> bool:
    """True if ``choose`` keeps the PCA of 12's map: its confidence is higher (a tie keeps the gate's)."""
    return wide_confidence > gate_confidence


def choice_confidences(gate_confidence: float, wide_confidence: float) -> str:
    """Both confidences of a ``choose``, as the result line and the app's banner say them."""
    return f"choose: confidence {gate_confidence:.3f} with the gate's normals, {wide_confidence:.3f} with the PCA of 12"


def match_with_cloud_normals(source: Shape, target: Shape, setting: str | None, match: Match,
                             on_step: Callable[[Any], None] | None = None) -> MatchResult:
    """``match(source, target, on_step)`` with the clouds' normals of ``setting`` (:data:`CLOUD_NORMALS`).

    ``choose`` with two matches runs the gate's first, then the PCA of 12's, each on its own shapes (a
    mesh or a cloud whose normals do not change is the same object in both, so its eigenbasis and
    descriptors are computed once); ``on_step`` then sees the kept match's states, after both ran.
    The result's ``cloud_normals`` says which normals it used, and for a choice both confidences;
    its timings are the sums of both matches' plus ``normals_choice`` (the two confidences).
    """
    setting = check_cloud_normals(setting)
    (gs, gt), second = normals_plan(source, target, setting)
    if second is not None:
        return _choose(source, target, gs, gt, match, on_step)
    result = match(gs, gt, on_step)
    if result.source.is_point_cloud or result.target.is_point_cloud:
        result.cloud_normals = f"{pair_normals_name(result.source, result.target)} ({setting})"
    return result


def _choose(source: Shape, target: Shape, gate_source: Shape, gate_target: Shape, match: Match,
            on_step: Callable[[Any], None] | None) -> MatchResult:
    """Both matches, the map of higher :func:`~corrkit.map_scores.probe_confidence` kept (a tie: the gate's).

    Each match starts with a named :func:`corrkit.cancel.checkpoint` (``corrkit match`` prints it as a
    stage line: its progress bar sees the kept match's steps only after both ran)."""
    from .cancel import checkpoint
    from .map_scores import probe_confidence

    runs = []
    for n, (S, T) in enumerate(((gate_source, gate_target), (source, target))):
        which = "the noise gate's normals" if n == 0 else "the PCA of 12"
        names = pair_normals_name(S, T)
        detail = "" if names == which.removeprefix("the ") else f" ({names})"  # not 'the PCA of 12 (PCA of 12)'
        checkpoint(f"cloud normals choose: match {n + 1} of 2, with {which}{detail}"
                   + ("; the steps of the map kept are shown after both" if n == 0 else ""))
        states: list[Any] = []
        result = match(S, T, states.append)
        t = time.perf_counter()
        confidence = probe_confidence(S, T, result.p2p)
        runs.append((result, states, confidence, time.perf_counter() - t))
    (gate, gate_states, c_gate, t_gate), (wide, wide_states, c_wide, t_wide) = runs
    kept, states = (wide, wide_states) if keeps_second(c_gate, c_wide) else (gate, gate_states)
    if on_step is not None:
        for state in states:
            on_step(state)
    timings = {k: gate.timings.get(k, 0.0) + wide.timings.get(k, 0.0) for k in {**gate.timings, **wide.timings}}
    kept.timings = {**timings, "normals_choice": t_gate + t_wide}
    kept.cloud_normals = f"{pair_normals_name(kept.source, kept.target)} ({choice_confidences(c_gate, c_wide)})"
    return kept
