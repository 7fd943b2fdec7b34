"""Example inputs for the README's point-cloud and partial-scan pictures, made from FAUST_r.

Writes into ``OUT`` (default ``scans/``):

- ``cloud_080.xyz``, ``cloud_081.xyz``: 5000 random surface points of FAUST_r shapes 80 and 81
  with Gaussian noise of 0.5 % of sqrt(area) (:func:`corrkit.derive.resample_surface`, seeds
  1080 and 1081), and ``cloud_landmarks.txt``: the benchmark's 5 landmarks (``.vts`` rows 1,
  4537, 307, 3, 783) as the nearest points;
- ``cut_080.off``: shape 80 cut by a horizontal plane to 70 % of its area, the legs removed
  (:func:`corrkit.derive.cut_by_plane`), ``full_081.off`` (a copy of shape 81), and
  ``cut_landmarks.txt``: the 3 landmarks that the cut kept (hands and head).

    python benchmarks/make_scans.py scans/
    corrkit-app scans/cloud_080.xyz scans/cloud_081.xyz --landmarks scans/cloud_landmarks.txt --run ifm
    corrkit-app scans/cut_080.off scans/full_081.off --landmarks scans/cut_landmarks.txt --run ifm
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import ifm_common as ic  # noqa: E402


def _write_xyz(path: Path, P: np.ndarray) -> None:
    from corrkit.atomicio import save_txt

    save_txt(path, P, fmt="%.7f")


def _write_off(path: Path, V: np.ndarray, F: np.ndarray) -> None:
    from corrkit.atomicio import atomic_write

    with atomic_write(path, "w") as fh:
        fh.write(f"OFF\n{len(V)} {len(F)} 0\n")
        np.savetxt(fh, V, fmt="%.7f")
        np.savetxt(fh, np.hstack([np.full((len(F), 1), 3), F]), fmt="%d")


def main(argv=None) -> None:
    from scipy.spatial import cKDTree

    from corrkit.derive import cut_by_plane, resample_surface
    from corrkit.landmarks import write_landmarks

    out = Path((argv or sys.argv[1:] or ["scans"])[0])
    out.mkdir(parents=True, exist_ok=True)
    i, j = 80, 81
    M, N = ic.load_shape(i), ic.load_shape(j)
    lm = ic.landmarks(i, j)  # cleaned = file indices on FAUST_r (no vertex is merged)
    names = ["1", "2", "3", "4", "5"]
    clouds = []
    for k, shape in ((i, M), (j, N)):
        P, _ = resample_surface(shape.vertices, shape.faces, 5000, 0.005, seed=1000 + k)
        _write_xyz(out / f"cloud_{k:03d}.xyz", P)
        clouds.append(P)
    pairs = np.stack([cKDTree(clouds[0]).query(M.vertices[lm[:, 0]])[1],
                      cKDTree(clouds[1]).query(N.vertices[lm[:, 1]])[1]], axis=1)
    write_landmarks(out / "cloud_landmarks.txt", pairs, names)
    V, F, kept = cut_by_plane(M.vertices, M.faces, 0.7, direction=np.array([0.0, -1.0, 0.0]))
    _write_off(out / f"cut_{i:03d}.off", V, F)
    _write_off(out / f"full_{j:03d}.off", N.vertices, N.faces)
    inv = -np.ones(M.n_vertices, np.int64)
    inv[kept] = np.arange(len(kept))
    keep = inv[lm[:, 0]] >= 0
    write_landmarks(out / "cut_landmarks.txt", np.stack([inv[lm[keep, 0]], lm[keep, 1]], axis=1),
                    [n for n, k in zip(names, keep, strict=True) if k])
    print(f"wrote {out}: clouds of 5000 points, a cut keeping {len(kept)} of {M.n_vertices} vertices "
          f"and {int(keep.sum())} of 5 landmarks")


if __name__ == "__main__":
    main()
