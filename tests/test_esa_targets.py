import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from overactuated.esa.orthogonal import minimize_orthogonal
from overactuated.esa.targets import (
    gain_hessian,
    gain_metric,
    gain_objective,
    min_gain_target,
    nearest_open_loop,
    range_of_b,
    real_block_form,
)


def random_poles(rng, n, npairs):
    poles = list(-rng.uniform(0.5, 5.0, n - 2 * npairs))
    for _ in range(npairs):
        s, w = -rng.uniform(0.5, 5.0), rng.uniform(0.1, 5.0)
        poles += [s + 1j * w, s - 1j * w]
    return np.array(poles, dtype=complex)[rng.permutation(n)]


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 8), st.integers(0, 2**31 - 1))
def test_real_block_form_eigenvectors_are_unitary(n, seed):
    rng = np.random.default_rng(seed)
    poles = random_poles(rng, n, int(rng.integers(0, n // 2 + 1)))
    T, V = real_block_form(poles)
    assert np.isrealobj(T)
    np.testing.assert_allclose(T @ V, V * poles, atol=1e-14 * max(1, np.abs(poles).max()))
    np.testing.assert_allclose(V.conj().T @ V, np.eye(n), atol=1e-15)
    np.testing.assert_allclose(T @ T.T, T.T @ T, atol=1e-13)  # normal


def test_range_of_b_spans_b():
    rng = np.random.default_rng(0)
    B = rng.standard_normal((4, 6))
    U = range_of_b(B)
    np.testing.assert_allclose(U.T @ U, np.eye(4), atol=1e-14)
    np.testing.assert_allclose(U @ (U.T @ B), B, atol=1e-13)
    s = np.linalg.svd(B, compute_uv=False)
    np.testing.assert_allclose(np.abs(np.diag(U.T @ B @ B.T @ U)), s ** 2, rtol=1e-12)


def test_nearest_open_loop_symmetric_and_real_cases():
    rng = np.random.default_rng(1)
    Q = np.linalg.qr(rng.standard_normal((5, 5)))[0]
    lam = np.array([3.0, -1.0, 0.5, -2.0, 1.0])
    A = Q @ np.diag(lam) @ Q.T
    P = nearest_open_loop(A)
    order = np.argsort(lam)
    # orthogonal eigenvectors are their own polar factor, up to sign, sorted by eigenvalue
    np.testing.assert_allclose(np.abs(P.T @ Q[:, order]), np.eye(5), atol=1e-10)
    # non-normal with real eigenvalues: polar factor of the unit-column eigenvector matrix
    A = rng.standard_normal((4, 4))
    A = A @ A.T + np.triu(rng.standard_normal((4, 4)), 1)
    lam, E = np.linalg.eig(A)
    if np.all(lam.imag == 0):
        E = E[:, np.argsort(lam.real)].real
        E /= np.linalg.norm(E, axis=0)
        U, _, Vt = np.linalg.svd(E)
        P = nearest_open_loop(A)
        # same up to the (arbitrary) sign of each eigenvector
        signs = np.sign(np.diag(P.T @ (U @ Vt)))
        E = E * signs
        U, _, Vt = np.linalg.svd(E)
        np.testing.assert_allclose(P, U @ Vt, atol=1e-10)


def test_nearest_open_loop_complex_pairs_real_basis():
    # rotation-dilation blocks: the real basis [Re v, Im v] is orthogonal already
    rng = np.random.default_rng(2)
    Q = np.linalg.qr(rng.standard_normal((5, 5)))[0]
    T, _ = real_block_form(np.array([-1 + 2j, -1 - 2j, -3.0, -0.5 + 1j, -0.5 - 1j]))
    A = Q @ T @ Q.T
    P = nearest_open_loop(A)
    np.testing.assert_allclose(P.T @ P, np.eye(5), atol=1e-13)
    # each invariant plane of A is spanned by two columns of P
    # sorted by real part: -3 (col 0), -1 +- 2i (cols 1, 2), -0.5 +- i (cols 3, 4)
    for pcols, qcols in (([0], [2]), ([1, 2], [0, 1]), ([3, 4], [3, 4])):
        proj = Q[:, qcols] @ Q[:, qcols].T
        np.testing.assert_allclose(proj @ P[:, pcols], P[:, pcols], atol=1e-10)


def test_gradient_and_hessian_match_finite_differences():
    rng = np.random.default_rng(3)
    n, m = 6, 9
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    poles = random_poles(rng, n, 2)
    T, _ = real_block_form(poles)
    Mm = gain_metric(B, None)
    fun, hess = gain_objective(A, Mm, T), gain_hessian(A, Mm, T)
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    V = rng.standard_normal((n, n))
    h = 1e-6
    fd = (fun(Q + h * V)[0] - fun(Q - h * V)[0]) / (2 * h)
    assert abs(fd - np.vdot(fun(Q)[1], V)) <= 1e-7 * abs(fd)
    fdg = (fun(Q + h * V)[1] - fun(Q - h * V)[1]) / (2 * h)
    np.testing.assert_allclose(hess(Q, V), fdg, atol=1e-6 * np.abs(fdg).max())
    # the objective is ||B^+ (A - Q T Q^T)||_F^2
    K = np.linalg.pinv(B) @ (A - Q @ T @ Q.T)
    assert abs(fun(Q)[0] - np.sum(K * K)) <= 1e-10 * np.sum(K * K)


@settings(max_examples=15, deadline=None)
@given(st.integers(2, 7), st.integers(0, 2**31 - 1))
def test_min_gain_reaches_hoffman_wielandt_optimum(n, seed):
    # B B^T = c I: ||B^+ (A - Q L Q^T)||^2 = (||skew A||^2 + ||sym A - Q L Q^T||^2) / c,
    # minimised by the sorted eigenvectors of sym A (Hoffman-Wielandt).
    rng = np.random.default_rng(seed)
    m = n + int(rng.integers(0, 3))
    c = rng.uniform(0.5, 4.0)
    B = np.sqrt(c) * np.linalg.qr(rng.standard_normal((m, n)))[0].T
    A = rng.standard_normal((n, n))
    poles = -rng.uniform(0.5, 5.0, n)
    sym, skew = 0.5 * (A + A.T), 0.5 * (A - A.T)
    mu = np.linalg.eigvalsh(sym)
    opt = np.sqrt((np.sum(skew ** 2) + np.sum((mu - np.sort(poles)) ** 2)) / c)
    res = min_gain_target(A, B, poles.astype(complex))
    assert abs(res.value - opt) <= 1e-9 * opt
    assert res.value <= min(res.start_values.values()) * (1 + 1e-12)


def test_min_gain_matches_brute_force_multistart():
    # global optimality on small cases: many random starts find nothing better
    from scipy.stats import ortho_group

    for seed, poles in ((0, [-1.0, -2.0, -3.0, -4.0]), (1, [-1 + 2j, -1 - 2j, -3.0, -2.0])):
        rng = np.random.default_rng(seed)
        A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 6))
        poles = np.array(poles, dtype=complex)
        res = min_gain_target(A, B, poles)
        T, _ = real_block_form(poles)
        fun = gain_objective(A, gain_metric(B, None), T)
        starts = [ortho_group.rvs(4, random_state=k) for k in range(30)]
        brute = minimize_orthogonal(fun, starts, hess=gain_hessian(A, gain_metric(B, None), T))
        assert res.value <= np.sqrt(brute.value) * (1 + 1e-9)


@pytest.mark.parametrize("precond", [True, False])
def test_trust_region_agrees_with_lbfgs(precond):
    from overactuated.esa.targets import gain_preconditioner

    rng = np.random.default_rng(9)
    n = 5
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, 7))
    T, _ = real_block_form(np.array([-1.0, -2.0, -5.0, -0.5 + 1j, -0.5 - 1j]))
    Mm = gain_metric(B, None)
    fun = gain_objective(A, Mm, T)
    start = [range_of_b(B)]
    lb = minimize_orthogonal(fun, start)
    tr = minimize_orthogonal(fun, start, hess=gain_hessian(A, Mm, T),
                             precond=gain_preconditioner(Mm, T) if precond else None)
    assert abs(tr.value - lb.value) <= 1e-8 * lb.value
    np.testing.assert_allclose(tr.Q.T @ tr.Q, np.eye(n), atol=1e-12)


