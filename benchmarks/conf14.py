"""The map's confidence on point-cloud targets: maps of FAUST_r pairs as meshes and as vertex clouds.

Per pair and shape kind (``mesh``: mesh -> mesh; ``mc``: mesh -> vertex cloud of the target;
``cm``: vertex cloud of the source -> mesh; ``cc``: vertex cloud -> vertex cloud;
:func:`corrkit.derive.vertex_cloud`, cleaned indices equal the mesh's) and setting (``auto``: no
landmarks, the app's Run; ``lm5``: the pair's 5 landmarks), the full map of
:class:`corrkit.rematch.PairSession`, its error (mean geodesic error on the source *mesh*, 1e-3
sqrt(area)), its mean confidence, the search's kept (probe) confidence and escalation, and which
raw signals are silent (0 everywhere) or not finite. The map (p2p, C, landmarks) and the per-vertex
errors are saved to ``<out dir>/maps_<out stem>/<pair>_<kind>_<setting>.npz`` for
``benchmarks/conf14_signals.py`` (not committed: 4 MB per 90 maps, remade by the run).

    python benchmarks/conf14.py --pairs train15 --kinds mesh,mc,cc --settings auto \\
        --out benchmarks/results/conf14/maps.jsonl

``--signals before`` runs with the confidence signals of the branch point patched in
(``benchmarks/conf14_signals.py``), for a before/after of the search in one checkout.

Resumes: runs already in ``--out`` are skipped.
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
from correction_common import Pair, faust45  # noqa: E402

#: 15 training pairs: the 12 of benchmarks/flip13_auto.py (029-055 among them) and 3 more of
#: correction_common.TRAIN_PAIRS (one intra-subject, two across).
TRAIN15 = [(7, 9), (22, 29), (45, 47), (61, 68), (70, 76), (74, 78), (2, 10), (6, 46), (29, 55), (50, 70),
           (38, 74), (67, 72), (10, 17), (6, 76), (39, 45)]
SIGNALS = ("distortion", "residual", "commute", "fold", "stretch")
KINDS = {"mesh": ("mesh", "mesh"), "mc": ("mesh", "cloud"), "cm": ("cloud", "mesh"), "cc": ("cloud", "cloud")}


def pair_list(name: str) -> list[tuple[int, int]]:
    """``train15``, ``faust45`` (test: shapes 80-89) or explicit ``i-j,i-j``."""
    if name == "train15":
        return list(TRAIN15)
    if name == "faust45":
        return faust45()
    return [tuple(int(x) for x in p.split("-")) for p in name.split(",")]


class Shapes:
    """Each FAUST_r shape as a mesh and as its vertex cloud, made once (caches live on the objects)."""

    def __init__(self):
        from corrkit.datasets import load_dataset

        self.ds = load_dataset("faust_r", cache_shapes=False)
        self.cache: dict = {}

    def get(self, i: int, kind: str):
        key = (i, kind)
        if key not in self.cache:
            from corrkit.derive import vertex_cloud
            from corrkit.shape import Shape

            mesh = self.get(i, "mesh") if kind == "cloud" else self.ds.load(f"tr_reg_{i:03d}")
            self.cache[key] = Shape(vertex_cloud(mesh.vertices), None, f"cloud_{i:03d}") if kind == "cloud" else mesh
            if len(self.cache) > 16:
                self.cache.pop(next(iter(self.cache)))
        return self.cache[key]

    def pair(self, i: int, j: int) -> Pair:
        """The mesh pair with its ground truth and 5 landmarks (cleaned indices = the clouds')."""
        a, b = f"tr_reg_{i:03d}", f"tr_reg_{j:03d}"
        S, T = self.get(i, "mesh"), self.get(j, "mesh")
        gs, gt = self.ds.ground_truth(a, b, shapes=(S, T))
        return Pair(f"{i:03d}-{j:03d}", S, T, gs, gt, self.ds.landmarks(a, b, shapes=(S, T)))


def signal_summary(raw: dict[str, np.ndarray]) -> dict:
    """Per raw signal: share of exact zeros, non-finite count, mean (finite), max (finite)."""
    out = {}
    for k, v in raw.items():
        fin = np.isfinite(v)
        out[k] = {"zero": round(float((v == 0).mean()), 4), "nonfinite": int((~fin).sum()),
                  "mean": round(float(v[fin].mean()), 4) if fin.any() else None,
                  "max": round(float(v[fin].max()), 4) if fin.any() else None}
    return out


def run(shapes: Shapes, i: int, j: int, kind: str, setting: str, maps_dir: Path,
        init_params: dict | None = None) -> dict:
    from corrkit.confidence import confidence_features
    from corrkit.rematch import PairSession

    pair = shapes.pair(i, j)
    ks, kt = KINDS[kind]
    S, T = shapes.get(i, ks), shapes.get(j, kt)
    assert S.n_vertices == pair.source.n_vertices and T.n_vertices == pair.target.n_vertices
    lm = None if setting == "auto" else pair.landmarks
    t = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        session = PairSession(S, T, init_params=init_params, threads=1, fast_threads=1)
        r = list(session.rematch(lm, full=True))[-1]
        match_s = time.perf_counter() - t
        conf = session.confidence(r)
        raw = confidence_features(S, T, r.p2p, r.C, r.landmarks, which=SIGNALS)
    search = r.init.info.get("search") or {}
    record = search.get("confidence") or {}
    verts, err = pair.vertex_errors(r.p2p)
    np.savez_compressed(maps_dir / f"{pair.name}_{kind}_{setting}.npz", p2p=r.p2p, C=r.C,
                        landmarks=np.zeros((0, 2), np.int64) if lm is None else lm, verts=verts, err=err, conf=conf)
    esc = record.get("escalation")
    return {"pair": pair.name, "kind": kind, "setting": setting, "error": round(1000 * pair.mean_error(r.p2p), 1),
            "confidence": round(float(conf.mean()), 4), "label": search.get("label"),
            "kept": round(float(max(record["confidence"])), 4) if record.get("confidence") else None,
            "escalation": esc, "signals": signal_summary(raw), "match_s": round(match_s, 1),
            "warnings": sorted({f"{w.filename.split('/')[-1]}:{w.lineno} {w.message}" for w in caught})}


def main(argv: list[str] | None = None) -> int:
    from corrkit.threads import set_thread_budget

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", default="train15")
    ap.add_argument("--kinds", default="mesh,mc,cc")
    ap.add_argument("--settings", default="auto,lm5")
    ap.add_argument("--init-params", default=None,
                    help="JSON of initialiser parameters for a diagnostic run, e.g. '{\"escalate_below\": 0.75}'")
    ap.add_argument("--signals", default="now", choices=("now", "before"))
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    if a.signals == "before":
        from conf14_signals import PATCHED, old_signals

        from corrkit import confidence as cf

        old = old_signals()
        for name in PATCHED:
            setattr(cf, name, getattr(old, name))
    set_thread_budget(1)
    init_params = json.loads(a.init_params) if a.init_params else None
    maps_dir = a.out.parent / f"maps_{a.out.stem}"
    maps_dir.mkdir(parents=True, exist_ok=True)
    done = set()
    if a.out.exists():
        done = {(r["pair"], r["kind"], r["setting"]) for r in map(json.loads, a.out.read_text().splitlines()) if r}
    shapes = Shapes()
    for setting in a.settings.split(","):
        for i, j in pair_list(a.pairs):
            for kind in a.kinds.split(","):
                if (f"{i:03d}-{j:03d}", kind, setting) in done:
                    continue
                rec = run(shapes, i, j, kind, setting, maps_dir, init_params)
                rec["init_params"] = init_params
                rec["signals_of"] = a.signals
                with a.out.open("a") as fh:
                    fh.write(json.dumps(rec) + "\n")
                print(f"{rec['pair']} {kind:4s} {setting:4s} err {rec['error']:6.1f} conf {rec['confidence']:.3f} "
                      f"kept {rec['kept']} esc {bool(rec['escalation'])} {rec['match_s']} s {rec['warnings']}",
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
