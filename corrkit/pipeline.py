"""The matching pipeline: initial map and refinement through the plugin registry, with timings.

Every map these functions return has passed the degenerate-map guard: an initial functional map
that is non-finite, zero or of rank 1, and a final map that is non-finite or has collapsed onto a few source
vertices (:func:`corrkit.maps.check_not_collapsed`), raise
:class:`~corrkit.errors.DegenerateMapError` (the CLI exits 2) instead of being returned.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .maps import InitialMap, RefineState, check_functional_map, check_not_collapsed
from .registry import fit_to_shapes

if TYPE_CHECKING:
    from .plugin_spec import PluginSpec
    from .shape import Shape

_INIT_FIX = ("Check how the initial map is made: the fmap initialiser's weights (init.w_desc, init.w_lap, "
             "init.w_comm, init.w_orient) must be finite and init.w_desc above 0 (descriptor preservation is "
             "the only term that keeps C away from 0); "
             "check its descriptors and landmarks too.")
_MAP_FIX = ("The initial map carried too little information or the refinement diverged: add a few "
            "landmarks, check the initialiser's weights and descriptors, or try another refiner or its defaults.")


def check_initial_map(init: InitialMap, name: str | None = None) -> None:
    """Raise :class:`~corrkit.errors.DegenerateMapError` if the initial ``C`` is non-finite, zero or of rank 1.

    ``name`` is the initialiser's (None: a map the caller made).
    """
    what = f"the initial functional map ({name})" if name else "the given initial functional map"
    check_functional_map(init.C, what, _INIT_FIX, min_rank=2)


def check_final_state(state: RefineState, n_source: int, refiner: str = "the refiner") -> None:
    """Raise :class:`~corrkit.errors.DegenerateMapError` if a refiner's result is unusable.

    Its ``C`` must be finite and non-zero and its dense pointwise map must not have collapsed
    (:func:`corrkit.maps.check_not_collapsed`; computing the dense map if it is lazy).
    """
    check_functional_map(state.C, f"the functional map of {refiner}", _MAP_FIX)
    check_not_collapsed(state.p2p, n_source, f"the map of {refiner}", _MAP_FIX)


def guard_states(states: Iterable[RefineState], n_source: int, refiner: str = "the refiner") -> Iterator[RefineState]:
    """``states`` unchanged, except that a final state is checked (:func:`check_final_state`) before it passes."""
    for state in states:
        if state.final:
            check_final_state(state, n_source, refiner)
        yield state


def eigenpairs_needed(init_spec: PluginSpec, init_values: Mapping[str, Any] | None,
                      refine_spec: PluginSpec | None = None, refine_values: Mapping[str, Any] | None = None) -> int:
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
    source: Shape, target: Shape, landmarks: np.ndarray | None = None, name: str = "fmap",
    params: Mapping[str, Any] | None = None,
) -> InitialMap:
    """Run the initialiser plugin ``name``; ``landmarks`` are ``(l, 2)`` cleaned indices.

    Raises :class:`~corrkit.errors.DegenerateMapError` if its ``C`` is non-finite, zero or of rank 1.
    """
    from .registry import registry

    spec = registry().get("initialiser", name)
    fn = spec.load()
    values = fit_to_shapes(spec, spec.resolve(params), {"vertices": min(source.n_vertices, target.n_vertices)})
    init = fn(source, target, landmarks, **values)
    check_initial_map(init, name)
    init.info.setdefault("landmarks", landmarks)
    init.info.setdefault("initialiser", name)
    return init


def refine(
    source: Shape, target: Shape, init: InitialMap, name: str = "zoomout", params: Mapping[str, Any] | None = None
) -> Iterator[RefineState]:
    """The step iterator of refiner plugin ``name``, guarded against degenerate maps.

    Raises :class:`~corrkit.errors.DegenerateMapError` at once if ``init.C`` is non-finite, zero or of rank 1,
    and, instead of yielding it, if the final state's map is unusable (:func:`check_final_state`).
    """
    from .registry import registry

    spec = registry().get("refiner", name)
    fn = spec.load()
    check_initial_map(init, init.info.get("initialiser"))
    sizes = {"vertices": min(source.n_vertices, target.n_vertices), "init_k": int(min(np.shape(init.C)))}
    states = fn(source, target, init, **fit_to_shapes(spec, spec.resolve(params), sizes))
    return guard_states(with_search_info(states, init), source.n_vertices, name)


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
    #: Which estimated normals the point clouds were matched with (:mod:`corrkit.cloud_normals`); "" for meshes.
    cloud_normals: str = ""

    @property
    def final(self) -> RefineState:
        """The last refiner state."""
        return self.states[-1]

    @property
    def p2p(self) -> np.ndarray:
        """Dense pointwise map over the (cleaned) target vertices."""
        return self.final.p2p


def run_match(
    source: Shape,
    target: Shape,
    landmarks: np.ndarray | None = None,
    init: str = "fmap",
    init_params: Mapping[str, Any] | None = None,
    refiner: str = "zoomout",
    refine_params: Mapping[str, Any] | None = None,
    on_step: Callable[[RefineState], None] | None = None,
    keep_states: bool = False,
    threads: int | None = None,
    cloud_normals: str | None = None,
) -> MatchResult:
    """Laplacian, eigenbasis, initial map and refinement, timing each stage.

    ``cloud_normals``: the estimated normals of point clouds (:data:`corrkit.cloud_normals.CLOUD_NORMALS`,
    None: ``choose``, which may match a clean cloud pair twice and keep one map; see
    :func:`corrkit.cloud_normals.match_with_cloud_normals`). The result's ``source`` and ``target`` are
    the shapes of the kept match. Meshes and clouds with normals from their file are matched once, as given.

    ``on_step`` sees every refiner state as it is produced. Only the final state is kept unless
    ``keep_states``. ``threads`` caps every thread pool of every stage (None: the eigensolver and
    large products use all cores, small products one thread). A degenerate initial or final map
    raises :class:`~corrkit.errors.DegenerateMapError` (see the module docstring).
    """
    from .cloud_normals import match_with_cloud_normals
    from .threads import thread_budget

    def match(S: Shape, T: Shape, step: Callable[[RefineState], None] | None) -> MatchResult:
        return _run_match(S, T, landmarks, init, init_params, refiner, refine_params, step, keep_states)

    with thread_budget(threads):
        return match_with_cloud_normals(source, target, cloud_normals, match, on_step)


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
    sizes = {"vertices": min(source.n_vertices, target.n_vertices)}
    ivals = fit_to_shapes(ispec, ispec.resolve(init_params), sizes)
    rvals = fit_to_shapes(rspec, rspec.resolve(refine_params), sizes)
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
        check_initial_map(first, init)
        rvals = fit_to_shapes(rspec, rvals, {**sizes, "init_k": int(min(np.shape(first.C)))})
        timings["initial_map"] = time.perf_counter() - t

        t = time.perf_counter()
        states: list[RefineState] = []
        states_iter = with_search_info(rspec.load()(source, target, first, **rvals), first)
        for state in guard_states(states_iter, source.n_vertices, refiner):
            if on_step is not None:
                on_step(state)
            if keep_states or not states:
                states.append(state)
            else:
                states[-1] = state
        if not states[-1].final:  # a refiner that stopped without marking its last state
            check_final_state(states[-1], source.n_vertices, refiner)
        states[-1].p2p  # noqa: B018 - force the dense map inside the timed stage
        timings["refinement"] = time.perf_counter() - t
    return MatchResult(source, target, landmarks, first, states, timings)
