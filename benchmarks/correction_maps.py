"""Maps for the confidence study: run a method on a pair set in both settings and store what it produced.

For every pair of a set (see ``correction_common.pair_set``) and every setting (``auto``: no
landmarks; ``landmarks``: the 5 benchmark landmarks), runs the default initial map and one refiner,
and stores, outside the repository (``$CORRKIT_CACHE_DIR/correction_maps/METHOD/SET/``), one
``.npz`` per pair and setting: the final dense ``p2p``, its ``C``, the dense maps of the last
states that carry one (``history``, oldest first) and the mean error. The confidence study
(``benchmarks/confidence_study.py``) reads them, so the maps are computed once.

    python benchmarks/correction_maps.py train --method ifm --threads 1
    python benchmarks/correction_maps.py faust45 --method ifm --settings auto
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from correction_common import load_pair, pair_set  # noqa: E402

METHODS = {"ifm": ("ifm", {}), "ifm_star": ("ifm", {"samples": 500}), "zoomout": ("zoomout", {}),
           # IFM* on other farthest-point samples: an ensemble for benchmarks/confidence_ensemble_study.py
           "ifm_star_s1": ("ifm", {"samples": 500, "seed": 1}), "ifm_star_s2": ("ifm", {"samples": 500, "seed": 2})}
HISTORY = 4


def store_dir(method: str, set_name: str) -> Path:
    """Where the maps of ``method`` on ``set_name`` are kept."""
    root = Path(os.environ.get("CORRKIT_CACHE_DIR") or Path.home() / ".cache" / "corrkit")
    return root / "correction_maps" / method / set_name


def pair_file(method: str, set_name: str, pair_name: str, setting: str) -> Path:
    """The ``.npz`` of one pair and setting."""
    return store_dir(method, set_name) / f"{pair_name}__{setting}.npz"


def run(set_name: str, method: str, settings: list[str], force: bool = False) -> None:
    """Compute and store the maps of every pair of ``set_name`` (skips the stored ones unless ``force``)."""
    from corrkit.pipeline import initial_map, refine

    refiner, params = METHODS[method]
    store_dir(method, set_name).mkdir(parents=True, exist_ok=True)
    for spec in pair_set(set_name):
        p = None
        for setting in settings:
            out = pair_file(method, set_name, spec if isinstance(spec, str) else f"{spec[0]:03d}-{spec[1]:03d}",
                            setting)
            if out.exists() and not force:
                continue
            p = p or load_pair(spec)
            lm = p.landmarks if setting == "landmarks" else None
            if setting == "landmarks" and lm is None:
                continue
            t = time.perf_counter()
            init = initial_map(p.source, p.target, lm)
            history = []
            for state in refine(p.source, p.target, init, refiner, params):
                if state.has_dense or state.final:
                    history.append(state.p2p)
                    history = history[-HISTORY:]
            err = p.mean_error(state.p2p)
            np.savez(out, p2p=state.p2p, C=state.C, history=np.array(history), mean_error=err,
                     landmarks=lm if lm is not None else np.zeros((0, 2), np.int64))
            print(f"{set_name} {p.name} {setting}: error {1000 * err:.1f} ({time.perf_counter() - t:.1f} s)",
                  flush=True)


def load(method: str, set_name: str, pair_name: str, setting: str) -> dict | None:
    """The stored maps of one pair and setting, or None."""
    path = pair_file(method, set_name, pair_name, setting)
    if not path.exists():
        return None
    with np.load(path) as data:
        return {key: data[key] for key in data.files}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("set", help="train, faust45, cross20, cat_lion, ...")
    ap.add_argument("--method", default="ifm", choices=sorted(METHODS))
    ap.add_argument("--settings", default="auto,landmarks")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--force", action="store_true")
    args = ap.parse_args(argv)
    from corrkit.threads import set_thread_budget

    set_thread_budget(args.threads)
    run(args.set, args.method, [s for s in args.settings.split(",") if s], args.force)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
