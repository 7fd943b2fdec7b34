"""Escalation of the hypothesis search when even the confidence check keeps a very unconfident map.

After :func:`corrkit.hypotheses.confidence_rerank` (no landmarks), the map the search keeps has a
mean confidence (:func:`corrkit.map_scores.probe_confidence` of its IFM* probe). On 900 fresh FAUST_r
training pairs 9 of 877 right maps were kept below 0.7, and 15 of the 23 left-right swaps and
scrambled maps (docs/studies/auto12.md). Only there, hypotheses the search does not have yet are drawn
from other sources, each probed like the finalists, and the most confident map of all is kept:

- ``next`` (a study option, not a default source): the next distinct candidates of the search's own
  ranking, not yet refined;
- ``reverse``: the search run from the target to the source (another set of fits and another coarse
  basin); its best distinct candidates' ``C0`` transposed, which inverts a near-orthogonal map;
- ``alternative``: the search on another descriptor's fit (the caller's; :func:`corrkit.initial.descriptor_fmap`
  gives WKS for HKS and HKS for any other descriptor), with its own check.

Above the threshold nothing is done and the search's result is bit for bit what it was.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

# Chosen on FAUST_r training pairs 0-79 only (docs/studies/auto12.md).
ESCALATE_BELOW = 0.7  # escalate when the kept map's confidence is below this (0: never)
# the extra sources; "next" (the ranking's next candidates) is not among them: its wrong maps were more
# confident than a right kept map on 5 of 24 recorded pairs (benchmarks/auto_escalation_sources_report.py)
ESCALATE_SOURCES = ("reverse", "alternative")
ESCALATE_NEXT = 4  # next distinct candidates of the ranking to probe
ESCALATE_REVERSE = 3  # distinct finalists of the reverse search to probe
ESCALATE_MARGIN = 0.02  # an extra map must be more confident than the kept one by more than this


def reverse_fit(fit):
    """The descriptor fit of the swapped pair (target -> source), from the same operators, no new descriptors.

    The fit's energy is symmetric in the two shapes' terms (the common operator scale too), so
    swapping every source term with its target counterpart is the fit of the reverse direction.
    """
    from dataclasses import replace

    from .descriptor_fit import DescriptorFit

    t = fit.terms
    return DescriptorFit(replace(t, evals_M=t.evals_N, evals_N=t.evals_M, phi_M=t.phi_N, phi_N=t.phi_M,
                                 coef_M=t.coef_N, coef_N=t.coef_M, comm_M=t.comm_N, comm_N=t.comm_M,
                                 orient_M=t.orient_N, orient_N=t.orient_M, lm_M=t.lm_N, lm_N=t.lm_M))


def _probe(source, target, C0: np.ndarray, seed: int) -> float:
    """Confidence of the probe's refined map from ``C0`` (a collapsed probe: 0, the least trusted)."""
    from .errors import DegenerateMapError
    from .hypotheses import probe_map
    from .map_scores import probe_confidence

    try:
        return probe_confidence(source, target, probe_map(source, target, C0, seed))
    except DegenerateMapError:
        return 0.0


def escalate(source, target, fit, variant: dict, candidates: list, best: int, record: dict, seed: int,
             coarse: Callable[[list], None], below: float | None = None, alternative: Callable | None = None,
             search_args: dict | None = None, sources: tuple[str, ...] | None = None,
             margin: float | None = None) -> int:
    """Below ``below`` (default :data:`ESCALATE_BELOW`), probe more hypotheses and keep the most confident.

    ``candidates``/``best``/``record``: the search's candidates, its choice and the confidence check's
    record (:func:`corrkit.hypotheses.confidence_rerank`). When the kept map's confidence (the largest
    in ``record``) is at least ``below``, or the check did not run, nothing happens. Otherwise each of
    ``sources`` (default :data:`ESCALATE_SOURCES`; module docstring) adds probed hypotheses; those
    new to the search are appended to ``candidates`` (label prefixed by the source, coarse-refined by
    ``coarse`` on the search's samples so they carry the same scores, ``score`` after every ranked
    one). ``fit``/``variant``: the search's descriptor fit and weights; ``alternative``: a callable
    returning another descriptor's fit (None: that source is skipped); ``search_args``: keyword
    arguments of the inner searches (:func:`corrkit.hypotheses.search_hypotheses`). An extra map wins
    only when more confident than the kept one by more than ``margin``; ties: the earlier.
    Returns the new best index; ``record["escalation"]`` lists what was probed.
    """
    from .cancel import checkpoint
    from .hypotheses import Candidate, distinct_best, search_hypotheses

    below = ESCALATE_BELOW if below is None else float(below)
    sources = ESCALATE_SOURCES if sources is None else tuple(sources)
    margin = ESCALATE_MARGIN if margin is None else float(margin)
    if below <= 0 or not record.get("refined"):
        return best
    kept = float(max(record["confidence"]))
    if kept >= below:
        return best
    args = dict(search_args or {}, seed=seed, escalate_below=0.0)  # inner searches never escalate
    tried: list[tuple[str, int, float]] = []  # (source, candidate index, confidence)
    new: list = []
    if "next" in sources:
        refined = set(record["refined"])
        order = [i for i in distinct_best(candidates, len(refined) + ESCALATE_NEXT + 1) if i not in refined]
        for i in order[:ESCALATE_NEXT]:
            checkpoint("hypothesis search: escalation, next candidates")
            value = _probe(source, target, candidates[i].C0, seed)
            tried.append(("next", i, value))
            candidates[i].scores["confidence"] = value
    if "reverse" in sources:
        # its own confidence check is left out: its finalists are probed in this direction below
        checkpoint("hypothesis search: escalation, the reverse direction's search")
        rbest, rcands, _ = search_hypotheses(target, source, reverse_fit(fit), variant,
                                             **{**args, "confidence_finalists": 0})
        order = [rbest] + [i for i in distinct_best(rcands, ESCALATE_REVERSE + 1) if i != rbest]
        for i in order[:ESCALATE_REVERSE]:
            checkpoint("hypothesis search: escalation, probe of a reverse finalist")
            c = Candidate("reverse " + rcands[i].label, np.ascontiguousarray(rcands[i].C0.T))
            new.append(c)
            tried.append(("reverse", len(candidates) + len(new) - 1, _probe(source, target, c.C0, seed)))
    if "alternative" in sources and alternative is not None:
        checkpoint("hypothesis search: escalation, the other descriptor's search")
        info: dict = {}
        abest, acands, _ = search_hypotheses(source, target, alternative(), variant, info=info, **args)
        rec = info.get("confidence")
        value = float(max(rec["confidence"])) if rec and rec["refined"] else _probe(source, target,
                                                                                    acands[abest].C0, seed)
        new.append(Candidate("alternative " + acands[abest].label, acands[abest].C0))
        tried.append(("alternative", len(candidates) + len(new) - 1, value))
    if new:
        coarse(new)
        last = max(c.score for c in candidates)
        for c in new:
            c.score = float(last + 1.0)  # outside the ranking: after every ranked candidate
        candidates.extend(new)
        for (_, i, v) in tried:
            if i >= len(candidates) - len(new):
                candidates[i].scores["confidence"] = v
    choice, top = best, kept + margin
    for (_, i, v) in tried:
        if v > top:
            choice, top = i, v
    record["escalation"] = {"below": below, "kept": kept, "sources": [s for s, _, _ in tried],
                            "candidates": [int(i) for _, i, _ in tried], "confidence": [float(v) for _, _, v in tried],
                            "selected": int(choice), "changed": choice != best}
    return choice
