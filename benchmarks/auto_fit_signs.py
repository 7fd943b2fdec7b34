"""Signs of the plain descriptor fit's first six diagonal entries, per training pair of a study file."""

import json
import sys

import numpy as np
from auto_common import RESULTS, load_shape

from corrkit.hypotheses import DescriptorFit
from corrkit.threads import set_thread_budget

set_thread_budget(1)
out = {}
for line in open(sys.argv[1]):
    i, j = json.loads(line)["pair"]
    C = DescriptorFit.build(load_shape(i), load_shape(j)).solve()
    s = np.sign(np.diag(C)[:6]).astype(int)
    s[0] = 1
    out[f"{i}-{j}"] = s.tolist()
(RESULTS / "auto_fit_signs.json").write_text(json.dumps(out))
