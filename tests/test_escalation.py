"""The escalation of the hypothesis search below a low confidence (issue 16, round 12; corrkit.escalation).

On the y-symmetric body of test_hypotheses against a permuted, rotated copy of itself: a planted
scrambled winner whose right hypothesis is only among the extra sources is repaired (from the next
candidates, and from the reverse direction's search); above the threshold nothing changes, bit for
bit; the escalated search is deterministic for a seed and its record says what was probed.
"""

import numpy as np
import pytest
from test_hypotheses import K_EIG, _errors, rotated_body_pair
from test_hypotheses_confidence import _candidates

from corrkit.descriptor_fit import DescriptorFit
from corrkit.escalation import escalate, reverse_fit
from corrkit.hypotheses import confidence_rerank, probe_map
from corrkit.map_scores import SampleGeometry
from corrkit.sampled_pair import SampledPair, refine_candidates


@pytest.fixture(scope="module")
def body_pair():
    """The symmetric body and a permuted, rotated, moved copy: ``(M, N, perm, mirror)``."""
    return rotated_body_pair()


def _coarse(M, N):
    """The search's coarse refinement of new candidates, on 300 samples up to k = 30."""
    pair = SampledPair.build(M, N, 30, samples=300)
    geom = SampleGeometry.build(pair, distances=False)
    return lambda new: refine_candidates(pair, geom, new, 30, 5)


def test_the_reverse_fit_is_the_fit_of_the_swapped_pair(body_pair):
    M, N, _, _ = body_pair
    values = {"descriptor_k": K_EIG}
    rev = reverse_fit(DescriptorFit.build(M, N, k=12, values=values)).solve()
    np.testing.assert_allclose(rev, DescriptorFit.build(N, M, k=12, values=values).solve(), atol=1e-8)


def test_a_planted_scrambled_winner_is_repaired_by_the_next_candidate(body_pair):
    M, N, perm, mirror = body_pair
    cands = _candidates(M, N, perm, mirror)  # scrambled (first), mirror, true: only two are refined
    best, record = confidence_rerank(M, N, cands, 0, finalists=2, threshold=1.0)
    assert best == 1 and record["refined"] == [0, 1]
    kept = max(record["confidence"])
    new = escalate(M, N, None, {}, cands, best, record, 0, _coarse(M, N), below=1.0, sources=("next",))
    assert new == 2 and record["escalation"]["candidates"] == [2] and record["escalation"]["changed"]
    assert record["escalation"]["confidence"][0] > kept == record["escalation"]["kept"]
    assert _errors(M, probe_map(M, N, cands[new].C0), perm, mirror)[0] < 0.05
    # below a threshold under the kept confidence nothing is probed and the record is untouched
    cands = _candidates(M, N, perm, mirror)
    best, record = confidence_rerank(M, N, cands, 0, finalists=2, threshold=1.0)
    before = {k: list(v) if isinstance(v, list) else v for k, v in record.items()}
    assert escalate(M, N, None, {}, cands, best, record, 0, _coarse(M, N), below=kept - 1e-9) == best
    assert record == before and "confidence" not in cands[2].scores


def test_a_planted_winner_without_a_right_candidate_is_repaired_by_the_reverse_search(body_pair):
    M, N, perm, mirror = body_pair
    cands = _candidates(M, N, perm, mirror)[:2]  # scrambled and mirror only: the search holds no right map
    best, record = confidence_rerank(M, N, cands, 0, finalists=2, threshold=1.0)
    fit = DescriptorFit.build(M, N, values={"descriptor_k": K_EIG})
    variant = {"w_desc": 1.0, "w_lap": 1e-2, "w_comm": 1.0, "w_orient": 1.0}
    args = {"hypotheses": 8, "samples": 300}
    new = escalate(M, N, fit, variant, cands, best, record, 0, _coarse(M, N), below=1.0, search_args=args,
                   sources=("reverse",))
    esc = record["escalation"]
    assert esc["sources"] == ["reverse"] * len(esc["candidates"]) and 1 <= len(esc["candidates"]) <= 3
    assert new >= 2 and cands[new].label.startswith("reverse ") and esc["selected"] == new
    assert {"embedding", "laplacian", "orientation", "confidence"} <= set(cands[new].scores)  # coarse-scored
    assert _errors(M, probe_map(M, N, cands[new].C0), perm, mirror)[0] < 0.05  # the identity, not the mirror


def test_escalation_is_off_above_the_threshold_bit_for_bit_and_deterministic_when_on(body_pair):
    from corrkit.initial import descriptor_fmap

    M, N, perm, mirror = body_pair
    kw = {"descriptor_k": K_EIG, "hypotheses": 8, "seed": 5}
    off = descriptor_fmap(M, N, None, escalate_below=0.0, **kw)
    default = descriptor_fmap(M, N, None, **kw)  # the identity is confident: the default does not escalate
    assert max(default.info["search"]["confidence"]["confidence"]) >= 0.7
    assert np.array_equal(off.C, default.C) and np.array_equal(off.p2p, default.p2p)
    assert off.info["search"]["confidence"] == default.info["search"]["confidence"]
    assert off.info["search"]["candidates"] == default.info["search"]["candidates"]
    assert "escalation" not in default.info["search"]["timings"]
    runs = [descriptor_fmap(M, N, None, escalate_below=1.0, **kw) for _ in range(2)]  # always escalates
    a, b = runs
    esc = a.info["search"]["confidence"]["escalation"]
    assert esc == b.info["search"]["confidence"]["escalation"] and np.array_equal(a.C, b.C)
    assert set(esc["sources"]) == {"reverse", "alternative"} and "escalation" in a.info["search"]["timings"]
    assert len(a.info["search"]["candidates"]) == 9 + esc["sources"].count("reverse") + 1
    assert _errors(M, a.p2p, perm, mirror)[0] < 0.1  # still the identity, not the mirror
    with pytest.raises(Exception, match="escalate_below"):
        descriptor_fmap(M, N, None, descriptor_k=K_EIG, escalate_below=-0.1)
