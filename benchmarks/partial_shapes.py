"""Partial shapes on FAUST_r: partial-aware IFM and ZoomOut against the plain ones (5 landmarks).

For each pair (source i, target j):

- **partial target**: target j cut by a random plane (seed j) to a fraction of its area drawn in
  [0.6, 0.8] (:func:`corrkit.derive.cut_by_plane`; ``--cut holes``: three geodesic balls removed
  instead, :func:`corrkit.derive.cut_holes`); IFM and ZoomOut with ``partial="auto"`` (the
  partial functional map, slanted sizes, part indicator, partial Sinkhorn marginals) and with
  ``partial="off"`` (the complete-shape methods). Error: the geodesic error on the source mesh, in
  units of sqrt(area), of every kept target vertex (the kept part), to compare with the full pair's
  error (``mesh`` rows of ``point_clouds.py`` on the same pairs).
- **partial source**: source i cut the same way (seed i), IFM ``partial="auto"`` onto the full
  target; precision and recall of the ``-1`` marks (a target vertex has no counterpart when its
  ground-truth source vertex was cut away) and the error on the target vertices matched correctly
  as having a counterpart.

Landmarks on a removed vertex are dropped. One thread; results appended per run (resumes).

    python benchmarks/partial_shapes.py --pairs test --every 5 --out benchmarks/results/partial_test.jsonl
    python benchmarks/partial_shapes.py --pairs test --cut holes --runs target:ifm:auto --out ...holes.jsonl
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
from point_clouds import correspondence_lines  # noqa: E402

RUNS = ("target:ifm:auto", "target:ifm:off", "target:zoomout:auto", "target:zoomout:off", "source:ifm:auto")


CUT = "plane"  # --cut: 'plane' (cut_by_plane) or 'holes' (3 geodesic balls, cut_holes)
#: Added to every cut's seeds (0: the benchmark's cuts); studies set it for other cuts of the same shapes.
CUT_SEED = 0


def cut(i: int, kind: str | None = None):
    """``(Shape of the cut, kept original vertices, fraction)`` of shape i (plane or holes, seed i;
    :data:`CUT_SEED` ``c`` adds ``100000 c`` to the seeds)."""
    from corrkit.derive import cut_by_plane, cut_holes
    from corrkit.shape import Shape

    kind = kind or CUT
    mesh = ic.load_shape(i)
    seed = i + 100_000 * CUT_SEED
    fraction = 0.6 + 0.2 * float(np.random.default_rng(10_000 + seed).random())
    if kind == "holes":
        V, F, kept = cut_holes(mesh.vertices, mesh.faces, fraction, holes=3, seed=seed)
    else:
        V, F, kept = cut_by_plane(mesh.vertices, mesh.faces, fraction, seed=seed)
    return Shape(V, F, f"cut_{i:03d}"), kept, fraction


def cut_target_pair(i: int, j: int):
    """Source i against the cut of target j: ``(M, T, kept, inv, lm, gt, fraction)``.

    ``kept`` are T's original vertices of j, ``inv`` maps j's vertices to T's (-1: cut away),
    ``lm`` the benchmark landmarks that survive the cut as ``[source, cut vertex]`` rows, and ``gt``
    the original source vertex of every cut vertex (-1: no ground truth).
    """
    M = ic.load_shape(i)
    T, kept, fraction = cut(j)
    inv = -np.ones(ic.load_shape(j).n_vertices, np.int64)
    inv[kept] = np.arange(len(kept))
    lm = ic.landmarks(i, j)
    lm = np.stack([lm[:, 0], inv[lm[:, 1]]], axis=1)
    lm = lm[lm[:, 1] >= 0]
    return M, T, kept, inv, lm, correspondence_lines(i, j)[kept], fraction

def kept_error(evaluator, i: int, M, gt: np.ndarray):
    """``error(p2p)``: the mean geodesic error on source i (unit sqrt(area)) of the cut vertices with
    a ground truth ``gt`` (>= 0), for a map cut vertex -> source vertex."""
    ok = gt >= 0
    D = evaluator.distances(i)
    scale = 1 / np.sqrt(M.area)

    def error(p2p: np.ndarray) -> float:
        return float((D[gt[ok], p2p[ok]] * scale).mean())

    return error

def records_by_pair(path) -> dict[tuple[int, int], list[dict]]:
    """The JSON-lines records of ``path`` grouped by ``(source, target)``, in file order."""
    pairs: dict[tuple[int, int], list[dict]] = {}
    for line in Path(path).read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            pairs.setdefault((r["source"], r["target"]), []).append(r)
    return pairs


def run_training_cuts(args, run_pair, describe) -> None:
    """Run ``run_pair(i, j) -> [records]`` over the training pairs ``ic.train_pairs(args.pairs)[args.skip:]``
    whose cut keeps ``args.only_landmarks`` landmarks (0: every cut), appending the records to the
    JSON-lines file ``args.out`` and printing ``describe(records)`` per pair; pairs already in the file
    are skipped, so a cut-off study resumes where it stopped. One BLAS thread."""
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    out = Path(args.out)
    done = ic.recorded_keys(out, lambda r: (r["source"], r["target"]))
    for i, j in ic.train_pairs(args.pairs)[args.skip:]:
        if (i, j) in done:
            continue
        if args.only_landmarks and len(cut_target_pair(i, j)[4]) != args.only_landmarks:
            continue
        recs = run_pair(i, j)
        with out.open("a") as fh:
            for rec in recs:
                fh.write(json.dumps(rec) + "\n")
        print(f"{i:03d}->{j:03d} lm {recs[0]['landmarks']} " + describe(recs), flush=True)



def run(kind: str, i: int, j: int, evaluator) -> dict:
    from corrkit.pipeline import run_match

    side, refiner, mode = kind.split(":")
    M, N = ic.load_shape(i), ic.load_shape(j)
    lm = ic.landmarks(i, j)
    truth = correspondence_lines(i, j)  # original source vertex of every original target vertex
    if side == "target":
        T, kept, fraction = cut(j)
        S, orig_M, orig_N = M, np.arange(M.n_vertices), kept
    else:
        S, kept, fraction = cut(i)
        T, orig_M, orig_N = N, kept, np.arange(N.n_vertices)
    inv_M = -np.ones(M.n_vertices, np.int64)
    inv_M[orig_M] = np.arange(len(orig_M))
    inv_N = -np.ones(N.n_vertices, np.int64)
    inv_N[orig_N] = np.arange(len(orig_N))
    lm = np.stack([inv_M[lm[:, 0]], inv_N[lm[:, 1]]], axis=1)
    lm = lm[(lm >= 0).all(axis=1)]
    t = time.perf_counter()
    result = run_match(S, T, lm, "fmap", {"partial": mode}, refiner, {"partial": mode}, threads=1)
    seconds = time.perf_counter() - t
    p2p = result.p2p
    D = evaluator.distances(i)
    scale = 1 / np.sqrt(M.area)
    rec = {"run": kind, "cut": CUT, "source": i, "target": j, "fraction": fraction, "landmarks": int(len(lm)),
           "n_source": S.n_vertices, "n_target": T.n_vertices, "match_s": seconds,
           "partial": result.final.info.get("partial"), "start": result.init.info.get("start"),
           "start_check": result.final.info.get("start_check")}
    gt = truth[orig_N]  # original source vertex of each target vertex (-1: no ground-truth line)
    if side == "target":
        ok = gt >= 0
        err = D[gt[ok], orig_M[p2p[ok]]] * scale
        rec.update(mean=float(err.mean()), median=float(np.median(err)), unmatched=int((p2p < 0).sum()))
    else:
        has = (gt >= 0) & (inv_M[np.maximum(gt, 0)] >= 0)
        known = gt >= 0
        marked = p2p < 0
        tp = int((marked & ~has & known).sum())
        rec["precision"] = tp / max(int((marked & known).sum()), 1)
        rec["recall"] = tp / max(int((~has & known).sum()), 1)
        both = has & ~marked
        err = D[gt[both], orig_M[p2p[both]]] * scale
        rec.update(mean=float(err.mean()), median=float(np.median(err)), unmatched=int(marked.sum()),
                   true_unmatched=int((~has & known).sum()))
    return rec


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", default="test", help="'test' (80-89, 45 pairs) or 'train:N'")
    ap.add_argument("--every", type=int, default=1, help="run every N-th pair only (a shared machine)")
    ap.add_argument("--runs", default=",".join(RUNS))
    ap.add_argument("--cut", default="plane", choices=("plane", "holes"))
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    global CUT
    CUT = args.cut
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    pairs = ic.test_pairs_80_89() if args.pairs == "test" else ic.train_pairs(int(args.pairs.split(":")[1]))
    pairs = pairs[::max(1, args.every)]
    out = Path(args.out)
    done = set()
    if out.is_file():
        done = {(r["run"], r["source"], r["target"]) for r in map(json.loads, out.read_text().splitlines())}
    evaluator = ic.Evaluator()
    for i, j in pairs:
        for kind in args.runs.split(","):
            if (kind, i, j) in done:
                continue
            rec = run(kind, i, j, evaluator)
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            extra = f" P {rec['precision']:.2f} R {rec['recall']:.2f}" if "precision" in rec else ""
            print(f"{kind:20s} {i:03d}->{j:03d} kept {rec['fraction']:.2f} mean {1000 * rec['mean']:6.1f}{extra} "
                  f"{rec['match_s']:6.1f} s", flush=True)


if __name__ == "__main__":
    main()
