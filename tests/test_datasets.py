"""Tests of the dataset loader: a synthetic dataset in tmp_path, and the real FAUST_r (marked)."""

from __future__ import annotations

import numpy as np
import pytest

from corrkit import datasets as ds
from corrkit.evaluation import mean_geodesic_error
from corrkit.shape import Shape

needs_faust = pytest.mark.skipif(not ds.dataset_available("faust_r"), reason="faust_r dataset not found")


def _write_off(path, V, F):
    lines = ["OFF", f"{len(V)} {len(F)} 0"]
    lines += [f"{x:.9f} {y:.9f} {z:.9f}" for x, y, z in V]
    lines += [f"3 {a} {b} {c}" for a, b, c in F]
    path.write_text("\n".join(lines) + "\n")


def _grid(nx=9):
    x = np.linspace(0, 1, nx)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), 0.1 * np.sin(3 * X.ravel())], axis=1)
    idx = np.arange(nx * nx).reshape(nx, nx)
    F = []
    for i in range(nx - 1):
        for j in range(nx - 1):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            F += [[a, b, c], [a, c, d]]
    return V, np.array(F)


@pytest.fixture
def toy(tmp_path):
    """Three permuted copies of one grid, named like FAUST, with 1-based .vts ground truth."""
    V, F = _grid()
    n = len(V)
    (tmp_path / "corres").mkdir()
    perms = {}
    for k, num in enumerate((80, 81, 82)):
        perm = np.random.default_rng(k).permutation(n)  # file vertex j is template vertex perm[j]
        inv = np.argsort(perm)
        _write_off(tmp_path / f"tr_reg_{num:03d}.off", V[perm], inv[F])
        rows = np.arange(0, n, 2)  # template vertices used as ground-truth lines
        (tmp_path / "corres" / f"tr_reg_{num:03d}.vts").write_text("\n".join(str(i + 1) for i in inv[rows]) + "\n")
        perms[num] = perm
    (tmp_path / "tr_reg_083.off").write_text("OFF\n0 0 0\n")  # a mesh without ground truth
    return tmp_path, perms


def test_toy_dataset_names_pairs_and_ground_truth(toy, monkeypatch):
    root, perms = toy
    d = ds.CorrespondenceDataset(root)
    assert d.names() == ["tr_reg_080", "tr_reg_081", "tr_reg_082"]
    assert "tr_reg_083" in d.names(with_ground_truth=False)
    assert d.resolve_name(81) == d.resolve_name("tr_reg_081.off") == "tr_reg_081"
    assert d.pairs_among([80, 81, 82]) == [
        ("tr_reg_080", "tr_reg_081"), ("tr_reg_080", "tr_reg_082"), ("tr_reg_081", "tr_reg_082")
    ]
    gs, gt = d.ground_truth("tr_reg_080", "tr_reg_082")
    src, tgt = d.load(80), d.load(82)
    # Same template point on both sides.
    assert np.allclose(src.vertices[gs], tgt.vertices[gt])
    # The exact map built from the ground truth has zero error.
    p2p = np.zeros(tgt.n_vertices, dtype=np.int64)
    p2p[gt] = gs
    assert mean_geodesic_error(p2p, gs, gt, source=src) == 0.0
    lm = d.landmarks(80, 82, rows=(0, 3, 5))
    assert lm.shape == (3, 2) and np.array_equal(lm[:, 0], gs[[0, 3, 5]])
    # A pair list with names, numbers, tabs, commas and comments.
    (root / "pairs.txt").write_text("# comment\ntr_reg_080\ttr_reg_081\n81, 82  # trailing\n\n")
    assert d.read_pairs(root / "pairs.txt") == [("tr_reg_080", "tr_reg_081"), ("tr_reg_081", "tr_reg_082")]
    # Dataset lookup by name under CORRKIT_DATASETS.
    monkeypatch.setenv("CORRKIT_DATASETS", str(root.parent))
    assert ds.resolve_dataset(root.name) == root
    assert ds.load_dataset(root.name).directory == root


