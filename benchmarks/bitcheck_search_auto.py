"""Check: the hypothesis search without landmarks is bit-identical to another copy of the code.

    git show main:corrkit/hypotheses.py > /tmp/main_hypotheses.py
    git show main:corrkit/map_scores.py > /tmp/main_map_scores.py
    python benchmarks/bitcheck_search_auto.py /tmp/main_hypotheses.py /tmp/main_map_scores.py

Loads the given files as modules of the corrkit package (the reference search imports the
reference scores), runs ``search_hypotheses`` of both on FAUST_r training pairs (shapes 0-79)
without landmarks, and compares the selected index, every candidate's ``C0``, coarse ``C`` and
scores; exits with status 1 on any difference.

With ``--band-off`` the new code runs with ``WKS_BAND_TOLERANCE = 0`` (the band term not computed) and
must match the reference bit for bit, scores included. Without it (the product's default, the band
term on), every candidate's ``C0``, coarse ``C`` and the scores both versions compute must still be
identical; the combined rank differs by the band term, and the selection is reported (it may change
only through that term).
"""

import importlib.util
import sys

import numpy as np

from corrkit.datasets import load_dataset
from corrkit.hypotheses import DescriptorFit, search_hypotheses
from corrkit.threads import set_thread_budget


def load(name: str, path: str):
    """The file at ``path`` as module ``corrkit.<name>``."""
    spec = importlib.util.spec_from_file_location(f"corrkit.{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


set_thread_budget(1)
band_off = "--band-off" in sys.argv
argv = [a for a in sys.argv[1:] if a != "--band-off"]
if band_off:
    import corrkit.hypotheses as _hyp

    _hyp.WKS_BAND_TOLERANCE = 0.0
ref_hyp, ref_scores = load("_reference_hypotheses", argv[0]), load("_reference_map_scores", argv[1])
variant = {"w_desc": 1.0, "w_lap": 1e-2, "w_comm": 1.0, "w_orient": 1.0}
data = load_dataset("faust_r")
bad = 0
for i, j in [(4, 15), (7, 8)]:
    M, N = data.load(f"tr_reg_{i:03d}"), data.load(f"tr_reg_{j:03d}")
    fit = DescriptorFit.build(M, N, values={"descriptor_k": 100})
    new = search_hypotheses(M, N, fit, variant)
    current = sys.modules["corrkit.map_scores"]
    sys.modules["corrkit.map_scores"] = ref_scores  # the reference search's relative import gets the reference
    try:
        ref = ref_hyp.search_hypotheses(M, N, fit, variant)
    finally:
        sys.modules["corrkit.map_scores"] = current
    if band_off:
        same = new[0] == ref[0] and all(
            np.array_equal(a.C0, b.C0) and np.array_equal(a.C, b.C) and a.scores == b.scores and a.score == b.score
            for a, b in zip(new[1], ref[1], strict=True))
    else:
        same = all(np.array_equal(a.C0, b.C0) and np.array_equal(a.C, b.C)
                   and {k: v for k, v in a.scores.items() if k != "wks_band"}
                   == {k: v for k, v in b.scores.items() if k != "wks_band"}
                   for a, b in zip(new[1], ref[1], strict=True))
    bad += not same
    print(f"{i}-{j}: selected {new[0]} / {ref[0]}, every candidate identical"
          f"{'' if band_off else ' (but the band term)'}: {same}")
sys.exit(1 if bad else 0)
