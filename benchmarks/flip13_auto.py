"""The automatic map (no landmarks) of mesh -> point-cloud FAUST_r training pairs, with the search's
orientation score from the faces' normals (before flip13: all zero on a cloud) and from the cloud's
own normals (after), in one process. Errors in 1e-3 sqrt(area(source))::

    python benchmarks/flip13_auto.py --out benchmarks/results/flip13/auto.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from flip13 import load  # noqa: E402

#: Training pairs of benchmarks/correction_common.py (6 of one subject, 6 across subjects).
PAIRS = [(7, 9), (22, 29), (45, 47), (61, 68), (70, 76), (74, 78), (2, 10), (6, 46), (29, 55), (50, 70),
         (38, 74), (67, 72)]


def main(argv: list[str] | None = None) -> int:
    from corrkit import map_scores
    from corrkit.geometry import vertex_normals
    from corrkit.rematch import PairSession

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    done = {json.loads(x)["pair"] for x in a.out.read_text().splitlines() if x} if a.out.exists() else set()
    fixed = map_scores.sample_normals
    before = lambda shape, idx: vertex_normals(shape.vertices, shape.faces)[idx]  # noqa: E731
    for i, j in PAIRS:
        pair, _ = load(i, j, "cloud")
        if pair.name in done:
            continue
        rec = {"pair": pair.name}
        for name, normals in (("faces", before), ("shape", fixed)):
            map_scores.sample_normals = normals
            t = time.perf_counter()
            s = PairSession(pair.source, pair.target)
            r = list(s.rematch(None, full=True))[-1]
            search = r.init.info.get("search") or {}
            kept = search["candidates"][search["selected"]]
            rec[name] = {"error": round(1000 * pair.mean_error(r.p2p), 1), "label": search.get("label"),
                         "orientation": round(kept["orientation"], 3),
                         "confidence": round(float(s.confidence(r).mean()), 3),
                         "seconds": round(time.perf_counter() - t, 1)}
        map_scores.sample_normals = fixed
        print(json.dumps(rec), flush=True)
        with a.out.open("a") as f:
            f.write(json.dumps(rec) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
