"""Refiner variants for partial targets from one fixed start (issue 14, training plane cuts).

The start (the default :func:`corrkit.partial_init.geodesic_initial_map`, start hypotheses and all) is
computed once per cut and kept (``--starts DIR``, outside the repository); then partial-aware IFM
runs from it under each variant (``--variants``), one JSON line per (cut, variant) with the error on
the kept part (ground truth), the ratio used, and per state its error and the ground-truth-free
score of :mod:`corrkit.partial_select` (``--scores``; for rules that keep the best state, read
offline by ``--report``). The variants:

- ``default``: the product's IFM (run through :func:`partial_variants.variant_ifm`, state for state
  the product's);
- ``kl<t>``: unbalanced (KL-relaxed) Sinkhorn marginal on the full shape, exponent ``t = rho / (rho
  + eps)`` (Chizat et al. 2018; ``t = 1`` is balanced; :mod:`partial_variants`);
- ``reratio<n>``: the area ratio re-read off the current map every ``n`` outer steps
  (:func:`corrkit.partial.map_area_ratio`, raised by the margin as the start's; :mod:`partial_variants`);
- ``reratio<n>up``: the same, but the ratio never goes below the start's (too small an indicator
  costs more than too large a one);
- ``ratio<f>``: the start's ratio multiplied by ``f`` (a wrong ratio: what a variant must survive);
- combinations joined by ``+``.

    python benchmarks/partial_refine_study.py --pairs 20 --starts /tmp/starts --only-starts
    python benchmarks/partial_refine_study.py --pairs 20 --starts /tmp/starts --variants default,kl0.5 \\
        --out benchmarks/results/partial_refine_train.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from partial_shapes import cut_target_pair, kept_error  # noqa: E402


def start_of(i: int, j: int, folder: Path, M, T, lm) -> tuple[np.ndarray, float, str, float]:
    """``(start map cut vertex -> source vertex, ratio, start name, seconds)``, computed once and kept."""
    import partial_shapes

    tag = "" if partial_shapes.CUT == "plane" else f"{partial_shapes.CUT}_"
    path = folder / f"start_{tag}{i:03d}_{j:03d}.npz"
    if path.is_file():
        z = np.load(path)
        return z["p2p"], float(z["ratio"]), str(z["name"]), float(z["seconds"])
    from corrkit.partial import Partiality
    from corrkit.partial_init import geodesic_initial_map

    t = time.perf_counter()
    init = geodesic_initial_map(M, T, lm, Partiality("target", T.area / M.area), 30)
    seconds = time.perf_counter() - t
    p2p = np.asarray(init.p2p, dtype=np.int64)
    ratio = float(init.info["partial"]["ratio"])
    np.savez(path, p2p=p2p, ratio=ratio, name=str(init.info.get("start")), seconds=seconds)
    return p2p, ratio, str(init.info.get("start")), seconds


def parse(variant: str) -> tuple[dict, float]:
    """``(partial_variants.variant_ifm keyword arguments, ratio factor)`` of a variant name."""
    kw: dict = {}
    factor = 1.0
    for part in variant.split("+"):
        if part == "default":
            continue
        if part.startswith("kl"):
            kw["relax"] = float(part[2:])
        elif part.startswith("reratio"):
            kw["reratio"] = int(part[7:].removesuffix("up"))
            kw["upward"] = part.endswith("up")
        elif part.startswith("ratio"):
            factor = float(part[5:])
        else:
            raise SystemExit(f"unknown variant {part!r}")
    return kw, factor


def run_variant(M, T, lm, start: np.ndarray, ratio: float, variant: str, error, scorer) -> dict:
    """One IFM run from ``start``; per-state errors (and scores with a ``scorer``)."""
    from partial_variants import variant_ifm

    from corrkit.partial import Partiality
    from corrkit.partial_refine import init_from_map

    kw, factor = parse(variant)
    r = float(min(ratio * factor, 1.0))
    t = time.perf_counter()
    init = init_from_map(M, T, start, Partiality("target", r), 30, lm)
    states = []
    for st in variant_ifm(M, T, init, "target", r, **kw):
        p2p = np.asarray(st.p2p)
        row = {"step": st.step, "k": st.k, "error": error(p2p), "ratio": st.info.get("partial_ratio")}
        if scorer is not None:
            row.update(score=scorer(p2p), orient=scorer.orientation(p2p))
        states.append(row)
    return {"mean": states[-1]["error"], "ratio_start": r, "ratio_end": states[-1]["ratio"], "states": states,
            "seconds": time.perf_counter() - t}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=20, help="the first N of ifm_common.train_pairs")
    ap.add_argument("--skip", type=int, default=0, help="leave out the first N pairs")
    ap.add_argument("--only-landmarks", type=int, default=0, help="only cuts keeping this many landmarks")
    ap.add_argument("--starts", required=True, help="folder of the kept starts (outside the repository)")
    ap.add_argument("--only-starts", action="store_true")
    ap.add_argument("--variants", default="default")
    ap.add_argument("--scores", default="", help="variants whose every state is scored (ground-truth free)")
    ap.add_argument("--cut", default="plane", choices=("plane", "holes"))
    ap.add_argument("--out")
    args = ap.parse_args(argv)
    import partial_shapes

    partial_shapes.CUT = args.cut
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    folder = Path(args.starts)
    folder.mkdir(parents=True, exist_ok=True)
    out = Path(args.out) if args.out else None
    done = set()
    if out is not None and out.is_file():
        done = {(r["variant"], r["source"], r["target"]) for r in map(json.loads, out.read_text().splitlines())}
    evaluator = ic.Evaluator()
    for i, j in ic.train_pairs(args.pairs)[args.skip:]:
        M, T, _, _, lm, gt, fraction = cut_target_pair(i, j)
        if len(lm) < 2 or (args.only_landmarks and len(lm) != args.only_landmarks):
            continue
        start, ratio, name, start_s = start_of(i, j, folder, M, T, lm)
        error = kept_error(evaluator, i, M, gt)
        print(f"{i:03d}->{j:03d} lm {len(lm)} kept {fraction:.2f} ratio {ratio:.3f} start {name} "
              f"{1000 * error(start):.1f} ({start_s:.1f} s)", flush=True)
        if args.only_starts:
            continue
        scorer = None
        scored = set(args.scores.split(",")) - {""}
        if scored:
            from corrkit.partial_select import MapDistortion

            scorer = MapDistortion(T, M, lm_part=lm[:, 1], lm_full=lm[:, 0])
        for variant in args.variants.split(","):
            if (variant, i, j) in done:
                continue
            sc = scorer if variant in scored else None
            rec = {"variant": variant, "cut": args.cut, "source": i, "target": j, "fraction": fraction,
                   "landmarks": int(len(lm)),
                   "start": name, "start_error": error(start), "start_score": None}
            if sc is not None:
                rec["start_score"], rec["start_orient"] = sc(start), sc.orientation(start)
            rec.update(run_variant(M, T, lm, start, ratio, variant, error, sc))
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(f"  {variant:24s} {1000 * rec['mean']:6.1f}  ratio {rec['ratio_start']:.3f}->"
                  f"{rec['ratio_end']:.3f} {rec['seconds']:5.1f} s", flush=True)


if __name__ == "__main__":
    main()
