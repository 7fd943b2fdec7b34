"""The ``cloud_normals`` setting (corrkit.cloud_normals): which estimated normals a point cloud is matched with.

Truths independent of the code: the gate's clean/noisy split on spheres with the test's own noise
(tests/test_orientation_noise_gate.py's clouds), the identity map between a cloud and itself against
a scrambled one, the cache's arrays against a solve without the cache, and a mesh pair matched with
every setting against the map of the code path without the setting (``pca12``, main's)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from meshes import bumpy_torus, fibonacci_sphere
from test_orientation_noise_gate import random_sphere

from corrkit import cloud_normals as cn
from corrkit import orientation as ori
from corrkit.maps import InitialMap, RefineState
from corrkit.pipeline import MatchResult, run_match
from corrkit.pointcloud import point_cloud_laplacian_tag
from corrkit.shape import Shape
from corrkit.spectral import mesh_key

AXES = np.array([1.0, 0.8, 0.6])  # an ellipsoid: no reflection symmetry the confidence could not tell


def clean_cloud(n: int = 700) -> Shape:
    return Shape(fibonacci_sphere(n) * AXES, None, "clean")


def noisy_cloud(n: int = 700) -> Shape:
    return Shape(random_sphere(n, noise=0.01)[0] * AXES, None, "noisy")


def test_the_gate_gives_a_clean_cloud_a_pca6_shape_and_leaves_every_other_shape_itself():
    S = clean_cloud()
    G = cn.gate_shape(S)
    assert ori.gate_neighbours(S.vertices) == ori.CLEAN_NEIGHBOURS and G is not S and G.normal_neighbours == 6
    assert np.array_equal(G.normals, ori.estimate_normals(S.vertices, None))  # the study's gate, bit for bit
    assert np.array_equal(S.normals, ori.estimate_normals(S.vertices))  # the default stays the PCA of 12
    assert np.array_equal(G.file_to_clean, S.file_to_clean) and np.array_equal(G.vertices, S.vertices)
    N = noisy_cloud()
    assert ori.gate_neighbours(N.vertices) == ori.NOISY_NEIGHBOURS and cn.gate_shape(N) is N
    V, F = bumpy_torus(20, 10)
    mesh = Shape(V, F, "mesh")
    given = Shape(S.vertices, None, "given", normals=S.vertices / np.linalg.norm(S.vertices, axis=1, keepdims=True))
    assert cn.gate_shape(mesh) is mesh and cn.gate_shape(given) is given


def test_cache_keys_name_the_neighbourhood_and_the_pca12_key_is_mains():
    S = clean_cloud()
    G = S.with_normal_neighbours(6)
    assert S.content_key == mesh_key(S.vertices, S.faces, point_cloud_laplacian_tag(None))  # unchanged key
    assert G.content_key != S.content_key and "-pca6" in point_cloud_laplacian_tag(None, 6)
    assert S.with_normal_neighbours(12).content_key == S.content_key
    given = np.tile([0.0, 0.0, 1.0], (S.n_vertices, 1))
    assert point_cloud_laplacian_tag(given, 6) == point_cloud_laplacian_tag(given)  # file normals: never PCA


def test_a_cached_pca12_eigenbasis_is_never_served_for_gate_normals(tmp_path, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("CORRKIT_NO_CACHE", raising=False)
    S = clean_cloud()
    wide = S.eigenbasis(12)  # stored on disk under the PCA of 12's key
    gate = clean_cloud().with_normal_neighbours(6).eigenbasis(12)
    fresh = clean_cloud().with_normal_neighbours(6).eigenbasis(12, use_cache=False)
    assert not np.allclose(gate[0], wide[0])
    assert np.array_equal(gate[0], fresh[0]) and np.array_equal(gate[1], fresh[1])


def _result(S: Shape, T: Shape, p2p: np.ndarray) -> MatchResult:
    state = RefineState(0, 4, np.eye(4), 0.0, final=True, _p2p=np.asarray(p2p, dtype=np.int64))
    return MatchResult(S, T, None, InitialMap(np.eye(4), p2p), [state], {"refinement": 1.0})


@pytest.mark.parametrize("wrong", ["gate", "pca12"])
def test_choose_keeps_the_map_of_higher_confidence_whichever_setting_flips(wrong):
    S, T = clean_cloud(), clean_cloud()
    n = T.n_vertices
    scrambled = np.random.default_rng(0).permutation(n)
    calls, seen = [], []

    def match(A, B, on_step):
        setting = "gate" if A.normal_neighbours == 6 else "pca12"
        calls.append(setting)
        result = _result(A, B, scrambled if setting == wrong else np.arange(n))
        if on_step is not None:
            on_step(result.final)
        return result

    result = cn.match_with_cloud_normals(S, T, "choose", match, seen.append)
    assert calls == ["gate", "pca12"]  # the gate's match first, the PCA of 12's second
    assert np.array_equal(result.p2p, np.arange(n))  # the identity, the true map of a cloud to itself
    kept = "pca12" if wrong == "gate" else "gate"
    assert (result.source.normal_neighbours == 6) == (kept == "gate")
    assert [s.p2p is result.p2p for s in seen] == [True]  # on_step saw the kept match's states only
    assert result.timings["refinement"] == 2.0 and "normals_choice" in result.timings
    assert result.cloud_normals.startswith("PCA of 6 (choose" if kept == "gate" else "PCA of 12 (choose")
    for setting in ("gate", "pca12"):  # the single settings run one match each, with their normals
        calls.clear()
        one = cn.match_with_cloud_normals(S, T, setting, match)
        assert calls == [setting] and one.cloud_normals == f"PCA of {6 if setting == 'gate' else 12} ({setting})"


def test_meshes_noisy_clouds_and_file_normals_are_matched_once_as_given():
    V, F = bumpy_torus(20, 10)
    mesh = Shape(V, F, "mesh")
    N = noisy_cloud()
    given = Shape(N.vertices, None, "given", normals=N.vertices)
    for S, T in ((mesh, mesh), (N, noisy_cloud()), (given, given), (mesh, N)):
        for setting in ("choose", "gate"):
            shapes: list = []

            def match(A, B, _step, shapes=shapes):
                shapes.append((A, B))
                return _result(A, B, np.zeros(B.n_vertices, dtype=np.int64))

            result = cn.match_with_cloud_normals(S, T, setting, match)
            assert len(shapes) == 1 and shapes[0][0] is S and shapes[0][1] is T
            assert "normals_choice" not in result.timings
            if S.is_point_cloud or T.is_point_cloud:
                assert result.cloud_normals.endswith(f"({setting})")
            else:
                assert result.cloud_normals == ""
    with pytest.raises(Exception, match="cloud normals setting"):
        cn.match_with_cloud_normals(mesh, mesh, "pca6", lambda *a: None)


def test_a_mesh_pair_gives_mains_map_bit_for_bit_with_every_setting(monkeypatch):
    monkeypatch.setenv("CORRKIT_NO_CACHE", "1")  # every run solves its own eigenbasis, as the first one does
    V, F = bumpy_torus(24, 12)
    maps = {}
    for setting in ("pca12", "choose", "gate"):  # pca12 is the code path of main (no gate, one match)
        S, T = Shape(V, F, "S"), Shape(V[::-1].copy(), F.max() - F[:, ::-1], "T")
        result = run_match(S, T, None, "fmap", None, "zoomout", {"k_max": 30}, cloud_normals=setting)
        maps[setting] = (result.p2p, result.final.C, result.cloud_normals)
    for setting in ("choose", "gate"):
        assert np.array_equal(maps[setting][0], maps["pca12"][0]) and np.array_equal(maps[setting][1], maps["pca12"][1])
        assert maps[setting][2] == ""


def test_corrkit_match_on_a_clean_cloud_pair_says_which_normals_it_used(tmp_path):
    P = fibonacci_sphere(600) * AXES
    for name, Q in (("a.xyz", P), ("b.xyz", P[::-1])):
        np.savetxt(tmp_path / name, Q)
    env = {**os.environ, "CORRKIT_CACHE_DIR": str(tmp_path / "cache")}
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", tmp_path / "a.xyz", tmp_path / "b.xyz",
                        "--out", tmp_path / "map.txt", "--refine", "zoomout", "--set", "k_max=30"],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert "cloud normals" in r.stdout and "(choose: confidence" in r.stdout
    assert "cloud normals: PCA of" in r.stderr  # the progress line too
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", tmp_path / "a.xyz", tmp_path / "b.xyz",
                        "--out", tmp_path / "map12.txt", "--refine", "zoomout", "--set", "k_max=30",
                        "--cloud-normals", "pca12", "--quiet"], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    assert "cloud normals PCA of 12 (pca12)" in r.stdout


def test_corrkit_batch_matches_a_clean_cloud_pair_as_run_match_and_records_the_normals(tmp_path):
    from corrkit.batch import match_collection
    from corrkit.mapio import read_p2p

    P = fibonacci_sphere(600) * AXES
    folder = tmp_path / "clouds"
    folder.mkdir()
    for name, Q in (("a.ply", P), ("b.ply", P[::-1] * 1.1)):  # point clouds: PLY without faces
        header = f"ply\nformat ascii 1.0\nelement vertex {len(Q)}\n" + "".join(f"property float {c}\n" for c in "xyz")
        rows = "\n".join(" ".join(map(repr, q)) for q in Q.tolist())
        (folder / name).write_text(header + "end_header\n" + rows + "\n")
    params = {"k_max": 30}
    summary = match_collection(folder, tmp_path / "out", [("a", "b")], refine="zoomout", refine_params=params,
                               scheduler="local", evaluate=False, progress=False, dashboard=False)
    (row,) = summary["pairs"] if "pairs" in summary else summary["rows"]
    assert row["status"] == "done" and "(choose: confidence" in row["cloud_normals"]
    assert "cloud_normals" not in summary["settings"]  # the default: earlier batches' settings keys stay valid
    core = run_match(Shape.load(folder / "a.ply"), Shape.load(folder / "b.ply"), None, "fmap", None, "zoomout", params)
    assert row["cloud_normals"] == core.cloud_normals
    np.testing.assert_array_equal(read_p2p(tmp_path / "out" / row["map"]), core.p2p)
    with pytest.raises(Exception, match="cloud normals setting"):
        match_collection(folder, tmp_path / "out2", [("a", "b")], cloud_normals="pca6", scheduler="local")
    assert not (tmp_path / "out2").exists()  # refused before any output
