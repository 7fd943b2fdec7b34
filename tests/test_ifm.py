"""IFM and MWP refiners: exact isometry, schedules, the Eq. (6) energy, determinism, the smooth steps."""

from __future__ import annotations

import numpy as np
import pytest

from corrkit.ifm import ifm_refiner, ifm_schedule, mwp_refiner, topological_schedule
from corrkit.maps import InitialMap, p2p_to_fmap
from corrkit.wavelet_loop import PointwiseSolver, embeddings
from corrkit.wavelets import meyer_frame, wavelet_energy


@pytest.fixture(scope="module")
def isometric_pair():
    """A bumpy ellipsoid (non-repeated spectrum) and a randomly permuted copy: p2p = perm exactly."""
    import os

    import pymeshlab

    from corrkit.shape import Shape

    old = os.environ.get("CORRKIT_NO_CACHE")
    os.environ["CORRKIT_NO_CACHE"] = "1"
    try:
        ms = pymeshlab.MeshSet()
        ms.create_sphere(subdiv=3)
        V = ms.current_mesh().vertex_matrix() * np.array([1.0, 1.3, 1.7])
        V = V + 0.05 * np.sin(3 * V[:, [1, 2, 0]])
        F = ms.current_mesh().face_matrix()
        perm = np.random.default_rng(0).permutation(len(V))
        M = Shape(V, F, "ellipsoid")
        N = Shape(V[perm], np.argsort(perm)[F], "ellipsoid-permuted")
        M.eigenbasis(60)
        N.eigenbasis(60)
    finally:
        if old is None:
            os.environ.pop("CORRKIT_NO_CACHE", None)
        else:
            os.environ["CORRKIT_NO_CACHE"] = old
    ev_M, phi_M = M.eigenbasis(60)
    ev_N, phi_N = N.eigenbasis(60)
    C_true = p2p_to_fmap(perm, phi_M, phi_N, N.mass)
    return M, N, perm, C_true


def _noisy_init(C_true: np.ndarray, k0: int, noise: float, seed: int = 0) -> InitialMap:
    rng = np.random.default_rng(seed)
    return InitialMap(C=C_true[:k0, :k0] + noise * rng.normal(size=(k0, k0)))


def _run(gen):
    states = list(gen)
    return states, states[-1]


@pytest.mark.parametrize("direction", ["adjoint", "pushforward"])
@pytest.mark.parametrize("pointwise", ["sinkhorn", "nn"])
def test_ifm_recovers_exact_isometry(isometric_pair, direction, pointwise):
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.1)
    states, last = _run(ifm_refiner(M, N, init, k_step=10, k_max=40, direction=direction, pointwise=pointwise))
    assert np.array_equal(last.p2p, perm)
    assert np.allclose(last.C, C_true[:40, :40], atol=1e-6)  # filtered map = coarse map (Appendix C)
    assert last.energy < 1e-12 * max(1.0, states[0].energy)


def test_ifm_protocol_steps_sizes_and_energy(isometric_pair):
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.2)
    states, last = _run(ifm_refiner(M, N, init, k_step=7, k_max=40, smooth_steps=0))
    assert [s.step for s in states] == list(range(len(states)))
    assert [s.k for s in states] == [10, 10, 17, 24, 31, 38, 40]  # step 0 = init, then Algorithm 1
    assert [s.final for s in states] == [False] * (len(states) - 1) + [True]
    assert all(s.C.shape == (s.k, s.k) and np.isfinite(s.energy) and s.has_dense for s in states)
    assert states[1].energy <= states[0].energy + 1e-12  # the C-step never increases Eq. (6) here


