"""Wall time per stage of whole ``corrkit match`` runs on a 5k FAUST_r pair (run by hand).

Each run is a fresh ``corrkit match`` process with the eigenbasis cache disabled (cold start) and 5
ground-truth landmarks. "total" is the sum of the stages corrkit reports (load to refinement);
"wall" adds interpreter start-up and writing the map. Refiners and thread settings are interleaved
and repeated, so machine load affects all alike; the table gives medians and the ratio of totals to
the first configuration. Usage::

    python benchmarks/match_timing.py [--pair tr_reg_080 tr_reg_081] [--repeats 3]
        [--config "zoomout" --config "zoomout --threads 1" --config "ifm --set samples=500"]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from corrkit.datasets import LANDMARK_ROWS, CorrespondenceDataset  # noqa: E402

DEFAULT_CONFIGS = ("zoomout", "zoomout --threads 1", "ifm", "ifm --set samples=500",
                   "ifm --set samples=500 --threads 1", "zoomout --set samples=500")
STAGES = ("load", "laplacian", "eigenbasis", "initial_map", "refinement")


def write_landmarks_file(dataset: CorrespondenceDataset, source: str, target: str, folder: Path) -> Path:
    """The pair's 5 ground-truth landmarks in the files' own vertex order (0-based)."""
    from corrkit.landmarks import write_landmarks

    M, N = dataset.load(source), dataset.load(target)
    lm = dataset.landmarks(source, target, LANDMARK_ROWS, shapes=(M, N))
    path = folder / "landmarks.txt"
    write_landmarks(path, [(int(M.clean_to_file[a]), int(N.clean_to_file[b])) for a, b in lm])
    return path


def run_once(paths: tuple[Path, Path], lm: Path, config: str) -> dict[str, float]:
    """One cold ``corrkit match``; returns the stage seconds, their total and the wall time."""
    parts = shlex.split(config)
    cmd = [sys.executable, "-m", "corrkit.cli", "match", str(paths[0]), str(paths[1]), "--refine", parts[0],
           *parts[1:], "--landmarks", str(lm)]
    with tempfile.TemporaryDirectory() as tmp:
        cmd += ["--out", str(Path(tmp) / "map.txt")]
        env = {**os.environ, "CORRKIT_NO_CACHE": "1"}
        t = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t
    if r.returncode:
        raise RuntimeError(f"{config}: {r.stderr.strip()}")
    out = {"wall": wall}
    for stage in (*STAGES, "total"):
        m = re.search(rf"{stage} ([0-9.]+)s", r.stdout + r.stderr)
        out[stage] = float(m.group(1)) if m else float("nan")
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the configurations, print the median table, write JSON with ``--json``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", default="faust_r")
    ap.add_argument("--pair", nargs=2, default=("tr_reg_080", "tr_reg_081"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--config", action="append", help="refiner and extra corrkit match options")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    configs = args.config or list(DEFAULT_CONFIGS)
    dataset = CorrespondenceDataset(args.dataset)
    paths = (dataset.mesh_path(args.pair[0]), dataset.mesh_path(args.pair[1]))
    runs: dict[str, list[dict[str, float]]] = {c: [] for c in configs}
    with tempfile.TemporaryDirectory() as tmp:
        lm = write_landmarks_file(dataset, *args.pair, Path(tmp))
        for _ in range(args.repeats):
            for c in configs:
                runs[c].append(run_once(paths, lm, c))
    med = {c: {k: statistics.median(r[k] for r in rs) for k in rs[0]} for c, rs in runs.items()}
    base = med[configs[0]]["total"]
    cols = (*STAGES, "total", "wall")
    print(f"{'configuration':42s} " + " ".join(f"{s:>11s}" for s in (*cols, "ratio")))
    for c in configs:
        m = med[c]
        print(f"{c:42s} " + " ".join(f"{m[s]:11.2f}" for s in cols) + f" {m['total'] / base:11.2f}")
    print(f"medians of {args.repeats} cold runs; load average {os.getloadavg()[0]:.2f}; cores {os.cpu_count()}")
    if args.json:
        Path(args.json).write_text(json.dumps({"pair": args.pair, "median": med, "runs": runs,
                                               "load": os.getloadavg()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
