"""The initial functional map solver and operators, against brute force and exact isometries."""

import numpy as np
from meshes import bumpy_torus, grid, permuted_copy

from corrkit.fmap import _commutator_normal, fit_functional_map, gradient_operator, orientation_operators
from corrkit.initial import descriptor_fmap
from corrkit.maps import fmap_to_p2p, p2p_to_fmap
from corrkit.shape import Shape


def test_solver_matches_brute_force_least_squares():
    rng = np.random.default_rng(0)
    k, p = 5, 7
    ev_M, ev_N = np.sort(rng.uniform(0, 10, k)), np.sort(rng.uniform(0, 10, k))
    B_M, B_N = rng.normal(size=(k, p)), rng.normal(size=(k, p))
    X, Y = rng.normal(size=(3, k, k)), rng.normal(size=(3, k, k))
    O_M, O_N = rng.normal(size=(2, k, k)), rng.normal(size=(2, k, k))
    w = dict(w_desc=0.7, w_lap=0.3, w_comm=1.3, w_orient=0.4)
    C = fit_functional_map(ev_M, ev_N, B_M, B_N, X, Y, O_M, O_N, **w)

    # independent construction: stack every residual as rows of one explicit linear system
    rows, rhs = [], []
    I = np.eye(k)
    scale = ev_N.max()
    for j in range(p):  # (C B_M - B_N)[:, j]
        rows.append(np.sqrt(w["w_desc"]) * np.kron(B_M[:, j][None, :], I))
        rhs.append(np.sqrt(w["w_desc"]) * B_N[:, j])
    lap = np.kron(np.diag(ev_M / scale), I) - np.kron(I, np.diag(ev_N / scale))
    rows.append(np.sqrt(w["w_lap"]) * lap)
    rhs.append(np.zeros(k * k))
    for Xs, Ys, wt in ((X, Y, w["w_comm"]), (O_M, O_N, w["w_orient"])):
        for a, b in zip(Xs, Ys, strict=True):
            rows.append(np.sqrt(wt) * (np.kron(a.T, I) - np.kron(I, b)))
            rhs.append(np.zeros(k * k))
    sol = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    np.testing.assert_allclose(C, sol.reshape(k, k, order="F"), atol=1e-8)


def test_commutator_normal_is_gram_of_the_kronecker_operator():
    rng = np.random.default_rng(1)
    X, Y = rng.normal(size=(2, 4, 4)), rng.normal(size=(2, 4, 4))
    I = np.eye(4)
    explicit = sum((np.kron(x.T, I) - np.kron(I, y)).T @ (np.kron(x.T, I) - np.kron(I, y))
                   for x, y in zip(X, Y, strict=True))
    np.testing.assert_allclose(_commutator_normal(X, Y), explicit, atol=1e-10)


def test_gradient_of_linear_function_is_exact():
    V, F = grid(6, 5, jitter=0.3)
    V[:, 2] = 0.2 * V[:, 0]  # a tilted plane
    a = np.array([0.5, -1.0, 0.1])
    g = (gradient_operator(V, F) @ (V @ a)).reshape(-1, 3)
    n = np.array([-0.2, 0.0, 1.0]) / np.linalg.norm([-0.2, 0.0, 1.0])
    tangential = a - (a @ n) * n
    np.testing.assert_allclose(g, np.broadcast_to(tangential, g.shape), atol=1e-10)


def test_orientation_operator_flips_sign_with_face_orientation():
    V, F = bumpy_torus(24, 12)
    s = Shape(V, F)
    _, phi = s.eigenbasis(10, use_cache=False)
    f = V[:, :1] ** 2
    O = orientation_operators(V, F, phi, f)
    O_flipped = orientation_operators(V, F[:, ::-1], phi, f)
    np.testing.assert_allclose(O_flipped, -O, atol=1e-10)


