"""Units and placement: a map does not depend on the units either mesh comes in, nor on where it lies.

The pipeline works on the unit-area shapes (:class:`corrkit.shape.Shape`: ``scale``, ``mass``,
``eigenbasis``, ``unit_vertices``), so scaling one mesh by 1e-3 ... 1e3, or rotating and
translating it, changes its inputs only by rounding, and every refiner must then return the same
map.

"Identical up to ties" is checked exactly: the two maps must agree at every target vertex except
where the reference run's last decision was a near-tie. For the refiners whose last step is a
nearest-neighbour search in the spectral embedding of the final ``C`` (nn, icp, zoomout, mwp), a
differing vertex j is accepted only if, in the reference run's own embedding, the other run's
choice is within a relative 1e-6 of the reference's choice (float32 ranking swaps such pairs).
For IFM (a Sinkhorn plan and the smooth steps' local search) no difference is accepted at all.
The test meshes are jittered, so they have no exact symmetries that would make ties common; on
them every map below comes out bit-identical.
"""

from __future__ import annotations

import numpy as np
import pytest
from meshes import bumpy_torus, icosphere

from corrkit.pipeline import run_match
from corrkit.shape import Shape

TIE_TOLERANCE = 1e-6
INIT = {"k": 20, "descriptor_k": 50}  # small meshes: fewer eigenpairs than the defaults, same code paths
# (refiner, parameters, how its last pointwise step decides: embedding direction, or None for Sinkhorn)
REFINERS = [
    ("nn", {}, "pushforward"),
    ("icp", {}, "adjoint"),
    ("zoomout", {"k_max": 40}, "adjoint"),
    ("ifm", {"k_max": 40}, None),
    ("ifm", {"k_max": 40, "samples": 120}, None),
    ("mwp", {}, "adjoint"),
    ("ifm", {"k_max": 40, "topological_noise": True}, None),
]
REFINER_IDS = ["nn", "icp", "zoomout", "ifm", "ifm-samples", "mwp", "ifm-topological"]


def _rotation(seed: int) -> np.ndarray:
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return Q if np.linalg.det(Q) > 0 else Q @ np.diag([-1.0, 1.0, 1.0])


# (name, which shape is moved, transform of its coordinates)
TRANSFORMS = [
    ("target x1e-3", "target", lambda V: V * 1e-3),
    ("source x1e-1", "source", lambda V: V * 1e-1),
    ("target x10", "target", lambda V: V * 10.0),
    ("source x1e3", "source", lambda V: V * 1e3),
    ("source rotated+translated", "source", lambda V: V @ _rotation(5).T + np.array([3.0, -7.0, 11.0])),
    ("target rotated+translated", "target", lambda V: V @ _rotation(6).T + np.array([-40.0, 25.0, 9.0])),
]


