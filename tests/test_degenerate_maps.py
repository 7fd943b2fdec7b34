"""A degenerate map is never a success: the pipeline's guard (corrkit.maps, corrkit.pipeline).

An initial functional map that is non-finite, zero or of rank 1, and a final map that is
non-finite or has collapsed onto a few source vertices, raise DegenerateMapError from
``run_match``, ``initial_map`` and ``refine`` (the CLI exits 2 with one line and writes nothing),
for every refiner. Honest maps between meshes of very different resolutions pass.
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import pytest
from meshes import bumpy_torus

from corrkit.errors import CorrkitError, DegenerateMapError
from corrkit.maps import (
    COLLAPSE_FRACTION,
    InitialMap,
    check_functional_map,
    check_not_collapsed,
    collapse,
    p2p_to_fmap,
)
from corrkit.pipeline import refine, run_match
from corrkit.shape import Shape

REFINERS = [("nn", {}), ("icp", {}), ("zoomout", {"k_max": 30}), ("ifm", {"k_max": 30}),
            ("ifm", {"k_max": 30, "samples": 100}), ("mwp", {}), ("ifm", {"k_max": 30, "topological_noise": True})]
REFINER_IDS = ["nn", "icp", "zoomout", "ifm", "ifm-samples", "mwp", "ifm-topological"]
INIT = {"k": 20, "descriptor_k": 40}


@pytest.fixture(autouse=True)
def no_disk_cache(monkeypatch):
    monkeypatch.setenv("CORRKIT_NO_CACHE", "1")


def _torus(n_major, n_minor, seed):
    V, F = bumpy_torus(n_major, n_minor)
    return Shape(V + 0.01 * np.random.default_rng(seed).normal(size=V.shape), F)


@pytest.fixture(scope="module")
def pair():
    return _torus(24, 12, 0), _torus(22, 13, 1)


def _bad_initial_maps(source, target, k=20):
    """NaN, infinite, zero, and the (rank-1) functional map of a constant pointwise map."""
    _, phi_M = source.eigenbasis(k)
    _, phi_N = target.eigenbasis(k)
    nan = np.eye(k)
    nan[3, 4] = np.nan
    inf = np.eye(k)
    inf[0, 0] = np.inf
    constant = p2p_to_fmap(np.full(target.n_vertices, 17), phi_M, phi_N, target.mass)
    return {"nan": nan, "inf": inf, "zero": np.zeros((k, k)), "constant map": constant}


# -- the rule ------------------------------------------------------------------------------------


def test_collapse_rule_counts_only_matched_vertices_and_scales_with_the_reachable_count():
    assert collapse(np.zeros(6890, int), 6890) == (6890, 1, 69)
    with pytest.raises(DegenerateMapError, match="only 1 of the 6890 source vertices"):
        check_not_collapsed(np.zeros(6890, int), 6890)
    # exactly at the threshold: 1 % of min(matched, source vertices) = 50 of 5000
    p2p = np.arange(5000) % 50
    check_not_collapsed(p2p, 5000)
    with pytest.raises(DegenerateMapError):
        check_not_collapsed(np.arange(5000) % 49, 5000)
    # partial maps: -1 entries are unmatched and do not count
    partial = np.full(10_000, -1)
    partial[:100] = 3
    assert collapse(partial, 5000) == (100, 1, 2)
    with pytest.raises(DegenerateMapError, match="100 matched target vertices"):
        check_not_collapsed(partial, 5000)
    partial[:1000] = np.arange(1000) % 40  # a partial target on a small region of the source: honest
    check_not_collapsed(partial, 5000)
    assert collapse(np.full(50, -1), 5000)[2] == 0  # nothing matched: nothing to judge
    assert collapse(np.zeros(9, int), 5000)[2] == 0  # too small to judge


def test_honest_maps_between_very_different_resolutions_pass_the_rule():
    """500 -> 150k vertices hits at most 500 source vertices, 150k -> 500 at most 500: both are judged
    against min(matched, source vertices), which honest maps reach to 60-90 %."""
    rng = np.random.default_rng(0)
    check_not_collapsed(rng.choice(150_000, 500, replace=False), 150_000)  # coarse target, fine source
    check_not_collapsed(rng.integers(0, 500, 150_000), 500)  # fine target, coarse source
    assert COLLAPSE_FRACTION * 500 < 0.6 * 500 / 50  # a margin of more than 50x below honest coverage


def test_functional_map_checks():
    check_functional_map(np.eye(5), min_rank=2)
    check_functional_map(np.diag([1.0, 1e-6, 0, 0]), min_rank=2)  # rank 2 is not degenerate
    for C, message in ((np.full((4, 4), np.nan), "4 NaN|16 NaN"), (np.zeros((4, 4)), "is zero"),
                       (np.outer(np.arange(1, 5), np.ones(4)), "rank 1")):
        with pytest.raises(DegenerateMapError, match=message):
            check_functional_map(C, min_rank=2)
    assert issubclass(DegenerateMapError, CorrkitError)


# -- every refiner: degenerate initial maps --------------------------------------------------------


@pytest.mark.parametrize(("refiner", "params"), REFINERS, ids=REFINER_IDS)
def test_every_refiner_refuses_a_degenerate_initial_map(pair, refiner, params):
    source, target = pair
    for label, C in _bad_initial_maps(source, target).items():
        with pytest.raises(DegenerateMapError, match="initial functional map") as info:
            refine(source, target, InitialMap(C), refiner, params)  # raises before any step runs
        assert "init.w_desc" in str(info.value), label


@pytest.mark.parametrize("label", ["nan", "inf", "zero", "constant map"])
def test_run_match_refuses_a_degenerate_initial_map(pair, monkeypatch, label):
    import corrkit.initial

    source, target = pair
    C = _bad_initial_maps(source, target)[label]
    monkeypatch.setattr(corrkit.initial, "descriptor_fmap", lambda *a, **k: InitialMap(C.copy()))
    steps = []
    with pytest.raises(DegenerateMapError, match=r"initial functional map \(fmap\)"):
        run_match(source, target, refiner="zoomout", refine_params={"k_max": 30}, on_step=steps.append)
    assert steps == []  # the refiner never ran


def test_the_initialiser_refuses_weights_that_would_make_a_degenerate_map(pair):
    """NaN, infinite or negative weights, and w_desc = 0, are refused by the initialiser itself, with and
    without the hypothesis search (whose sign priors alone would otherwise give a non-zero map made of
    priors only); the CLI and the app refuse them earlier, when parameters are parsed."""
    from corrkit.errors import ParameterError
    from corrkit.initial import descriptor_fmap

    source, target = pair
    for weights, name in (({"w_desc": np.nan}, "w_desc"), ({"w_lap": np.inf}, "w_lap"),
                          ({"w_comm": -1.0}, "w_comm"), ({"w_desc": 0.0, "w_comm": 0.0, "w_orient": 0.0}, "w_desc"),
                          ({"w_slant": -0.5}, "w_slant")):
        for search in ("off", "on"):
            with pytest.raises(ParameterError, match=f"init: parameter '{name}'"):
                descriptor_fmap(source, target, **INIT, search=search, **weights)
    with pytest.raises(ParameterError, match="'search' must be one of auto, on, off"):
        descriptor_fmap(source, target, **INIT, search="sometimes")


def test_the_initialiser_checks_the_ranges_its_declaration_states(pair, monkeypatch):
    """The direct call's check is the declaration's: a tighter declared range is enforced at once."""
    import dataclasses

    import corrkit.registry
    from corrkit.errors import ParameterError
    from corrkit.initial import descriptor_fmap
    from corrkit.registry import registry

    spec = registry().get("initialiser", "fmap")
    params = tuple(dataclasses.replace(p, high=0.5) if p.name == "w_orient" else p for p in spec.params)
    tighter = dataclasses.replace(spec, params=params)

    class Registry:
        def get(self, kind, name):
            return tighter if (kind, name) == ("initialiser", "fmap") else registry().get(kind, name)

    monkeypatch.setattr(corrkit.registry, "registry", Registry)
    source, target = pair
    with pytest.raises(ParameterError, match=r"'w_orient' = 1.0 is outside \[0.0, 0.5\]"):
        descriptor_fmap(source, target, **INIT, search="off", w_orient=1.0)


# -- every refiner: a map that collapses during refinement -----------------------------------------


@pytest.fixture
def collapsing_pointwise_steps(monkeypatch):
    """Every pointwise step (nearest neighbour, local search, Sinkhorn) matches all targets to source 0."""
    import corrkit.maps
    import corrkit.refine
    import corrkit.sinkhorn
    import corrkit.wavelet_loop

    def constant(X, *args, **kwargs):
        return np.zeros(len(X), dtype=np.int64)

    original = corrkit.maps.nearest_neighbors
    for name, module in list(sys.modules.items()):  # every module that imported it by name
        if name.startswith("corrkit") and getattr(module, "nearest_neighbors", None) is original:
            monkeypatch.setattr(module, "nearest_neighbors", constant)
    monkeypatch.setattr(corrkit.sinkhorn, "fast_sinkhorn_filter", constant)
    monkeypatch.setattr(corrkit.sinkhorn, "knn_among", lambda X, Y, c, k: (np.zeros((len(X), 1), int), None))


@pytest.mark.parametrize(("refiner", "params"), REFINERS, ids=REFINER_IDS)
def test_every_refiner_reports_a_collapsed_final_map(pair, refiner, params, collapsing_pointwise_steps):
    source, target = pair
    init = InitialMap(np.eye(20))
    with pytest.raises(DegenerateMapError, match=f"the map of {refiner} collapsed") as info:
        run_match(source, target, init_params=INIT, refiner=refiner, refine_params=params)
    assert "landmarks" in str(info.value)  # says what to change
    yielded = []
    with pytest.raises(DegenerateMapError):
        for state in refine(source, target, init, refiner, params):
            yielded.append(state)
    assert not any(s.final for s in yielded)  # the degenerate result is never handed out


@pytest.mark.parametrize("refiner", ["nn", "zoomout", "ifm"])
def test_the_apps_rematch_session_is_guarded_too(pair, refiner, collapsing_pointwise_steps):
    """The correction loop (corrkit.rematch, the app's re-match after each landmark edit) never
    hands out a collapsed map: it raises, so the app keeps the map it shows and reports the message."""
    from corrkit.rematch import PairSession

    source, target = pair
    params = {"k_max": 30} if refiner != "nn" else {}
    session = PairSession(source, target, init_params=INIT, refiner=refiner, refine_params=params,
                          fast_params=None, threads=1)
    session.prepare()
    results = []
    with pytest.raises(DegenerateMapError, match=f"the map of {refiner} collapsed"):
        for result in session.rematch(np.array([[0, 0], [150, 140]]), full=True):
            results.append(result)
    assert results == [] and session.previous is None


def test_the_rematch_session_refuses_a_degenerate_initial_map(pair):
    from corrkit.rematch import PairSession

    session = PairSession(*pair, init_params=INIT, refiner="nn", fast_params=None, threads=1)
    # past the weight checks: what an initialiser that goes wrong (a third-party one, say) hands back
    nan_map = InitialMap(np.full((INIT["k"], INIT["k"]), np.nan))
    session.init_spec = SimpleNamespace(name="fmap", load=lambda: (lambda *args, **kwargs: nan_map))
    with pytest.raises(DegenerateMapError, match="initial functional map"):
        list(session.rematch(None, full=True))


def test_a_nearly_empty_initial_map_collapses_nearest_neighbour(pair):
    """Without any patching: a rank-2 initial map that says almost nothing makes nn collapse."""
    source, target = pair
    C = np.zeros((20, 20))
    C[0, 0], C[1, 1] = 1.0, 1e-6
    with pytest.raises(DegenerateMapError, match="the map of nn collapsed"):
        list(refine(source, target, InitialMap(C), "nn"))


# -- honest maps at very different resolutions pass -------------------------------------------------


@pytest.fixture(scope="module")
def coarse_and_fine():
    return _torus(16, 8, 3), _torus(100, 64, 4)


@pytest.mark.parametrize("coarse_side", ["target", "source"])
def test_honest_maps_between_a_coarse_and_a_fine_mesh_pass_the_guard(coarse_and_fine, coarse_side):
    """128 against 6,400 vertices (the same bumpy torus meshed twice), both ways, with ZoomOut and IFM*."""
    coarse, fine = coarse_and_fine
    source, target = (fine, coarse) if coarse_side == "target" else (coarse, fine)
    for refiner, params in (("zoomout", {"k_max": 30}), ("ifm", {"k_max": 30, "samples": 100})):
        result = run_match(source, target, init_params=INIT, refiner=refiner, refine_params=params)
        matched, distinct, required = collapse(result.p2p, source.n_vertices)
        assert distinct >= 0.3 * min(matched, source.n_vertices) > 10 * required, (refiner, distinct)


# -- the command line -------------------------------------------------------------------------------


@pytest.mark.parametrize("sets", [["init.w_desc=nan"], ["init.w_lap=inf"],
                                  ["init.w_desc=0", "init.w_lap=0", "init.w_comm=0", "init.w_orient=0"]],
                         ids=["w_desc=nan", "w_lap=inf", "all weights 0"])
def test_cli_exits_2_with_one_error_line_and_keeps_the_previous_map(tmp_path, pair, sets):
    """Whichever check catches it first (parameter parsing, or the guard after the initial map)."""
    import subprocess
    import sys

    from meshes import write_off

    files = []
    for shape, name in zip(pair, ("source.off", "target.off"), strict=True):
        write_off(tmp_path / name, shape.vertices, shape.faces)
        files.append(str(tmp_path / name))
    out = tmp_path / "map.txt"
    out.write_text("previous result\n")
    args = [a for s in [*sets, "init.k=20", "init.descriptor_k=40"] for a in ("--set", s)]
    r = subprocess.run([sys.executable, "-m", "corrkit.cli", "match", *files, "--out", str(out), "--refine", "nn",
                        "--quiet", *args], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("corrkit: error:")]
    assert len(errors) == 1 and "Traceback" not in r.stderr and "internal error" not in r.stderr, r.stderr
    assert out.read_text() == "previous result\n"
