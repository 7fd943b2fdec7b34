"""Whole-body flips of plane-cut partial targets: training analogues of the test's shape-87 cuts (round 15).

The test's worst plane cuts are whole-body flips of one pose-7 target (shape 87, 2 landmarks left on
the cut). The benchmark cuts each shape with one seed, and no training cut flipped (round 9). Here
pose-6/7 training targets (6, 7, 16, 17, ..., 76, 77) are cut with several planes (seeds), and the
cuts that keep ``--only-landmarks`` landmarks are matched by the product (``fmap partial=auto``,
``ifm partial=auto``) from a few sources each. One JSON line per (source, cut) records the start's and
the result's error on the kept part, the ``flip`` error (the result composed with the source's own
left-right symmetry, :func:`partial_spectral.full_symmetries`' self-map of least distortion: small
when the result is a whole-body mirror image), the start hypotheses' scores and the keep-start check.
The maps go to ``--maps DIR`` (outside the repository) for offline variants.

Cut seeds: cut ``c`` of target ``t`` uses the seed ``t + 100000 c`` (c = 0: the benchmark's cut) for
the plane's normal and the kept fraction (as :func:`partial_shapes.cut`); ``--seed-of S`` uses the
seed ``S`` for every target instead (the same plane normal and fraction on every target).

    python benchmarks/plane15_flips.py --seeds 0,1,2,3 --out benchmarks/results/plane15/flips_train.jsonl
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
from partial_shapes import kept_error  # noqa: E402
from point_clouds import correspondence_lines  # noqa: E402

#: Pose-6/7 training shapes (FAUST: shape = 10 subject + pose); test shape 87 is pose 7.
POSE67 = tuple(10 * s + p for s in range(8) for p in (6, 7))
#: A result over this error (sqrt(area)) whose flip error is smaller counts as a whole-body flip.
FLIP_ERROR = 0.1


#: ``--cut``: 'plane' (the benchmark's plane recipe) or 'holes' (its three geodesic balls).
CUT = "plane"


def cut_with_seed(t: int, seed: int):
    """``(Shape, kept, fraction)``: target ``t`` cut by the benchmark's recipe (:data:`CUT`) with ``seed``."""
    from corrkit.derive import cut_by_plane, cut_holes
    from corrkit.shape import Shape

    mesh = ic.load_shape(t)
    fraction = 0.6 + 0.2 * float(np.random.default_rng(10_000 + seed).random())
    if CUT == "holes":
        V, F, kept = cut_holes(mesh.vertices, mesh.faces, fraction, holes=3, seed=seed)
    else:
        V, F, kept = cut_by_plane(mesh.vertices, mesh.faces, fraction, seed=seed)
    return Shape(V, F, f"cut_{t:03d}_{seed}"), kept, fraction


def cut_pair(i: int, t: int, seed: int):
    """Source i against target t cut with ``seed``: ``(M, T, lm, gt, fraction)`` (as ``cut_target_pair``)."""
    M = ic.load_shape(i)
    T, kept, fraction = cut_with_seed(t, seed)
    inv = -np.ones(ic.load_shape(t).n_vertices, np.int64)
    inv[kept] = np.arange(len(kept))
    lm = ic.landmarks(i, t)
    lm = np.stack([lm[:, 0], inv[lm[:, 1]]], axis=1)
    lm = lm[lm[:, 1] >= 0]
    return M, T, lm, correspondence_lines(i, t)[kept], fraction


_SYMMETRY: dict[int, np.ndarray] = {}


def left_right(i: int) -> np.ndarray:
    """Source i's self-map of least distortion (its left-right symmetry), cached."""
    from partial_spectral import full_symmetries

    if i not in _SYMMETRY:
        found = full_symmetries(ic.load_shape(i))
        _SYMMETRY[i] = found[0][1] if found else np.arange(ic.load_shape(i).n_vertices)
    return _SYMMETRY[i]


