"""Check: ``descriptor_fmap(search="off")`` is bit-identical to another copy of corrkit/initial.py.

    git show main:corrkit/initial.py > /tmp/main_initial.py
    python benchmarks/bitcheck_search_off.py /tmp/main_initial.py

Loads the given file as a module of the corrkit package and compares ``C`` and the dense map on
FAUST_r training pairs (shapes 0-79), without landmarks and with 5 landmarks from the ground
truth; exits with status 1 on any difference.
"""

import importlib.util
import inspect
import sys

import numpy as np

from corrkit.datasets import load_dataset
from corrkit.initial import descriptor_fmap
from corrkit.threads import set_thread_budget

set_thread_budget(1)
spec = importlib.util.spec_from_file_location("corrkit._reference_initial", sys.argv[1])
reference = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = reference  # dataclasses (FitTerms) look their module up there
spec.loader.exec_module(reference)
params = inspect.signature(reference.descriptor_fmap).parameters
data = load_dataset("faust_r")
bad = 0
for i, j in [(4, 15), (7, 8), (30, 62)]:
    M, N = data.load(f"tr_reg_{i:03d}"), data.load(f"tr_reg_{j:03d}")
    gt_M, gt_N = data.ground_truth(f"tr_reg_{i:03d}", f"tr_reg_{j:03d}")
    rows = np.linspace(0, len(gt_N) - 1, 5).astype(int)
    for landmarks in (None, np.stack([gt_M[rows], gt_N[rows]], axis=1)):
        # a reference that has the search too is asked for its plain fit; an older one has only that
        ref = reference.descriptor_fmap(M, N, landmarks, **({"search": "off"} if "search" in params else {}))
        new = descriptor_fmap(M, N, landmarks, search="off")
        same_C = np.array_equal(ref.C, new.C)
        same_p2p = np.array_equal(ref.p2p, new.p2p)
        bad += not (same_C and same_p2p)
        print(f"{i}-{j} landmarks={0 if landmarks is None else len(landmarks)}: C identical {same_C} "
              f"(max diff {np.abs(ref.C - new.C).max():.1e}), p2p identical {same_p2p}")
sys.exit(1 if bad else 0)