def _jittered_torus(n_major: int, n_minor: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    V, F = bumpy_torus(n_major, n_minor)
    return V + 0.01 * np.random.default_rng(seed).normal(size=V.shape), F


@pytest.fixture(scope="module")
def pair():
    """Two different meshings of the bumpy torus (288 and 286 vertices), the target stretched and permuted."""
    VM, FM = _jittered_torus(24, 12, 0)
    VN, FN = _jittered_torus(22, 13, 1)
    VN = VN * np.array([1.05, 0.97, 1.0])
    perm = np.random.default_rng(2).permutation(len(VN))
    inv = np.argsort(perm)
    # The unmoved side of every comparison is one Shape, so its eigenbasis is solved once.
    return Shape(VM, FM, "source"), Shape(VN[perm], inv[FN], "target"), np.array([[0, inv[0]], [150, inv[140]]])


@pytest.fixture(autouse=True)
def no_disk_cache(monkeypatch):
    monkeypatch.setenv("CORRKIT_NO_CACHE", "1")


def _match(source, target, landmarks, refiner, params):
    return run_match(source, target, landmarks, init_params=INIT, refiner=refiner, refine_params=params, threads=1)


_references: dict[str, object] = {}


def _reference(pair, key, refiner, params):
    if key not in _references:
        _references[key] = _match(*pair, refiner, params)
    return _references[key]


def _untied_differences(ref, other_p2p: np.ndarray, direction: str | None) -> np.ndarray:
    """Target vertices where ``other_p2p`` differs from the reference map and the decision was no near-tie."""
    from corrkit.wavelet_loop import embeddings

    differ = np.flatnonzero(other_p2p != ref.p2p)
    if direction is None or not len(differ):
        return differ
    C = ref.final.C
    _, phi_M = ref.source.eigenbasis(C.shape[1])
    _, phi_N = ref.target.eigenbasis(C.shape[0])
    X, Y = embeddings(C, phi_M, phi_N, direction)
    d_ref = ((X[differ] - Y[ref.p2p[differ]]) ** 2).sum(axis=1)
    d_other = ((X[differ] - Y[other_p2p[differ]]) ** 2).sum(axis=1)
    tied = np.abs(d_other - d_ref) <= TIE_TOLERANCE * np.maximum(d_ref, d_other)
    return differ[~tied]


@pytest.mark.parametrize("transform", TRANSFORMS, ids=[t[0] for t in TRANSFORMS])
@pytest.mark.parametrize(("refiner", "params", "direction"), REFINERS, ids=REFINER_IDS)
def test_maps_do_not_depend_on_units_or_placement(pair, refiner, params, direction, transform):
    source, target, landmarks = pair
    name, side, fn = transform
    key = f"{refiner}{sorted(params.items())}"
    ref = _reference(pair, key, refiner, params)
    if side == "source":
        source = Shape(fn(source.vertices), source.faces)
    else:
        target = Shape(fn(target.vertices), target.faces)
    out = _match(source, target, landmarks, refiner, params)
    assert len(np.unique(ref.p2p)) > 0.3 * len(ref.p2p)  # a real map, not a degenerate one
    bad = _untied_differences(ref, out.p2p, direction)
    assert len(bad) == 0, f"{name}: {len(bad)} of {len(out.p2p)} target vertices matched differently"


def test_sample_strip_target_scaled_gives_the_unscaled_map(monkeypatch):
    """The bundled strip with the defaults: the target x10 or x0.1 (issue 11: x10 once matched every
    target vertex to one source vertex)."""
    from corrkit.samples import sample_pair

    paths = sample_pair()
    source, target = Shape.load(paths["source"]), Shape.load(paths["target"])
    for refiner, params in (("zoomout", {}), ("ifm", {"k_max": 40})):  # corrkit match's default, and IFM
        maps = [run_match(Shape(source.vertices, source.faces), Shape(target.vertices * f, target.faces),
                          refiner=refiner, refine_params=params, threads=1).p2p for f in (1.0, 10.0, 0.1)]
        assert len(np.unique(maps[0])) > 0.5 * source.n_vertices
        for f, p2p in zip((10.0, 0.1), maps[1:], strict=True):
            assert np.array_equal(p2p, maps[0]), f"{refiner}, target x{f}: {(p2p != maps[0]).sum()} differ"


# -- the normalisation itself --------------------------------------------------------------------


def test_unit_area_mass_and_eigenbasis():
    """mass sums to 1, Phi^T diag(mass) Phi = I, and the eigenpairs are the raw ones rescaled by the area."""
    from corrkit.spectral import laplacian_eigenbasis

    V, F = _jittered_torus(24, 12, 0)
    s = Shape(V * 3.7, F)
    assert s.mass.sum() == pytest.approx(1.0, abs=1e-14)
    assert s.scale == pytest.approx(1 / np.sqrt(s.area))
    evals, evecs = s.eigenbasis(20, use_cache=False)
    np.testing.assert_allclose(evecs.T @ (s.mass[:, None] * evecs), np.eye(20), atol=1e-10)
    W, A = s.laplacian
    raw_evals, raw_evecs = laplacian_eigenbasis(W, A, 20)
    area = A.diagonal().sum()
    np.testing.assert_allclose(evals, raw_evals * area, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(evecs, raw_evecs * np.sqrt(area), atol=1e-7)


def test_unit_area_sphere_spectrum():
    """A sphere of any radius normalised to unit area has lambda = l (l + 1) 4 pi (multiplicity 2l + 1)."""
    V, F = icosphere(3)
    for radius in (0.01, 3.0, 500.0):
        evals, _ = Shape(V * radius, F).eigenbasis(9, use_cache=False)
        assert evals[0] == 0.0
        np.testing.assert_allclose(evals[1:4], 2 * 4 * np.pi, rtol=0.02)
        np.testing.assert_allclose(evals[4:9], 6 * 4 * np.pi, rtol=0.02)


def test_unit_quantities_under_scale_and_rigid_motion():
    """Scaling: eigenpairs, descriptors, unit positions and the initial C equal to rounding; a rigid
    motion rotates the unit positions and leaves the rest unchanged."""
    from corrkit.descriptors import hks_descriptor, wks_descriptor
    from corrkit.initial import descriptor_fmap

    V, F = _jittered_torus(24, 12, 0)
    V2, F2 = _jittered_torus(22, 13, 1)
    R, t = _rotation(7), np.array([100.0, -3.0, 0.5])
    base, other = Shape(V, F), Shape(V2, F2)
    lm = np.array([[5, 9]])
    ref_C = descriptor_fmap(base, other, lm, k=15, descriptor_k=40).C
    for moved, rotation in ((Shape(V * 1e-3, F), np.eye(3)), (Shape(V * 1e3, F), np.eye(3)),
                            (Shape(V @ R.T + t, F), R)):
        e0, p0 = base.eigenbasis(40, use_cache=False)
        e1, p1 = moved.eigenbasis(40, use_cache=False)
        np.testing.assert_allclose(e1, e0, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(p1, p0, atol=1e-8)
        np.testing.assert_allclose(moved.mass, base.mass, rtol=1e-12)
        np.testing.assert_allclose(moved.unit_vertices, base.unit_vertices @ rotation.T, atol=1e-10)
        for fn in (wks_descriptor, hks_descriptor):
            np.testing.assert_allclose(fn(moved, lm[:, 0], descriptor_k=40), fn(base, lm[:, 0], descriptor_k=40),
                                       rtol=1e-7, atol=1e-9)
        C = descriptor_fmap(moved, other, lm, k=15, descriptor_k=40).C
        np.testing.assert_allclose(C, ref_C, atol=1e-7)


def test_a_cached_eigenbasis_in_the_mesh_units_is_not_read_as_a_unit_area_one(tmp_path, monkeypatch):
    """An entry holding the eigenpairs of the mesh in its own units (the layout before unit areas)
    fails the orthonormality check against the unit-area mass and is recomputed."""
    from corrkit.spectral import CACHE_VERSION, laplacian_eigenbasis, store_cached

    monkeypatch.delenv("CORRKIT_NO_CACHE")
    monkeypatch.setenv("CORRKIT_CACHE_DIR", str(tmp_path))
    assert "unit-area" in CACHE_VERSION
    V, F = _jittered_torus(24, 12, 0)
    s = Shape(V * 5.0, F)
    W, A = s.laplacian
    store_cached(s.content_key, *laplacian_eigenbasis(W, A, 12))
    evals, evecs = s.eigenbasis(12)
    np.testing.assert_allclose(evecs.T @ (s.mass[:, None] * evecs), np.eye(12), atol=1e-10)
    assert evals[-1] > 10.0  # unit-area eigenvalues (the raw ones are 25x smaller here)
