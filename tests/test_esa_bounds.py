import numpy as np
import pytest

from overactuated.errors import RankError, SpectrumError
from overactuated.esa import assign, gain_lower_bound
from overactuated.esa.targets import real_block_form


def random_case(seed, complex_pairs=0):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    m = n + int(rng.integers(0, 4))
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    k = min(complex_pairs, n // 2)
    poles = list(-np.arange(1, n - 2 * k + 1.0))
    for _ in range(k):
        s, w = -rng.uniform(1, 5), rng.uniform(0.5, 4)
        poles += [s + 1j * w, s - 1j * w]
    return A, B, np.array(poles)


def test_real_poles_bound_is_valid_and_nearly_tight():
    gaps = []
    for seed in range(16):
        A, B, poles = random_case(seed)
        lb = gain_lower_bound(A, B, poles)
        res = assign(A, B, poles)
        assert lb.status == "optimal" and lb.relaxation == "schur-horn"
        assert lb.value <= res.gain_norm * (1 + 1e-6)
        gaps.append(res.gain_norm / lb.value - 1)
        # the relaxed closed loop is feasible: spectrum majorised by the poles
        ev = np.sort(np.linalg.eigvalsh(lb.S))[::-1]
        p = np.sort(poles.real)[::-1]
        assert np.all(np.cumsum(ev) <= np.cumsum(p) + 1e-6)
        assert abs(ev.sum() - p.sum()) < 1e-6
    gaps = np.array(gaps)
    # measured: 12 of 16 within 1e-5, all within 0.3%; a gap is a relaxation gap
    # (the relaxed S is off the orbit), not a miss of the optimiser
    assert np.median(gaps) < 2e-3
    assert gaps.max() < 5e-3


def test_real_bound_analytic_values():
    # A = diag(poles) + skew N0, B = I: min-gain is ||N0||_F (Q = I) and so is the bound.
    rng = np.random.default_rng(0)
    n = 4
    poles = np.array([-1.0, -2.0, -3.0, -4.0])
    X = rng.standard_normal((n, n))
    N0 = X - X.T
    A = np.diag(poles) + N0
    lb = gain_lower_bound(A, np.eye(n), poles)
    assert abs(lb.value - np.linalg.norm(N0)) < 1e-6 * np.linalg.norm(N0)
    assert abs(assign(A, np.eye(n), poles).gain_norm - np.linalg.norm(N0)) < 1e-9
    # A = s I: the hull's centre mean(poles) I is feasible, bound sqrt(n)|s - mean|,
    # while every orthonormal target costs sqrt(sum (s - p)^2): a large relaxation gap
    s = 2.0
    lb = gain_lower_bound(s * np.eye(n), np.eye(n), poles)
    assert abs(lb.value - np.sqrt(n) * abs(s - poles.mean())) < 1e-6
    res = assign(s * np.eye(n), np.eye(n), poles)
    assert abs(res.gain_norm - np.sqrt(np.sum((s - poles) ** 2))) < 1e-9


def test_weighted_bound():
    A, B, poles = random_case(3)
    m = B.shape[1]
    W = np.diag(np.linspace(0.5, 3.0, m))
    lb = gain_lower_bound(A, B, poles, weight=W)
    res = assign(A, B, poles, weight=W)
    assert lb.value <= res.weighted_gain_norm * (1 + 1e-6)
    assert lb.value >= 0.99 * res.weighted_gain_norm


def test_complex_bound_is_valid():
    for seed in range(5):
        A, B, poles = random_case(seed, complex_pairs=1 + seed % 3)
        lb = gain_lower_bound(A, B, poles)
        res = assign(A, B, poles)
        assert lb.relaxation == "hermitian-pencil"
        assert lb.value <= res.gain_norm * (1 + 1e-6)
        np.testing.assert_allclose(lb.N, -lb.N.T, atol=1e-9)
        # the skew part's spectrum is majorised by +-omega
        om = np.sort(np.abs(poles.imag))[::-1][::2]
        sv = np.linalg.svd(lb.N, compute_uv=False)[::2]
        assert np.all(np.cumsum(sv) <= np.cumsum(np.pad(om, (0, sv.size - om.size))) + 1e-6)


def test_complex_bound_is_zero_for_a_reachable_normal_plant():
    # A = Q T Q^T is itself an orthonormal target: min-gain 0 and bound 0
    rng = np.random.default_rng(1)
    poles = np.array([-1 + 2j, -1 - 2j, -3.0, -2 + 0.5j, -2 - 0.5j])
    T, _ = real_block_form(poles)
    Q = np.linalg.qr(rng.standard_normal((5, 5)))[0]
    A = Q @ T @ Q.T
    B = rng.standard_normal((5, 6))
    lb = gain_lower_bound(A, B, poles)
    assert lb.value < 1e-6
    assert assign(A, B, poles).gain_norm < 1e-8


def test_bound_errors():
    with pytest.raises(RankError):
        gain_lower_bound(np.eye(3), np.ones((3, 1)), [-1.0, -2.0, -3.0])
    with pytest.raises(SpectrumError, match="poles"):
        gain_lower_bound(np.eye(2), np.eye(2), [-1.0])