@pytest.mark.parametrize("samples", [None, 300])
def test_the_energy_is_computed_when_first_read_and_is_the_same_then(isometric_pair, samples):
    # Each state's Eq. (6) is computed on first read (a re-match after an edit never reads it):
    # read at once while stepping, or only after the whole run (the later states' C and map made
    # meanwhile), it is the same number, for Algorithm 1's steps and the smooth steps.
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.2)
    params = dict(k_step=10, k_max=30, smooth_steps=2, samples=samples)
    eager = []
    for state in ifm_refiner(M, N, init, **params):
        eager.append(state.energy)
    late = list(ifm_refiner(M, N, init, **params))
    assert all(s.__dict__.get("_energy") is not None for s in late)  # nothing computed yet
    assert [s.energy for s in late] == eager
    assert all(np.isfinite(e) for e in eager) and len(eager) == len(late) > 4


def test_default_adds_smooth_steps_at_k_max_and_keeps_an_isometry_exact(isometric_pair):
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.2)
    states, last = _run(ifm_refiner(M, N, init, k_step=10, k_max=40))
    assert [s.k for s in states] == [10, 10, 20, 30, 40, 40, 40]  # Algorithm 1, then 2 smooth steps
    assert [s.info.get("smooth_step") for s in states[-3:]] == [None, 1, 2]
    assert all(s.info["total_steps"] == 6 for s in states)
    assert last.final and np.array_equal(last.p2p, perm)


def test_accelerated_variant_recovers_isometry_and_is_deterministic(isometric_pair):
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.1)
    for smooth_steps in (0, 2):  # the paper's variant, and the default with smooth steps on all vertices
        _, a = _run(ifm_refiner(M, N, init, k_step=10, k_max=40, samples=150, seed=3, smooth_steps=smooth_steps))
        _, b = _run(ifm_refiner(M, N, init, k_step=10, k_max=40, samples=150, seed=3, smooth_steps=smooth_steps))
        assert not a.has_dense or a.final
        assert np.array_equal(a.p2p, b.p2p) and np.array_equal(a.C, b.C)
        assert np.array_equal(a.p2p, perm)
        if not smooth_steps:
            assert len(a.info["p2p_samples"]) == 150


def test_full_runs_are_deterministic(isometric_pair):
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 8, 0.4, seed=5)
    maps = [np.stack([s.p2p for s in ifm_refiner(M, N, init, k_step=8, k_max=32)]) for _ in range(2)]
    assert np.array_equal(maps[0], maps[1])


def test_mwp_fixed_k_recovers_isometry_and_stops_when_fixed(isometric_pair):
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 30, 0.05)
    states, last = _run(mwp_refiner(M, N, init, iterations=20))
    assert np.array_equal(last.p2p, perm)
    assert {s.k for s in states} == {30}
    assert len(states) < 21 and last.final


def test_topological_variant_on_isometry_uses_equal_sizes(isometric_pair):
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.1)
    states, last = _run(ifm_refiner(M, N, init, k_step=10, k_max=40, topological_noise=True, k_limit_M=60))
    assert all(s.info["k_N"] == s.info["k_M"] for s in states)  # equal spectra -> equal sizes
    assert np.array_equal(last.p2p, perm)


def test_ifm_schedule():
    assert ifm_schedule(30, 5, 100) == [(k, k) for k in range(30, 101, 5)]
    assert ifm_schedule(30, 7, 100)[-2:] == [(93, 93), (100, 100)]
    assert ifm_schedule(100, 5, 100) == [(100, 100)]
    with pytest.raises(ValueError):
        ifm_schedule(10, 0, 20)


