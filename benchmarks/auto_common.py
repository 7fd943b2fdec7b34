"""Shared helpers of the automatic-matching study (issue 16): training pair sets, shapes, errors.

Run by hand (not collected by pytest). Training shapes only: FAUST_r 0-79, subjects are blocks of
ten shapes (tr_reg_000-009 is subject 0). Errors are mean geodesic errors (heat method, all-pairs
cached on disk) over the ground-truth lines, in units of sqrt(area of the source).
"""

from __future__ import annotations

import json
import sys
import time
from functools import cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
RESULTS = ROOT / "benchmarks" / "results"


def subject(i: int) -> int:
    """FAUST subject of shape ``i`` (ten poses per subject)."""
    return i // 10


def train_pair_set(intra_per_subject: int = 5, cross: int = 80, seed: int = 16) -> list[tuple[int, int]]:
    """Training pairs (source < target, shapes 0-79): ``intra_per_subject`` random pairs within each of
    the 8 training subjects and ``cross`` random pairs of shapes of different subjects, fixed by ``seed``."""
    rng = np.random.default_rng(seed)
    out: list[tuple[int, int]] = []
    for s in range(8):
        chosen: list[tuple[int, int]] = []
        while len(chosen) < intra_per_subject:
            i, j = sorted((10 * s + rng.choice(10, 2, replace=False)).tolist())
            if (i, j) not in chosen:
                chosen.append((i, j))
        out += chosen
    seen = set(out)
    while len(out) < 8 * intra_per_subject + cross:
        i, j = sorted(rng.choice(80, 2, replace=False).tolist())
        if subject(i) != subject(j) and (i, j) not in seen:
            seen.add((i, j))
            out.append((i, j))
    return out


def split_halves(pairs: list[tuple[int, int]]) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """Two halves (A: pairs whose source subject is even, B: odd), to check a choice made on A on B."""
    a = [p for p in pairs if subject(p[0]) % 2 == 0]
    b = [p for p in pairs if subject(p[0]) % 2 == 1]
    return a, b


@cache
def dataset():
    from corrkit.datasets import load_dataset

    return load_dataset("faust_r")


def name(i: int) -> str:
    return f"tr_reg_{i:03d}"


def load_shape(i: int):
    """The cleaned Shape of training shape ``i`` (kept in memory by the dataset)."""
    if i >= 80:
        raise ValueError("the study uses training shapes 0-79 only")
    return dataset().load(name(i))


def ground_truth(i: int, j: int, symmetric: bool = False) -> tuple[np.ndarray, np.ndarray]:
    return dataset().ground_truth(name(i), name(j), symmetric=symmetric)


@cache
def geodesics(i: int) -> np.ndarray:
    from corrkit import evaluation as ev

    return ev.all_pairs_geodesics(load_shape(i))


class Scorer:
    """Mean geodesic error of maps of the pair (i, j), also against the mirrored ground truth."""

    def __init__(self, i: int, j: int):
        self.D = geodesics(i)
        self.gs, self.gt = ground_truth(i, j)
        self.gt_sym = ground_truth(i, j, symmetric=True)[1]
        self.scale = 1.0 / np.sqrt(load_shape(i).area)

    def error(self, p2p: np.ndarray) -> float:
        return float(self.D[self.gs, p2p[self.gt]].mean() * self.scale)

    def sym_error(self, p2p: np.ndarray) -> float:
        return float(self.D[self.gs, p2p[self.gt_sym]].mean() * self.scale)

    def lines_error(self, pair, C: np.ndarray, every: int = 5) -> tuple[float, float]:
        """(error, mirrored error) of the map recovered from ``C`` on every ``every``-th ground-truth
        line only (the dense map is computed at those target vertices alone: a quick estimate)."""
        from corrkit.maps import nearest_neighbors

        kN, kM = C.shape
        rows = np.arange(0, len(self.gt), every)
        tv = np.concatenate([self.gt[rows], self.gt_sym[rows]])
        full_M = pair.source.eigenbasis(kM)[1]
        full_N = pair.target.eigenbasis(kN)[1]
        hit = nearest_neighbors(full_N[tv, :kN], full_M[:, :kM] @ C.T)
        d = self.D[np.concatenate([self.gs[rows], self.gs[rows]]), hit] * self.scale
        return float(d[: len(rows)].mean()), float(d[len(rows):].mean())

    def reason(self, p2p: np.ndarray, threshold: float = 0.05) -> str:
        """'ok', 'flip' (closer to the mirrored ground truth and below the threshold) or 'scrambled'."""
        e = self.error(p2p)
        if e <= threshold:
            return "ok"
        return "flip" if self.sym_error(p2p) <= threshold else "scrambled"


def open_resumable(out: str):
    """``(done, file)``: the pairs already in the JSON-lines file ``out`` (a name in ``RESULTS`` or a
    path) and the file opened for appending, so an interrupted study resumes where it stopped."""
    path = RESULTS / out if "/" not in out else Path(out)
    done = set()
    if path.exists():
        done = {tuple(json.loads(line)["pair"]) for line in path.read_text().splitlines() if line}
    return done, open(path, "a")


def pending_pairs(pairs, done):
    """``(n, i, j, t0, M, N)`` for each pair of ``pairs`` not in ``done`` (:func:`open_resumable`): its
    index in ``pairs``, the time its work starts and the two shapes loaded."""
    for n, (i, j) in enumerate(pairs):
        if (i, j) in done:
            continue
        t0 = time.perf_counter()
        yield n, i, j, t0, load_shape(i), load_shape(j)


def stage1_top(hyps: list[dict], top: int) -> list[dict]:
    """The ``top`` sign-prior hypotheses of a study record by the search's stage-1 rule
    (:func:`corrkit.hypotheses.coarse_rank`: embedding + Laplacian residuals over their medians,
    orientation below 0.6 ranked after the rest)."""
    hs = [h for h in hyps if h["kind"] == "prior"]
    emb = np.array([h["embedding"] for h in hs])
    lap = np.array([h["laplacian"] for h in hs])
    v = emb / np.median(emb) + lap / np.median(lap)
    v = np.where(np.array([h["orientation"] for h in hs]) >= 0.6, v, v + 100)
    return [hs[t] for t in np.argsort(v)[:top]]
