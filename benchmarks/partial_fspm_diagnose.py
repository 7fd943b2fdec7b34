"""Why the fully spectral fit misses on FAUST_r cuts: its energy at the ground-truth ``Q`` against the fit's.

For the first ``--cuts`` training cuts keeping 2 landmarks (``partial_shapes.cut_target_pair`` over
``ifm_common.train_pairs(40)``): the ground-truth ``Q`` (the part's eigenfunctions extended by zero through
the true map, projected on the full shape's basis, polar-orthonormalised) and the fitted one
(:func:`corrkit.experimental.fspm.fspm_fit`, one IRLS round, landmark WKS), each with its read-out error on
the kept part (1e-3 sqrt(area)) and its terms: data residual relative to ``||b||^2``, off-diagonal energy
``off(Q^T Lambda_F Q)`` (eigenvalues divided by the largest) and slant penalty. ``--geodesic W`` adds the
landmarks' geodesic Gaussians weighted ``W`` (``fspm_part_to_full``'s ``geodesic``).

    python benchmarks/partial_fspm_diagnose.py --cuts 3 --k 20,30,50 \\
        --out benchmarks/results/partial_fspm_diagnose.jsonl
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402
from partial_shapes import cut_target_pair, kept_error  # noqa: E402


def terms(Q, a, b, ev_F, S) -> dict:
    """The fit's energy terms at ``Q`` (see the module docstring)."""
    R = Q.T @ a - b
    M = Q.T @ ((ev_F / ev_F[-1])[:, None] * Q)
    X = M - np.diag(np.diag(M))
    return {"data": float((R**2).sum() / (b**2).sum()), "off": float((X**2).sum()), "slant": float((S * Q**2).sum())}


def main(argv=None) -> None:
    from corrkit.experimental import fspm as fs
    from corrkit.partial import CommonScale, Partiality
    from corrkit.threads import set_thread_budget

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cuts", type=int, default=3)
    ap.add_argument("--k", default="20,30,50")
    ap.add_argument("--geodesic", type=float, default=0.0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    set_thread_budget(1)
    warnings.simplefilter("ignore")
    evaluator = ic.Evaluator()
    pairs = [p for p in ic.train_pairs(40) if len(cut_target_pair(*p)[4]) == 2][: args.cuts]
    for i, j in pairs:
        M, T, _, _, lm, gt, _ = cut_target_pair(i, j)
        error = kept_error(evaluator, i, M, gt)
        r = float(T.area / M.area)
        part_c, full_c = CommonScale(T, T.area / r), CommonScale(M, M.area)
        pty = Partiality("target", r)
        evd_P, phid_P = part_c.eigenbasis(100)
        evd_F, phid_F = full_c.eigenbasis(pty.full_size(100))
        f, g = fs.fspm_descriptors(evd_F, phid_F, evd_P, phid_P, part_c.mass, lm[:, 0], lm[:, 1])
        if args.geodesic > 0:
            fg, gg = fs.geodesic_descriptors(T, M, lm[:, 1], lm[:, 0])
            norms = np.sqrt((part_c.mass[:, None] * gg**2).sum(axis=0))
            w = args.geodesic * math.sqrt(f.shape[1] / fg.shape[1])
            f, g = np.hstack([f, w * fg / norms]), np.hstack([g, w * gg / norms])
        ok = gt >= 0
        for k in map(int, args.k.split(",")):
            k_F = pty.full_size(k)
            ev_P, phi_P = evd_P[:k], phid_P[:, :k]
            ev_F, phi_F = evd_F[:k_F], phid_F[:, :k_F]
            ext = np.zeros((M.n_vertices, k))
            ext[gt[ok]] = phi_P[ok]
            Q_gt = fs._polar(phi_F.T @ (full_c.mass[:, None] * ext))
            a = phi_F.T @ (full_c.mass[:, None] * f)
            b = phi_P.T @ (part_c.mass[:, None] * g)
            fit = fs.fspm_fit(ev_F, ev_P, a, b, r, irls=1)
            S = fs.slanted_mask(k_F, k, k_F / k) * max(k_F, k) ** 2 / k_F
            rec = {"source": i, "target": j, "k": k, "geodesic": args.geodesic}
            for name, Q in (("truth", Q_gt), ("fit", fit.Q)):
                rec[name] = {"error": error(fs.fspm_map(phi_F, phi_P, Q)), **terms(Q, a, b, ev_F, S)}
            ic.emit_record(rec, args.out)


if __name__ == "__main__":
    main()
