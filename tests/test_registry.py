"""Plugin declarations, discovery through entry points, and parameter checking."""

import subprocess
import sys

import numpy as np
import pytest
from fake_plugin import install_fake_plugin

from corrkit.errors import ParameterError, PluginError
from corrkit.registry import Param, PluginSpec, registry


def test_builtins_are_registered_through_entry_points():
    reg = registry(refresh=True)
    for name in ("nn", "icp", "zoomout", "ifm", "mwp"):
        spec = reg.get("refiner", name)
        assert spec.source.startswith(("refiners", "wavelet-refiners"))
        assert spec.description and all(p.help for p in spec.params)
    assert reg.get("initialiser", "fmap").param("k").default == 30
    with pytest.raises(PluginError, match="no refiner called 'zoom'.*zoomout"):
        reg.get("refiner", "zoom")


def test_param_coercion_and_errors():
    p = Param("k", "int", 5, "basis size", low=2, high=10)
    assert p.coerce("7") == 7
    with pytest.raises(ParameterError, match="'k' = 11 is outside"):
        p.coerce("11")
    with pytest.raises(ParameterError, match="must be int"):
        p.coerce("seven")
    b = Param("flag", "bool", True, "a flag")
    assert b.coerce("off") is False and b.coerce("yes") is True
    o = Param("samples", "int", None, "n", optional=True)
    assert o.coerce("none") is None
    c = Param("dir", "choice", "a", "d", choices=("a", "b"))
    with pytest.raises(ParameterError, match="one of a, b"):
        c.coerce("z")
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

        out = subprocess.run([sys.executable, "-m", "corrkit.cli", "plugins"], capture_output=True, text=True,
                             env={**os.environ, **env}, check=True).stdout
        assert "shuffle-free: Test refiner" in out and "steps (int [1..10], default 2)" in out
    finally:
        monkeypatch.undo()
        registry(refresh=True)
