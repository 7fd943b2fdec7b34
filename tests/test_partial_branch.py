"""The branched growth of a partial start's anchors (``partial_hypotheses=branched``, round 15)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from corrkit.shape import Shape


@pytest.fixture(scope="module")
def mirror_grid():
    """A flat 31 x 21 grid over [-1.5, 1.5] x [-1, 1], its mirror y -> -y, two landmarks on y = 0."""
    xs, ys = np.meshgrid(np.linspace(-1.5, 1.5, 31), np.linspace(-1, 1, 21))
    V = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    idx = np.arange(xs.size).reshape(xs.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    mirror = np.empty(xs.size, np.int64)
    mirror[idx.ravel()] = idx[::-1].ravel()
    assert np.allclose(V[mirror], V * [1, -1, 1])
    return Shape(V, F, "grid"), mirror, np.array([idx[10, 5], idx[10, 25]])


def test_a_growth_branched_at_its_first_anchor_is_the_mirror_image(mirror_grid):
    """Landmarks on the grid's axis of symmetry: the plain growth matches every anchor to itself (the
    identity, as the side terms say), the growth branched at round 0 sends its first anchor to its
    mirror image, and every later anchor follows: all are matched to their exact mirror images."""
    from corrkit.partial_init import SECOND_MODE, grown_anchors

    grid, mirror, lm = mirror_grid
    _, _, a_P, a_F = grown_anchors(grid, grid, lm, lm, rounds=4)
    assert len(a_P) == 6 and (a_F == a_P).all()
    _, _, b_P, b_F = grown_anchors(grid, grid, lm, lm, rounds=4, branch=0)
    assert (b_F[:2] == lm).all()  # the landmarks stay
    assert (b_F[2:] == mirror[b_P[2:]]).all(), (grid.vertices[b_P[2:]], grid.vertices[b_F[2:]])
    far = np.linalg.norm(grid.vertices[b_F[2]] - grid.vertices[a_F[2]]) / np.sqrt(grid.area)
    assert far > SECOND_MODE  # the second mode is not next to the first (Euclidean <= geodesic here)


def test_branch_hypotheses_only_with_two_landmarks(mirror_grid):
    """``branch`` adds one hypothesis per round of BRANCH_ROUNDS with two landmarks and none with three."""
    from corrkit.partial_select import BRANCH_ROUNDS, start_hypotheses

    grid, _, lm = mirror_grid
    names = [h[0] for h in start_hypotheses(grid, grid, lm, lm, 4, ("anchors", "branch"))]
    assert names == ["anchors"] + [f"branch{b}" for b in BRANCH_ROUNDS]
    three = np.append(lm, lm[0] + 3)
    names = [h[0] for h in start_hypotheses(grid, grid, three, three, 4, ("anchors", "branch"))]
    assert names == ["anchors"]


def test_branched_start_of_a_two_landmark_cut_still_recovers_the_identity(cut_pair):
    """The torus cut with two landmarks (as in test_partial.py): with the branched hypotheses scored,
    the chosen start is within one edge length of the truth and partial IFM from it too."""
    from corrkit.pipeline import run_match

    full, part, kept, D, _ = cut_pair
    edge = full.mean_edge_length / np.sqrt(full.area)
    on = np.random.default_rng(2).choice(len(kept), 2, replace=False)
    lm = np.stack([kept[on], on], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_match(full, part, lm, "fmap", {"partial_hypotheses": "branched"}, "ifm", None, threads=1)
    names = [row["name"] for row in result.init.info["hypotheses"]]
    assert names[:2] == ["anchors", "mirror"] and "branch0" in names
    assert D[kept, result.init.p2p].mean() < edge
    assert D[kept, result.p2p].mean() < edge


def test_branched_equals_refined_with_three_landmarks(cut_pair):
    """With three landmarks there is nothing to branch: the start is the refined set's, bit for bit."""
    from corrkit.pipeline import initial_map

    full, part, kept, _, _ = cut_pair
    on = np.random.default_rng(3).choice(len(kept), 3, replace=False)
    lm = np.stack([kept[on], on], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = initial_map(full, part, lm, "fmap", {"partial_hypotheses": "refined"})
        b = initial_map(full, part, lm, "fmap", {"partial_hypotheses": "branched"})
    assert np.array_equal(a.p2p, b.p2p) and np.array_equal(a.C, b.C)


def test_a_branch_replaces_the_plain_start_only_when_it_is_a_different_map(mirror_grid):
    """Planted hypotheses on the grid (sqrt(area) = sqrt(6)): a branch that scores best but moves
    every match by one grid step (0.1, i.e. 0.04 sqrt(area)) gives way to the best plain start; one
    that is the mirror image (mean displacement 0.5 = 0.2 sqrt(area)) is kept."""
    from corrkit.partial_select import BRANCH_DISTINCT, kept_branch

    grid, mirror, _ = mirror_grid
    V = grid.vertices
    ident = np.arange(grid.n_vertices)
    step = np.argmin(np.linalg.norm(V[:, None, :] - (V + [0.1, 0, 0])[None, :, :], axis=2), axis=1)
    moved_step = np.linalg.norm(V[step] - V, axis=1).mean() / np.sqrt(grid.area)
    moved_mirror = np.linalg.norm(V[mirror] - V, axis=1).mean() / np.sqrt(grid.area)
    assert moved_step < BRANCH_DISTINCT < moved_mirror
    scores = {"anchors": 0.05, "mirror": 0.09, "branch0": 0.04}
    for branch_map, expected, moved in ((step, 0, moved_step), (mirror, 2, moved_mirror)):
        hyps = [("anchors", ident), ("mirror", mirror), ("branch0", branch_map)]
        table = [{"name": name, "score": score} for name, score in scores.items()]
        assert kept_branch(hyps, table, 2, grid) == expected
        assert abs(table[2]["moved"] - moved) < 1e-12
    # a plain best is left alone
    assert kept_branch(hyps, [dict(t) for t in table], 0, grid) == 0
