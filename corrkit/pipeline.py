"""The matching pipeline: initial map and refinement through the plugin registry, with timings."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .maps import InitialMap, RefineState


def eigenpairs_needed(init_spec, init_values: Mapping[str, Any] | None, refine_spec=None,
                      refine_values: Mapping[str, Any] | None = None) -> int:
    """Eigenpairs of each shape a run of these two plugins asks for, from their declarations.

    The largest of :meth:`corrkit.registry.PluginSpec.eigenpairs` of the initialiser (with its
    descriptor) and the refiner (``refine_spec`` None: no refiner), so that one eigensolve,
    timed and off any UI thread, serves the whole run. A refiner that works on the source's
    eigenvalues beyond this (IFM's ``topological_noise``, which searches ``k_limit_M`` of them)
    computes those itself.
    """
    count = init_spec.eigenpairs(init_values) if init_spec is not None else 0
    if refine_spec is not None:
        count = max(count, refine_spec.eigenpairs(refine_values))
    return count


def initial_map(
    source, target, landmarks: np.ndarray | None = None, name: str = "fmap", params: Mapping[str, Any] | None = None
) -> InitialMap:
    """Run the initialiser plugin ``name``; ``landmarks`` are ``(l, 2)`` cleaned indices."""
    from .registry import registry

    spec = registry().get("initialiser", name)
    fn = spec.load()
    init = fn(source, target, landmarks, **spec.resolve(params))
    init.info.setdefault("landmarks", landmarks)
    init.info.setdefault("initialiser", name)
    return init


def refine(
    source, target, init: InitialMap, name: str = "zoomout", params: Mapping[str, Any] | None = None
) -> Iterator[RefineState]:
    """The step iterator of refiner plugin ``name``."""
    from .registry import registry

    spec = registry().get("refiner", name)
    fn = spec.load()
    return with_search_info(fn(source, target, init, **spec.resolve(params)), init)


def with_search_info(states: Iterator[RefineState], init: InitialMap) -> Iterator[RefineState]:
    """The refiner's states, each carrying the initialiser's hypothesis search in ``info["search"]``.

    Returns ``states`` itself when the initial map has no search record.
    """
    search = init.info.get("search")
    if search is None:
        return states

    def tagged() -> Iterator[RefineState]:
        try:
            for state in states:
                state.info.setdefault("search", search)
                yield state
        finally:
            close = getattr(states, "close", None)
            if close is not None:
                close()

    return tagged()


@dataclass
class MatchResult:
    """Everything a ``corrkit match`` run produces."""

    source: Any
    target: Any
    landmarks: np.ndarray | None
    init: InitialMap
    states: list[RefineState]
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def final(self) -> RefineState:
        """The last refiner state."""
        return self.states[-1]

    @property
    def p2p(self) -> np.ndarray:
        """Dense pointwise map over the (cleaned) target vertices."""
        return self.final.p2p


def run_match(
    source,
    target,
    landmarks: np.ndarray | None = None,
    init: str = "fmap",
    init_params: Mapping[str, Any] | None = None,
    refiner: str = "zoomout",
    refine_params: Mapping[str, Any] | None = None,
    on_step: Callable[[RefineState], None] | None = None,
    keep_states: bool = False,
    threads: int | None = None,
) -> MatchResult:
    """Laplacian, eigenbasis, initial map and refinement, timing each stage.

    ``on_step`` sees every refiner state as it is produced. Only the final state is kept unless
    ``keep_states``. ``threads`` caps every thread pool of every stage (None: the eigensolver and
    large products use all cores, small products one thread).
    """
    from .threads import thread_budget

    with thread_budget(threads):
        return _run_match(source, target, landmarks, init, init_params, refiner, refine_params, on_step,
                          keep_states)


def _run_match(source, target, landmarks, init, init_params, refiner, refine_params, on_step,
               keep_states) -> MatchResult:
    """:func:`run_match` inside its thread budget."""
    from .registry import registry
    from .threads import blas_threads

    timings: dict[str, float] = {}
    t = time.perf_counter()
    for shape in (source, target):
        shape.laplacian  # noqa: B018 - cached property, computed here to time it
    timings["laplacian"] = time.perf_counter() - t

    reg = registry()
    ispec, rspec = reg.get("initialiser", init), reg.get("refiner", refiner)
    ivals, rvals = ispec.resolve(init_params), rspec.resolve(refine_params)
    k_needed = eigenpairs_needed(ispec, ivals, rspec, rvals)
    t = time.perf_counter()
    with blas_threads(None):
        for shape in (source, target):
            if k_needed:
                shape.eigenbasis(k_needed)
    timings["eigenbasis"] = time.perf_counter() - t

    # Small products run single-threaded (oversubscribed BLAS threads slow them by up to 25x);
    # large ones raise their own limit within the budget (threads_for_product).
    with blas_threads(1):
        t = time.perf_counter()
        first = ispec.load()(source, target, landmarks, **ivals)
        first.info.setdefault("landmarks", landmarks)
        timings["initial_map"] = time.perf_counter() - t

        t = time.perf_counter()
        states: list[RefineState] = []
        for state in with_search_info(rspec.load()(source, target, first, **rvals), first):
            if on_step is not None:
                on_step(state)
            if keep_states or not states:
                states.append(state)
            else:
                states[-1] = state
        states[-1].p2p  # noqa: B018 - force the dense map inside the timed stage
        timings["refinement"] = time.perf_counter() - t
    return MatchResult(source, target, landmarks, first, states, timings)