def run_one(i: int, t: int, seed: int, evaluator, maps: Path, ifm: dict | None = None,
            fmap: dict | None = None) -> dict:
    """The product (or with ``fmap``'s / ``ifm``'s extra values) on source i and target t cut with ``seed``."""
    from corrkit.pipeline import run_match

    M, T, lm, gt, fraction = cut_pair(i, t, seed)
    error = kept_error(evaluator, i, M, gt)
    sigma = left_right(i)
    t0 = time.perf_counter()
    result = run_match(M, T, lm, "fmap", {"partial": "auto", **(fmap or {})}, "ifm",
                       {"partial": "auto", **(ifm or {})}, threads=1)
    seconds = time.perf_counter() - t0
    start = np.asarray(result.init.p2p, dtype=np.int64)
    final = np.asarray(result.p2p, dtype=np.int64)
    info = result.final.info
    rec = {"source": i, "target": t, "seed": seed, "cut": CUT, "landmarks": int(len(lm)), "fraction": fraction,
           "seconds": seconds, "start_name": result.init.info.get("start"),
           "hypotheses": result.init.info.get("hypotheses"), "start_check": info.get("start_check"),
           "ratio": info.get("partial_ratio"), "start": error(start), "start_flip": error(sigma[start]),
           "mean": error(final), "flip": error(sigma[final])}
    rec["flipped"] = bool(rec["mean"] > FLIP_ERROR and rec["flip"] < rec["mean"])
    maps.mkdir(parents=True, exist_ok=True)
    tag = "" if not (ifm or fmap) else "_" + "_".join(f"{k}-{v}" for k, v in {**(fmap or {}), **(ifm or {})}.items())
    np.savez(maps / f"maps_{CUT}_{i:03d}_{t:03d}_{seed}{tag}.npz", start=start, final=final)
    return rec


def plan(targets, seeds, seed_of: int | None, only: int, per_cut: int, same_subject: bool) -> list[tuple]:
    """``[(source, target, seed)]``: every cut with ``only`` landmarks (0: any) and its sources."""
    rng = np.random.default_rng(15)
    out = []
    for t in targets:
        for c in seeds:
            seed = seed_of if seed_of is not None else t + 100_000 * c
            _, T, lm, _, _ = cut_pair(0, t, seed)
            if only and len(lm) != only:
                continue
            pool = [s for s in range(10 * (t // 10), 10 * (t // 10) + 10)] if same_subject else list(range(80))
            pool = [s for s in pool if s != t]
            for i in rng.choice(pool, min(per_cut, len(pool)), replace=False):
                out.append((int(i), int(t), int(seed)))
            if seed_of is not None:
                break
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--targets", default=",".join(map(str, POSE67)))
    ap.add_argument("--seeds", default="0,1,2,3", help="cut seeds c (seed t + 100000 c)")
    ap.add_argument("--seed-of", type=int, default=None, help="one seed for every target's cut instead")
    ap.add_argument("--only-landmarks", type=int, default=2)
    ap.add_argument("--per-cut", type=int, default=2, help="sources per cut")
    ap.add_argument("--same-subject", action="store_true", help="sources of the target's subject (as 80-86 -> 87)")
    ap.add_argument("--ifm", default="{}", help="extra IFM values (JSON)")
    ap.add_argument("--fmap", default="{}",
                    help="extra initialiser values (JSON), e.g. '{\"partial_hypotheses\": \"branched\"}'")
    ap.add_argument("--from", dest="records", default=None,
                    help="run the (source, target, seed) of these records instead of the plan")
    ap.add_argument("--cut", default="plane", choices=("plane", "holes"))
    ap.add_argument("--maps", default="/tmp/plane15")
    ap.add_argument("--dry", action="store_true", help="print the plan only")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    global CUT
    CUT = args.cut
    targets = [int(v) for v in args.targets.split(",")]
    seeds = [int(v) for v in args.seeds.split(",")]
    if args.records:
        records = map(json.loads, Path(args.records).read_text().splitlines())
        todo = [(r["source"], r["target"], r["seed"]) for r in records]
    else:
        todo = plan(targets, seeds, args.seed_of, args.only_landmarks, args.per_cut, args.same_subject)
    print(f"{len(todo)} runs", flush=True)
    if args.dry:
        print(todo)
        return
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    done = ic.recorded_keys(out, lambda r: (r["source"], r["target"], r["seed"]))
    evaluator = ic.Evaluator()
    for i, t, seed in todo:
        if (i, t, seed) in done:
            continue
        rec = run_one(i, t, seed, evaluator, Path(args.maps), json.loads(args.ifm), json.loads(args.fmap))
        with out.open("a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(f"{i:03d}->{t:03d} seed {seed} lm {rec['landmarks']} start {1000 * rec['start']:6.1f} "
              f"final {1000 * rec['mean']:6.1f} flip {1000 * rec['flip']:6.1f}{' FLIP' if rec['flipped'] else ''} "
              f"{rec['start_name']} {rec['seconds']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
