"""Plugin declarations, discovery through entry points, and parameter checking."""

import subprocess
import sys

import numpy as np
import pytest
from fake_plugin import install_fake_plugin

from corrkit.errors import ParameterError, PluginError
from corrkit.registry import KINDS, Param, PluginSpec, check_signature, registry


def _builtin_specs(reg) -> list:
    """The registry's built-in plugins: a developer's environment may hold third-party ones too."""
    return [s for s in reg if s.is_builtin]


def test_builtins_are_registered_through_entry_points():
    import importlib

    reg = registry(refresh=True)
    builtins = _builtin_specs(reg)
    # Every declaration of every manifest module in plugins/ is found through its entry point.
    declared = {(s.kind, s.name) for module in ("descriptors", "initialisers", "refiners", "wavelet_refiners",
                                                "exporters")
                for s in importlib.import_module(f"corrkit_plugins.{module}").MANIFEST}
    assert {(s.kind, s.name) for s in builtins} == declared
    assert {s.kind for s in builtins} == set(KINDS)
    for spec in builtins:
        assert spec.description and all(p.help for p in spec.params)
    with pytest.raises(PluginError, match="no refiner called 'zoom'.*zoomout"):
        reg.get("refiner", "zoom")


def test_every_builtin_manifest_matches_its_signature():
    """Names, defaults and types of every declaration against the implementation's signature."""
    specs = _builtin_specs(registry(refresh=True))
    assert len(specs) >= 15
    problems = [problem for spec in specs for problem in check_signature(spec)]
    assert problems == []


def _spec(*params, target="corrkit.refine:zoomout_refiner"):
    return PluginSpec("refiner", "test", "a deliberately wrong declaration", target, tuple(params))


_ZOOMOUT = (Param("k_max", "int", 100, "h"), Param("k_step", "int", 1, "h"),
            Param("samples", "int", None, "h", optional=True), Param("seed", "int", 0, "h"),
            Param("landmark_weight", "float", 10.0, "h"),
            Param("partial", "str", "auto", "h"), Param("partial_ratio", "float", None, "h", optional=True))


def test_check_signature_reports_each_kind_of_disagreement():
    assert check_signature(_spec(*_ZOOMOUT)) == []
    wrong_default = _spec(Param("k_max", "int", 99, "h"), *_ZOOMOUT[1:])
    assert check_signature(wrong_default) == [
        "refiner 'test': parameter 'k_max' is declared with default 99 but corrkit.refine:zoomout_refiner has 100"]
    wrong_type = _spec(Param("k_max", "float", 100.0, "h"), *_ZOOMOUT[1:])
    assert check_signature(wrong_type) == [
        "refiner 'test': parameter 'k_max' is declared with default 100.0 but corrkit.refine:zoomout_refiner has 100",
        "refiner 'test': parameter 'k_max' is declared float but corrkit.refine:zoomout_refiner annotates it int"]
    missing = _spec(*_ZOOMOUT[:3], *_ZOOMOUT[4:])
    assert check_signature(missing) == [
        "refiner 'test': argument 'seed' of corrkit.refine:zoomout_refiner is not declared"]
    unknown = _spec(*_ZOOMOUT, Param("k_min", "int", 3, "h"))
    assert "'k_min' is declared but" in check_signature(unknown)[0]
    not_optional = _spec(*_ZOOMOUT[:2], Param("samples", "int", 500, "h", low=10), *_ZOOMOUT[3:])
    assert "default 500 but corrkit.refine:zoomout_refiner has None" in check_signature(not_optional)[0]
    bad_choice = _spec(Param("direction", "choice", "up", "h", choices=("adjoint", "pushforward")), _ZOOMOUT[4],
                       target="corrkit.refine:nn_refiner")
    assert len(check_signature(bad_choice)) == 2  # fails its own choices, and differs from 'pushforward'
    assert "cannot read the signature" in check_signature(_spec(target="corrkit.refine:no_such_refiner"))[0]


