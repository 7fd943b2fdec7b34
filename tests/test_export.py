"""Exports and session files (corrkit.export): every file written, read back and checked.

The pair is a bumpy torus and a permuted copy whose file has a duplicated and an isolated vertex,
so cleaning changes the vertex order and every exported index must be translated back.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from meshes import bumpy_torus, permuted_copy, write_off

from corrkit.errors import CorrkitError
from corrkit.export import (
    GeodesicErrorEvaluator,
    MatchBundle,
    SessionError,
    bundle_from_session,
    export_all,
    export_fmap,
    export_landmarks,
    export_maps,
    export_metrics,
    export_ply,
    inverse_p2p,
    read_metrics_csv,
    read_session,
    run_exporters,
    write_session,
)
from corrkit.mapio import p2p_from_file_order, read_p2p
from corrkit.registry import registry
from corrkit.shape import Shape


def _read_ply(path):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix()), np.asarray(m.face_matrix()), np.asarray(m.vertex_color_matrix())


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """Source torus; target = permuted copy + a duplicate of vertex 10 (used by face 0) + an isolated vertex."""
    folder = tmp_path_factory.mktemp("export_pair")
    V, F = bumpy_torus(24, 12)
    Vt, Ft, perm = permuted_copy(V, F, seed=4)
    n = len(Vt)
    dup_of = 10
    Vt2 = np.vstack([Vt, Vt[dup_of], [[4.0, 4.0, 4.0]]])
    Ft2 = Ft.copy()
    face = int(np.flatnonzero((Ft == dup_of).any(axis=1))[0])
    Ft2[face][Ft2[face] == dup_of] = n  # the duplicate is used by one face
    write_off(folder / "src.off", V, F)
    write_off(folder / "tgt.off", Vt2, Ft2)
    gt_file = np.concatenate([perm, [perm[dup_of]], [perm[0]]])  # the isolated vertex: any valid index
    S, T = Shape.load(folder / "src.off"), Shape.load(folder / "tgt.off")
    assert T.n_file_vertices == n + 2 and T.n_vertices < T.n_file_vertices  # cleaning merged/dropped
    p2p = p2p_from_file_order(gt_file, S, T)
    gt_file = S.clean_to_file[p2p[T.file_to_clean]]  # what a perfect map exports (isolated -> its stand-in)
    metrics = [
        {"run": r, "label": f"run{r}", "step": s, "k": 20 + 5 * s, "k_N": 20 + 5 * s, "k_M": 20 + 5 * s,
         "seconds": 0.01 * s, "energy": 1.0 / (s + 1), "coverage": 0.9, "smoothness": 1.1,
         "mean_error": 0.1 / (s + 1) if r == 1 else float("nan")}
        for r in (1, 2) for s in range(4)
    ]
    bundle = MatchBundle(S, T, p2p, np.arange(12.0).reshape(3, 4), [[0, 5], [7, n]], ["nose", "tail"],
                         "fmap", {"k": 20}, "ifm", {"samples": 500, "k_max": 40}, metrics)
    return bundle, folder, gt_file, perm


def test_maps_in_both_directions_keep_file_order_and_state_the_base(pair, tmp_path):
    bundle, _, gt_file, _ = pair
    S, T = bundle.source, bundle.target
    for one_based in (False, True):
        out = tmp_path / f"b{int(one_based)}"
        files = export_maps(bundle, out, one_based=one_based)
        assert sorted(f.name for f in files) == sorted(
            f"src--tgt_{d}.{e}" for d in ("target_to_source", "source_to_target") for e in ("txt", "npy"))
        fwd_txt = out / "src--tgt_target_to_source.txt"
        head = [ln for ln in fwd_txt.read_text().splitlines() if ln.startswith("#")]
        assert f"# index-base: {int(one_based)}" in head and "# direction: tgt -> src" in head
        rev_txt = out / "src--tgt_source_to_target.txt"
        assert "# direction: src -> tgt" in rev_txt.read_text()
        raw = np.loadtxt(fwd_txt, dtype=np.int64)
        assert raw.min() == int(one_based) and len(raw) == T.n_file_vertices
        fwd = read_p2p(fwd_txt, n_target=T.n_file_vertices, n_source=S.n_file_vertices)
        np.testing.assert_array_equal(fwd, gt_file)
        np.testing.assert_array_equal(np.load(out / "src--tgt_target_to_source.npy"), gt_file)
        rev = read_p2p(rev_txt, n_target=S.n_file_vertices, n_source=T.n_file_vertices)
        np.testing.assert_array_equal(np.load(out / "src--tgt_source_to_target.npy"), rev)
        assert len(rev) == S.n_file_vertices
        # a bijection on the cleaned vertices: the reverse map is its exact inverse
        np.testing.assert_array_equal(fwd[rev], np.arange(S.n_file_vertices))


def test_inverse_uses_the_nearest_preimage_where_the_map_is_not_onto():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [10, 0, 0]])
    p2p = np.array([2, 0, 0, 3])  # source 1 is never hit; 0 is hit by targets 1 and 2
    inv = inverse_p2p(p2p, V)
    assert inv[0] == 1 and inv[2] == 0 and inv[3] == 3
    assert inv[1] in (0, 1)  # the preimage of source 0 or 2, both at distance 1
    assert p2p[inv[1]] in (0, 2)


def test_position_colours_follow_the_principal_axes():
    """Colour channels are the principal coordinates: red along the longest extent, green the next."""
    from corrkit.export import position_colors

    rng = np.random.default_rng(0)
    V = rng.uniform(0, 1, (4000, 3)) * [4.0, 2.0, 0.5]
    c = position_colors(V)
    assert c.shape == V.shape and c.min() >= 0.12 and c.max() <= 0.95
    for channel, axis in ((0, 0), (1, 1), (2, 2)):
        assert abs(np.corrcoef(c[:, channel], V[:, axis])[0, 1]) > 0.98
    np.testing.assert_allclose(position_colors(V + [5.0, -3.0, 1.0]), c, atol=1e-9)  # translation-invariant
    # Nearby points get nearby colours: at most the colour range over the 1st-99th percentile extent.
    step = 0.83 * 0.01 / (np.percentile(V[:, 2], 99) - np.percentile(V[:, 2], 1))
    moved = position_colors(np.vstack([V, V[:1] + [0.0, 0.0, 0.01]]))
    assert np.abs(moved[-1] - moved[0]).max() <= 1.05 * step


def test_fmap_npy_and_text(pair, tmp_path):
    bundle = pair[0]
    npy, txt = export_fmap(bundle, tmp_path)
    np.testing.assert_array_equal(np.load(npy), bundle.C)
    np.testing.assert_allclose(np.loadtxt(txt), bundle.C)
    assert "rows = target basis" in txt.read_text().splitlines()[0]


def test_ply_meshes_carry_correspondence_colours_in_file_order(pair, tmp_path):
    bundle, folder, gt_file, _ = pair
    S, T = bundle.source, bundle.target
    src_ply, tgt_ply = export_ply(bundle, tmp_path)
    Vs, Fs, Cs = _read_ply(src_ply)
    Vt, Ft, Ct = _read_ply(tgt_ply)
    assert len(Vs) == S.n_file_vertices and len(Vt) == T.n_file_vertices
    assert len(Fs) == len(S.faces) and len(Ft) == len(T.faces)
    # vertex j of the PLY is vertex j of the original file (positions re-read from it)
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(folder / "tgt.off"))
    np.testing.assert_allclose(Vt, ms.current_mesh().vertex_matrix(), atol=1e-12)
    # target vertex j shows the colour of its matched source vertex (same 8-bit quantisation)
    np.testing.assert_array_equal(Ct[:, :3], Cs[gt_file, :3])
    np.testing.assert_allclose(Cs[:, :3], bundle.colors()[S.file_to_clean], atol=1 / 255 + 1e-9)  # 8-bit (truncated)
    assert Cs[:, :3].std(axis=0).min() > 0.05  # really coloured, not one flat colour


def test_landmarks_txt_and_pp(pair, tmp_path):
    from corrkit.landmarks import read_landmarks
    from corrkit.pickpoints import read_pp_pair

    bundle = pair[0]
    txt, sp, tp = export_landmarks(bundle, tmp_path)
    assert "0-based" in txt.read_text().splitlines()[0]
    np.testing.assert_array_equal(read_landmarks(txt), bundle.landmarks)
    pairs, names, _ = read_pp_pair(sp, tp, bundle.source, bundle.target)
    assert names == ["nose", "tail"]
    # .pp stores positions: the duplicated target vertex snaps back to its cleaned stand-in's file index
    np.testing.assert_array_equal(
        bundle.target.file_to_clean[pairs[:, 1]], bundle.target.file_to_clean[bundle.landmarks[:, 1]])
    np.testing.assert_array_equal(pairs[:, 0], bundle.landmarks[:, 0])


def test_metrics_csv_and_plots(pair, tmp_path):
    bundle = pair[0]
    files = export_metrics(bundle, tmp_path, x="step")
    csv_path = files[0]
    rows = read_metrics_csv(csv_path)
    assert len(rows) == len(bundle.metrics)
    for a, b in zip(rows, bundle.metrics, strict=True):
        assert a["run"] == b["run"] and a["step"] == b["step"] and a["k"] == b["k"]
        assert a["energy"] == pytest.approx(b["energy"])
        assert (np.isnan(a["mean_error"]) and np.isnan(b["mean_error"])) or a["mean_error"] == pytest.approx(
            b["mean_error"])
    pngs = {p.name for p in files[1:]}
    assert pngs == {f"src--tgt_{m}.png" for m in ("mean_error", "energy", "coverage", "smoothness")}
    for p in files[1:]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


def test_session_round_trip_and_changed_mesh_refused(pair, tmp_path):
    bundle, folder, gt_file, _ = pair
    path = write_session(tmp_path / "s.json", bundle)
    data = json.loads(path.read_text())
    assert data["corrkit_version"] and data["source"]["sha256"] and data["map"]["index_base"] == 0
    assert data["refiner"] == {"name": "ifm", "params": {"samples": 500, "k_max": 40}}
    s = read_session(path)
    assert (s.source, s.target) == ((folder / "src.off").resolve(), (folder / "tgt.off").resolve())
    np.testing.assert_array_equal(s.p2p_file, gt_file)
    np.testing.assert_array_equal(s.landmarks, bundle.landmarks)
    assert s.landmark_names == ["nose", "tail"] and s.init_params == {"k": 20}
    np.testing.assert_array_equal(s.C, bundle.C)
    assert len(s.metrics) == 8 and np.isnan(s.metrics[-1]["mean_error"])
    b2 = bundle_from_session(s)
    np.testing.assert_array_equal(b2.p2p, bundle.p2p)

    # a changed mesh file is refused with the file, the problem and the fix
    changed = tmp_path / "copy"
    changed.mkdir()
    for name in ("src.off", "tgt.off"):
        (changed / name).write_bytes((folder / name).read_bytes())
    b3 = MatchBundle(Shape.load(changed / "src.off"), Shape.load(changed / "tgt.off"), bundle.p2p)
    p3 = write_session(changed / "s.json", b3)
    read_session(p3)
    text = (changed / "tgt.off").read_text().splitlines()
    text[2] = " ".join(str(float(x) + 1e-3) for x in text[2].split())
    (changed / "tgt.off").write_text("\n".join(text) + "\n")
    with pytest.raises(SessionError, match="target mesh file .*tgt.off changed since the session was saved") as exc:
        read_session(p3)
    assert "Restore the original mesh file" in str(exc.value) and "s.json" in str(exc.value)
    (changed / "src.off").unlink()
    with pytest.raises(SessionError, match="source mesh .* was not found"):
        read_session(p3)
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(SessionError, match="is not a corrkit session file"):
        read_session(bad)


def test_session_finds_meshes_moved_with_it(pair, tmp_path):
    bundle, folder, _, _ = pair
    a = tmp_path / "a"
    a.mkdir()
    for name in ("src.off", "tgt.off"):
        (a / name).write_bytes((folder / name).read_bytes())
    b = MatchBundle(Shape.load(a / "src.off"), Shape.load(a / "tgt.off"), bundle.p2p)
    write_session(a / "s.json", b)
    moved = tmp_path / "moved"
    a.rename(moved)
    s = read_session(moved / "s.json")
    assert s.source == (moved / "src.off").resolve()


def test_export_all_through_the_registry(pair, tmp_path):
    bundle = pair[0]
    names = registry(refresh=True).names("exporter")
    assert names == ["maps", "fmap", "ply", "landmarks", "metrics", "session"]
    files = export_all(bundle, tmp_path, one_based=True)
    assert len(files) == 4 + 2 + 2 + 3 + 1 + 4 + 1 and all(f.exists() for f in files)
    # parts without data are skipped when running everything, and fail clearly when asked for
    bare = MatchBundle(bundle.source, bundle.target, bundle.p2p)
    got = {f.name for f in run_exporters(bare, tmp_path / "bare")}
    assert not any("landmarks" in n or "metrics" in n or "fmap" in n for n in got) and "src--tgt_session.json" in got
    with pytest.raises(CorrkitError, match="no per-step metrics"):
        run_exporters(bare, tmp_path / "bare", ["metrics"])
    with pytest.raises(CorrkitError, match="no map to export"):
        run_exporters(MatchBundle(bundle.source, bundle.target), tmp_path / "none")


def test_error_evaluator_matches_the_evaluation_module():
    from corrkit.evaluation import geodesic_errors
    from corrkit.geodesics import geodesic_solver
    from corrkit.samples import sample_pair

    p = sample_pair()
    S, T = Shape.load(p["source"]), Shape.load(p["target"])
    gt = read_p2p(p["gt"], T.n_file_vertices, S.n_file_vertices)
    gs, gtgt = S.file_to_clean[gt], T.file_to_clean
    ev = GeodesicErrorEvaluator(S, gs, gtgt)
    wrong = np.roll(p2p_from_file_order(gt, S, T), 7)
    ref = geodesic_errors(wrong, gs, gtgt, S, distances=geodesic_solver(S))
    np.testing.assert_allclose(ev.errors(wrong), ref, rtol=1e-5, atol=1e-6)
    sub = GeodesicErrorEvaluator(S, gs, gtgt, max_sources=100)
    assert len(np.unique(sub.gt_source)) <= 100
    np.testing.assert_allclose(sub.errors(wrong), ref[sub.lines], rtol=1e-5, atol=1e-6)


def _cli(*args):
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen"}
    return subprocess.run([sys.executable, "-m", "corrkit.cli", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_cli_match_export_and_session_then_corrkit_export(tmp_path):
    from corrkit.samples import sample_pair

    p = sample_pair()
    out, ses, exp = tmp_path / "map.txt", tmp_path / "run.json", tmp_path / "exp"
    r = _cli("match", p["source"], p["target"], "--landmarks", p["landmarks"], "--gt", p["gt"], "--refine", "ifm",
             "--set", "samples=300", "--set", "k_max=45", "--out", out, "--export", exp, "--session", ses, "--quiet")
    assert r.returncode == 0, r.stderr
    names = {f.name for f in exp.iterdir()}
    prefix = "strip_source--strip_target"
    for part in ("target_to_source.txt", "source_to_target.npy", "fmap.npy", "fmap.txt", "source.ply", "target.ply",
                 "landmarks.txt", "source.pp", "target.pp", "metrics.csv", "mean_error.png", "session.json"):
        assert f"{prefix}_{part}" in names
    np.testing.assert_array_equal(read_p2p(out), read_p2p(exp / f"{prefix}_target_to_source.txt"))
    rows = read_metrics_csv(exp / f"{prefix}_metrics.csv")
    assert [r["k"] for r in rows] == [30, 30, 35, 40, 45, 45, 45]  # then 2 smooth steps at k_max
    assert all(np.isfinite(r["mean_error"]) for r in rows)
    s = read_session(ses)
    assert s.refiner == "ifm" and s.refine_params["samples"] == 300 and s.init_params["k"] == 30
    assert len(s.landmarks) == 5 and s.landmark_names[-1] == "middle" and len(s.ground_truth) == 1
    np.testing.assert_array_equal(s.p2p_file, read_p2p(out))

    again = tmp_path / "again"
    r = _cli("export", ses, again, "--only", "maps,ply", "--one-based")
    assert r.returncode == 0, r.stderr
    assert "index-base: 1" in (again / f"{prefix}_target_to_source.txt").read_text()
    assert len(list(again.iterdir())) == 6
    # a changed mesh: one line on stderr, exit 2, no traceback
    src_copy = tmp_path / "src.off"
    src_copy.write_bytes(Path(p["source"]).read_bytes())
    data = json.loads(ses.read_text())
    data["source"]["path"], data["source"]["relative_path"] = str(src_copy), None
    data["source"]["sha256"] = "0" * 64
    ses.write_text(json.dumps(data))
    r = _cli("export", ses, again)
    assert r.returncode == 2 and "changed since the session was saved" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
