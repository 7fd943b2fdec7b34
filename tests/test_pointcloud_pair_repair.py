"""The partner-repair study (benchmarks/cloud_repair_study.py): stretched neighbour pairs are cut,
and the repaired Laplacian no longer couples two sheets that touch in one shape but not in its
partner; a cloud whose partner has no contacts is left as it is."""

import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from cloud_repair_study import RepairedCloud, cut_mask, stretched_pairs  # noqa: E402

from corrkit.pointcloud import mean_spacing  # noqa: E402
from corrkit.shape import Shape  # noqa: E402


def sheets(gap: float, n: int = 15) -> np.ndarray:
    """Two parallel square sheets of ``n x n`` points (spacing 1 / (n - 1), jittered in the plane:
    a regular grid is degenerate for Delaunay), ``gap`` apart in z."""
    u = np.linspace(0.0, 1.0, n)
    X, Y = np.meshgrid(u, u)
    rng = np.random.default_rng(0)
    sheet = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    lower = sheet + np.c_[rng.uniform(-0.15, 0.15, (X.size, 2)) / (n - 1), np.zeros(X.size)]
    upper = sheet + np.c_[rng.uniform(-0.15, 0.15, (X.size, 2)) / (n - 1), np.full(X.size, gap)]
    return np.concatenate([lower, upper])


def cloud(P: np.ndarray) -> Shape:
    """A point-cloud shape with the sheets' normals given (+z everywhere)."""
    return Shape(P, None, "sheets", normals=np.tile([0.0, 0.0, 1.0], (len(P), 1)))


def test_cut_mask_marks_pairs_in_either_order():
    idx = np.array([[1, 2], [0, 2], [0, 1]])
    mask = cut_mask(idx, np.array([[2, 0]]))
    assert mask.tolist() == [[False, True], [False, False], [True, False]]


def test_sheets_touching_only_in_one_shape_are_parted():
    h = 1.0 / 14
    touching, apart = sheets(0.3 * h), sheets(5.0)
    half = len(touching) // 2
    side = np.arange(len(touching)) >= half
    base = cloud(touching)
    W = base.laplacian[0].tocoo()
    across = side[W.row] != side[W.col]
    assert np.abs(W.data[across]).sum() > 0.05 * np.abs(W.data).sum()  # the contact couples the sheets
    cut = stretched_pairs(touching, apart, mean_spacing(apart))  # the identity map onto the partner
    assert len(cut) and (side[cut[:, 0]] != side[cut[:, 1]]).all()  # only pairs across the contact
    repaired = RepairedCloud(base, cut)
    R = repaired.laplacian[0].tocoo()
    assert not (np.abs(R.data[side[R.row] != side[R.col]]) > 1e-12).any()
    assert repaired.content_key != base.content_key
    evals = repaired.eigenbasis(3, use_cache=False)[0]
    assert evals[1] < 1e-8  # two pieces: a second zero eigenvalue


def test_a_cloud_without_contacts_in_its_partner_is_unchanged():
    P = sheets(5.0)
    assert len(stretched_pairs(P, P, mean_spacing(P))) == 0
    base = cloud(P)
    repaired = RepairedCloud(base, np.zeros((0, 2), dtype=np.int64))
    assert abs(repaired.laplacian[0] - base.laplacian[0]).max() == 0
    assert sp.issparse(repaired.laplacian[1])
