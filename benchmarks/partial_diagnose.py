"""Where partial-target matching loses accuracy: initial map, landmarks or refinement (training pairs).

For each training pair (source i, target j cut by the plane of ``partial_shapes.cut``), one JSON line
per variant with the error on the kept part after the initial map (``init``) and after partial-aware
IFM (``mean``), and the number of the 5 landmarks left on the cut:

- ``default``: the ``fmap`` initialiser with ``partial=auto`` (the partial functional map), then IFM;
- ``oracle_C``: IFM started from the ground-truth map's functional map (``k = 30`` on the part,
  ``ceil(30 / r)`` on the full source) and its part indicator: the refinement's own error floor;
- ``oracle_true``: the same with the true area fraction of the cut as the ratio;
- ``off_init``: the complete-shape initialiser (orientation term, hypothesis search) with
  ``partial=off``, its pointwise map turned into a slanted partial map, then partial-aware IFM;
- ``lm5``: the default with 5 landmarks all on the kept part (the surviving ones plus ground-truth
  vertices farthest from them): what the lost landmarks cost;
- ``two_pass``: the default, then IFM again from its map with the area ratio read off it;
- further variants (``--variants``, ';'-separated) pass parameters to the initialiser and IFM,
  e.g. ``init:partial_start=auto|ifm:k_max=80``. (The ``partial_passes=2`` rows of the records ran
  with a refiner option that lost and was removed.)

    python benchmarks/partial_diagnose.py --pairs 10 --out benchmarks/results/partial_diagnose.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from partial_shapes import cut_target_pair, kept_error  # noqa: E402

VARIANTS = ("default", "oracle_C", "off_init", "lm5")


def init_from_p2p(S, T, p2p: np.ndarray, rows: np.ndarray, partiality, k: int, landmarks):
    """A partial-target :class:`~corrkit.maps.InitialMap` from a pointwise map on the target ``rows``.

    ``C = Phi_N^+ Pi Phi_M`` in the full shape's unit area (:class:`corrkit.partial.CommonScale`),
    ``k`` functions on the part (the target) and ``ceil(k / r)`` on the source; the part indicator
    is where the rows land.
    """
    from corrkit.maps import InitialMap
    from corrkit.partial import PartIndicator, common_scale

    M, N = common_scale(S, T, partiality)
    kN, kM = partiality.sizes(k, S.n_vertices)
    phi_M, phi_N = M.eigenbasis(kM)[1], N.eigenbasis(kN)[1]
    w = np.zeros(N.n_vertices)
    w[rows] = N.mass[rows]
    C = phi_N.T @ (w[:, None] * phi_M[np.maximum(p2p, 0)])
    indicator = PartIndicator(M, partiality.ratio)
    eta = indicator.update(np.bincount(p2p[rows], weights=N.mass[rows], minlength=M.n_vertices))
    info = {"landmarks": landmarks, "partial": {"side": "target", "ratio": partiality.ratio}, "indicator": eta}
    return InitialMap(C=C, p2p=p2p, info=info)


def lm_on_part(i: int, j: int, kept: np.ndarray, inv_N: np.ndarray, lm: np.ndarray) -> np.ndarray:
    """5 landmarks on the kept part: the surviving ones, then ground-truth vertices farthest from them."""
    src, tgt = ic.gt_rows(i), ic.gt_rows(j)
    ok = inv_N[tgt] >= 0
    src, tgt = src[ok], inv_N[tgt[ok]]
    V = ic.load_shape(j).vertices[kept]
    chosen = [np.flatnonzero(tgt == t)[0] for t in lm[:, 1]]
    while len(chosen) < 5:
        d = np.min(np.linalg.norm(V[tgt][:, None] - V[tgt[chosen]][None], axis=2), axis=1) if chosen else \
            np.linalg.norm(V[tgt] - V[tgt].mean(0), axis=1)
        chosen.append(int(d.argmax()))
    return np.stack([src[chosen], tgt[chosen]], axis=1)


def run(variant: str, i: int, j: int, evaluator) -> dict:
    from corrkit.partial import detect_partiality
    from corrkit.pipeline import initial_map, refine

    M, T, kept, inv_N, lm, gt, fraction = cut_target_pair(i, j)
    ok = gt >= 0
    error = kept_error(evaluator, i, M, gt)

    t = time.perf_counter()
    # the defaults before this study (the partial functional map fit, one refinement pass)
    init_params: dict = {"partial": "auto", "partial_start": "pfm"}
    ifm_params: dict = {"partial": "auto"}
    use_lm = lm
    name = variant
    for part_spec in (variant.split("|") if ":" in variant else []):  # 'init:a=1,b=2|ifm:c=3'
        stage, spec = part_spec.split(":", 1)
        for item in spec.split(","):
            key, value = item.split("=")
            target = init_params if stage == "init" else ifm_params
            try:
                target[key] = float(value) if "." in value else int(value)
            except ValueError:
                target[key] = value
    if variant == "lm5":
        use_lm = lm_on_part(i, j, kept, inv_N, lm)
    if variant == "true_ratio":
        init_params["partial_ratio"] = fraction
    extra = {}
    if variant == "two_pass":  # default, then the ratio read off its map, then IFM again from that map
        from corrkit.partial import map_area_ratio

        init = initial_map(M, T, lm, "fmap", {**init_params, "partial_start": "pfm"})
        last = deque(refine(M, T, init, "ifm", ifm_params), maxlen=1)[0]
        extra["pass1"] = error(last.p2p)
        ratio = map_area_ratio(T, M, np.arange(T.n_vertices), last.p2p)
        extra.update(ratio=ratio, measured=T.area / M.area)
        part = detect_partiality(M, T, "target", ratio)
        ifm_params = {"partial": "target", "partial_ratio": ratio}  # given: one pass
        init = init_from_p2p(M, T, last.p2p, np.arange(T.n_vertices), part, 30, lm)
        variant = "_custom"
    if variant in ("oracle_C", "oracle_true", "off_init"):
        part = detect_partiality(M, T, "target", fraction if variant == "oracle_true" else None)
        ifm_params = {"partial": "target", "partial_ratio": part.ratio}
        if variant.startswith("oracle"):
            init = init_from_p2p(M, T, np.where(ok, gt, 0), np.flatnonzero(ok), part, 30, lm)
        else:
            plain = initial_map(M, T, lm, "fmap", {"partial": "off"})
            init = init_from_p2p(M, T, plain.p2p, np.arange(T.n_vertices), part, 30, lm)
    elif variant != "_custom":
        init = initial_map(M, T, use_lm, "fmap", init_params)
    e_init = error(init.p2p)
    refiner = ifm_params.pop("refiner", "ifm")
    last = deque(refine(M, T, init, refiner, ifm_params), maxlen=1)[0]
    rec = {"variant": name, "source": i, "target": j, "fraction": fraction, "landmarks": int(len(lm)),
           "used_landmarks": int(len(use_lm)), "init": e_init, "mean": error(last.p2p),
           "seconds": time.perf_counter() - t, **extra}
    return rec


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=10, help="first N random training pairs (ifm_common.train_pairs)")
    ap.add_argument("--variants", default=",".join(VARIANTS), help="';'-separated variants")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    out = Path(args.out)
    done = set()
    if out.is_file():
        done = {(r["variant"], r["source"], r["target"]) for r in map(json.loads, out.read_text().splitlines())}
    evaluator = ic.Evaluator()
    variants = args.variants.split(";") if ";" in args.variants else args.variants.split(",")
    for i, j in ic.train_pairs(args.pairs):
        for v in variants:
            if (v, i, j) in done:
                continue
            rec = run(v, i, j, evaluator)
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(f"{v:24s} {i:03d}->{j:03d} kept {rec['fraction']:.2f} lm {rec['landmarks']} init "
                  f"{1000 * rec['init']:6.1f} final {1000 * rec['mean']:6.1f} {rec['seconds']:5.1f} s", flush=True)


if __name__ == "__main__":
    main()
