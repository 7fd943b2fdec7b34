"""Generate the bad-input corpus: mesh and landmark files that users really bring, with expectations.

Run ``python tests/corpus/make_corpus.py OUTDIR`` to write the files (and ``cases.json`` listing
what each should do), or call :func:`build` from a test. Every file is generated here from one small
analytic shape, so nothing binary is committed and the expectations stay next to the data.

The shape (:func:`mirror_shape`) is a bumpy ellipsoid with exactly one mirror symmetry (y -> -y):
a map between it and a copy can only tell the true map from its mirror image through the surface
orientation, so the orientation cases check that inverted or inconsistent faces still give the
orientation-consistent (non-mirrored) map.

Kinds: ``mesh-error`` and ``landmark-error`` cases must make ``corrkit match`` fail with exit 2
and one line naming the file, the problem (``expect`` fragments) and the fix; ``mesh-ok`` and
``landmark-ok`` cases must work, and ``gt[j]`` (``-1``: not checked) is the source file vertex of
target file vertex ``j``; ``warn`` is a fragment of the expected warning. ``tests/corpus/hostile.py``
adds the hostile cases (PLY header grammar, FIFOs and devices, size limits, ground truth, sessions,
autosaves) and the kinds ``gt-error``, ``session-error``/``session-ok`` and ``autosave-error``;
``extra["env"]`` holds environment variables a case runs with.
"""

from __future__ import annotations

import json
import struct
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

SOURCE = "source.off"
TARGET = "target.off"


@dataclass
class Case:
    """One corpus file and what ``corrkit match`` must do with it."""

    name: str
    kind: str
    expect: tuple[str, ...] = ()
    gt: list[int] | None = None
    warn: str | None = None
    args: tuple[str, ...] = ()
    note: str = ""
    extra: dict = field(default_factory=dict)


# --------------------------------------------------------------------------------------------------
# Shapes and writers


