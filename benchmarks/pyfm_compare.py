"""pyFM against corrkit on the same FAUST_r pairs, scored by the same evaluation, in one run.

Needs the pyFM library (MIT), which corrkit does not depend on::

    pip install pyfmaps        # import name: pyFM

For every pair (source = the lower-numbered shape) and setting (``landmarks``: the 5 ground-truth
landmarks, ``.vts`` rows 1, 4537, 307, 3, 783; ``auto``: none) this runs

- corrkit: the ``fmap`` initial map and the refiners given by ``--methods`` (default
  ``init,zoomout``: ZoomOut to k = 100), through :func:`corrkit.bench.bench_pair`;
- pyFM: ``TriMesh`` built from *the same cleaned vertex and face arrays* that corrkit uses (so
  landmark and ground-truth indices agree), ``mesh.process(k_process)``, ``preprocess`` (WKS,
  landmark WKS), ``fit(K=(20, 20))``, ``get_p2p`` (the initial map), and
  ``refine.mesh_zoomout_refine`` 20 -> 100 (80 steps of 1) with ``return_p2p`` (the ZoomOut map).

pyFM runs with 1 BLAS thread and ``n_jobs=1``, as for the reference figures it is compared with; corrkit
runs as ``corrkit match`` does (its own per-stage thread settings) unless ``--threads`` is given.
Both are scored by :func:`corrkit.bench.score_map` with the same cached heat-method geodesics.

Example (the side-by-side table of docs/studies/results.md, first 20 pairs for pyFM's ZoomOut)::

    python benchmarks/pyfm_compare.py --json pyfm_compare.json --pyfm-zoomout-pairs 20

pyFM's parameters default to its own defaults except ``K=(20, 20)`` and ``w_orient`` (0 with
landmarks, 1 in the automatic setting, where pyFM needs it to resolve symmetric flips); change them
with ``--pyfm-preprocess name=value`` and ``--pyfm-fit name=value``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from corrkit import bench
from corrkit.datasets import LANDMARK_ROWS, CorrespondenceDataset
from corrkit.threads import blas_threads


def _value(text: str) -> Any:
    """Parse a command-line value: int, float, bool, None, tuple 'a,b', or string."""
    low = text.strip().lower()
    if low in ("none", "null"):
        return None
    if low in ("true", "false"):
        return low == "true"
    if "," in text:
        return tuple(_value(t) for t in text.split(","))
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def _kv(items: list[str] | None) -> dict[str, Any]:
    out = {}
    for item in items or ():
        key, _, value = item.partition("=")
        out[key.strip()] = _value(value)
    return out


def run_pyfm(source, target, landmarks, k_process: int, preprocess: dict, fit: dict, zoomout_to: int | None
             ) -> dict[str, Any]:
    """pyFM on one pair with 1 thread: returns maps (target -> source) and stage seconds."""
    import pyFM.refine
    from pyFM.functional import FunctionalMapping
    from pyFM.mesh import TriMesh

    out: dict[str, Any] = {"stages": {}}
    with blas_threads(1):
        t = time.perf_counter()
        model = FunctionalMapping(TriMesh(source.vertices.copy(), source.faces.copy()),
                                  TriMesh(target.vertices.copy(), target.faces.copy()))
        model.mesh1.process(k_process)
        model.mesh2.process(k_process)
        out["stages"]["eigenbasis"] = time.perf_counter() - t
        t = time.perf_counter()
        model.preprocess(k_process=k_process, landmarks=landmarks, **preprocess)
        out["stages"]["descriptors"] = time.perf_counter() - t
        t = time.perf_counter()
        model.fit(**fit)
        p2p = model.get_p2p(n_jobs=1)
        out["stages"]["fit"] = time.perf_counter() - t
        out["init"] = np.asarray(p2p)
        out["k0"] = model.FM_12.shape
        if zoomout_to is not None:
            k0 = min(model.FM_12.shape)
            t = time.perf_counter()
            _, p2p_zo = pyFM.refine.mesh_zoomout_refine(model.FM_12, model.mesh1, model.mesh2,
                                                        nit=zoomout_to - k0, step=1, return_p2p=True, n_jobs=1)
            out["stages"]["zoomout"] = time.perf_counter() - t
            out["zoomout"] = np.asarray(p2p_zo)
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the comparison; print both tables and the ratios; optionally write JSON."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", default="faust_r")
    p.add_argument("--pairs", help="pair list file (default: the 45 pairs among shapes 80-89)")
    p.add_argument("--limit", type=int, help="first N pairs only")
    p.add_argument("--settings", default="landmarks,auto")
    p.add_argument("--landmark-rows", default=",".join(map(str, LANDMARK_ROWS)),
                   help="0-based .vts rows used as landmarks (default 1,4537,307,3,783)")
    p.add_argument("--methods", default="init,zoomout", help="corrkit methods (see corrkit bench)")
    p.add_argument("--init-set", action="append", help="corrkit initialiser parameter name=value")
    p.add_argument("--threads", type=int, help="BLAS threads in every corrkit stage (default: as corrkit match)")
    p.add_argument("--pyfm-k-process", type=int, default=200, help="pyFM eigenpairs (default 200)")
    p.add_argument("--pyfm-k", type=int, default=20, help="pyFM initial map size K (default 20)")
    p.add_argument("--pyfm-zoomout-to", type=int, default=100, help="pyFM ZoomOut final size (default 100)")
    p.add_argument("--pyfm-zoomout-pairs", type=int, help="run pyFM ZoomOut on the first N pairs only")
    p.add_argument("--pyfm-preprocess", action="append", help="pyFM preprocess() parameter name=value")
    p.add_argument("--pyfm-fit", action="append", help="pyFM fit() parameter name=value")
    p.add_argument("--no-pyfm", action="store_true", help="corrkit only (e.g. to check the harness)")
    p.add_argument("--json", help="write everything as JSON")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)

    settings = [s for s in args.settings.split(",") if s]
    rows = [int(r) for r in args.landmark_rows.split(",")]
    dataset = CorrespondenceDataset(args.dataset, cache_shapes=False)
    pairs = dataset.read_pairs(args.pairs) if args.pairs else dataset.bench_pairs()
    if args.limit:
        pairs = pairs[: args.limit]
    methods = bench.parse_methods(args.methods)
    ours_labels = [m.label for m in methods]
    init_params = {s: bench._kv(args.init_set) for s in settings}
    pre = _kv(args.pyfm_preprocess)
    fit_user = _kv(args.pyfm_fit)
    geodesics = bench.GeodesicCache()
    ours_records, pyfm_records = [], []
    t_run = time.perf_counter()
    for i, pair in enumerate(pairs, 1):
        rec = bench.bench_pair(dataset, pair, methods, settings, "fmap", init_params, rows,
                               geodesics, curves=False, threads=args.threads)
        ours_records.append(rec)
        line = {s: f"{s}: ours " + _means(rec["settings"][s]["methods"]) for s in settings}
        if not args.no_pyfm:
            source, target = dataset.load(pair[0]), dataset.load(pair[1])
            gs, gt = dataset.ground_truth(*pair, shapes=(source, target))
            try:
                gt_sym = dataset.vts(pair[1], symmetric=True, shape=target)
            except Exception:
                gt_sym = None
            D = geodesics.get(source)
            lm = dataset.landmarks(*pair, rows, shapes=(source, target))
            prec: dict[str, Any] = {"source": pair[0], "target": pair[1], "settings": {}}
            do_zo = args.pyfm_zoomout_pairs is None or i <= args.pyfm_zoomout_pairs
            for s in settings:
                fit = {"K": (args.pyfm_k, args.pyfm_k), "w_orient": 0.0 if s == "landmarks" else 1.0, **fit_user}
                res = run_pyfm(source, target, lm if s == "landmarks" else None, args.pyfm_k_process, pre, fit,
                               args.pyfm_zoomout_to if do_zo else None)
                st = res["stages"]
                base = st["eigenbasis"] + st["descriptors"] + st["fit"]
                block: dict[str, Any] = {"initial_map": st["descriptors"] + st["fit"],
                                         "descriptors": st["descriptors"], "eigenbasis": st["eigenbasis"],
                                         "methods": {}}
                sc = bench.score_map(res["init"], source, target, gs, gt, D, gt_sym)
                sc.update(refinement=0.0, total=base)
                block["methods"]["init"] = sc
                if "zoomout" in res:
                    sc = bench.score_map(res["zoomout"], source, target, gs, gt, D, gt_sym)
                    sc.update(refinement=st["zoomout"], total=base + st["zoomout"])
                    block["methods"]["zoomout"] = sc
                prec["settings"][s] = block
                line[s] += ", pyFM " + _means(block["methods"])
            # pyFM stages are per setting (it recomputes everything); record the landmark one.
            first = prec["settings"][settings[0]]
            prec["stages"] = {"load": rec["stages"]["load"], "laplacian": 0.0, "eigenbasis": first["eigenbasis"]}
            pyfm_records.append(prec)
        if not args.quiet:
            print(f"[{i}/{len(pairs)}] {pair[0]} -> {pair[1]}: " + "; ".join(line.values()),
                  file=sys.stderr, flush=True)

    print("corrkit")
    ours = bench.summarize(ours_records, settings, ours_labels)
    print(bench.format_table(ours, settings, ours_labels))
    result: dict[str, Any] = {"pairs": [list(p) for p in pairs], "settings": settings,
                              "environment": bench.environment(), "corrkit": {"summary": ours},
                              "wall_seconds": None}
    if pyfm_records:
        import pyFM

        theirs = bench.summarize(pyfm_records, settings, ["init", "zoomout"])
        print("\npyFM " + getattr(pyFM, "__version__", "") + " (1 BLAS thread, n_jobs=1; 'laplacian' is inside "
              "'eigenbasis'; pyFM's stages are recomputed for each setting)")
        print(bench.format_table(theirs, settings, ["init", "zoomout"]))
        result["pyfm"] = {"summary": theirs, "preprocess": pre, "fit": fit_user, "k": args.pyfm_k,
                          "k_process": args.pyfm_k_process, "version": getattr(pyFM, "__version__", None)}
        print("\nratios on the pairs where both ran (corrkit / pyFM; < 1 means corrkit is better or faster)")
        ratios = {}
        for s in settings:
            for ours_label, their_label in (("init", "init"), (_zoomout_label(ours_labels), "zoomout")):
                if ours_label is None:
                    continue
                pairs_both = [j for j, r in enumerate(pyfm_records) if their_label in r["settings"][s]["methods"]]
                if not pairs_both:
                    continue
                o = [ours_records[j]["settings"][s]["methods"][ours_label] for j in pairs_both]
                t = [pyfm_records[j]["settings"][s]["methods"][their_label] for j in pairs_both]
                err = _ratio(np.mean([x["mean"] for x in o]), np.mean([x["mean"] for x in t]))
                sec = _ratio(np.median([x["total"] for x in o]), np.median([x["total"] for x in t]))
                ratios[f"{s}/{ours_label}"] = {"pairs": len(pairs_both), "error_ratio": float(err),
                                               "time_ratio": float(sec),
                                               "ours_mean": float(np.mean([x["mean"] for x in o])),
                                               "pyfm_mean": float(np.mean([x["mean"] for x in t])),
                                               "ours_seconds": float(np.median([x["total"] for x in o])),
                                               "pyfm_seconds": float(np.median([x["total"] for x in t]))}
                r = ratios[f"{s}/{ours_label}"]
                print(f"  {s:<10} {ours_label:<12} vs pyFM {their_label:<8} ({len(pairs_both)} pairs): "
                      f"error {r['ours_mean'] * 1e3:.1f} / {r['pyfm_mean'] * 1e3:.1f} = {err:.2f}x, "
                      f"time per pair {r['ours_seconds']:.2f} / {r['pyfm_seconds']:.2f} s = {sec:.2f}x")
        result["ratios"] = ratios
        result["pyfm"]["per_pair"] = pyfm_records
    result["corrkit"]["per_pair"] = ours_records
    result["wall_seconds"] = time.perf_counter() - t_run
    if args.json:
        Path(args.json).write_text(json.dumps(bench._jsonable(result), indent=1))
    return 0


def _ratio(a: float, b: float) -> float:
    return float(a / b) if b > 0 else float("nan")


def _means(methods: dict[str, Any]) -> str:
    return " ".join(f"{k}={v['mean'] * 1e3:.1f}" for k, v in methods.items())


def _zoomout_label(labels: list[str]) -> str | None:
    for lab in labels:
        if lab.split(":")[0] == "zoomout":
            return lab
    return None


if __name__ == "__main__":
    raise SystemExit(main())
