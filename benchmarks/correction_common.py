"""Pairs, ground truth and scoring shared by the correction studies (landmarks, confidence, suggestions).

The pair lists are fixed here so every study and its report use the same ones:

- ``TRAIN_PAIRS``: 24 FAUST_r training pairs (shapes 0-79 only; parameters are chosen on these),
  12 of one subject in two poses and 12 across subjects, drawn once with
  ``numpy.random.default_rng(13)`` (source = the lower number);
- ``faust45()``: the 45 test pairs among shapes 80-89 (one subject, ten poses);
- ``CROSS20``: 20 cross-subject test pairs, shape ``80 + i`` against ``90 + i`` and against
  ``90 + (i + 5) % 10`` for ``i = 0..9`` (every test shape used twice);
- ``cat_lion``: the non-isometric pair, source = cat, target = lion, ground truth ``lion2cat``.

Errors are geodesic on the source in units of sqrt(area(source)), per ground-truth row (the FAUST
protocol of :mod:`corrkit.evaluation`); the source's all-pairs heat geodesics come from the disk
cache of :func:`corrkit.geodesics.all_pairs_geodesics`.

    python benchmarks/correction_common.py warm [--sets train,faust45,cross20,cat_lion]

fills the eigenbasis and geodesic caches of those pairs (run once, on one thread).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

TRAIN_INTRA = [(7, 9), (10, 17), (22, 29), (26, 27), (33, 38), (45, 47), (61, 68), (62, 64), (70, 76), (74, 78),
               (75, 77), (77, 78)]
TRAIN_INTER = [(2, 10), (6, 46), (6, 76), (6, 79), (10, 41), (29, 55), (29, 56), (29, 77), (38, 74), (39, 45),
               (50, 70), (67, 72)]
TRAIN_PAIRS = TRAIN_INTRA + TRAIN_INTER
CROSS20 = [(80 + i, 90 + i) for i in range(10)] + [(80 + i, 90 + (i + 5) % 10) for i in range(10)]
EIGENPAIRS = 100  # the defaults' largest basis (IFM k_max, WKS descriptor_k)


def faust45() -> list[tuple[int, int]]:
    """The 45 pairs ``i < j`` among FAUST_r shapes 80-89."""
    return [(i, j) for i in range(80, 90) for j in range(i + 1, 90)]


def pair_set(name: str) -> list:
    """A pair list by name: ``train``, ``train_intra``, ``train_inter``, ``faust45``, ``cross20``, ``cat_lion``."""
    sets = {"train": TRAIN_PAIRS, "train_intra": TRAIN_INTRA, "train_inter": TRAIN_INTER, "faust45": faust45(),
            "cross20": CROSS20, "cat_lion": ["cat_lion"]}
    if name not in sets:
        raise SystemExit(f"unknown pair set {name!r} (known: {', '.join(sets)})")
    return list(sets[name])


def select(specs: list, stride: int | None = None, limit: int | None = None) -> list:
    """Every ``stride``-th pair of ``specs`` (from the first), then the first ``limit`` of those.

    A stride spreads a cut-down run over the whole set (every source shape of faust45 appears
    with stride 5), where a limit alone would keep the pairs of the first source only.
    """
    specs = list(specs)[:: max(int(stride or 1), 1)]
    return specs[:limit] if limit else specs


@dataclass
class Pair:
    """A loaded pair with its ground truth: ``p2p[gt_target[k]]`` should be ``gt_source[k]`` (cleaned indices)."""

    name: str
    source: object
    target: object
    gt_source: np.ndarray
    gt_target: np.ndarray
    landmarks: np.ndarray | None  # the benchmark's 5 landmarks (FAUST_r .vts rows 1, 4537, 307, 3, 783)
    _D: np.ndarray | None = field(default=None, repr=False)

    @property
    def D(self) -> np.ndarray:
        """All-pairs heat geodesics of the source ``(m, m)`` float32 (disk-cached)."""
        if self._D is None:
            from corrkit.geodesics import all_pairs_geodesics

            self._D = all_pairs_geodesics(self.source)
        return self._D

    def errors(self, p2p: np.ndarray) -> np.ndarray:
        """Per ground-truth row geodesic errors on the source, in sqrt(area) units."""
        return self.D[self.gt_source, p2p[self.gt_target]] / np.sqrt(self.source.area)

    def mean_error(self, p2p: np.ndarray) -> float:
        """Mean of :meth:`errors`."""
        return float(self.errors(p2p).mean())

    def vertex_errors(self, p2p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(target vertices with ground truth, their errors)``: one error per target vertex (first row)."""
        verts, first = np.unique(self.gt_target, return_index=True)
        return verts, self.errors(p2p)[first]

    def true_match(self, target_vertex: int) -> tuple[int, int]:
        """``(source vertex, target vertex)`` of the ground-truth row nearest ``target_vertex`` on the target.

        What a simulated user clicks: the target vertex itself when it has a ground-truth row, else
        the nearest target vertex (in space) that has one, with its source match.
        """
        rows = np.flatnonzero(self.gt_target == target_vertex)
        if len(rows) == 0:
            V = self.target.vertices
            rows = [int(np.argmin(np.linalg.norm(V[self.gt_target] - V[target_vertex], axis=1)))]
        k = int(rows[0])
        return int(self.gt_source[k]), int(self.gt_target[k])


