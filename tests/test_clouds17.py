"""Mixed partial pairs (a partial mesh against a point cloud) and the ``choose`` stages (round 17, clouds17).

Truths independent of the code: the cut's index map to the full shape (the ground truth of a cut), the
formula of the landmark coordinates on meshes (the side terms' definition), the confidence of a
complete map by the formula before the change, and the identity between a cloud and itself against a
scrambled map."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
from meshes import fibonacci_sphere
from partial_fixtures import cut_pair  # noqa: F401 - a fixture

from corrkit.shape import Shape


def test_on_meshes_the_landmark_coordinates_are_mains_formula(cut_pair):  # noqa: F811 - the fixture
    from corrkit.geodesics import geodesic_solver
    from corrkit.geometry import face_normals, gradient_operator
    from corrkit.partial import pairwise_distances
    from corrkit.partial_init import SIDE_WEIGHT, landmark_coordinates

    full, part, _kept, _D, lm = cut_pair
    X_P = geodesic_solver(part, for_matching=True).distances(lm[:, 1]).T
    X_F = geodesic_solver(full, for_matching=True).distances(lm[:, 0]).T
    got_P, got_F = landmark_coordinates(part, full, X_P, X_F, lm[:, 1], lm[:, 0])
    d_P, d_F = pairwise_distances(X_P[lm[:, 1]]), pairwise_distances(X_F[lm[:, 0]])
    ok = d_P > 1e-12
    w = SIDE_WEIGHT * float(np.median(d_F[ok]))

    def sines(shape, X):
        G, area = gradient_operator(shape.vertices, shape.faces)
        n, faces = shape.n_vertices, shape.faces
        weight = np.bincount(faces.ravel(), weights=np.repeat(area, 3), minlength=n)
        out = []
        for a in range(X.shape[1]):
            for b in range(a + 1, X.shape[1]):
                ga, gb = (np.asarray(G @ X[:, c]).reshape(-1, 3) for c in (a, b))
                s = np.einsum("ij,ij->i", np.cross(ga, gb), face_normals(shape.vertices, faces))
                s /= np.maximum(np.linalg.norm(ga, axis=1) * np.linalg.norm(gb, axis=1), 1e-300)
                out.append(np.bincount(faces.ravel(), weights=np.repeat(s * area, 3), minlength=n) / weight)
        return np.stack(out, axis=1)

    scaled = X_P * float(np.median(d_F[ok] / d_P[ok]))
    np.testing.assert_array_equal(got_P, np.hstack([scaled, w * sines(part, scaled)]))
    np.testing.assert_array_equal(got_F, np.hstack([X_F, w * sines(full, X_F)]))


def test_a_partial_mesh_against_its_vertex_cloud_recovers_the_identity(cut_pair):  # noqa: F811
    from corrkit.partial import Partiality
    from corrkit.partial_init import geodesic_initial_map

    full, part, kept, D, lm = cut_pair
    cloud = Shape(full.vertices, None, "cloud")
    L = lm[:, ::-1]  # [part, full]: the part is the source
    init = geodesic_initial_map(part, cloud, L, Partiality("source", part.area / full.area), 30)
    p2p = init.p2p  # cloud vertex -> part vertex, -1 off the part
    on = p2p[kept] >= 0
    assert on.mean() > 0.85
    assert D[kept[on], kept[p2p[kept[on]]]].mean() < 0.05  # the identity on the kept part, within a few edges


def test_probe_confidence_scores_a_partial_map_on_its_matched_vertices_and_complete_maps_as_before():
    from corrkit import confidence as cf
    from corrkit.map_scores import probe_confidence, probe_model

    S = Shape(fibonacci_sphere(600) * np.array([1.0, 0.8, 0.6]), None, "cloud")
    n = S.n_vertices
    ident, scrambled = np.arange(n), np.random.default_rng(0).permutation(n)
    model = probe_model()
    names = [k for k, v in model.coefficients.items() if v]
    for p2p in (ident, scrambled):  # complete maps: the formula before the change, bit for bit
        raw = cf.confidence_features(S, S, p2p, None, which=names)
        assert probe_confidence(S, S, p2p) == float(model(cf.model_inputs(S, raw)).mean())
    off = S.vertices[:, 2] > 0.3  # a cap with no counterpart
    part_ident, part_scrambled = np.where(off, -1, ident), np.where(off, -1, scrambled)
    good, bad = probe_confidence(S, S, part_ident), probe_confidence(S, S, part_scrambled)
    assert good > bad + 0.3 and abs(good - probe_confidence(S, S, ident)) < 0.15
    assert probe_confidence(S, S, -np.ones(n, dtype=np.int64)) == 0.0


def test_choose_matches_a_partial_mesh_against_a_clean_cloud(cut_pair):  # noqa: F811 - it raised ValueError
    from corrkit.pipeline import run_match

    full, part, _kept, _D, lm = cut_pair
    cloud = Shape(full.vertices, None, "cloud")
    r = run_match(part, cloud, lm[:, ::-1], "fmap", {"partial": "source"}, "zoomout", {"k_max": 30})
    assert "(choose: confidence" in r.cloud_normals and (r.p2p < 0).any()


def test_corrkit_match_names_the_two_matches_of_choose(tmp_path):
    P = fibonacci_sphere(600) * np.array([1.0, 0.8, 0.6])
    for name, Q in (("a.xyz", P), ("b.xyz", P[::-1])):
        np.savetxt(tmp_path / name, Q)
    env = {**os.environ, "CORRKIT_CACHE_DIR": str(tmp_path / "cache")}
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", tmp_path / "a.xyz", tmp_path / "b.xyz",
                        "--out", tmp_path / "map.txt", "--refine", "zoomout", "--set", "k_max=30"],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    first = r.stderr.index("cloud normals choose: match 1 of 2, with the noise gate's normals (PCA of 6)")
    second = r.stderr.index("cloud normals choose: match 2 of 2, with the PCA of 12")
    assert "(PCA of 12)" not in r.stderr  # the normals named once
    assert first < second < r.stderr.rindex("  refine")  # both before the (replayed) bar of the kept match
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", tmp_path / "a.xyz", tmp_path / "b.xyz",
                        "--out", tmp_path / "m2.txt", "--refine", "zoomout", "--set", "k_max=30",
                        "--cloud-normals", "gate"], capture_output=True, text=True, env=env)
    assert r.returncode == 0 and "match 1 of 2" not in r.stderr  # one match: no stage line


def test_gt_on_a_cloud_source_measures_alike_on_either_normals():
    """``--gt`` measures on the loaded source (the PCA of 12's shape) whichever normals were kept: one
    ruler for every setting; the same map measured on the kept shape differs only in the last digits."""
    from corrkit.evaluation import geodesic_errors

    P = fibonacci_sphere(600) * np.array([1.0, 0.8, 0.6])
    loaded, gate = Shape(P, None, "a"), Shape(P, None, "a", normal_neighbours=6)
    p2p = np.random.default_rng(1).permutation(len(P))
    rows = np.arange(0, len(P), 7)
    on_loaded = geodesic_errors(p2p, rows, rows, loaded)
    on_gate = geodesic_errors(p2p, rows, rows, gate)
    assert abs(float(np.mean(on_loaded)) - float(np.mean(on_gate))) < 0.02 * float(np.mean(on_loaded))