def test_studies_quick(tmp_path):
    from overactuated.studies.registry import run_studies

    res = run_studies(["esa-2d", "esa-targets"], tmp_path, quick=True, echo=lambda *a, **k: None)
    d2 = res["esa-2d"].numbers
    assert d2["max_eigenvalue_error"] < 1e-12 and d2["max_abs_kappa_minus_1"] < 1e-12
    assert d2["min_gain_norm"] <= d2["best_gain_in_range"] + 1e-12
    tg = res["esa-targets"].numbers
    for row in tg["rows"]:
        assert row["min-gain"] <= min(row["range-of-b"], row["open-loop"]) * (1 + 1e-12)
        assert abs(row["min-gain kappa"] - 1) < 1e-9
        if np.isfinite(row["bound"]):
            assert row["bound"] <= row["min-gain"] * (1 + 1e-6)
    assert (tmp_path / "esa-2d" / "esa_2d.png").exists()
    assert (tmp_path / "esa-targets" / "esa_targets.png").exists()


@pytest.mark.parametrize("poles, expected", [
    ([-1.0, -2.0, -3.0, -4.0], 0),                        # distinct real poles: no symmetry
    ([-1 + 2j, -1 - 2j, -3.0, -2.0], 1),                  # a rotation inside the pair's plane
    ([-1 + 2j, -1 - 2j, -3 + 1j, -3 - 1j, -2.0], 2),
    ([-2.0, -2.0, -2.0, -5.0], 3),                        # a repeated pole: so(3) in its eigenspace
    ([-1 + 2j, -1 - 2j, -1 + 2j, -1 - 2j], 4),            # a repeated pair: u(2)
])
def test_symmetries_of_the_gain_objective(poles, expected):
    from scipy.linalg import expm

    from overactuated.esa.orthogonal import _from_coords, _skew_basis
    from overactuated.esa.targets import RotatedGain

    rng = np.random.default_rng(0)
    n = len(poles)
    T, _ = real_block_form(np.array(poles, dtype=complex))
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, n + 2))
    model = RotatedGain(A, gain_metric(B, None), T)
    N = model.symmetry
    assert N.shape[0] == expected
    if expected:
        np.testing.assert_allclose(N @ N.T, np.eye(expected), atol=1e-12)
        iu = _skew_basis(n)[1]
        Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
        for z in N:
            X = _from_coords(z, iu, n)
            np.testing.assert_allclose(X @ T, T @ X, atol=1e-12)
            assert abs(np.linalg.norm(X) - 1.0) <= 1e-12
            # f(Q expm(t X)) = f(Q) along the symmetry
            assert abs(model.value(Q @ expm(0.7 * X)) - model.value(Q)) <= 1e-12 * model.value(Q)


