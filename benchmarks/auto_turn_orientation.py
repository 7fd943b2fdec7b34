"""Issue 16 study: where a coarse map reverses the surface orientation, per body region (training only).

For the search's choice and the best candidate by ground truth of a few training pairs (the turns
first), the fraction of target samples around which the coarse sampled map reverses orientation,
per body region (auto_flip_regions.vertex_labels: torso, legs, arms, feet, head), by two local
estimates:

- ``knn``: the search's own estimate (corrkit.map_scores.orientation: least-squares 2x2 map on the
  6 nearest samples), which on thin parts takes samples from the other side of the limb;
- ``filtered``: the same from the first 6 of the 16 nearest samples whose normals, and whose
  images' normals, are within 60 degrees of the sample's (and of its image's); samples with fewer
  than 3 such neighbours are not counted (their share is ``thin``);
- ``dense``: per target face, from the dense map of the candidate's coarse functional map
  (SampledPair.dense): the sign of the image triangle's normal against the source normals at its
  corners; faces whose three corners share an image are not counted (their share is ``thin``).

    python benchmarks/auto_turn_orientation.py [PAIRS like 7-23,3-15 ...]
"""

from __future__ import annotations

import sys

import numpy as np
from auto_common import Scorer, load_shape
from auto_flip_regions import vertex_labels
from auto_local_scores import VARIANT, local_maps

from corrkit.hypotheses import DescriptorFit, search_hypotheses
from corrkit.map_scores import SampleGeometry, filtered_local_maps
from corrkit.sampled_pair import SampledPair
from corrkit.threads import blas_threads, set_thread_budget

PAIRS = [(7, 23), (6, 24), (6, 79), (3, 15), (38, 69), (13, 42), (2, 8)]
REGIONS = ("torso", "leg", "arm", "foot", "head")


def filtered_reversal(pair: SampledPair, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(reversed (s,), counted (s,))``: the ``filtered`` estimate of the module docstring."""
    loc = filtered_local_maps(pair, q)
    return (np.linalg.det(loc["A"]) < 0) & loc["counted"], loc["counted"]


def dense_reversal(pair: SampledPair, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(reversed (f,), counted (f,))`` per target face: the ``dense`` estimate of the module docstring."""
    F = np.asarray(pair.target.faces)
    p = pair.dense(C)[F]
    P = pair.source.vertices[p]
    n_img = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    d = np.einsum("ij,ij->i", n_img, pair.source.normals[p].sum(axis=1))
    counted = np.linalg.norm(n_img, axis=1) > 1e-12
    return (d < 0) & counted, counted


def main() -> None:
    pairs = [tuple(int(x) for x in a.split("-")) for a in sys.argv[1:]] or PAIRS
    set_thread_budget(1)
    print("| pair | map | coarse error | estimate | all | thin | " + " | ".join(REGIONS) + " |")
    print("|---|---|---|---|---|---|" + "---|" * len(REGIONS))
    for i, j in pairs:
        M, N = load_shape(i), load_shape(j)
        sc = Scorer(i, j)
        with blas_threads(1):
            best, cands, _ = search_hypotheses(M, N, DescriptorFit.build(M, N), VARIANT)
            pair = SampledPair.build(M, N, 50, 500, 0)
            geom = SampleGeometry.build(pair, neighbours=6, distances=False)
        errs = [sc.lines_error(pair, c.C, 5)[0] for c in cands]
        vlab = np.array([x.split()[0] for x in vertex_labels(j)])
        lab, flab = vlab[pair.idx_N], vlab[np.asarray(N.faces)[:, 0]]
        for name, k in (("selected", best), ("best", int(np.argmin(errs)))):
            q = cands[k].q
            knn = local_maps(geom, q)[0] < 0
            filt, counted = filtered_reversal(pair, q)
            dense, dcount = dense_reversal(pair, cands[k].C)
            for est, rev, thin, lb in (("knn", knn, 0.0, lab), ("filtered", filt, 1 - counted.mean(), lab),
                                       ("dense", dense, 1 - dcount.mean(), flab)):
                cells = " | ".join(f"{rev[lb == r].mean():.2f}" for r in REGIONS)
                print(f"| {i}-{j} | {name} | {errs[k] * 1e3:.0f} | {est} | {rev.mean():.2f} | {thin:.2f} | {cells} |",
                      flush=True)


if __name__ == "__main__":
    main()