def test_check_signature_compares_types_without_the_default():
    bools = _spec(Param("k_max", "int", 100, "h"), Param("k_step", "bool", True, "h"), *_ZOOMOUT[2:])
    problems = check_signature(bools)
    assert any("'k_step' is declared bool but corrkit.refine:zoomout_refiner annotates it int" in p
               for p in problems)
    assert any("'k_step' is declared with default True" in p for p in problems)  # True is not 1


def test_retired_parameters_are_accepted_only_with_the_value_now_used():
    """Sessions saved before an option was removed still resolve; a different value is a clear error."""
    ifm = registry(refresh=True).get("refiner", "ifm")
    old_session = {"k_max": 50, "lmax": "current", "bijective": False, "filter_until": None, "marginals": "area",
                   "sinkhorn_reverse": "uncovered", "sinkhorn_tol": 0.0, "final_pointwise": "auto",
                   "smooth_scale": "finer"}
    assert ifm.resolve(old_session) == ifm.resolve({"k_max": 50})
    assert ifm.resolve({"bijective": "no", "filter_until": "none"}) == ifm.resolve()  # command-line spellings
    for name, value in (("bijective", True), ("lmax", "final"), ("filter_until", 50), ("sinkhorn_reverse", "full")):
        with pytest.raises(ParameterError, match=f"no longer has the parameter '{name}'.*docs/ifm.md"):
            ifm.resolve({name: value})
    with pytest.raises(ParameterError, match="has no parameter 'lmax'"):
        registry().get("refiner", "zoomout").resolve({"lmax": "current"})


def test_eigenpairs_needed_follows_the_declarations():
    from corrkit.pipeline import eigenpairs_needed

    reg = registry(refresh=True)
    fmap, ifm, mwp, icp = (reg.get("initialiser", "fmap"), reg.get("refiner", "ifm"), reg.get("refiner", "mwp"),
                           reg.get("refiner", "icp"))
    assert eigenpairs_needed(fmap, fmap.resolve(), ifm, ifm.resolve()) == 100
    assert eigenpairs_needed(fmap, {"k": 20, "descriptor_k": 40}, ifm, {"k_max": 60}) == 60
    assert eigenpairs_needed(fmap, {"k": 20, "descriptor_k": 140}, ifm, {"k_max": 60}) == 140
    assert eigenpairs_needed(fmap, {"k": 20, "descriptor_k": 40}, mwp, {"k": 120}) == 120
    assert eigenpairs_needed(fmap, {"k": 50, "descriptor_k": 40}, mwp, {}) == 50  # mwp at the initial size
    assert eigenpairs_needed(fmap, {"k": 50, "descriptor_k": 40}, icp, {}) == 50
    assert eigenpairs_needed(fmap, {"k": 50, "descriptor_k": 40}) == 50


def test_a_descriptor_plugin_adds_its_needs_to_the_initialisers():
    from corrkit.registry import Needs, Registry

    reg = registry(refresh=True)
    wide = PluginSpec("descriptor", "wide", "needs 250 eigenpairs", "m:f", needs=Needs(eigenpairs=(250,)))
    local = Registry([*reg, wide])
    fmap = local.get("initialiser", "fmap")
    assert fmap.eigenpairs({"descriptor": "wks"}, local) == 100
    # 'wide' is not a declared choice, so resolve() rejects it until the registry links its choices.
    with pytest.raises(ParameterError, match="one of wks, hks, file"):
        fmap.eigenpairs({"descriptor": "wide"}, local)
    local.link_plugin_choices()
    fmap = local.get("initialiser", "fmap")
    assert fmap.param("descriptor").choices == ("wks", "hks", "file", "wide")
    assert fmap.eigenpairs({"descriptor": "wide"}, local) == 250


def test_run_match_computes_exactly_the_declared_eigenpairs_once():
    from meshes import bumpy_torus

    from corrkit.pipeline import run_match
    from corrkit.shape import Shape

    calls = []

    class Counting(Shape):
        def eigenbasis(self, k, use_cache=True):
            if self._eig is None or len(self._eig[0]) < k:
                calls.append(k)
            return super().eigenbasis(k, use_cache=False)

    V, F = bumpy_torus(24, 12)
    s = Counting(V, F)
    run_match(s, s, None, init_params={"k": 10, "descriptor_k": 30}, refiner="zoomout",
              refine_params={"k_max": 45, "k_step": 5})
    # one solve, before the initialiser, serving both stages (the initialiser's hypothesis search,
    # on without landmarks, refines on samples up to 50 eigenfunctions)
    assert calls == [50]


