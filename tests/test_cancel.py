"""Cooperative cancel of the initial map's hypothesis search (corrkit.cancel).

A cancel set while the search runs stops it at its next checkpoint: fewer candidates scored, or
fewer probe steps run, than a full search does (counted, not timed), with a CancelledError, and
nothing left behind (no hook, no offered candidates, the BLAS thread limit restored, the same map
from the next run).
"""

import threading

import numpy as np
import pytest
from meshes import permuted_copy
from test_hypotheses import K_EIG, symmetric_body

import corrkit.map_scores as map_scores
from corrkit import cancel
from corrkit.cancel import cancellable, checkpoint
from corrkit.errors import CancelledError
from corrkit.shape import Shape

SEARCH = {"descriptor_k": K_EIG, "search": "on", "hypotheses": 8}


@pytest.fixture(scope="module")
def pair():
    V, F, _ = symmetric_body()
    V2, F2, _ = permuted_copy(V, F, seed=1)
    M, N = Shape(V, F, "body"), Shape(V2 + [0.3, -1.0, 2.0], F2, "copy")
    for s in (M, N):
        s.eigenbasis(K_EIG, use_cache=False)
    return M, N


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [p["num_threads"] for p in threadpool_info()]


def test_a_checkpoint_does_nothing_outside_a_block_and_stops_inside_once_cancelled():
    checkpoint("anything")  # no block: a no-op
    stop, seen = threading.Event(), []
    with cancellable(stop, progress=lambda text, fraction: seen.append((text, fraction))):
        checkpoint("first", 0.5)
        checkpoint()  # no stage: checks only, reports nothing
        stop.set()
        with pytest.raises(CancelledError, match="during second"):
            checkpoint("second")
    assert seen == [("first", 0.5)]
    assert cancel._HOOK.get() is None


def test_blocks_nest_and_the_outer_cancel_stops_the_inner_block():
    outer, seen = threading.Event(), []
    with cancellable(outer, progress=lambda text, fraction: seen.append(text)):
        with cancellable(lambda: False):  # no progress of its own: the outer block's shows the stage
            checkpoint("inner stage")
            outer.set()
            with pytest.raises(CancelledError):
                checkpoint()
        assert cancel._HOOK.get() is not None
    assert seen == ["inner stage"]


def test_a_cancel_during_the_coarse_scores_stops_before_every_candidate_is_scored(pair, monkeypatch):
    from corrkit.initial import descriptor_fmap

    M, N = pair
    reference = descriptor_fmap(M, N, None, **SEARCH)
    scored = []
    original = map_scores.ranking_scores

    def counting(*args, **kwargs):
        scored.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(map_scores, "ranking_scores", counting)
    descriptor_fmap(M, N, None, **SEARCH)
    total = len(scored)
    assert total >= 3  # distinct coarse maps: the search scores several
    scored.clear()
    stop = threading.Event()

    def cancel_after_two(*args, **kwargs):
        if len(scored) == 1:
            stop.set()  # the Cancel arrives while the second candidate is scored
        return counting(*args, **kwargs)

    monkeypatch.setattr(map_scores, "ranking_scores", cancel_after_two)
    threads = _blas_threads()
    with cancellable(stop):
        with pytest.raises(CancelledError):
            descriptor_fmap(M, N, None, **SEARCH)
    assert len(scored) == 2 < total
    # nothing left behind: the hook, the offered candidates, the BLAS limit; the next run is unchanged
    from corrkit.initial import _EXTRA_CANDIDATES

    assert cancel._HOOK.get() is None and _EXTRA_CANDIDATES.get() == ()
    assert _blas_threads() == threads
    monkeypatch.setattr(map_scores, "ranking_scores", original)
    again = descriptor_fmap(M, N, None, **SEARCH)
    assert np.array_equal(again.C, reference.C) and np.array_equal(again.p2p, reference.p2p)
    assert again.info["search"]["candidates"] == reference.info["search"]["candidates"]


def test_a_cancel_during_the_confidence_probe_stops_between_its_ifm_steps(pair, monkeypatch):
    from corrkit.initial import descriptor_fmap
    from corrkit.pipeline import refine

    M, N = pair
    steps, probes = [], []
    original_probe = map_scores.probe_confidence

    def counted_refine(*args, **kwargs):
        for state in refine(*args, **kwargs):
            steps.append(state.step)
            yield state

    def counted_probe(*args, **kwargs):
        probes.append(1)
        return original_probe(*args, **kwargs)

    monkeypatch.setattr("corrkit.pipeline.refine", counted_refine)
    monkeypatch.setattr(map_scores, "probe_confidence", counted_probe)
    full = descriptor_fmap(M, N, None, **SEARCH)
    full_steps = len(steps)
    assert full.info["search"]["confidence"]["refined"]  # the confidence stage ran
    assert full_steps >= 3 and probes
    steps.clear()
    probes.clear()
    stop, stages = threading.Event(), []

    def on_stage(text: str, fraction: float) -> None:
        stages.append(text)

    def stop_after_first_step(*args, **kwargs):
        for state in counted_refine(*args, **kwargs):
            stop.set()  # the Cancel arrives during the probe's first IFM* step
            yield state

    monkeypatch.setattr("corrkit.pipeline.refine", stop_after_first_step)
    with cancellable(stop, on_stage):
        # the message names the stage it stopped in, although the step checkpoint has no name of its own
        with pytest.raises(CancelledError, match="during hypothesis search: confidence check"):
            descriptor_fmap(M, N, None, **SEARCH)
    assert len(steps) == 1 < full_steps and probes == []
    assert stages[-1] == "hypothesis search: confidence check"
    assert [s.split(" of ")[0] for s in stages] == ["initial map: descriptors", "hypothesis search: fits",
                                                   "hypothesis search: coarse refinement",
                                                   "hypothesis search: twist", "hypothesis search: confidence check"]
