"""Choosing a partial start without ground truth (:mod:`corrkit.partial_select`).

A planted flip must be rejected: on a plane, the reflection across the line through two landmarks
keeps every geodesic (its distortion equals the identity's), and only the side agreement tells
them apart. On the bumpy torus of ``tests/meshes.py`` (no intrinsic symmetry), a map that swaps two
halves is distorted and the identity is not.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from meshes import bumpy_torus

from corrkit.shape import Shape


def _plane(n: int = 21) -> tuple[Shape, np.ndarray]:
    """A square grid in z = 0 (normals +z) and its ``(n, n)`` vertex index grid (rows: y, columns: x)."""
    xs, ys = np.meshgrid(np.linspace(-1, 1, n), np.linspace(-1, 1, n))
    V = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return Shape(V, F, "plane"), idx


def test_a_planted_flip_is_rejected_by_the_selection():
    """The reflection y -> -y across the landmarks' line: same distortion as the identity (both
    isometries), side agreement -1 against +1, so :func:`choose_start` keeps the identity whichever
    comes first."""
    from corrkit.partial_select import MapDistortion, choose_start

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        part, idx = _plane()
        full, _ = _plane()
    lm = np.array([idx[10, 5], idx[10, 15]])  # (-0.5, 0) and (0.5, 0)
    identity = np.arange(part.n_vertices)
    flip = idx[::-1].ravel()  # row y -> row -y
    assert (flip[lm] == lm).all()
    scorer = MapDistortion(part, full, lm_part=lm, lm_full=lm)
    assert abs(scorer(flip) - scorer(identity)) < 0.01
    assert scorer.orientation(identity) > 0.9 and scorer.orientation(flip) < -0.9
    for order in ([("flip", flip), ("identity", identity)], [("identity", identity), ("flip", flip)]):
        best, table = choose_start(order, scorer)
        assert order[best][0] == "identity", table


@pytest.fixture(scope="module")
def torus():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        V, F = bumpy_torus(40, 20)
        return Shape(V, F, "torus")


def test_the_distortion_sees_a_map_that_is_not_an_isometry(torus):
    """Identity: distortion near 0 (the heat method is not exactly symmetric); the map that sends
    each vertex to the vertex half way round the major circle is not an isometry of the bumpy torus
    and its distortion is at least 10 times larger."""
    from corrkit.partial_select import MapDistortion

    scorer = MapDistortion(torus, torus)
    identity = np.arange(torus.n_vertices)
    turned = (identity + torus.n_vertices // 2) % torus.n_vertices  # the torus' rows go round the major circle
    assert scorer(identity) < 0.02
    assert scorer(turned) > 10 * max(scorer(identity), 0.005)


@pytest.fixture(scope="module")
def two_landmark_cut(torus):
    """``(part, kept, landmarks [full, part], distances on the torus / sqrt(area), edge / sqrt(area))``."""
    from corrkit.derive import cut_by_plane
    from corrkit.geodesics import geodesic_solver

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Vc, Fc, kept = cut_by_plane(torus.vertices, torus.faces, 0.7, seed=0)
        part = Shape(Vc, Fc, "part")
    on = np.random.default_rng(2).choice(len(kept), 2, replace=False)
    D = geodesic_solver(torus).distances(np.arange(torus.n_vertices)) / np.sqrt(torus.area)
    return part, kept, np.stack([kept[on], on], axis=1), D, torus.mean_edge_length / np.sqrt(torus.area)


def test_the_partial_start_scores_its_mirror_image_and_keeps_the_right_one(torus, two_landmark_cut):
    """A 70 % cut with two landmarks, ``partial_hypotheses=mirror``: the grown anchors and their
    mirror image are scored, the grown anchors kept (side agreement near 1, the mirror's negative),
    the same map as without hypotheses, within one edge length of the identity."""
    from corrkit.pipeline import initial_map

    part, kept, lm, D, edge = two_landmark_cut
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        init = initial_map(torus, part, lm, "fmap", {"partial_hypotheses": "mirror"})
        off = initial_map(torus, part, lm, "fmap", {"partial_hypotheses": "off"})
    table = {row["name"]: row for row in init.info["hypotheses"]}
    assert set(table) == {"anchors", "mirror"}
    assert table["anchors"]["orientation"] > 0.5 > 0 > table["mirror"]["orientation"]
    assert init.info["start"] == "landmark geodesics" and off.info["hypotheses"] is None
    np.testing.assert_array_equal(init.p2p, off.p2p)
    assert D[kept, init.p2p].mean() < edge


def test_the_default_start_scores_cheaply_refined_hypotheses_and_recovers_the_identity(torus, two_landmark_cut):
    """The default (``branched``): grown anchors, their mirror image and the branched growths (two
    landmarks: none to leave out), each scored after a cheap partial IFM; the mirror image is not
    kept (its refinement keeps the flipped sides), and partial-aware IFM from the start kept
    recovers the identity within one edge length."""
    from corrkit.pipeline import run_match

    part, kept, lm, D, edge = two_landmark_cut
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_match(torus, part, lm, "fmap", None, "ifm", None, threads=1)
    table = {row["name"]: row for row in result.init.info["hypotheses"]}
    assert set(table) == {"anchors", "mirror", "branch0", "branch1", "branch2"}
    assert table["mirror"]["orientation"] < 0 < table["anchors"]["orientation"]
    assert result.init.info["start"] == "landmark geodesics"  # the grown anchors
    assert D[kept, result.p2p].mean() < edge


def test_an_unknown_partial_hypotheses_value_is_refused_with_the_choices(torus, two_landmark_cut):
    """A direct library call with a wrong ``hypotheses`` names the value and the choices; through
    the plugin the declaration refuses it first, naming the parameter."""
    from corrkit.errors import ParameterError
    from corrkit.partial import Partiality
    from corrkit.partial_init import geodesic_initial_map
    from corrkit.pipeline import initial_map

    part, _, lm, _, _ = two_landmark_cut
    with pytest.raises(ParameterError) as direct:
        geodesic_initial_map(torus, part, lm, Partiality("target", 0.7), 20, hypotheses="mirrors")
    assert "'mirrors'" in str(direct.value) and "Choose one of off, mirror, all, refined" in str(direct.value)
    with pytest.raises(ParameterError, match="partial_hypotheses"):
        initial_map(torus, part, lm, "fmap", {"partial_hypotheses": "mirrors"})