def test_param_coercion_and_errors():
    p = Param("k", "int", 5, "basis size", low=2, high=10)
    assert p.coerce("7") == 7
    with pytest.raises(ParameterError, match="'k' = 11 is outside") as info:
        p.coerce("11")
    # the fix says what to give, then what the parameter means (not the meaning alone, as if it were the fix)
    assert info.value.fix == "Give an int value in [2, 10] ('k': basis size)."
    with pytest.raises(ParameterError, match="must be int"):
        p.coerce("seven")
    b = Param("flag", "bool", True, "a flag")
    assert b.coerce("off") is False and b.coerce("yes") is True
    with pytest.raises(ParameterError, match="'flag' must be true or false, got 'maybe'") as info:
        b.coerce("maybe")
    assert info.value.fix == "Give true or false (also yes/no, on/off, 1/0) ('flag': a flag)."
    o = Param("samples", "int", None, "n", optional=True)
    assert o.coerce("none") is None
    c = Param("dir", "choice", "a", "d", choices=("a", "b"))
    with pytest.raises(ParameterError, match="one of a, b") as info:
        c.coerce("z")
    assert info.value.fix == "Give one of a, b ('dir': d)."
    with pytest.raises(ParameterError, match="'dir' needs a value") as info:
        c.coerce(None)
    assert info.value.fix == "Give one of a, b ('dir': d)."  # not "a choice value", which names none
    spec = PluginSpec("refiner", "x", "d", "m:f", (p,))
    with pytest.raises(ParameterError, match="has no parameter 'q'"):
        spec.resolve({"q": 1})


def test_manifests_import_nothing_heavy():
    code = ("import sys; from corrkit.registry import registry; registry(); import corrkit.cli; "
            "corrkit.cli.build_parser(); "
            "print(sorted(m for m in ('numpy', 'scipy', 'open3d', 'PySide6', 'pymeshlab') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_third_party_plugin_is_listed_and_runnable(tmp_path, monkeypatch):
    root = install_fake_plugin(tmp_path / "site")
    monkeypatch.syspath_prepend(str(root))
    reg = registry(refresh=True)
    try:
        spec = reg.get("refiner", "shuffle-free")
        assert [p.name for p in spec.params] == ["steps", "mode"]
        from meshes import bumpy_torus

        from corrkit.maps import InitialMap
        from corrkit.pipeline import refine
        from corrkit.shape import Shape

        s = Shape(*bumpy_torus(20, 10))
        states = list(refine(s, s, InitialMap(np.eye(6)), "shuffle-free", {"steps": "3"}))
        assert len(states) == 4 and states[-1].final
        env = {"PYTHONPATH": str(root)}
        import os

        proc = subprocess.run([sys.executable, "-m", "corrkit.cli", "plugins"], capture_output=True, text=True,
                              env={**os.environ, **env}, check=True)
        assert "shuffle-free: Test refiner" in proc.stdout and "steps (int [1..10], default 2)" in proc.stdout
        # The third-party descriptor's declared default (2) differs from its signature (3): reported.
        assert ("warning: descriptor 'coords': parameter 'power' is declared with default 2 but "
                "corrkit_testplugin_impl:coords has 3") in proc.stderr
        assert "shuffle-free" not in proc.stderr
        # An installed descriptor becomes a choice of the initialiser and runs through it.
        assert reg.get("initialiser", "fmap").param("descriptor").choices[-1] == "coords"
        from corrkit.pipeline import initial_map

        init = initial_map(s, s, None, "fmap", {"descriptor": "coords", "k": "6"})
        assert init.C.shape == (6, 6)
    finally:
        monkeypatch.undo()
        registry(refresh=True)
