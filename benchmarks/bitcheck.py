"""Bit-identity check of every refiner: run them, save p2p and C, compare two runs exactly (run by hand).

Refactorings of the refiners must not change their results. This script runs every built-in
refiner through :func:`corrkit.pipeline.run_match` (default initialiser, default parameters) on the
bundled sample (with its landmarks) and on FAUST_r pairs (no landmarks), and saves the initial and
final ``p2p`` and ``C`` of each run as ``.npz`` files. Usage::

    python benchmarks/bitcheck.py run OUT_DIR [--pairs 080-081,085-087] [--threads 1]
    python benchmarks/bitcheck.py compare REF_DIR NEW_DIR

``compare`` reports, per case, whether ``p2p`` is identical (``np.array_equal``) and the largest
absolute difference of ``C`` (0 when bit-identical); it exits with status 1 on any difference.
Every run starts from an empty eigenbasis cache (a temporary ``CORRKIT_CACHE_DIR``) and fresh
shapes, and uses one thread by default, so its results depend only on the code.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

# label -> (refiner, parameters); the order is fixed so that runs compare.
REFINERS: dict[str, tuple[str, dict]] = {
    "nn": ("nn", {}),
    "icp": ("icp", {}),
    "zoomout": ("zoomout", {}),
    "ifm": ("ifm", {}),
    "ifm_samples500": ("ifm", {"samples": 500}),
    "mwp": ("mwp", {}),
    "zoomout_samples500": ("zoomout", {"samples": 500}),
    "ifm_topological": ("ifm", {"topological_noise": True}),
}


def _cases(pairs: list[str]):
    """``(name, source path, target path, landmark file or None)`` of every case."""
    yield "sample", ROOT / "samples" / "strip_source.off", ROOT / "samples" / "strip_target.off", \
        ROOT / "samples" / "strip_landmarks.txt"
    base = Path(os.environ.get("CORRKIT_DATASETS", ROOT.parent / "shared" / "datasets")) / "faust_r"
    for pair in pairs:
        i, j = pair.split("-")
        yield f"faust_{i}_{j}", base / f"tr_reg_{i}.off", base / f"tr_reg_{j}.off", None


def run(out: Path, pairs: list[str], threads: int) -> None:
    """Run every refiner on every case and save the maps under ``out``."""
    from corrkit.landmarks import read_landmarks
    from corrkit.pipeline import run_match
    from corrkit.shape import Shape

    out.mkdir(parents=True, exist_ok=True)
    for case, src, tgt, lm_file in _cases(pairs):
        with tempfile.TemporaryDirectory() as cache:
            os.environ["CORRKIT_CACHE_DIR"] = cache
            for label, (name, params) in REFINERS.items():
                source, target = Shape.load(src), Shape.load(tgt)
                landmarks = None
                if lm_file is not None:
                    file_pairs = read_landmarks(lm_file)
                    landmarks = np.stack([source.file_to_clean[file_pairs[:, 0]],
                                          target.file_to_clean[file_pairs[:, 1]]], axis=1)
                t = time.perf_counter()
                result = run_match(source, target, landmarks, refiner=name, refine_params=params, threads=threads)
                np.savez(out / f"{case}__{label}.npz", p2p=result.p2p, C=result.final.C, init_C=result.init.C,
                         steps=np.array([result.final.step]))
                print(f"{case:16s} {label:20s} steps {result.final.step:3d} {time.perf_counter() - t:6.1f} s",
                      flush=True)


def compare(ref: Path, new: Path) -> int:
    """Print the differences between two runs; 0 if every case is bit-identical, else 1."""
    status = 0
    names = sorted({p.name for p in ref.glob("*.npz")} | {p.name for p in new.glob("*.npz")})
    for name in names:
        a, b = ref / name, new / name
        if not (a.is_file() and b.is_file()):
            print(f"{name:45s} missing in {'new' if a.is_file() else 'ref'}")
            status = 1
            continue
        with np.load(a) as x, np.load(b) as y:
            same_p2p = np.array_equal(x["p2p"], y["p2p"])
            dC = float(np.abs(x["C"] - y["C"]).max()) if x["C"].shape == y["C"].shape else float("inf")
            dI = float(np.abs(x["init_C"] - y["init_C"]).max()) if x["init_C"].shape == y["init_C"].shape \
                else float("inf")
            same = same_p2p and dC == 0.0 and dI == 0.0 and np.array_equal(x["steps"], y["steps"])
            changed = "" if same_p2p else f" ({int(np.count_nonzero(x['p2p'] != y['p2p']))} vertices differ)"
        if not same:
            status = 1
        print(f"{name:45s} {'identical' if same else 'DIFFERENT'}: p2p {'equal' if same_p2p else 'differs'}"
              f"{changed}, max|dC| {dC:.3g}, max|d init C| {dI:.3g}")
    return status


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run")
    r.add_argument("out", type=Path)
    r.add_argument("--pairs", default="080-081,085-087", help="FAUST_r pairs source-target (3 digits)")
    r.add_argument("--threads", type=int, default=1)
    c = sub.add_parser("compare")
    c.add_argument("ref", type=Path)
    c.add_argument("new", type=Path)
    args = ap.parse_args(argv)
    if args.command == "run":
        run(args.out, [p for p in args.pairs.split(",") if p], args.threads)
        return 0
    return compare(args.ref, args.new)


if __name__ == "__main__":
    sys.exit(main())