def test_orientation_operator_closed_form_on_a_flat_rectangle():
    """f = x, basis (1, x, y) on [0,1] x [0,2], normal +z: (n x grad x) . grad h = dh/dy.

    So column h = y of the operator is the integral of each basis function (area 2, int x = 1,
    int y = 2) and the columns h = 1 and h = x vanish; the face average of a linear function is
    exact, so these hold to rounding, also on a jittered mesh and with many descriptors at once.
    """
    V, F = grid(9, 13, width=1.0, height=2.0, jitter=0.3)
    if np.cross(V[F[0, 1]] - V[F[0, 0]], V[F[0, 2]] - V[F[0, 0]])[2] < 0:
        F = F[:, ::-1]  # normals +z
    basis = np.stack([np.ones(len(V)), V[:, 0], V[:, 1]], axis=1)
    descriptors = np.stack([V[:, 0], 2.0 * V[:, 0], V[:, 1]], axis=1)
    O = orientation_operators(V, F, basis, descriptors)
    assert O.shape == (3, 3, 3)
    np.testing.assert_allclose(O[0, :, 2], [2.0, 1.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(O[0, :, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(O[1], 2.0 * O[0], atol=1e-12)  # linear in the descriptor
    # f = y: n x grad y = -x_hat, so column h = x holds minus the integrals
    np.testing.assert_allclose(O[2, :, 1], [-2.0, -1.0, -2.0], atol=1e-12)
    np.testing.assert_allclose(O[2][:, [0, 2]], 0.0, atol=1e-12)


def test_orientation_operators_match_a_per_descriptor_reference():
    """The blocked contraction equals the direct per-descriptor formula on a curved shape."""
    V, F = bumpy_torus(30, 14)
    s = Shape(V, F)
    _, phi = s.eigenbasis(12, use_cache=False)
    rng = np.random.default_rng(1)
    desc = np.column_stack([V[:, 0] ** 2, np.sin(V[:, 1]), rng.normal(size=len(V))])
    G = gradient_operator(V, F)
    normal = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    unit = normal / (2 * area)[:, None]
    grad_phi = (G @ phi).reshape(len(F), 3, -1)
    expected = np.empty((3, 12, 12))
    for p in range(3):
        rot = np.cross(unit, (G @ desc[:, p]).reshape(-1, 3))
        dots = np.einsum("tc,tcb->tb", rot, grad_phi)
        expected[p] = (phi[F].mean(axis=1) * area[:, None]).T @ dots
    np.testing.assert_allclose(orientation_operators(V, F, phi, desc), expected, rtol=1e-10, atol=1e-12)


def test_initial_map_of_a_permuted_copy_is_exact():
    V, F = bumpy_torus(36, 16)
    V2, F2, perm = permuted_copy(V, F, seed=4)
    M, N = Shape(V, F), Shape(V2, F2)
    init = descriptor_fmap(M, N, None, k=12)
    # target vertex j is source vertex perm[j]
    assert np.mean(init.p2p == perm) > 0.97
    _, pM = M.eigenbasis(12)
    _, pN = N.eigenbasis(12)
    C_true = p2p_to_fmap(perm, pM, pN, N.mass)
    assert np.linalg.norm(init.C - C_true) < 0.2 * np.linalg.norm(C_true)


def test_fmap_round_trip_of_identity():
    V, F = bumpy_torus(24, 12)
    s = Shape(V, F)
    _, phi = s.eigenbasis(15, use_cache=False)
    C = p2p_to_fmap(np.arange(len(V)), phi, phi, s.mass)
    np.testing.assert_allclose(C, np.eye(15), atol=1e-10)
    for direction in ("adjoint", "pushforward"):
        assert np.mean(fmap_to_p2p(C, phi, phi, direction) == np.arange(len(V))) > 0.95


def test_initial_map_pointwise_map_is_lazy(monkeypatch):
    """Refiners start from C; the initial p2p (a full n x m search) is only paid for when read."""
    import corrkit.initial as initial

    V, F = bumpy_torus(30, 14)
    V2, F2, perm = permuted_copy(V, F, seed=2)
    M, N = Shape(V, F), Shape(V2, F2)
    calls = []
    original = initial.fmap_to_p2p

    def counting(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(initial, "fmap_to_p2p", counting)
    init = descriptor_fmap(M, N, None, k=12)
    assert not calls and "lazy" in repr(init)
    first = init.p2p
    assert np.array_equal(init.p2p, first) and len(calls) == 1  # computed once, on first read
    assert np.mean(first == perm) > 0.9
