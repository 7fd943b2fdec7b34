"""Structure of the ground-truth functional map's low block on training pairs (issue 16 study).

For every training pair, C_gt = lstsq(Phi_N[gt_target, :K], Phi_M[gt_source, :K]) (K x K), and per
row i the column of its largest entry, that entry, and the eigenvalue gaps. Tells which sign flips
and swaps of the first eigenfunctions are plausible across FAUST subjects.
"""

import json
import sys
from collections import Counter

import numpy as np
from auto_common import RESULTS, ground_truth, load_shape, subject, train_pair_set

K = int(sys.argv[1]) if len(sys.argv) > 1 else 12
rows = []
for i, j in train_pair_set():
    M, N = load_shape(i), load_shape(j)
    evM, phM = M.eigenbasis(100)
    evN, phN = N.eigenbasis(100)
    gs, gt = ground_truth(i, j)
    C = np.linalg.lstsq(phN[gt, :K], phM[gs, :K], rcond=None)[0].T  # (K_N, K_M): C @ coef_M ~ coef_N
    C = np.linalg.lstsq(phM[gs, :K], phN[gt, :K], rcond=None)[0].T
    arg = np.abs(C).argmax(axis=1)
    val = C[np.arange(K), arg]
    rows.append({"pair": [i, j], "cross": subject(i) != subject(j), "arg": arg.tolist(),
                 "val": np.round(val, 3).tolist(), "evM": evM[:K].tolist(), "evN": evN[:K].tolist()})
(RESULTS / f"auto_gt_structure_k{K}.json").write_text(json.dumps(rows))
diag = np.array([r["arg"] == list(range(K)) for r in rows])
print(f"K={K}: pairs whose low block is diagonal up to sign: {diag.sum()}/{len(rows)}")
for upto in range(3, K + 1):
    ok = sum(r["arg"][:upto] == list(range(upto)) for r in rows)
    print(f"  first {upto}: identity permutation on {ok}/{len(rows)}, |max| min over pairs "
          f"{min(min(abs(v) for v in r['val'][:upto]) for r in rows):.2f}")
swaps = Counter()
for r in rows:
    for a, b in enumerate(r["arg"]):
        if a != b:
            swaps[(a, b)] += 1
print("off-diagonal maxima (row, col): count", swaps.most_common(20))
signs = np.array([np.sign(r["val"]) for r in rows])
print("fraction of + sign per row:", np.round((signs > 0).mean(axis=0), 2).tolist())
