"""How the start's image cover reads IFM's area ratio when a mesh is remeshed denser or coarser (round 17, offline).

plane17's ``cover2`` (the source's area share within two edge rings of the vertices the start hits) read the
plane-cut ratio best on FAUST_r (mean absolute error 0.037), but two edge rings are a length only at
FAUST_r's density. Here the saved starts of round 16's raw training cuts (seeds 8 and 9) are carried over to
remeshed copies of the pair, with the geometry (so the true ratio) unchanged:

- ``M fine``: the source split by midpoint subdivision (4x faces; the old vertices keep their indices, so
  the start is unchanged);
- ``M half``: the source decimated to half its vertices (pymeshlab quadric edge collapse); each image
  point goes to the nearest kept vertex;
- ``T half``: the part decimated to half its vertices; each new part vertex takes the image of the old
  part vertex nearest to it;
- ``T fine``: the part split by midpoint subdivision; a new vertex takes the source vertex nearest to the
  midpoint of its edge's two images;
- ``M fine T half``: both (the source 8x as dense as the part).

and each estimator (:data:`ESTIMATORS`) is read on every copy against the truth (plane17's records).
Estimates only: IFM is not run. Distances are edge-graph (Dijkstra) distances on the source.

    python benchmarks/ratio17_density.py --out benchmarks/results/ratio17/density.jsonl
    python benchmarks/ratio17_density.py --report benchmarks/results/ratio17/density.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

TAG = "_partial_keep_start-False_partial_boundary-False"
RUNS = (("benchmarks/results/plane16/fresh_seed8_raw.jsonl", "/tmp/plane16/A"),
        ("benchmarks/results/plane16/fresh_seed9_raw.jsonl", "/tmp/plane16/B"))
TRUTHS = ("benchmarks/results/plane17/ratio_cover_fit8.jsonl", "benchmarks/results/plane17/ratio_cover_seed9.jsonl")
VARIANTS = ("base", "M fine", "M half", "T half", "T fine", "M fine T half")
#: Radii in units of the image's sampling length (the coarser of the source's and the part's mean edges,
#: the part's in the source's units).
RADII = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0)


def vertex_mass(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Barycentric vertex areas (a third of each incident triangle's area)."""
    a = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    return np.bincount(F.ravel(), weights=np.repeat(a / 3.0, 3), minlength=len(V))


def mean_edge(V: np.ndarray, F: np.ndarray) -> float:
    """The mean length of the mesh's edges."""
    from corrkit.geometry import edges

    E = edges(np.asarray(F, dtype=np.int64))
    return float(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).mean())


def midpoint_subdivide(V: np.ndarray, F: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each triangle split in four at its edge midpoints: ``(V', F', E)``, old vertices first with their
    indices, then one new vertex per edge ``E[k]`` (index ``len(V) + k``). The surface is unchanged."""
    from corrkit.geometry import edges

    F = np.asarray(F, dtype=np.int64)
    E = edges(F)
    n = len(V)
    key = {(int(a), int(b)): n + k for k, (a, b) in enumerate(E)}

    def mid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.array([key[(min(x, y), max(x, y))] for x, y in zip(a.tolist(), b.tolist(), strict=True)])

    ab, bc, ca = mid(F[:, 0], F[:, 1]), mid(F[:, 1], F[:, 2]), mid(F[:, 2], F[:, 0])
    F2 = np.concatenate([np.stack([F[:, 0], ab, ca], 1), np.stack([ab, F[:, 1], bc], 1),
                         np.stack([ca, bc, F[:, 2]], 1), np.stack([ab, bc, ca], 1)])
    return np.vstack([V, 0.5 * (V[E[:, 0]] + V[E[:, 1]])]), F2, E


def decimate(V: np.ndarray, F: np.ndarray, share: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """The mesh decimated to about ``share`` of its vertices (pymeshlab quadric edge collapse)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(V, F))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(share * len(F)), preservetopology=True,
                                                preserveboundary=True)
    ms.meshing_remove_unreferenced_vertices()
    m = ms.current_mesh()
    return m.vertex_matrix().astype(float), m.face_matrix().astype(np.int64)