def _faust(dataset, number: int) -> str:
    return f"tr_reg_{number:03d}"


def load_pair(spec, dataset=None) -> Pair:
    """A :class:`Pair` from ``(i, j)`` FAUST_r numbers or ``"cat_lion"``."""
    from corrkit.datasets import load_dataset

    if spec == "cat_lion":
        return load_cat_lion()
    dataset = dataset or load_dataset("faust_r", cache_shapes=False)
    i, j = spec
    a, b = _faust(dataset, i), _faust(dataset, j)
    source, target = dataset.load(a), dataset.load(b)
    gs, gt = dataset.ground_truth(a, b, shapes=(source, target))
    lm = dataset.landmarks(a, b, shapes=(source, target))
    return Pair(f"{i:03d}-{j:03d}", source, target, gs, gt, lm)


def load_cat_lion() -> Pair:
    """cat (source) and lion (target) with the ``lion2cat`` map as ground truth (0-based file indices)."""
    import warnings

    from corrkit.datasets import datasets_root
    from corrkit.errors import ShapeWarning
    from corrkit.shape import Shape

    d = datasets_root() / "cat_lion"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShapeWarning)
        source, target = Shape.load(d / "cat-00.off"), Shape.load(d / "lion-00.off")
    lion2cat = np.loadtxt(d / "lion2cat", dtype=np.int64).ravel()
    rows = np.arange(len(lion2cat))
    gs = source.from_file_indices(lion2cat, "lion2cat: cat vertex")
    gt = target.from_file_indices(rows, "lion2cat: lion vertex")
    return Pair("cat_lion", source, target, gs, gt, None)


def warm(sets: list[str]) -> None:
    """Eigenbases and source geodesics of every pair in ``sets`` into the disk caches."""
    import time

    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    done = set()
    for name in sets:
        for spec in pair_set(name):
            t = time.perf_counter()
            p = load_pair(spec)
            for s in (p.source, p.target):
                s.eigenbasis(EIGENPAIRS)
            if p.source.content_key not in done:
                p.D  # noqa: B018 - fills the geodesic cache
                done.add(p.source.content_key)
            print(f"{name} {p.name}: {time.perf_counter() - t:.1f} s", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    w = sub.add_parser("warm")
    w.add_argument("--sets", default="train,faust45,cross20,cat_lion")
    args = ap.parse_args(argv)
    warm([s for s in args.sets.split(",") if s])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
