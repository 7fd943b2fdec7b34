"""Initialisers: a small functional map from descriptors and landmarks."""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

import numpy as np

from .cancel import checkpoint
from .maps import InitialMap, fmap_to_p2p


def shape_descriptors(shape, landmarks: np.ndarray | None, descriptor: str = "wks",
                      values: Mapping[str, Any] | None = None) -> np.ndarray:
    """Descriptor matrix ``(n, p)`` of the initial map, columns normalised to unit L2(A) norm.

    Runs the ``descriptor`` plugin named ``descriptor`` (looked up in the registry) on ``shape``
    with ``landmarks`` (``(l,)`` cleaned indices or None) and the entries of ``values`` it
    declares (:meth:`corrkit.registry.PluginSpec.shared_values`).
    """
    from .descriptors import normalize_columns
    from .registry import registry

    spec = registry().get("descriptor", descriptor)
    features = np.asarray(spec.load()(shape, landmarks, **spec.shared_values(values or {})), dtype=np.float64)
    if features.ndim != 2 or len(features) != shape.n_vertices:
        from .errors import DescriptorError

        raise DescriptorError(f"descriptor '{descriptor}' returned an array of shape {features.shape} for "
                              f"{shape.n_vertices} vertices", fix="A descriptor returns (vertices, features).")
    return normalize_columns(features, shape.mass)


#: Descriptor values (vertices x columns) built at once per block of landmarks in :func:`descriptor_fmap`.
LANDMARK_BLOCK_VALUES = 1_000_000


def _same_columns(cols: np.ndarray, base: np.ndarray) -> bool:
    """Whether a block call's leading columns are the global ones (``np.allclose``).

    Equal arrays first: they are the usual case (the global columns come from the same cache and
    are normalised column by column), and the check costs a tenth of ``allclose``'s (14 ms per
    block at 50k vertices, one block per landmark there).
    """
    return bool(np.array_equal(cols, base) or np.allclose(cols, base))


def _descriptor_blocks(shape, landmarks: np.ndarray | None, descriptor: str, values: Mapping[str, Any],
                       per_block: int):
    """The columns of :func:`shape_descriptors` in order, in blocks of ``per_block`` landmarks.

    The global columns (a call without landmarks) come first, then each block's landmark kernels:
    the columns after the global ones of a call with that block. A plugin whose output does not
    have this layout (checked) gets one call with the remaining landmarks.
    """
    if landmarks is None or len(landmarks) <= per_block:
        yield shape_descriptors(shape, landmarks, descriptor, values)
        return
    base = shape_descriptors(shape, None, descriptor, values)
    yield base
    g, energies = base.shape[1], int(values.get("landmark_energies") or 0)
    for start in range(0, len(landmarks), per_block):
        block = landmarks[start:start + per_block]
        cols = shape_descriptors(shape, block, descriptor, values)
        if cols.shape[1] != g + len(block) * energies or not _same_columns(cols[:, :g], base):
            yield shape_descriptors(shape, landmarks[start:], descriptor, values)[:, g:]
            return
        yield cols[:, g:]


def _reduced_descriptors(shape, k: int, landmarks: np.ndarray | None, descriptor: str,
                         values: Mapping[str, Any], per_block: int, comm: bool, orient: bool):
    """``(evals, evecs, coef (k, p), multiplication ops (p, k, k) or None, orientation ops or None,
    seconds spent on descriptors, p)`` of one shape, with its first ``k`` eigenpairs.

    Built block by block (:func:`_descriptor_blocks`): with every landmark at once, the ``(n, p)``
    descriptors (16 columns per landmark by default) and the ``(3f, p)`` gradients of the
    orientation operators grew by ~12 MB per landmark at 7k vertices; each block is reduced to
    k x k operators before the next one is built.
    """
    from .fmap import cached_operators

    coef, mult, rot = [], [], []
    seconds = 0.0
    evals = phi = None
    t = time.perf_counter()
    for desc in _descriptor_blocks(shape, landmarks, descriptor, values, per_block):
        seconds += time.perf_counter() - t
        checkpoint()  # between the descriptors and each operator stack (cancel)
        if phi is None:  # after the first descriptors: one eigensolve serves both when descriptor_k >= k
            evals, phi = shape.eigenbasis(k)
        coef.append(phi.T @ (shape.mass[:, None] * desc))
        if comm:
            # cached per shape and column: a re-fit after a landmark edit computes only the new columns
            mult.append(cached_operators(shape, "multiplication", phi, desc))
            checkpoint()
        if orient:
            rot.append(cached_operators(shape, "orientation", phi, desc))
        del desc
        checkpoint()
        t = time.perf_counter()
    p = sum(c.shape[1] for c in coef)
    return (evals, phi, np.hstack(coef), np.concatenate(mult) if comm else None,
            np.concatenate(rot) if orient else None, seconds, p)


