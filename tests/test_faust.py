"""The whole pipeline on one real FAUST_r pair (needs FAUST_r under CORRKIT_DATASETS; skipped without it)."""

import numpy as np
import pytest

from corrkit import datasets as ds
from corrkit.evaluation import geodesic_errors
from corrkit.pipeline import run_match

pytestmark = [pytest.mark.dataset,
              pytest.mark.skipif(not ds.dataset_available("faust_r"), reason="FAUST_r dataset not available")]


@pytest.fixture(scope="module")
def pair():
    d = ds.load_dataset("faust_r")
    src, tgt = "tr_reg_080", "tr_reg_081"
    M, N = d.load(src), d.load(tgt)
    gt_M, gt_N = d.vts(src, shape=M), d.vts(tgt, shape=N)
    return M, N, gt_M, gt_N, d.landmarks(src, tgt)


def _error(result, M, gt_M, gt_N):
    return float(np.mean(geodesic_errors(result.p2p, gt_M, gt_N, M)))


def test_zoomout_with_five_landmarks_is_accurate(pair):
    M, N, gt_M, gt_N, landmarks = pair
    res = run_match(M, N, landmarks, refiner="zoomout", refine_params={"k_step": 5}, keep_states=True)
    init_err = float(np.mean(geodesic_errors(res.init.p2p, gt_M, gt_N, M)))
    err = _error(res, M, gt_M, gt_N)
    # pyFM's figures on these shapes: ~0.034 initial, ~0.014 after ZoomOut (heat-method geodesics)
    assert init_err < 0.08
    assert err < 0.025 and err < 0.6 * init_err
    assert [s.k for s in res.states][-1] == 100


def test_automatic_initial_map_is_not_flipped(pair):
    M, N, gt_M, gt_N, _ = pair
    res = run_match(M, N, None, refiner="zoomout", refine_params={"k_step": 5})
    err = _error(res, M, gt_M, gt_N)
    d = ds.load_dataset("faust_r")
    sym_N = d.vts("tr_reg_081", symmetric=True, shape=N)
    err_sym = float(np.mean(geodesic_errors(res.p2p, gt_M, sym_N, M)))
    assert err < 0.05 and err < err_sym


def test_one_correct_landmark_does_not_flip_the_initial_map():
    """FAUST_r 086 -> 096 with one ground-truth landmark pair: the plain landmark fit is the mirror
    image (error about 0.13); ``search="auto"`` searches with up to four landmarks and is not."""
    from corrkit.initial import descriptor_fmap

    d = ds.load_dataset("faust_r")
    src, tgt = "tr_reg_086", "tr_reg_096"
    M, N = d.load(src), d.load(tgt)
    gt_M, gt_N = d.vts(src, shape=M), d.vts(tgt, shape=N)
    landmarks = np.array([[3796, 3560]])  # a ground-truth pair (the simulated user's random click)
    errors = {}
    for search in ("auto", "off"):
        init = descriptor_fmap(M, N, landmarks, search=search)
        assert init.p2p[3560] == 3796
        errors[search] = float(np.mean(geodesic_errors(init.p2p, gt_M, gt_N, M)))
    assert errors["auto"] < 0.08 < 0.1 < errors["off"]