def icosphere(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere (pymeshlab), outward faces."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.create_sphere(subdiv=subdivisions)
    m = ms.current_mesh()
    V = np.array(m.vertex_matrix(), float)
    return V / np.linalg.norm(V, axis=1, keepdims=True), np.array(m.face_matrix(), np.int64)


def mirror_shape(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A bumpy ellipsoid whose only symmetry is the mirror y -> -y (642 vertices at 3 subdivisions)."""
    V, F = icosphere(subdivisions)

    def bump(c, s):
        return np.exp(-((V - np.asarray(c)) ** 2).sum(1) / s)

    r = (1 + 0.35 * bump([0.7, 0, 0.7], 0.15) + 0.2 * bump([-0.8, 0, -0.3], 0.1)
         + 0.25 * bump([0, 0.7, 0.7], 0.08) + 0.25 * bump([0, -0.7, 0.7], 0.08))
    return V * r[:, None] * np.array([1.6, 1.0, 0.8]), F


def mirror_partner(V: np.ndarray) -> np.ndarray:
    """Index of the mirror image (y -> -y) of every vertex of :func:`mirror_shape`."""
    from scipy.spatial import cKDTree

    return cKDTree(V).query(V * [1, -1, 1])[1]


def _num(x: float) -> str:
    return repr(float(x))


def write_off(path: Path, V, faces, header: str = "OFF") -> None:
    """ASCII OFF with polygons of any size."""
    lines = [header, f"{len(V)} {len(faces)} 0"]
    lines += [" ".join(_num(x) for x in v) for v in V]
    lines += [f"{len(f)} " + " ".join(str(int(i)) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")


def write_obj(path: Path, V, faces) -> None:
    """OBJ (1-based), polygons of any size."""
    lines = ["# corrkit corpus"] + ["v " + " ".join(_num(x) for x in v) for v in V]
    lines += ["f " + " ".join(str(int(i) + 1) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")


def ply_bytes(V, F, binary: bool = True, with_faces: bool = True) -> bytes:
    """PLY bytes (binary little-endian or ASCII), float vertices, uchar/int triangle lists."""
    head = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0", "comment corrkit corpus",
            f"element vertex {len(V)}", "property float x", "property float y", "property float z"]
    if with_faces:
        head += [f"element face {len(F)}", "property list uchar int vertex_indices"]
    head.append("end_header")
    text = ("\n".join(head) + "\n").encode()
    if binary:
        body = np.asarray(V, "<f4").tobytes()
        if with_faces:
            rec = np.zeros(len(F), dtype=[("n", "u1"), ("i", "<i4", 3)])
            rec["n"], rec["i"] = 3, F
            body += rec.tobytes()
        return text + body
    rows = [" ".join(_num(x) for x in v) for v in V]
    if with_faces:
        rows += ["3 " + " ".join(str(int(i)) for i in f) for f in F]
    return text + ("\n".join(rows) + "\n").encode()


def stl_bytes(V, F) -> bytes:
    """Binary STL."""
    rec = np.zeros(len(F), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = np.asarray(V)[F]
    return b"corrkit corpus".ljust(80, b" ") + struct.pack("<I", len(F)) + rec.tobytes()


def _permuted(V, F, seed):
    perm = np.random.default_rng(seed).permutation(len(V))
    inv = np.argsort(perm)
    return V[perm], inv[F], perm


def _polygon_fans(F: np.ndarray, centres: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Replace each centre vertex's fan of triangles by one polygon (its ring), in face order."""
    used = np.zeros(len(F), bool)
    polys = []
    for v in centres:
        fans = np.flatnonzero((F == v).any(axis=1))
        if used[fans].any():
            continue
        nxt = {}
        for f in F[fans]:
            k = int(np.flatnonzero(f == v)[0])
            nxt[int(f[(k + 1) % 3])] = int(f[(k + 2) % 3])
        ring = [next(iter(nxt))]
        while len(ring) < len(nxt):
            ring.append(nxt[ring[-1]])
        polys.append(np.array(ring))
        used[fans] = True
    return polys, used


def _quads(F: np.ndarray, skip: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Merge pairs of triangles sharing an edge into quads (greedy); returns quads and used faces."""
    used = skip.copy()
    edge_face: dict[tuple[int, int], int] = {}
    quads = []
    for fi, f in enumerate(F):
        if used[fi]:
            continue
        for k in range(3):
            a, b = int(f[k]), int(f[(k + 1) % 3])
            other = edge_face.get((b, a))
            if other is not None and not used[other]:
                g = F[other]
                c = int(f[(k + 2) % 3])
                d = int(g[~np.isin(g, [a, b])][0])
                quads.append(np.array([a, d, b, c]))  # a -> d -> b -> c keeps f's orientation
                used[fi] = used[other] = True
                break
        else:
            for k in range(3):
                edge_face[(int(f[k]), int(f[(k + 1) % 3]))] = fi
    return quads, used


# --------------------------------------------------------------------------------------------------
# The corpus


def build(out: str | Path) -> list[Case]:
    """Write the corpus into ``out`` (created) and return its cases (also saved as ``cases.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    V, F = mirror_shape(3)
    n = len(V)
    write_off(out / SOURCE, V, F)
    Vt, Ft, perm = _permuted(V, F, seed=1)
    write_off(out / TARGET, Vt, Ft)
    rng = np.random.default_rng(7)
    cases: list[Case] = []

    def err(name, data, *expect, note=""):
        (out / name).write_bytes(data if isinstance(data, bytes) else data.encode())
        cases.append(Case(name, "mesh-error", tuple(expect), note=note))

    def ok(name, gt, warn=None, args=(), note="", **extra):
        cases.append(Case(name, "mesh-ok", (), [int(x) for x in gt], warn, tuple(args), note, extra))

    good_off = (out / TARGET).read_bytes()
    # --- unreadable files
    err("empty.off", b"", "file is empty")
    err("blank.obj", b"\n   \n\t\n", "only whitespace")
    err("truncated.off", good_off[: int(len(good_off) * 0.6)], "truncated")
    good_ply = ply_bytes(Vt, Ft)
    err("truncated_binary.ply", good_ply[: int(len(good_ply) * 0.7)], "truncated")
    good_stl = stl_bytes(Vt, Ft)
    err("truncated_binary.stl", good_stl[:-30], "truncated")
    for ext in ("off", "ply", "obj", "stl"):
        err(f"random.{ext}", rng.bytes(4096), f"could not be read as {'a' if ext == 'ply' else 'an'} {ext.upper()}")
    err("mesh.xyz", good_off, "line 1 is not a row of numbers", "'x y z'",
        note="wrong extension; the content is OFF, read as a point-cloud text file")
    err("off_content.ply", good_off, "could not be read as a PLY", "looks like OFF",
        note="an OFF file named .ply")
    err("off_bad_counts.off", good_off.replace(f"\n{n} ".encode(), f"\n{n + 500} ".encode(), 1),
        f"declares {n + 500} vertices", note="vertex count larger than the data")
    err("off_counts_not_numbers.off", b"OFF\nmany 3 0\n0 0 0\n", "is not 'vertices faces edges' integers")
    bad_face = good_off.rsplit(b"\n3 ", 1)
    err("off_face_index_out_of_range.off", bad_face[0] + f"\n3 0 1 {n + 7}\n".encode(), f"refers to vertex {n + 7}",
        note="crashes pymeshlab's own reader")
    err("off_face_too_short.off", bad_face[0] + b"\n5 0 1 2\n", "declares a face of 5 corners",
        note="crashes pymeshlab's own reader")
    err("obj_index_zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "OBJ indices start at 1",
        note="crashes pymeshlab's own reader")
    err("binary.off", b"OFF BINARY\n" + b"\0" * 64, "binary OFF is not supported")
    (out / "point_cloud.ply").write_bytes(ply_bytes(Vt, Ft, binary=True, with_faces=False))
    ok("point_cloud.ply", perm, note="the target's vertices without faces: matched as a point cloud")
    (out / "point_cloud.off").write_text(f"OFF\n{n} 0 0\n" + "\n".join(" ".join(_num(x) for x in v) for v in Vt)
                                         + "\n")
    ok("point_cloud.off", perm, note="an OFF file with no faces: matched as a point cloud")
    Vnan = Vt.copy()
    Vnan[[3, 40], 1] = np.nan
    write_off(out / "nan.off", Vnan, Ft)
    cases.append(Case("nan.off", "mesh-error", ("2 line(s) hold NaN or infinite coordinates", "line 6, 43")))
    Vinf = Vt.copy()
    Vinf[5, 2] = np.inf
    write_obj(out / "inf.obj", Vinf, Ft)
    cases.append(Case("inf.obj", "mesh-error", ("NaN or infinite",)))
    (out / "nan_binary.ply").write_bytes(ply_bytes(Vnan, Ft, binary=True))
    cases.append(Case("nan_binary.ply", "mesh-error", ("2 vertices have NaN or infinite coordinates",)))
    write_off(out / "huge_coordinates.off", Vt * 1e200, Ft)
    cases.append(Case("huge_coordinates.off", "mesh-error", ("overflow", "Rescale")))
    write_off(out / "single_triangle.off", np.eye(3), [[0, 1, 2]])
    cases.append(Case("single_triangle.off", "mesh-error", ("only 3 usable vertices", "at least 50")))
    line = np.stack([np.linspace(0, 1, 60), np.zeros(60), np.zeros(60)], 1)
    write_off(out / "all_zero_area.off", line, [[i, i + 1, i + 2] for i in range(58)])
    cases.append(Case("all_zero_area.off", "mesh-error", ("no faces with non-zero area",)))
    tiny = icosphere(0)
    write_off(out / "too_small.off", *tiny)
    cases.append(Case("too_small.off", "mesh-error", ("only 12 usable vertices",)))

    # --- files that must work (target file vertex j corresponds to source vertex gt[j])
    write_obj(out / "plain.obj", Vt, Ft)
    ok("plain.obj", perm)
    (out / "binary.ply").write_bytes(good_ply)
    ok("binary.ply", perm)
    (out / "ascii.ply").write_bytes(ply_bytes(Vt, Ft, binary=False))
    ok("ascii.ply", perm)
    (out / "binary.stl").write_bytes(good_stl)
    first = np.unique(Ft.ravel(), return_index=True)[1]
    stl_order = np.unique(Ft.ravel())[np.argsort(first)]  # distinct corners by first appearance
    ok("binary.stl", perm[stl_order], note="STL vertices: distinct corners in order of first appearance")
    centres = np.flatnonzero(rng.random(n) < 0.08)
    polys, fan_used = _polygon_fans(Ft, centres)
    quads, used = _quads(Ft, fan_used)
    rest = [f for f, u in zip(Ft, used, strict=True) if not u]
    write_obj(out / "quads_ngons.obj", Vt, polys + quads + rest)
    removed = np.setdiff1d(np.arange(n), np.concatenate([np.concatenate(polys + quads + rest)]))
    gt = perm.copy()
    gt[removed] = -1
    ok("quads_ngons.obj", gt, note=f"{len(quads)} quads, {len(polys)} pentagons/hexagons, rest triangles",
       polygons=len(polys), quads=len(quads))
    # duplicate vertices: every face corner that uses vertex i < n/2 uses its copy instead, half the time
    dup_of = np.arange(0, n, 3)
    Vd = np.vstack([Vt, Vt[dup_of]])
    Fd = Ft.copy()
    copy_index = {int(v): n + k for k, v in enumerate(dup_of)}
    for fi in range(0, len(Fd), 2):
        Fd[fi] = [copy_index.get(int(i), int(i)) for i in Fd[fi]]
    write_off(out / "duplicate_vertices.off", Vd, Fd)
    ok("duplicate_vertices.off", np.concatenate([perm, perm[dup_of]]))
    Vi = np.vstack([Vt, rng.normal(size=(5, 3)) * 0.1 + [0, 0, 3]])
    write_off(out / "isolated_vertices.off", Vi, Ft)
    ok("isolated_vertices.off", np.concatenate([perm, -np.ones(5, int)]))
    Fz = np.vstack([Ft, [[0, 0, 1], [2, 3, 3]]])
    Vz = np.vstack([Vt, Vt[0] * 0.5 + Vt[1] * 0.5])  # a vertex on edge 0-1: triangle (0, 1, mid) has zero area
    Fz = np.vstack([Fz, [[0, 1, n]]])
    write_off(out / "zero_area_faces.off", Vz, Fz)
    ok("zero_area_faces.off", np.concatenate([perm, [-1]]))
    a, b = Ft[0, 0], Ft[0, 1]
    apex = 0.5 * (Vt[a] + Vt[b]) + 0.3 * np.cross(Vt[b] - Vt[a], [0, 0, 1.0])
    write_off(out / "non_manifold_edge.off", np.vstack([Vt, apex]), np.vstack([Ft, [[a, b, n]]]))
    ok("non_manifold_edge.off", np.concatenate([perm, [-1]]), warn="non-manifold edges")
    Vs, Fs = icosphere(1)
    Vc = np.vstack([Vt, Vs * 0.2 + [4.0, 0, 0]])
    Fc = np.vstack([Ft, Fs + n])
    write_off(out / "two_components.off", Vc, Fc)
    ok("two_components.off", np.concatenate([perm, -np.ones(len(Vs), int)]), warn="dropped 1 small connected component",
       note="a small floating piece (debris) is dropped with a warning that counts it")
    ok("two_components.off", np.concatenate([perm, -np.ones(len(Vs), int)]), args=("--keep-largest",))
    write_off(out / "inverted_orientation.off", Vt, Ft[:, ::-1])
    ok("inverted_orientation.off", perm, warn="faces had inconsistent or inward orientation",
       note="every face inward: the loader makes the closed surface outward again", mirror_check=True)
    Fi = Ft.copy()
    flip = rng.random(len(Fi)) < 0.3
    Fi[flip] = Fi[flip][:, ::-1]
    write_off(out / "inconsistent_orientation.off", Vt, Fi)
    ok("inconsistent_orientation.off", perm, warn="faces had inconsistent or inward orientation",
       note="30% of faces flipped at random", mirror_check=True)
    write_off(out / "colour_off.off", np.hstack([Vt, np.full((n, 4), 0.5)]), Ft, header="COFF")
    ok("colour_off.off", perm, note="COFF with per-vertex colours")
    # --- units and placement (issue 11, item 1): the target in other units than the source, or far away
    write_off(out / "target_millimetres.off", Vt * 1000.0, Ft)
    ok("target_millimetres.off", perm, note="the target x 1000 (millimetres against metres)", mirror_check=True)
    write_off(out / "target_kilometres.off", Vt * 1e-3, Ft)
    ok("target_kilometres.off", perm, note="the target x 0.001", mirror_check=True)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q if np.linalg.det(Q) > 0 else -Q  # a rotation (det +1): a reflection would be the mirror case
    write_off(out / "target_moved.off", (Vt @ Q.T + [2e4, -1e4, 5e3]) * 30.0, Ft)
    ok("target_moved.off", perm, note="the target rotated, 20 km away and x 30", mirror_check=True)

    # --- parameters that would make a degenerate map (issue 11, items 2 and 8): refused, exit 2
    def bad_set(name, sets, *expect):
        cases.append(Case(name, "param-error", tuple(expect),
                          args=tuple(a for s in sets for a in ("--set", s))))

    bad_set("set_w_desc_nan", ["init.w_desc=nan"], "w_desc", "finite")
    bad_set("set_w_lap_inf", ["init.w_lap=inf"], "w_lap", "finite")
    bad_set("set_all_weights_zero", ["init.w_desc=0", "init.w_lap=0", "init.w_comm=0", "init.w_orient=0"], "w_desc")
    bad_set("set_sinkhorn_eps_nan", ["sinkhorn_eps=NaN"], "sinkhorn_eps", "finite")

    # --- landmark files for the pair (source.off, target.off): "source target" file indices
    inv = np.argsort(perm)  # source vertex i is target vertex inv[i]

    def lm(name, text, *expect, kind="landmark-error", args=()):
        (out / name).write_bytes(text if isinstance(text, bytes) else text.encode())
        cases.append(Case(name, kind, tuple(expect), args=tuple(args)))

    pairs = [(i, int(inv[i])) for i in (0, 100, 200, 300, 400)]
    good_lm = "".join(f"{a} {b}\n" for a, b in pairs)
    lm("lm_out_of_range.txt", good_lm + f"5 {n + 10}\n", f"target vertex {n + 10}, but the target mesh has only")
    lm("lm_out_of_range_source.txt", f"{n} 3\n" + good_lm, f"source vertex {n}, but the source mesh has only")
    lm("lm_duplicate_source.txt", good_lm + f"0 {int(inv[1])}\n", "source vertex 0 is used by more than one")
    lm("lm_duplicate_target.txt", good_lm + f"1 {pairs[0][1]}\n", f"target vertex {pairs[0][1]} is used by more")
    lm("lm_three_columns.txt", good_lm + "1 2 3\n", "line 6 has 3 columns, expected 2")
    lm("lm_one_column.txt", "# comment\n7\n", "line 2 has 1 column, expected 2")
    lm("lm_non_numeric.txt", good_lm + "left_hand right_hand\n", "line 6 is not two integers")
    lm("lm_float.txt", "1.5 2\n", "line 1 is not two integers")
    lm("lm_negative.txt", "-1 2\n", "line 1 has a negative index")
    lm("lm_binary.txt", b"\x89PNG\r\n\x1a\n" + rng.bytes(200), "is not a text file")
    lm("lm_one_based_zero.txt", "0 1\n", "line 1 holds index 0, but the file is read as 1-based",
       args=("--landmarks-one-based",))
    lm("lm_huge.txt", "123456789012345678901234567890 1\n", "index too large to be a vertex")
    cases.append(Case("lm_does_not_exist.txt", "landmark-error", ("landmark file not found",)))
    lm("lm_good_crlf_bom.txt", "\ufeff# source target\r\n" + good_lm.replace("\n", "\r\n"), kind="landmark-ok")
    lm("lm_good_comments_commas.txt", "# pairs\n" + "".join(f"{a}, {b}  # point\n" for a, b in pairs),
       kind="landmark-ok")
    lm("lm_empty.txt", "# no landmarks yet\n\n", kind="landmark-ok")

    from hostile import add_cases  # the hostile cases of issue 11 (same folder)

    cases += add_cases(out, Case, V, F, Vt, Ft, perm)
    with open(out / "cases.json", "w") as fh:
        json.dump({"source": SOURCE, "target": TARGET, "perm": perm.tolist(),
                   "mirror": mirror_partner(V).tolist(), "cases": [asdict(c) for c in cases]}, fh)
    return cases


def load_cases(out: str | Path) -> tuple[dict, list[Case]]:
    """Read ``cases.json`` written by :func:`build`."""
    meta = json.loads((Path(out) / "cases.json").read_text())
    cases = [Case(**{**c, "expect": tuple(c["expect"]), "args": tuple(c["args"])}) for c in meta.pop("cases")]
    return meta, cases


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("corpus_out")
    made = build(target)
    print(f"wrote {len(made)} cases to {target}")
