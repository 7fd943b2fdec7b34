"""The app's Run with the core's ``cloud_normals`` setting (:mod:`corrkit.cloud_normals`), on its worker thread.

A run on a clean point-cloud pair (the noise gate gives some cloud the PCA of 6) first matches, step
by step as any run, the shapes with the gate's normals (:class:`CloudPlan`'s ``source``/``target``:
own Laplacian and eigenbasis, solved on the run's thread). With ``choose`` (the default), after its
final state it matches the pair's own shapes (the PCA of 12) in one go (:func:`second_match`) and
shows that map instead when its :func:`corrkit.map_scores.probe_confidence` is higher, which is
what ``corrkit match`` keeps. A Cancel during the second match keeps the first's result (its final
state is already shown) and drops the second. Meshes, clouds with normals from their file and
noisy clouds run once, exactly as before.

The re-match after a landmark edit (:class:`~.correction.Correction`) matches the shapes of the map the
last Run showed on the pair under the same setting (:func:`rematch_shapes`: one match per click, on
the normals that Run kept), and before any Run those of the setting's first match (the gate's for
``choose`` and ``gate``, the model's own for ``pca12``). One plan per pair and setting is kept
(:func:`plan_for`), so the Run and the re-match share the gate shapes and their eigenbases.
"""

from __future__ import annotations

import warnings
import weakref
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from corrkit.cloud_normals import (
    check_cloud_normals,
    choice_confidences,
    keeps_second,
    normals_name,
    normals_plan,
    pair_normals_name,
)


@dataclass
class CloudPlan:
    """The shapes a run matches: ``source``/``target`` step by step, then ``second`` (the PCA of 12's) once
    when the choice needs it (None: one match). ``shown``: the shapes of the last map a Run showed from
    this plan (the normals ``choose`` kept), None before."""

    source: Any
    target: Any
    second: tuple[Any, Any] | None = None
    shown: tuple[Any, Any] | None = None


#: model source -> {(id(target), setting): (weakref to the target, plan)}: one plan per pair and setting.
_PLANS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def plan_for(source: Any, target: Any, setting: str | None = None) -> CloudPlan:
    """The :class:`CloudPlan` for the model's shapes under ``setting`` (None: the default, ``choose``),
    made once per pair and setting (the same gate shapes, with their eigenbases, every time)."""
    setting = check_cloud_normals(setting)
    plans = _PLANS.setdefault(source, {})
    found = plans.get((id(target), setting))
    if found is not None and found[0]() is target:
        return found[1]
    (gs, gt), second = normals_plan(source, target, setting)
    plan = CloudPlan(gs, gt, second)
    plans[(id(target), setting)] = (weakref.ref(target), plan)
    return plan


def remember_shown(source: Any, target: Any, setting: str | None, shapes: tuple[Any, Any]) -> None:
    """A Run under ``setting`` showed a map matched on ``shapes`` (GUI thread): the re-match uses them."""
    plan_for(source, target, setting).shown = shapes


def rematch_shapes(source: Any, target: Any, setting: str | None = None) -> tuple[Any, Any]:
    """The shapes a re-match after a landmark edit matches on the model's pair under ``setting``: those of
    the map the last Run showed (the normals ``choose`` kept), else those of the setting's first match."""
    plan = plan_for(source, target, setting)
    return plan.shown or (plan.source, plan.target)


def run_plan(init: Any, source: Any, target: Any, k: int, cancelled: Callable[[], bool],
             note: Callable[[str], None], setting: str | None = None) -> CloudPlan:
    """The plan a run's cached initial map ``init`` was made with, else (``init`` None) the pair's plan
    under ``setting`` with the ``k`` eigenpairs of every shape ready: the model's from the child process,
    the gate shapes' here."""
    if init is not None:
        return init.info.get("cloud_plan") or CloudPlan(source, target)
    from .spectral_worker import ensure_eigenbases

    ensure_eigenbases((source, target), k, cancelled, on_wait=lambda: note("waiting for the eigenbasis precomputation"))
    plan = plan_for(source, target, setting)
    prepare(plan, k, cancelled, note)
    return plan


def prepare(plan: CloudPlan, k: int, cancelled: Callable[[], bool], note: Callable[[str], None]) -> None:
    """``k`` eigenpairs of the plan's gate shapes (the model's own come from the child process before)."""
    from corrkit.errors import CancelledError
    from corrkit.threads import blas_threads

    for shape in (plan.source, plan.target):
        if k and shape.eigenpairs_in_memory < k:
            note(f"eigenbasis of {shape.name} with the noise gate's normals ({normals_name(shape)})")
            with blas_threads(None):
                shape.eigenbasis(k)
        if cancelled():
            raise CancelledError()


def second_match(plan: CloudPlan, first: Any, landmarks: Any, settings: Any,
                 cancelled: Callable[[], bool]) -> tuple[Any, Any, str]:
    """After the first match's final state ``first``: the PCA of 12's match, and ``(state, shapes, note)``
    where ``state`` is its final state when its confidence is higher (else None) and ``note`` says which
    normals were kept. Raises :class:`~corrkit.errors.CancelledError` when cancelled."""
    from corrkit.cancel import cancellable
    from corrkit.errors import CancelledError
    from corrkit.map_scores import probe_confidence
    from corrkit.pipeline import initial_map, refine

    S, T = plan.second
    c_gate = probe_confidence(plan.source, plan.target, first.p2p)
    with cancellable(cancelled):
        init = initial_map(S, T, landmarks, settings.initialiser, settings.init_params)
    last = None
    for state in refine(S, T, init, settings.refiner, settings.refine_params):
        if cancelled():
            raise CancelledError()
        last = state
        if state.final:
            break
    c_wide = probe_confidence(S, T, last.p2p)
    wide = keeps_second(c_gate, c_wide)
    kept = pair_normals_name(*((S, T) if wide else (plan.source, plan.target)))
    text = f"cloud normals: {kept} kept ({choice_confidences(c_gate, c_wide)})"
    return (last if wide else None), (S, T), text


def with_choice(plan: CloudPlan, state: Any, landmarks: Any, settings: Any, cancelled: Callable[[], bool],
                note: Callable[[str], None]) -> Iterator[tuple[Any, Any, Any]]:
    """``(state, source, target)`` of a refiner state to show: ``state`` itself, and after a final one with a
    planned second match (run only once the caller has shown the first), the PCA of 12's final state when
    kept. The run's warnings (its banner) get the line saying which normals were kept."""
    yield state, plan.source, plan.target
    if state.final and plan.second is not None:
        note("second match with the PCA of 12's normals (cloud normals: choose)")
        wide, (S, T), text = second_match(plan, state, landmarks, settings, cancelled)
        warnings.warn(text, stacklevel=1)
        if wide is not None:
            yield wide, S, T
