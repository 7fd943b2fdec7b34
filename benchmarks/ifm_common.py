"""Shared helpers of the IFM benchmarks: FAUST_r loading, landmarks, initial maps, evaluation.

Run by hand (not collected by pytest). Uses ``corrkit.datasets`` when present, else reads the
files directly (1-based ``.vts`` ground truth; landmarks = 0-based ``.vts`` rows 1, 4537, 307, 3, 783).
Geodesic errors use :mod:`corrkit.evaluation` (heat method, all-pairs cached on disk).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator
from functools import cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: Raw benchmark outputs (JSON, JSON lines, logs); plots and tables go to docs/.
RESULTS = ROOT / "benchmarks" / "results"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

LANDMARK_ROWS = (1, 4537, 307, 3, 783)


def dataset_root() -> Path:
    base = os.environ.get("CORRKIT_DATASETS") or str(ROOT.parent / "shared" / "datasets")
    return Path(base) / "faust_r"


@cache
def load_shape(i: int):
    from corrkit.shape import Shape

    return Shape.load(dataset_root() / f"tr_reg_{i:03d}.off")


@cache
def gt_rows(i: int) -> np.ndarray:
    """Cleaned vertex index of every ground-truth line of shape i (file is 1-based)."""
    shape = load_shape(i)
    vts = np.loadtxt(dataset_root() / "corres" / f"tr_reg_{i:03d}.vts", dtype=np.int64) - 1
    return shape.from_file_indices(vts, "ground-truth index")


def landmarks(i: int, j: int) -> np.ndarray:
    """``(5, 2)`` cleaned landmark indices ``[source, target]`` for the pair (source i, target j)."""
    rows = np.array(LANDMARK_ROWS)
    return np.stack([gt_rows(i)[rows], gt_rows(j)[rows]], axis=1)


def test_pairs_80_89() -> list[tuple[int, int]]:
    return [(i, j) for i in range(80, 90) for j in range(i + 1, 90)]


def train_pairs(count: int = 15, seed: int = 0) -> list[tuple[int, int]]:
    """Random unordered pairs of distinct training shapes (0-79), fixed by ``seed``."""
    rng = np.random.default_rng(seed)
    out: list[tuple[int, int]] = []
    while len(out) < count:
        i, j = sorted(rng.choice(80, 2, replace=False).tolist())
        if (i, j) not in out:
            out.append((i, j))
    return out


def initial(i: int, j: int, use_landmarks: bool = True, params: dict | None = None, cache: bool = True):
    """Initial map of the pair from the ``fmap`` initialiser, cached under ``CORRKIT_BENCH_CACHE``.

    The cache key includes the initialiser's resolved parameters, the landmark setting and a hash
    of the initialiser's modules (corrkit/initial.py, fmap.py, descriptors.py), so a change to them recomputes.
    """
    import hashlib
    import json

    from corrkit.maps import InitialMap
    from corrkit.pipeline import initial_map
    from corrkit.registry import registry

    M, N = load_shape(i), load_shape(j)
    lm = landmarks(i, j) if use_landmarks else None
    resolved = registry().get("initialiser", "fmap").resolve(params)
    h = hashlib.sha1(json.dumps(resolved, sort_keys=True).encode())
    for f in ("initial.py", "fmap.py", "descriptors.py"):
        h.update((ROOT / "corrkit" / f).read_bytes())
    tag = f"{i:03d}_{j:03d}_{'lm' if use_landmarks else 'auto'}_{h.hexdigest()[:12]}"
    path = Path(os.environ.get("CORRKIT_BENCH_CACHE", "/tmp/corrkit_bench")) / "init" / f"{tag}.npz"
    if cache and path.is_file():
        z = np.load(path)
        return InitialMap(C=z["C"], p2p=z["p2p"], info={"landmarks": lm, "cached": str(path)})
    init = initial_map(M, N, lm, "fmap", params)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, C=init.C, p2p=init.p2p)
    return init


class Evaluator:
    """Geodesic error on the source (heat method, all pairs cached), smoothness, coverage."""

    def __init__(self, lines: int | None = None, seed: int = 0):
        self.lines = lines
        self.seed = seed
        self._D: dict[int, np.ndarray] = {}

    def distances(self, i: int) -> np.ndarray:
        from corrkit.geodesics import all_pairs_geodesics

        if i not in self._D:
            if len(self._D) > 3:
                self._D.pop(next(iter(self._D)))
            self._D[i] = all_pairs_geodesics(load_shape(i))
        return self._D[i]

    def __call__(self, p2p: np.ndarray, i: int, j: int) -> dict[str, float]:
        from corrkit.evaluation import cqc_auc, geodesic_errors, map_smoothness

        M, N = load_shape(i), load_shape(j)
        err = geodesic_errors(p2p, gt_rows(i), gt_rows(j), M, self.distances(i))
        hit = np.zeros(M.n_vertices, bool)
        hit[p2p] = True
        return {
            "mean": float(err.mean()), "median": float(np.median(err)), "auc": cqc_auc(err),
            "smooth": map_smoothness(p2p, M, N), "coverage": float(hit.mean()),
            "gt50": float((err > 0.5).mean()),
        }

    def errors(self, p2p: np.ndarray, i: int, j: int) -> np.ndarray:
        from corrkit.evaluation import geodesic_errors

        return geodesic_errors(p2p, gt_rows(i), gt_rows(j), load_shape(i), self.distances(i))


def run_refiner(name: str, M, N, init, params: dict | None = None, keep: bool = False):
    """Run a registered refiner; returns (final state, refinement seconds, states if keep)."""
    from corrkit.pipeline import refine

    t = time.perf_counter()
    states = []
    last = None
    for st in refine(M, N, init, name, params or {}):
        last = st
        if keep:
            states.append(st)
    last.p2p  # noqa: B018
    return last, time.perf_counter() - t, states


def recorded_keys(out: str | Path | None, key: Callable[[dict], tuple]) -> set[tuple]:
    """``key`` of every record already in the JSON-lines file ``out`` (none when there is no such file),
    so that a resumed run skips what a cut-off run measured; blank lines are passed over."""
    import json

    if not out or not Path(out).is_file():
        return set()
    return {key(json.loads(line)) for line in Path(out).read_text().splitlines() if line.strip()}


def pair_seed(r: dict) -> tuple:
    """The key of a cut pair's record: ``(source, target, seed)``."""
    return r["source"], r["target"], r["seed"]


def pending_records(records: str | Path, out: str | Path | None,
                    key: Callable[[dict], tuple] = pair_seed) -> Iterator[dict]:
    """The records of the JSON-lines file ``records`` whose ``key`` is not yet in ``out``, in order: the
    loop of a resumable run over an earlier run's records (a cut-off run goes on where it stopped)."""
    import json

    done = recorded_keys(out, key)
    for line in Path(records).read_text().splitlines():
        if line.strip() and key(rec := json.loads(line)) not in done:
            yield rec


def append_record(rec: dict, out: str | Path) -> None:
    """Append one result to the JSON-lines file ``out`` at once (a cut-off run keeps it)."""
    import json

    with Path(out).open("a") as fh:
        fh.write(json.dumps(rec) + "\n")


def emit_record(rec: dict, out: str | Path | None) -> None:
    """Print one result as a JSON line and append it to ``out`` (when given), so a cut-off run keeps it."""
    import json

    line = json.dumps(rec)
    print(line, flush=True)
    if out:
        with Path(out).open("a") as fh:
            fh.write(line + "\n")