def distance_to(V: np.ndarray, F: np.ndarray, seeds: np.ndarray, limit: float) -> np.ndarray:
    """Edge-graph distance of every vertex to the vertex set ``seeds`` (``inf`` beyond ``limit``)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    from corrkit.geometry import edges

    E = edges(np.asarray(F, dtype=np.int64))
    w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    n = len(V)
    G = sp.coo_matrix((w, (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    return dijkstra(G, directed=False, indices=np.unique(seeds), min_only=True, limit=limit)


def ring_cover(F: np.ndarray, mass: np.ndarray, seeds: np.ndarray, rings: int = 2) -> float:
    """The share of the area (``mass``) within ``rings`` edge rings of ``seeds`` (plane17's cover)."""
    import scipy.sparse as sp

    from corrkit.geometry import edges

    E = edges(np.asarray(F, dtype=np.int64))
    n = len(mass)
    A = sp.coo_matrix((np.ones(2 * len(E)), (np.r_[E[:, 0], E[:, 1]], np.r_[E[:, 1], E[:, 0]])), shape=(n, n)).tocsr()
    hit = np.zeros(n, bool)
    hit[seeds] = True
    for _ in range(int(rings)):
        hit = hit | (A @ hit.astype(float) > 0)
    return float(mass[hit].sum() / mass.sum())


def radius_covers(V: np.ndarray, F: np.ndarray, mass: np.ndarray, seeds: np.ndarray,
                  radii: np.ndarray) -> np.ndarray:
    """The area share within each edge-graph distance of ``radii`` of ``seeds``."""
    d = distance_to(V, F, seeds, float(np.max(radii)) * 1.0001)
    return np.array([mass[d <= r].sum() for r in radii]) / mass.sum()


def extrapolated_cover(covers: np.ndarray, radii: np.ndarray) -> float:
    """The cover at radius 0 of the line through the last two ``(radius, cover)`` points.

    Beyond the radius that fills the gaps between hit vertices, growing the hit set adds a band along its
    boundary, of an area linear in the radius; the line through two such points, read at 0, is the area
    the hit set spans, free of the band (and so of the unit the radii are counted in)."""
    (r1, r2), (c1, c2) = radii[-2:], covers[-2:]
    return float(c1 - r1 * (c2 - c1) / (r2 - r1))


def variant(name: str, M, T, start: np.ndarray):
    """``(V_M, F_M, V_T, F_T, start)`` of the remeshed copy ``name`` (module docstring)."""
    from scipy.spatial import cKDTree

    VM, FM = np.asarray(M.vertices, float), np.asarray(M.faces, np.int64)
    VT, FT = np.asarray(T.vertices, float), np.asarray(T.faces, np.int64)
    if name == "base":
        return VM, FM, VT, FT, start
    if name == "M fine":
        V2, F2, _ = midpoint_subdivide(VM, FM)
        return V2, F2, VT, FT, start
    if name == "M half":
        V2, F2 = decimate(VM, FM)
        return V2, F2, VT, FT, cKDTree(V2).query(VM[start])[1]
    if name == "T half":
        V2, F2 = decimate(VT, FT)
        return VM, FM, V2, F2, start[cKDTree(VT).query(V2)[1]]
    if name == "T fine":
        V2, F2, E = midpoint_subdivide(VT, FT)
        mid = cKDTree(VM).query(0.5 * (VM[start[E[:, 0]]] + VM[start[E[:, 1]]]))[1]
        return VM, FM, V2, F2, np.r_[start, mid]
    if name == "M fine T half":
        V2, F2, _ = midpoint_subdivide(VM, FM)
        V3, F3 = decimate(VT, FT)
        return V2, F2, V3, F3, start[cKDTree(VT).query(V3)[1]]
    raise ValueError(name)


def estimates(VM, FM, VT, FT, start: np.ndarray, ratio: float) -> dict:
    """Every estimator on one copy; ``ratio`` (the product's, density-free) sets the part's length scale."""
    mass = vertex_mass(VM, FM)
    aM, aT = mass.sum(), vertex_mass(VT, FT).sum()
    hM = mean_edge(VM, FM)
    hT = mean_edge(VT, FT) * np.sqrt(aM * ratio / aT)  # the part's edge in the source's units
    h = max(hM, hT)
    out = {"hM": hM / np.sqrt(aM), "hT": hT / np.sqrt(aM), "cover0": ring_cover(FM, mass, start, 0),
           "cover1": ring_cover(FM, mass, start, 1), "cover2": ring_cover(FM, mass, start, 2)}
    radii = h * np.array(RADII)
    cov = radius_covers(VM, FM, mass, start, radii)
    for c, v in zip(RADII, cov, strict=True):
        out[f"r{c}"] = float(v)
    src = radius_covers(VM, FM, mass, start, hM * np.array([2.0, 2.5]))  # the source's edge only
    out["src2"], out["src2.5"] = float(src[0]), float(src[1])
    for a, b in ((2.0, 3.0), (2.0, 4.0), (3.0, 4.0)):
        ia, ib = RADII.index(a), RADII.index(b)
        out[f"x{a:g}-{b:g}"] = extrapolated_cover(cov[[ia, ib]], radii[[ia, ib]])
    geo = np.sqrt(aM) * np.array([0.04, 0.05, 0.06])  # fixed radii in the source's sqrt(area)
    for c, v in zip((0.04, 0.05, 0.06), radius_covers(VM, FM, mass, start, geo), strict=True):
        out[f"g{c}"] = float(v)
    return out


def report(paths: list[str]) -> None:
    """Per estimator and copy: mean − truth / mean absolute error, and the shift from the base copy."""
    rows = [json.loads(line) for p in paths for line in Path(p).read_text().splitlines() if line.strip()]
    names = [k for k in rows[0]["base"] if k not in ("hM", "hT")]
    truth = np.array([r["truth"] for r in rows])
    print(f"{len(rows)} cuts; sampling (in sqrt(area) of the source): "
          + ", ".join(f"{v} hM {np.mean([r[v]['hM'] for r in rows]):.4f} hT {np.mean([r[v]['hT'] for r in rows]):.4f}"
                      for v in VARIANTS))
    print("| estimate | " + " | ".join(VARIANTS) + " | largest mean shift from base |")
    print("|---|" + "---|" * (len(VARIANTS) + 1))
    for n in names:
        cells, shifts = [], []
        base = np.array([r["base"][n] for r in rows])
        for v in VARIANTS:
            x = np.array([r[v][n] for r in rows])
            cells.append(f"{(x - truth).mean():+.3f} / {np.abs(x - truth).mean():.3f}")
            shifts.append((x - base).mean())
        print(f"| {n} | " + " | ".join(cells) + f" | {max(shifts, key=abs):+.3f} |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out")
    ap.add_argument("--report", nargs="*")
    ap.add_argument("--limit", type=int, default=0)
    args = ap.parse_args(argv)
    if args.report:
        report(args.report)
        return
    import ifm_common as ic
    import plane15_flips as pf

    truth = {}
    for f in TRUTHS:
        for line in Path(f).read_text().splitlines():
            e = json.loads(line)
            truth[(e["source"], e["target"], e["seed"])] = e["ratios"]["truth"]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    count = 0
    for path, maps in RUNS:
        for rec in ic.pending_records(path, out):
            key = ic.pair_seed(rec)
            if rec["landmarks"] < 2:
                continue
            if args.limit and count >= args.limit:
                return
            count += 1
            i, t, seed = key
            M, T, _, _, _ = pf.cut_pair(i, t, seed)
            start = np.load(f"{maps}/maps_plane_{i:03d}_{t:03d}_{seed}{TAG}.npz")["start"].astype(np.int64)
            row = {"source": i, "target": t, "seed": seed, "truth": truth[key], "ratio": rec["ratio"]}
            for v in VARIANTS:
                row[v] = estimates(*variant(v, M, T, start), rec["ratio"])
            ic.append_record(row, out)
            print(f"{i:03d}->{t:03d} truth {truth[key]:.3f} " + " ".join(
                f"{v}: c2 {row[v]['cover2']:.3f} r2.5 {row[v]['r2.5']:.3f} x {row[v]['x2-4']:.3f}" for v in VARIANTS),
                flush=True)


if __name__ == "__main__":
    main()