def test_topological_schedule_follows_eigenvalue_ranges():
    ev_N = np.arange(120, dtype=float)  # lambda^N_i = i - 1
    ev_M = 0.5 * np.arange(240, dtype=float)  # source spectrum twice as dense
    sched = topological_schedule(ev_M, ev_N, 20, 100, 1)
    kN, kM = np.array(sched).T
    # k^M_ini = #{lambda^M <= lambda^N_20 = 19} = 39, k^M_max = #{lambda^M <= 99} = 199.
    assert kM[0] == 39 and kM[-1] == 199 and np.all(np.diff(kM) == 1)
    assert len(sched) == 199 - 39 + 1  # n_iter = k^M_max - k^M_ini + 1
    assert kN[0] == 20 and kN[-1] == 100 and np.all(np.diff(kN) >= 0)
    assert np.allclose(kN, np.rint(np.linspace(20, 100, len(sched))))
    # With a coarser step and a sparser source spectrum.
    sched = topological_schedule(2.0 * np.arange(80, dtype=float), ev_N, 20, 100, 5)
    kN, kM = np.array(sched).T
    assert kM[0] == 10 and kM[-1] == 50 and kN[0] == 20 and kN[-1] == 100
    # Identical spectra give identical sizes.
    assert all(a == b for a, b in topological_schedule(ev_N, ev_N, 10, 60, 5))


def test_wavelet_energy_matches_literal_eq6():
    rng = np.random.default_rng(0)
    m, n, kM, kN = 40, 35, 6, 5
    pinv_M, pinv_N = rng.normal(size=(kM, m)), rng.normal(size=(kN, n))
    p2p = rng.integers(0, m, n)
    C = rng.normal(size=(kN, kM))
    fM = meyer_frame(np.sort(rng.uniform(0, 10, kM)), 4)
    fN = meyer_frame(np.sort(rng.uniform(0, 12, kN)), 4)
    Pi = np.zeros((n, m))
    Pi[np.arange(n), p2p] = 1.0
    literal = sum(
        np.linalg.norm(C @ np.diag(fM[l]) @ pinv_M - np.diag(fN[l]) @ pinv_N @ Pi) ** 2 for l in range(4)
    )
    assert wavelet_energy(C, p2p, pinv_M, pinv_N, fM, fN) == pytest.approx(literal, rel=1e-10)


def test_pointwise_directions_agree_for_orthogonal_maps():
    rng = np.random.default_rng(1)
    phi_M = rng.normal(size=(300, 8))
    Q, _ = np.linalg.qr(rng.normal(size=(8, 8)))
    perm = rng.permutation(300)
    phi_N = phi_M[perm] @ Q.T  # rows of Phi_N Q equal rows of Phi_M: C = Q maps exactly
    for direction in ("adjoint", "pushforward"):
        for method in ("nn", "sinkhorn"):
            got = PointwiseSolver(method, direction).match(*embeddings(Q, phi_M, phi_N, direction))
            assert np.array_equal(got, perm)


def test_plugin_parameters_reach_the_refiner(isometric_pair):
    """Values set through the registry change what the refiner does (sizes, step count, sampling)."""
    from corrkit.pipeline import refine

    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.1)
    states = list(refine(M, N, init, "ifm", {"k_max": "30", "k_step": "10", "smooth_steps": "1",
                                             "samples": "150", "direction": "pushforward"}))
    assert [s.k for s in states] == [10, 10, 20, 30, 30] and states[-1].info["smooth_step"] == 1
    assert len(states[1].info["p2p_samples"]) == 150 and np.array_equal(states[-1].p2p, perm)
    states = list(refine(M, N, _noisy_init(C_true, 30, 0.05), "mwp", {"k": "20", "iterations": "3"}))
    assert {s.k for s in states} == {20} and len(states) <= 4 and states[-1].info["method"] == "mwp"


@pytest.mark.parametrize("params", [{"filter": "fmap"}, {"filter": "off"}, {"smooth_steps": 0}])
def test_filter_placements_keep_exact_isometry(isometric_pair, params):
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.1)
    states, last = _run(ifm_refiner(M, N, init, k_step=10, k_max=40, **params))
    assert np.array_equal(last.p2p, perm), params
    assert last.final and not any(s.final for s in states[:-1])