def _common_scale(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scale two operator stacks by one factor so their mean Frobenius norm is 1.

    Gradient-based operators are ~100x larger than multiplication operators; normalising makes
    the term weights comparable and independent of mesh scale and resolution.
    """
    scale = np.sqrt(0.5 * ((X**2).sum() / len(X) + (Y**2).sum() / len(Y)))
    return X / max(scale, 1e-300), Y / max(scale, 1e-300)


@dataclass
class FitTerms:
    """Everything the quadratic fit of :mod:`corrkit.fmap` needs for one pair, computed once.

    ``phi_*`` are the first ``k`` eigenfunctions (unit-area shapes), ``coef_* (k, p)`` the
    descriptors' spectral coefficients, ``comm_*`` and ``orient_*`` the ``(p, k, k)``
    commutativity and orientation operator stacks scaled to a common norm (None when unused),
    ``lm_*`` the landmark vertices or None.
    """

    evals_M: np.ndarray
    evals_N: np.ndarray
    phi_M: np.ndarray
    phi_N: np.ndarray
    coef_M: np.ndarray
    coef_N: np.ndarray
    comm_M: np.ndarray | None
    comm_N: np.ndarray | None
    orient_M: np.ndarray | None
    orient_N: np.ndarray | None
    lm_M: np.ndarray | None = None
    lm_N: np.ndarray | None = None
    n_descriptors: int = 0
    descriptor_seconds: float = 0.0


def fit_terms(source, target, landmarks: np.ndarray | None, k: int, descriptor: str, values: Mapping[str, Any],
              commutativity: bool = True, orientation: bool = True) -> FitTerms:
    """The descriptors' coefficients and operator stacks of one pair (see :class:`FitTerms`).

    ``landmarks`` is ``(l, 2)`` cleaned indices ``[source, target]`` or None; ``values`` goes to
    the descriptor plugin (:func:`shape_descriptors`). Built block-wise per shape
    (:func:`_reduced_descriptors`), so many landmarks stay within memory.
    """
    lm_M = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 0]
    lm_N = None if landmarks is None or not len(landmarks) else np.asarray(landmarks)[:, 1]
    energies = int(values.get("landmark_energies") or 0)
    per_block = max(1, LANDMARK_BLOCK_VALUES // max(1, max(source.n_vertices, target.n_vertices) * energies))
    ev_M, phi_M, coef_M, comm_M, orient_M, t_M, n_desc = _reduced_descriptors(
        source, k, lm_M, descriptor, values, per_block, commutativity, orientation)
    ev_N, phi_N, coef_N, comm_N, orient_N, t_N, _ = _reduced_descriptors(
        target, k, lm_N, descriptor, values, per_block, commutativity, orientation)
    if comm_M is not None:
        comm_M, comm_N = _common_scale(comm_M, comm_N)
    if orient_M is not None:
        orient_M, orient_N = _common_scale(orient_M, orient_N)
    return FitTerms(ev_M, ev_N, phi_M, phi_N, coef_M, coef_N, comm_M, comm_N, orient_M, orient_N, lm_M, lm_N,
                    n_desc, t_M + t_N)


#: ``search="auto"`` searches with at most this many landmarks: a few landmarks (on a body's plane
#: of symmetry, or close together) do not tell a map from its mirror image. In the simulated user
#: (benchmarks/simulated_user.py) the plain fit with 1, 3 or 4 correct landmarks flipped FAUST_r
#: pairs (error 0.014 -> 0.156 on 086 -> 096 with one); with 5 or more it never did.
SEARCH_MAX_LANDMARKS = 4


#: ``(label, C0)`` maps the hypothesis search of :func:`descriptor_fmap` ranks with its own
#: candidates, set for a block by :func:`search_candidates` (a re-match's previous map).
_EXTRA_CANDIDATES: ContextVar[tuple] = ContextVar("corrkit_search_candidates", default=())


@contextmanager
def search_candidates(*candidates: tuple[str, np.ndarray]) -> Iterator[None]:
    """Within this block (this thread/context only), the search also ranks these ``(label, C0)`` maps.

    :class:`corrkit.rematch.PairSession` (``warm_start="candidate"``) offers the previous
    result's functional map this way: it competes under the same rank, landmark term included
    (:func:`corrkit.hypotheses.search_hypotheses`, ``extra``). A plain fit (no search) ignores them.
    """
    token = _EXTRA_CANDIDATES.set(tuple(candidates))
    try:
        yield
    finally:
        _EXTRA_CANDIDATES.reset(token)


def _check_declared(**values) -> None:
    """Refuse values outside the ``fmap`` declaration (plugins/initialisers.py), before any work.

    A direct call skips the CLI's and the app's parsing, so the declaration's ranges are checked
    here too (one source of truth: e.g. ``w_desc`` must be above 0, since descriptor preservation
    is the only term that keeps ``C`` away from 0 and the hypothesis search's sign priors would
    otherwise hand back a map made of priors alone).
    """
    from .registry import registry

    spec = registry().get("initialiser", "fmap")
    for name, value in values.items():
        spec.param(name).coerce(value, plugin="init")


def descriptor_fmap(
    source,
    target,
    landmarks: np.ndarray | None = None,
    k: int = 30,
    descriptor: str = "wks",
    descriptor_k: int = 100,
    n_descriptors: int = 100,
    subsample: int = 5,
    landmark_energies: int = 16,
    w_desc: float = 1.0,
    w_lap: float = 1e-2,
    w_comm: float = 1.0,
    w_orient: float = 1.0,
    orientation: bool = True,
    descriptor_file: str = "{stem}.npy",
    search: str = "auto",
    hypotheses: int = 32,
    seed: int = 0,
    confidence_finalists: int = 2,
    escalate_below: float = 0.7,
    partial: str = "auto",
    partial_ratio: float | None = None,
    w_slant: float = 1.0,
    partial_start: str = "auto",
    partial_anchors: int = 16,
    partial_hypotheses: str = "branched",
) -> InitialMap:
    """A ``k x k`` functional map from descriptors (+ landmarks), by one exact linear solve.

    ``landmarks`` is ``(l, 2)`` cleaned vertex indices ``[source, target]``. ``descriptor`` names a
    descriptor plugin (``wks``, ``hks``, ``file``, ...), which receives ``descriptor_k``,
    ``n_descriptors``, ``subsample``, ``landmark_energies`` and ``descriptor_file`` where it
    declares them (:func:`shape_descriptors`). See :mod:`corrkit.fmap` for the energy. The
    returned ``p2p`` is recovered by nearest neighbour in ZoomOut's (adjoint) form. Every term
    is computed on the unit-area shapes (eigenpairs, mass, positions), so the weights mean the
    same whatever units the meshes come in.

    ``search`` (``auto``: with at most :data:`SEARCH_MAX_LANDMARKS` landmarks; ``on``; ``off``) also
    fits ``hypotheses`` maps with priors on the signs of the first eigenfunctions, refines every candidate coarsely on
    farthest-point samples (``seed``) and keeps the best by ground-truth-free scores
    (:func:`corrkit.hypotheses.search_hypotheses`); the candidates and their scores are in
    ``info["search"]``. Without landmarks the search then refines its winner by IFM* (and, when that
    map's confidence is low, the runner-up, up to ``confidence_finalists`` candidates; 0 or 1: not
    at all) and keeps the hypothesis whose refined map the confidence model trusts most
    (:func:`corrkit.hypotheses.confidence_rerank`; ``info["search"]["confidence"]``). When even the
    kept map's confidence is below ``escalate_below`` (0: never; nor without that check), more
    hypotheses are probed (the reverse direction's search and the search on another descriptor: WKS
    for HKS, HKS for any other) and the most confident kept (:func:`corrkit.escalation.escalate`;
    ``info["search"]["confidence"]["escalation"]``). With ``off`` the map is the plain fit.
    ``partial`` (``auto``, ``off``, ``source``, ``target``; :mod:`corrkit.partial`): for a partial
    pair, the partial functional map of Rodolà et al. 2017 (:mod:`corrkit.partial_init`, slanted
    ``C`` with penalty weight ``w_slant``, the part indicator in ``info``) instead; the
    commutativity and orientation terms are not used there; ``partial_start="auto"`` starts instead
    from the landmarks' geodesic distances when at least two landmarks lie on the part
    (:func:`corrkit.partial_init.geodesic_initial_map`, growing ``partial_anchors`` extra anchors
    from the landmarks; ``partial_hypotheses`` names the alternatives scored against it without
    ground truth, :mod:`corrkit.partial_select`), ``pfm`` always fits. Either way
    ``info["partial"]`` records the decision, which the refiners' ``partial="auto"`` follows.
    """
    from .fmap import fit_functional_map
    from .partial import detect_partiality

    _check_declared(w_desc=w_desc, w_lap=w_lap, w_comm=w_comm, w_orient=w_orient, w_slant=w_slant, search=search,
                    confidence_finalists=confidence_finalists, escalate_below=escalate_below)
    t0 = time.perf_counter()
    values = {"descriptor_k": descriptor_k, "n_descriptors": n_descriptors, "subsample": subsample,
              "landmark_energies": landmark_energies, "descriptor_file": descriptor_file}
    found = detect_partiality(source, target, partial, partial_ratio)
    if found is not None:
        from .partial_init import partial_initial_map

        return partial_initial_map(source, target, landmarks, found, k, values, descriptor, w_lap, w_slant,
                                   start=partial_start, estimate_ratio=partial_ratio is None,
                                   anchors=partial_anchors, hypotheses=partial_hypotheses)
    use_orient = orientation and w_orient > 0
    checkpoint("initial map: descriptors")
    terms = fit_terms(source, target, landmarks, k, descriptor, values, w_comm > 0, use_orient)
    t_desc = terms.descriptor_seconds
    weights = {"w_desc": w_desc, "w_lap": w_lap, "w_comm": w_comm, "w_orient": w_orient if use_orient else 0.0}
    info: dict[str, Any] = {"landmarks": landmarks, "descriptors": terms.n_descriptors}
    few_landmarks = terms.lm_M is None or len(terms.lm_M) <= SEARCH_MAX_LANDMARKS
    if search == "on" or (search == "auto" and few_landmarks):
        from .descriptor_fit import DescriptorFit
        from .hypotheses import search_hypotheses

        t = time.perf_counter()
        lm = None if terms.lm_M is None else np.stack([terms.lm_M, terms.lm_N], axis=1)
        stages: dict[str, Any] = {}  # the search's later stages' records (the confidence check)
        other = "wks" if descriptor == "hks" else "hks"  # the escalation's alternative fit, built only if needed

        def alternative() -> DescriptorFit:
            return DescriptorFit(fit_terms(source, target, None, k, other, values, w_comm > 0, use_orient))

        best, candidates, search_timings = search_hypotheses(source, target, DescriptorFit(terms), weights,
                                                             hypotheses, seed=seed, landmarks=lm,
                                                             confidence_finalists=confidence_finalists, info=stages,
                                                             extra=list(_EXTRA_CANDIDATES.get()) or None,
                                                             escalate_below=escalate_below, alternative_fit=alternative)
        C = candidates[best].C0
        info["search"] = {"selected": best, "label": candidates[best].label,
                          "candidates": [c.summary() for c in candidates], "timings": search_timings, **stages}
        if lm is not None:  # the ranking used them (corrkit.hypotheses.coarse_rank)
            info["search"]["n_landmarks"] = len(lm)
            info["search"]["landmarks"] = lm.tolist()
        t_search = time.perf_counter() - t
    else:
        C = fit_functional_map(terms.evals_M, terms.evals_N, terms.coef_M, terms.coef_N, terms.comm_M, terms.comm_N,
                               terms.orient_M, terms.orient_N, **weights)
        t_search = 0.0
    info["timings"] = {"descriptors": t_desc, "fit": time.perf_counter() - t0 - t_desc - t_search}
    if "search" in info:
        info["timings"]["search"] = t_search
    phi_M, phi_N, lm_M, lm_N = terms.phi_M, terms.phi_N, terms.lm_M, terms.lm_N

    def dense() -> np.ndarray:
        p2p = fmap_to_p2p(C, phi_M, phi_N, "adjoint")
        if lm_N is not None:
            p2p[lm_N] = lm_M  # every landmark pair holds in the initial map too
        return p2p

    info["partial"] = None
    return InitialMap(C=C, info=info, dense=dense)
