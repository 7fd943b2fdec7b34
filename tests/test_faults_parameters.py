"""Hostile parameters (issue 11): non-finite and out-of-range values refused with the valid range,
sizes above the shapes clipped with a warning; many landmarks computed in blocks give the same map."""

from __future__ import annotations

import numpy as np
import pytest
from fault_fixtures import SOURCE, TARGET, no_loading, one_line

from corrkit.cli import main

# --------------------------------------------------------------------------------------------------
# Parameters


def _float_params():
    from corrkit.registry import registry

    reg = registry()
    out = []
    for kind, prefix in (("initialiser", "init."), ("refiner", "")):
        for spec in reg.of_kind(kind):
            for p in spec.params:
                if p.type == "float":
                    out.append((kind, spec.name, prefix + p.name, p))
    return out


FLOATS = _float_params()


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e999", "NaN"])
@pytest.mark.parametrize("kind, plugin, name, param", FLOATS, ids=[f"{pl}.{n}" for _, pl, n, _ in FLOATS])
def test_non_finite_float_parameters_are_refused_with_the_range(corpus, tmp_path, capsys, monkeypatch, kind,
                                                                plugin, name, param, value):
    no_loading(monkeypatch)
    selector = ["--init", plugin] if kind == "initialiser" else ["--refine", plugin]
    code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), *selector, "--set", f"{name}={value}",
                 "--quiet"])
    line = one_line(capsys.readouterr().err)
    assert code == 2 and f"parameter '{param.name}' must be a finite number" in line, line
    if param.low is not None:
        assert f"{param.low}," in line  # the valid range is stated


def test_a_zero_descriptor_weight_is_refused(corpus, capsys, monkeypatch):
    """w_desc is the only term not homogeneous in C: with it at 0 (e.g. all four weights 0), C = 0."""
    no_loading(monkeypatch)
    args = ["match", str(corpus / SOURCE), str(corpus / TARGET), "--quiet"]
    for sets in (["init.w_desc=0"], ["init.w_desc=0", "init.w_lap=0", "init.w_comm=0", "init.w_orient=0"]):
        code = main(args + [x for s in sets for x in ("--set", s)])
        line = one_line(capsys.readouterr().err)
        assert code == 2 and "'w_desc' = 0.0 is outside (0.0, inf)" in line, line


def test_sizes_above_the_shapes_are_clipped_with_a_warning(corpus, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "m.txt"
    with pytest.warns(UserWarning) as caught:
        code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), "--refine", "ifm", "--set", "k_max=30",
                     "--set", "k_step=10", "--set", "samples=20", "--set", "sinkhorn_knn=150", "--set",
                     "init.descriptor_k=900", "--set", "smooth_steps=0", "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    text = " | ".join(str(w.message) for w in caught)
    assert "'descriptor_k' = 900 is more than the 642 vertices of the smaller shape; using 642" in text
    assert "'sinkhorn_knn' = 150 is more than samples=20; using 20" in text
    assert "'samples' = 20 is less than k_max=30; using 30" in text
    assert len(np.loadtxt(out, dtype=np.int64)) == 642


def test_mwp_samples_are_raised_to_the_initial_map_size(corpus, tmp_path, monkeypatch):
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.warns(UserWarning, match="'samples' = 20 is less than the initial map's basis size 30"):
        code = main(["match", str(corpus / SOURCE), str(corpus / TARGET), "--refine", "mwp", "--set", "samples=20",
                     "--set", "iterations=2", "--set", "init.descriptor_k=50", "--quiet"])
    assert code == 0


def test_param_coercion_edges():
    from corrkit.errors import ParameterError
    from corrkit.registry import Param

    f = Param("w", "float", 1.0, "a weight", low=0.0, low_exclusive=True)
    assert f.coerce("2.5") == 2.5
    for bad in ("nan", "inf", float("nan"), 10**400, "0", 0.0, "-1"):
        with pytest.raises(ParameterError):
            f.coerce(bad)
    i = Param("k", "int", 5, "k", low=2, high=10)
    for bad in (float("inf"), float("nan"), "1e3", 2.5, "9" * 5000):
        with pytest.raises(ParameterError):
            i.coerce(bad)
    assert "(0.0..]" in f.describe()


# --------------------------------------------------------------------------------------------------
# Many landmarks: their descriptors are computed in blocks


def test_landmark_blocks_give_the_same_initial_map(corpus, monkeypatch):
    from corrkit import initial
    from corrkit.shape import Shape

    src, tgt = Shape.load(corpus / SOURCE), Shape.load(corpus / TARGET)
    rng = np.random.default_rng(0)
    lms = np.stack([rng.choice(src.n_vertices, 40, replace=False), rng.choice(tgt.n_vertices, 40, replace=False)], 1)
    params = {"k": 12, "descriptor_k": 40, "landmark_energies": 4}
    whole = initial.descriptor_fmap(src, tgt, lms, **params)
    monkeypatch.setattr(initial, "LANDMARK_BLOCK_VALUES", 1)  # one landmark per block
    calls = []
    real = initial.shape_descriptors

    def spy(shape, landmarks, descriptor, values):
        calls.append(None if landmarks is None else len(landmarks))
        return real(shape, landmarks, descriptor, values)

    monkeypatch.setattr(initial, "shape_descriptors", spy)
    blocks = initial.descriptor_fmap(src, tgt, lms, **params)
    assert calls == ([None] + [1] * 40) * 2  # the built-in layout passes the check: no fallback call
    np.testing.assert_allclose(blocks.C, whole.C, rtol=1e-9, atol=1e-12)
    assert blocks.info["descriptors"] == whole.info["descriptors"]