def test_smoothed_image_keeps_constant_maps_and_shrinks_noise(isometric_pair):
    """The smooth steps' image of a map: one implicit heat step of the pulled-back source coordinates."""
    from corrkit.smooth_steps import heat_smoother

    M, N, perm, _ = isometric_pair
    smooth = heat_smoother(N, 2.0)
    const = smooth(M.vertices[np.full(N.n_vertices, 7)])
    assert np.allclose(const, M.vertices[7], atol=1e-10)  # W 1 = 0: constants are fixed points
    noisy = perm.copy()
    rng = np.random.default_rng(0)
    swap = rng.choice(len(perm), 60, replace=False)
    noisy[swap] = rng.integers(0, M.n_vertices, 60)
    X = M.vertices[noisy]
    Y = smooth(X)
    W, A = N.laplacian
    t = 2.0 * N.mean_edge_length**2
    assert np.allclose((A + t * W) @ Y, A @ X, atol=1e-10)  # the implicit heat step
    dirichlet = lambda Z: float(np.einsum("ij,ij->", Z, W @ Z))  # noqa: E731
    assert dirichlet(Y) < 0.5 * dirichlet(X)


def test_local_candidate_smooth_steps_match_the_global_search(isometric_pair):
    """smooth_candidates only restricts where each match is searched; near the answer it changes nothing."""
    M, N, perm, C_true = isometric_pair
    init = _noisy_init(C_true, 10, 0.1)
    maps = []
    for candidates in (0, 32):
        _, last = _run(ifm_refiner(M, N, init, k_step=10, k_max=40, smooth_steps=2, smooth_candidates=candidates))
        maps.append(last.p2p)
    assert np.array_equal(maps[0], maps[1]) and np.array_equal(maps[0], perm)


def test_heat_smoother_keeps_boundaries_and_linear_functions_on_open_surfaces():
    """On a flat sheet, cotan W annihilates linear functions inside; with the boundary held fixed the
    smoothing must return them unchanged (a free boundary would pull the sheet inwards)."""
    from meshes import grid

    from corrkit.shape import Shape
    from corrkit.smooth_steps import heat_smoother

    V, F = grid(12, 9, width=2.0, height=1.0, jitter=0.25)
    sheet = Shape(V, F)
    smooth = heat_smoother(sheet, 5.0)
    np.testing.assert_allclose(smooth(V), V, atol=1e-10)
    rng = np.random.default_rng(0)
    noisy = V + 0.01 * rng.normal(size=V.shape)
    out = smooth(noisy)
    from corrkit.geometry import boundary_vertices

    b = boundary_vertices(F, len(V))
    np.testing.assert_array_equal(out[b], noisy[b])
    inner = np.setdiff1d(np.arange(len(V)), b)
    assert np.abs(out[inner] - V[inner]).mean() < 0.7 * np.abs(noisy[inner] - V[inner]).mean()


def test_heat_smoother_on_a_mesh_that_is_all_boundary_is_the_identity():
    from meshes import grid

    from corrkit.shape import Shape
    from corrkit.smooth_steps import heat_smoother

    V, F = grid(40, 2, width=10.0, height=0.2)  # one triangle wide: every vertex is on the boundary
    f = np.random.default_rng(1).normal(size=(len(V), 3))
    np.testing.assert_array_equal(heat_smoother(Shape(V, F), 2.0)(f), f)


def test_meshes_smaller_than_k_max_clip_the_schedule():
    """An 80-vertex mesh has only 80 eigenfunctions: the schedules stop there even with k_max = 100."""
    from meshes import grid

    from corrkit.maps import InitialMap
    from corrkit.shape import Shape

    V, F = grid(10, 8, jitter=0.2)
    s = Shape(V, F)
    init = InitialMap(np.eye(30))
    for params in ({}, {"samples": 500}, {"topological_noise": True}):
        states, last = _run(ifm_refiner(s, s, init, k_max=100, **params))
        assert last.k == 80 and last.final and len(last.p2p) == 80, params
    *_, last = mwp_refiner(s, s, init, k=100, iterations=2)
    assert last.k == 80
