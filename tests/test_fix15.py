"""Round 15 fixes in the library (docs/studies/fix15.md): defects earlier rounds left."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from corrkit.shape import Shape


@pytest.fixture
def bundle(mesh_pair):
    """A matching result of the torus pair with its exact map."""
    from corrkit.export import MatchBundle

    S, T = Shape.load(mesh_pair.source), Shape.load(mesh_pair.target)
    return MatchBundle(S, T, mesh_pair.perm.copy(), refiner="ifm")


def test_a_session_whose_ground_truth_file_is_gone_warns_and_keeps_the_map(bundle, tmp_path):
    """A ground-truth file gone since the load was dropped from the session without a word."""
    import shutil
    from dataclasses import replace

    from corrkit.session import SessionWarning, read_session, write_session

    gt = tmp_path / "gt.txt"
    shutil.copy(bundle.source.path.parent / "torus_gt.txt", gt)
    result = replace(bundle, ground_truth=(gt,))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_session(write_session(tmp_path / "a.json", result)).ground_truth == (gt.resolve(),)
    gt.unlink()
    with pytest.warns(SessionWarning, match="without its ground truth.*gt.txt no longer exists"):
        path = write_session(tmp_path / "b.json", result)
    s = read_session(path)
    assert s.ground_truth == () and np.array_equal(s.p2p_file, bundle.p2p_file())


def _vts(path, rows_0_based):
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, np.asarray(rows_0_based) + 1, fmt="%d")
    return path


@pytest.fixture(scope="module")
def spheres():
    """Two spheres of 162 and 642 vertices, both named ``body`` (as two scans in two folders)."""
    from meshes import icosphere

    return Shape(*icosphere(2), "body"), Shape(*icosphere(3), "body")


def test_order_vts_keeps_two_files_of_one_name_in_the_order_whose_rows_fit(spheres, tmp_path):
    """The app's ``order_vts`` swapped two .vts files named as the target mesh whatever their rows: the
    names cannot tell here, the rows can (vertex 300 is only the larger sphere's)."""
    from corrkit.ground_truth import order_vts, read_ground_truth

    small, big = spheres
    lines = np.arange(150)
    s_vts, t_vts = _vts(tmp_path / "a" / "body.vts", lines), _vts(tmp_path / "b" / "body.vts", lines + 300)
    assert order_vts([s_vts, t_vts], small, big) == [s_vts, t_vts]
    assert order_vts([t_vts, s_vts], small, big) == [s_vts, t_vts]
    gs, gt = read_ground_truth(order_vts([t_vts, s_vts], small, big), small, big)
    assert np.array_equal(gs, lines) and np.array_equal(gt, lines + 300)
    both = _vts(tmp_path / "c" / "body.vts", lines)  # fits either way: as given
    assert order_vts([both, s_vts], small, big) == [both, s_vts]
    assert order_vts([s_vts, tmp_path / "gone.vts"], small, big) == [s_vts, tmp_path / "gone.vts"]


def test_order_vts_goes_by_the_names_where_they_tell(tmp_path):
    from meshes import icosphere

    from corrkit.ground_truth import order_vts

    src, tgt = Shape(*icosphere(2), "tr_reg_000"), Shape(*icosphere(2), "tr_reg_001")
    s_vts, t_vts = _vts(tmp_path / "tr_reg_000.vts", np.arange(10)), _vts(tmp_path / "tr_reg_001.vts", np.arange(10))
    other = _vts(tmp_path / "x.vts", np.arange(10))
    assert order_vts([t_vts, s_vts], src, tgt) == [s_vts, t_vts]
    assert order_vts([s_vts, t_vts], src, tgt) == [s_vts, t_vts]
    assert order_vts([other, s_vts], src, tgt) == [s_vts, other]
    assert order_vts([t_vts, other], src, tgt) == [other, t_vts]


def test_corrkit_match_refuses_vts_files_named_the_other_way_round(tmp_path):
    """Meshes of equal vertex counts (FAUST's 6,890): swapped .vts rows are in range either way, and
    ``corrkit match --gt`` measured the map against the swapped ground truth without a word."""
    import argparse

    from meshes import icosphere

    from corrkit.cli_match import _read_ground_truth
    from corrkit.errors import MapError

    src, tgt = Shape(*icosphere(2), "tr_reg_000"), Shape(*icosphere(2), "tr_reg_001")
    rng = np.random.default_rng(0)
    s_vts = _vts(tmp_path / "tr_reg_000.vts", rng.permutation(162)[:100])
    t_vts = _vts(tmp_path / "tr_reg_001.vts", rng.permutation(162)[:100])
    gs, gt = _read_ground_truth(argparse.Namespace(gt=[s_vts, t_vts], gt_one_based=False), src, tgt)
    assert len(gs) == 100
    with pytest.raises(MapError, match="tr_reg_001.vts: the names say this is the target's file and "
                                       "tr_reg_000.vts the source's.*other way round"):
        _read_ground_truth(argparse.Namespace(gt=[t_vts, s_vts], gt_one_based=False), src, tgt)


def test_the_app_orders_vts_files_by_rows_when_their_names_are_one(app_model, spheres, tmp_path):
    """File > Load ground truth with two .vts files of one name, in either order."""
    from meshes import icosphere

    app, q = app_model
    folder = {}
    for side, level in (("s", 2), ("t", 3)):
        folder[side] = tmp_path / side
        folder[side].mkdir()
        V, F = icosphere(level)
        with open(folder[side] / "body.off", "w") as fh:
            fh.write(f"OFF\n{len(V)} {len(F)} 0\n")
            fh.writelines(f"{x} {y} {z}\n" for x, y, z in V)
            fh.writelines(f"3 {a} {b} {c}\n" for a, b, c in F)
    app.loader.open_pair(folder["s"] / "body.off", folder["t"] / "body.off")
    assert q.wait_until(lambda: not app.loader.loading, 60)
    lines = np.arange(150)
    s_vts = _vts(folder["s"] / "body.vts", lines)
    t_vts = _vts(folder["t"] / "body.vts", lines + 300)
    for given in ([s_vts, t_vts], [t_vts, s_vts]):  # the first was swapped (both are named as the target)
        app.loader.load_ground_truth(given)
        assert app.loader.gt_paths == [s_vts, t_vts] and app.session.gt.n_rows == 150


@pytest.mark.parametrize("fail", ["exporter", "swap"])
def test_a_failed_batch_export_keeps_the_previous_exports_and_leaves_no_temporary_folder(tmp_path, monkeypatch,
                                                                                         fail):
    """``corrkit batch --export`` builds a pair's exports in a temporary folder and swaps it in. When the swap
    failed half-way, the previous exports stayed moved aside as ``.NAME.PID.old.tmp``, which the next
    run's sweep of stale temporary files deleted."""
    import os
    from types import SimpleNamespace

    import corrkit.batch_tasks as bt
    import corrkit.export as export

    final = tmp_path / "out" / "a__b"
    final.mkdir(parents=True)
    (final / "map.txt").write_text("previous")

    def exporters(bundle, folder, params=None):
        if fail == "exporter":
            raise OSError(28, "No space left on device")
        (folder / "map.txt").write_text("new")

    real_replace = os.replace

    def replace(src, dst):  # (os.replace itself: the restore must still work)
        if fail == "swap" and os.fspath(dst) == os.fspath(final) and not os.fspath(src).endswith(".old.tmp"):
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr(export, "bundle_from_match", lambda *a, **k: None)
    monkeypatch.setattr(export, "run_exporters", exporters)
    monkeypatch.setattr(bt.os, "replace", replace)
    job = SimpleNamespace(export_dir=str(final), landmarks=None, init="fmap", init_params={}, refine="ifm",
                          refine_params={}, gt_paths=(), keep_largest=False, min_component=None, one_based=False,
                          cloud_normals=None)
    with pytest.raises(OSError, match="No space"):
        bt._export(None, job, [])
    assert (final / "map.txt").read_text() == "previous"
    assert sorted(p.name for p in final.parent.iterdir()) == ["a__b"]
    monkeypatch.setattr(bt.os, "replace", real_replace)
    fail = "nothing"
    bt._export(None, job, [])
    assert (final / "map.txt").read_text() == "new" and sorted(p.name for p in final.parent.iterdir()) == ["a__b"]


def test_a_state_without_a_map_has_none_for_the_metrics():
    """``corrkit match``, ``corrkit batch`` and the app each caught the ValueError of a state without a
    map to measure it as None: now one property, :attr:`RefineState.p2p_or_none`."""
    from corrkit.maps import RefineState

    C = np.eye(3)
    assert RefineState(0, 3, C).p2p_or_none is None
    inner = RefineState(0, 3, C)
    assert RefineState(0, 3, C, _dense=lambda: inner.p2p).p2p_or_none is None  # (partial_refine wraps states)
    calls = []
    state = RefineState(0, 3, C, _dense=lambda: calls.append(1) or np.arange(4))
    assert np.array_equal(state.p2p_or_none, np.arange(4)) and np.array_equal(state.p2p_or_none, state.p2p)
    assert calls == [1]
