"""The ``kept_branch`` rule applied offline to a run of the unfiltered branched start (round 15).

The first branched runs (``partial_hypotheses=branched`` before :func:`corrkit.partial_select.kept_branch`
existed) kept the best-scoring hypothesis even when it was a branch next to the plain start. The
rule keeps such a branch only when its start moves the matches by more than
:data:`corrkit.partial_select.BRANCH_DISTINCT` from the plain start, so its result is exactly the
variant's record (the branch kept) or the product's (the plain start kept, as the product chose it).
The starts come from the ``--maps`` files both runs saved. Writes the filtered records (with
``moved`` and ``kept_branch``) to ``--out``.

    python benchmarks/plane15_filter.py benchmarks/results/plane15/flips_seed87_train.jsonl \
        benchmarks/results/plane15/flips_seed87_train_branched.jsonl --out .../flips_seed87_train_filtered.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from plane15_report import load  # noqa: E402


def start_map(maps: Path, cut: str, key: tuple, tag: str = "") -> np.ndarray:
    """The saved start of ``key`` (``plane15_flips.py``'s file names, old and new)."""
    i, t, s = key
    for name in (f"maps_{cut}_{i:03d}_{t:03d}_{s}{tag}.npz", f"maps_{i:03d}_{t:03d}_{s}{tag}.npz"):
        if (maps / name).is_file():
            return np.load(maps / name)["start"]
    raise FileNotFoundError(f"no saved start for {key} in {maps}")


def main(argv=None) -> None:
    from corrkit.partial_select import BRANCH_DISTINCT

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("product")
    ap.add_argument("variant")
    ap.add_argument("--maps", default="/tmp/plane15")
    ap.add_argument("--cut", default="plane")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    base, var = load(args.product), load(args.variant)
    with Path(args.out).open("w") as fh:
        for key, rec in var.items():
            if key not in base:
                continue
            branch = "branch" in (rec.get("start_name") or "")
            moved = 0.0
            if branch:
                M = ic.load_shape(key[0])
                a = start_map(Path(args.maps), args.cut, key)
                b = start_map(Path(args.maps), args.cut, key, "_partial_hypotheses-branched")
                moved = float(np.linalg.norm(M.vertices[a] - M.vertices[b], axis=1).mean() / np.sqrt(M.area))
            keep = branch and moved > BRANCH_DISTINCT
            out = dict(rec if keep else base[key], moved=moved, kept_branch=keep)
            fh.write(json.dumps(out) + "\n")
            print(f"{key} moved {moved:.3f} {'kept' if keep else 'plain'}: {1000 * base[key]['mean']:.1f} -> "
                  f"{1000 * out['mean']:.1f}")


if __name__ == "__main__":
    main()
