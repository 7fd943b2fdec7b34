"""Which stage fails on vertex clouds whose limbs touch: the initial map or IFM (round 12, training).

For each pair, four runs of the product's match (fmap with 5 landmarks, IFM, ``partial=off``):

- ``cloud``: the cloud's initial map refined on the clouds (the product's ``vertices`` row);
- ``mesh``: the mesh's initial map refined on the meshes;
- ``mesh_init_cloud_ifm``: the mesh's initial map (its pointwise map, as a functional map in the
  clouds' basis at the same size) refined on the clouds;
- ``cloud_init_mesh_ifm``: the cloud's initial map refined on the meshes.

A vertex cloud has the mesh's vertices in the mesh's order, so a pointwise map carries over as it
is. Each record has the error of every IFM state (state 0 is the initial map's pointwise map) in
``per_state`` (basis size, mean error). Errors as in benchmarks/point_clouds.py (units of sqrt(area)).

    python benchmarks/pc12_stage_swap.py --only 50-67,14-66 --out benchmarks/results/pc12/stage_swap.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
import point_clouds as pc  # noqa: E402

RUNS = ("cloud", "mesh", "mesh_init_cloud_ifm", "cloud_init_mesh_ifm")


def pair_errors(i: int, j: int, p2p: np.ndarray, evaluator) -> float:
    """Mean geodesic error of ``p2p`` (target vertex -> source vertex, same indices as the meshes)."""
    truth = pc.correspondence_lines(i, j)
    ok = truth >= 0
    return float((evaluator.distances(i)[truth[ok], p2p[ok]] / np.sqrt(ic.load_shape(i).area)).mean())


def transfer(init, source, target):
    """``init``'s pointwise map as an initial map in the basis of ``source`` and ``target``."""
    from corrkit.maps import InitialMap, p2p_to_fmap

    k = int(min(init.C.shape))
    _, ev_M = source.eigenbasis(k)
    _, ev_N = target.eigenbasis(k)
    C = p2p_to_fmap(init.p2p, ev_M, ev_N, target.mass)
    return InitialMap(C, init.p2p.copy(), {"landmarks": init.info["landmarks"], "initialiser": "fmap",
                                           "partial": None})


def refine_states(source, target, init, params: dict) -> list:
    """Every IFM state of ``init`` refined on ``source`` -> ``target``."""
    from corrkit.pipeline import refine

    return list(refine(source, target, init, "ifm", params))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", required=True, help="pairs 'i-j,...'")
    ap.add_argument("--refiner-params", default=None, help="JSON of extra IFM parameters")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    from corrkit.pipeline import eigenpairs_needed, initial_map
    from corrkit.registry import registry
    from corrkit.threads import set_thread_budget

    set_thread_budget(1)
    reg = registry()
    ispec, rspec = reg.get("initialiser", "fmap"), reg.get("refiner", "ifm")
    k = eigenpairs_needed(ispec, ispec.resolve({}), rspec, rspec.resolve({}))
    shapes = pc.Shapes(k)
    evaluator = ic.Evaluator()
    params = {"partial": "off", **(json.loads(args.refiner_params) if args.refiner_params else {})}
    out = Path(args.out)
    for pair in args.only.split(","):
        i, j = (int(x) for x in pair.split("-"))
        Sc, Tc = shapes.get("vertices", i)[0], shapes.get("vertices", j)[0]
        Sm, Tm = shapes.get("mesh", i)[0], shapes.get("mesh", j)[0]
        lm = pc.landmarks_for(i, j, np.arange(Sm.n_vertices), np.arange(Tm.n_vertices), Sm, Tm)
        init_c = initial_map(Sc, Tc, lm, "fmap", {"partial": "off"})
        init_m = initial_map(Sm, Tm, lm, "fmap", {"partial": "off"})
        runs = {
            "cloud": (Sc, Tc, init_c),
            "mesh": (Sm, Tm, init_m),
            "mesh_init_cloud_ifm": (Sc, Tc, transfer(init_m, Sc, Tc)),
            "cloud_init_mesh_ifm": (Sm, Tm, transfer(init_c, Sm, Tm)),
        }
        for name, (S, T, init) in runs.items():
            states = refine_states(S, T, init, params)
            per_state = [(int(s.k),
                          pair_errors(i, j, s.p2p, evaluator)) for s in states]
            rec = {"run": name, "source": i, "target": j, "refiner_params": params,
                   "mean": per_state[-1][1], "initial": per_state[0][1], "per_state": per_state}
            with out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            print(f"{i:03d}->{j:03d} {name:22s} init {1000 * rec['initial']:6.1f} final {1000 * rec['mean']:6.1f}",
                  flush=True)


if __name__ == "__main__":
    main()