def test_dense_steps_leave_the_symmetries_out():
    # Complex pairs make the objective invariant along rotations inside each pair's plane.
    # Away from the optimum the chart's curvature there is of the order of the gradient and
    # of either sign; without leaving those directions out, the dense trust-region step
    # spun along them at the radius and converged linearly (69 iterations over the three
    # starts of this seeded system, against 36 now, to the same optimum).
    rng = np.random.default_rng(1)
    n = 10
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    rng.uniform(1, 5, n)   # (a discarded draw: the system as first measured)
    poles = np.concatenate([-1 - 1j * np.arange(1, 3), -1 + 1j * np.arange(1, 3), -rng.uniform(1, 5, 6)])
    res = min_gain_target(A, B, poles)
    assert res.iterations <= 45
    assert res.gradient <= 1e-8
    # the same optimum as a multistart of the general trust-region path
    from scipy.stats import ortho_group

    T, _ = real_block_form(poles)
    Mm = gain_metric(B, None)
    starts = [ortho_group.rvs(n, random_state=k) for k in range(6)]
    brute = minimize_orthogonal(gain_objective(A, Mm, T), starts, hess=gain_hessian(A, Mm, T))
    assert res.value <= np.sqrt(brute.value) * (1 + 1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_commutant_generators_span_the_commutators_null_space(seed):
    # independent cross-check: the null space of X -> X T - T X on all skew matrices, by SVD
    from overactuated.esa.targets import commutant_generators

    rng = np.random.default_rng(seed)
    values = [-1.0, -2.0, -1 + 2j, -3 + 1j]
    poles = []
    for v in rng.choice(len(values), size=int(rng.integers(3, 6))):
        poles += [values[v]] if np.imag(values[v]) == 0 else [values[v], np.conj(values[v])]
    poles = np.array(poles, dtype=complex)[rng.permutation(len(poles))]   # pairs interleaved
    T, _ = real_block_form(poles)
    n = T.shape[0]
    G = commutant_generators(T)
    iu = np.triu_indices(n, 1)
    E = np.zeros((iu[0].size, n, n))
    E[np.arange(iu[0].size), iu[0], iu[1]] = 1.0
    E[np.arange(iu[0].size), iu[1], iu[0]] = -1.0
    C = (E @ T - T @ E).reshape(iu[0].size, -1)
    sv = np.linalg.svd(C, compute_uv=False)
    dim = iu[0].size - int(np.sum(sv > 1e-12 * sv[0]))
    assert G.shape[0] == dim
    if dim:
        np.testing.assert_allclose(G @ T, T @ G, atol=1e-12)
        np.testing.assert_allclose(np.einsum("aij,bij->ab", G, G), np.eye(dim), atol=1e-12)
