"""Does one exact landmark flip a good mesh -> point-cloud map, and does the previous map compete?

FAUST_r training pairs, source a mesh, target the target mesh's vertices saved as ``.xyz`` (no
faces, no normals; cleaned indices equal the mesh's, checked). Per pair: the automatic map
(``PairSession.rematch(None, full=True)``, the full result = what the app's Run shows), the first
suggestion on it, its TRUE match (ground truth) as one landmark, then the re-match (fast + full)

- ``app``: as the app does after a Run: a fresh session (no previous result: nothing offered);
- ``candidate``: the session's previous result = the automatic map (offered to the search);
- ``shown``: a fresh session given the automatic map as ``shown`` (what the app passes since
  flip13: the shown map's own functional map is offered).

Per variant: the fast/full errors, the kept hypothesis (label, coarse score) and whether the full
map is closer to the mirror ground truth. Errors in 1e-3 sqrt(area(source))::

    python benchmarks/flip13.py --pairs 12-47 --target cloud,mesh --normals faces \\
        --out benchmarks/results/flip13/repro.jsonl          # before the fix (faces' normals)
    python benchmarks/flip13.py --pairs 1-4,14-47,31-66 --target cloud --normals faces \\
        --out benchmarks/results/flip13/before.jsonl
    python benchmarks/flip13.py --pairs 12-47,1-4,14-47,31-66 --target cloud \\
        --out benchmarks/results/flip13/after.jsonl
    python benchmarks/flip13.py --pairs 12-47 --target cloud,mesh --variants app,shown \\
        --out benchmarks/results/flip13/shown.jsonl

``--normals faces`` scores the search's orientation with the faces' normals, as before the fix
(:func:`corrkit.map_scores.sample_normals`; a point cloud's are all zero).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from correction_common import Pair  # noqa: E402

CLOUD_DIR = Path("/tmp/flip13")


def load(i: int, j: int, target_kind: str) -> tuple[Pair, np.ndarray]:
    """The pair (target mesh or cloud) and the mirror ground truth's target rows."""
    from corrkit.datasets import load_dataset
    from corrkit.errors import ShapeWarning
    from corrkit.shape import Shape

    ds = load_dataset("faust_r", cache_shapes=False)
    a, b = f"tr_reg_{i:03d}", f"tr_reg_{j:03d}"
    source, tmesh = ds.load(a), ds.load(b)
    target = tmesh
    if target_kind == "cloud":
        CLOUD_DIR.mkdir(exist_ok=True)
        path = CLOUD_DIR / f"{b}.xyz"
        if not path.exists():
            np.savetxt(path, tmesh.vertices, fmt="%.7f")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ShapeWarning)
            target = Shape.load(path)
        assert target.n_vertices == tmesh.n_vertices
        assert np.allclose(target.vertices, tmesh.vertices, atol=1e-5)
    gs, gt = ds.ground_truth(a, b, shapes=(source, tmesh))
    _, gt_mirror = ds.ground_truth(a, b, symmetric=True, shapes=(source, tmesh))
    return Pair(f"{i:03d}-{j:03d}", source, target, gs, gt, None), gt_mirror


def search_summary(init) -> dict:
    s = init.info.get("search") or {}
    cands = s.get("candidates") or []
    sel = s.get("selected")
    out = {"label": s.get("label"), "n_candidates": len(cands), "warm_start": init.info.get("warm_start")}
    if cands:
        out["selected_summary"] = cands[sel] if sel is not None else None
        prev = [c for c in cands if str(c.get("label", "")).startswith("previous")]
        out["previous_summary"] = prev[0] if prev else None
    conf = s.get("confidence")
    if isinstance(conf, dict):
        out["confidence_keys"] = sorted(conf)
    return out


def run(i: int, j: int, target_kind: str, variants: tuple[str, ...] = ("app", "candidate")) -> dict:
    from corrkit.rematch import PairSession

    pair, gt_mirror = load(i, j, target_kind)

    def err(p2p):
        return round(1000 * pair.mean_error(p2p), 1)

    def mirror_err(p2p):
        D = pair.D
        e = D[pair.gt_source, p2p[gt_mirror]] / np.sqrt(pair.source.area)
        return round(1000 * float(e.mean()), 1)

    t = time.perf_counter()
    base = PairSession(pair.source, pair.target)
    base.prepare()
    start = list(base.rematch(None, full=True))[-1]
    conf0 = base.confidence(start)
    j0 = int(base.suggestions(start, 1, conf0)[0])
    src, tgt = pair.true_match(j0)
    lm = np.array([(src, tgt)])
    rec = {"pair": pair.name, "target": target_kind, "error0": err(start.p2p), "mirror0": mirror_err(start.p2p),
           "confidence0": round(float(conf0.mean()), 3), "suggested": j0, "landmark": [src, tgt],
           "search0": search_summary(start.init)}
    for variant in variants:
        s = PairSession(pair.source, pair.target)
        s.prepare()
        if variant == "candidate":
            s.previous = start
        rows = {}
        for r in s.rematch(lm, full=True, shown=start.p2p if variant == "shown" else None):
            rows[r.stage] = {"error": err(r.p2p), "mirror": mirror_err(r.p2p),
                             "confidence": round(float(s.confidence(r).mean()), 3),
                             "init_error": err(r.init.p2p), "init_mirror": mirror_err(r.init.p2p)}
        rows["search"] = search_summary(r.init)
        rec[variant] = rows
    rec["seconds"] = round(time.perf_counter() - t, 1)
    return rec


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", default="12-47")
    p.add_argument("--target", default="cloud")
    p.add_argument("--variants", default="app,candidate", help="app, candidate, shown (comma-separated)")
    p.add_argument("--normals", choices=("shape", "faces"), default="shape")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    if a.normals == "faces":
        from corrkit import map_scores
        from corrkit.geometry import vertex_normals

        map_scores.sample_normals = lambda shape, idx: vertex_normals(shape.vertices, shape.faces)[idx]
    done = set()
    if a.out.exists():
        done = {(r["pair"], r["target"]) for r in map(json.loads, a.out.read_text().splitlines()) if r}
    for spec in a.pairs.split(","):
        i, j = map(int, spec.split("-"))
        for kind in a.target.split(","):
            if (f"{i:03d}-{j:03d}", kind) in done:
                continue
            rec = run(i, j, kind, tuple(a.variants.split(",")))
            rec["normals"] = a.normals
            print(json.dumps(rec, default=str), flush=True)
            with a.out.open("a") as f:
                f.write(json.dumps(rec, default=str) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
