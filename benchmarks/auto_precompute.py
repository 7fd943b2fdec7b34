"""Precompute (disk caches) the eigenbases of training shapes and the geodesics of the study's sources."""

import sys

from auto_common import geodesics, load_shape, train_pair_set

from corrkit.threads import set_thread_budget

set_thread_budget(1)
pairs = train_pair_set()
shapes = sorted({i for p in pairs for i in p})
for i in shapes:
    load_shape(i).eigenbasis(100)
    print("eig", i, flush=True)
for i in sorted({p[0] for p in pairs}):
    geodesics(i)
    geodesics.cache_clear()
    print("geo", i, flush=True, file=sys.stderr)