def test_dataset_errors(toy, tmp_path_factory):
    root, _ = toy
    d = ds.CorrespondenceDataset(root)
    with pytest.raises(ds.DatasetError, match="no shape 'nope'"):
        d.resolve_name("nope")
    with pytest.raises(ds.DatasetError, match="missing"):
        d.pairs_among([80, 95])
    bad = root / "bad_pairs.txt"
    bad.write_text("tr_reg_080 tr_reg_081 tr_reg_082\n")
    with pytest.raises(ds.DatasetError, match="line 1 should hold two"):
        d.read_pairs(bad)
    bad.write_text("80 99\n")
    with pytest.raises(ds.DatasetError, match="line 1: no shape '99'"):
        d.read_pairs(bad)
    (root / "corres" / "tr_reg_081.vts").write_text("0\n5\n")
    with pytest.raises(ds.DatasetError, match="1-based"):
        d.vts("tr_reg_081")
    (root / "corres" / "tr_reg_081.vts").write_text("100000\n")
    with pytest.raises(ds.DatasetError, match="out of range"):
        d.vts("tr_reg_081")
    (root / "corres" / "tr_reg_081.vts").write_text("x\n")
    with pytest.raises(ds.DatasetError, match="not a list of integer"):
        d.vts("tr_reg_081")
    empty = tmp_path_factory.mktemp("empty")
    with pytest.raises(ds.DatasetError, match="no meshes"):
        ds.CorrespondenceDataset(empty)
    with pytest.raises(ds.DatasetError, match="not found"):
        ds.resolve_dataset(empty / "absent")


def test_default_root_is_beside_the_repo(monkeypatch):
    monkeypatch.delenv("CORRKIT_DATASETS", raising=False)
    assert ds.datasets_root() == (ds.repo_root().parent / "shared" / "datasets").resolve()
    assert ds.datasets_root("/x") == ds.Path("/x")


@pytest.mark.dataset
@needs_faust
def test_faust_r_loader():
    d = ds.load_dataset("faust_r")
    names = d.names()
    assert len(names) == 100 and names[0] == "tr_reg_000"
    pairs = d.bench_pairs()
    assert len(pairs) == 45 and pairs[0] == ("tr_reg_080", "tr_reg_081") and pairs[-1] == ("tr_reg_088", "tr_reg_089")
    assert all(d.number(a) < d.number(b) for a, b in pairs)
    assert len(d.test_split_pairs()) == 190
    assert len(d.read_pairs(d.directory / "test_pairs.txt")) == 300
    # tr_reg_087's file has a duplicate vertex that cleaning merges: the .vts must go through the
    # index map, so every row is a valid cleaned index.
    for name in ("tr_reg_080", "tr_reg_087"):
        s = d.load(name)
        v = d.vts(name)
        assert len(v) == 5000 and v.min() >= 0 and v.max() < s.n_vertices
        raw = ds.read_vts(d.corres / f"{name}.vts")
        assert np.array_equal(v, s.file_to_clean[raw])
        assert len(d.vts(name, symmetric=True)) == 5000
    # Ground-truth points of two poses of one person lie at similar relative positions: landmarks
    # map to the same body part (crude check: the 5 landmarks' pairwise distance patterns agree).
    lm = d.landmarks("tr_reg_080", "tr_reg_081")
    assert lm.shape == (5, 2)
    s, t = d.load("tr_reg_080"), d.load("tr_reg_081")
    assert isinstance(s, Shape)
    ds_ = np.linalg.norm(s.vertices[lm[:, 0]][:, None] - s.vertices[lm[:, 0]][None], axis=2)
    dt_ = np.linalg.norm(t.vertices[lm[:, 1]][:, None] - t.vertices[lm[:, 1]][None], axis=2)
    assert np.corrcoef(ds_.ravel(), dt_.ravel())[0, 1] > 0.8
