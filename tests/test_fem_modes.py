"""Accuracy of overactuated.fem modes against analytic solutions."""

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from overactuated.fem import (
    Beam,
    TorsionShaft,
    cantilever_frequencies,
    cantilever_modes,
    cantilever_roots,
    shaft_frequencies,
)
from overactuated.fem import modes as modes_mod

BETA_L = cantilever_roots(10)


def test_cantilever_roots_match_published():
    published = [1.875104068711961, 4.694091132974175, 7.854757438237613, 10.995540734875467]
    np.testing.assert_allclose(BETA_L[:4], published, rtol=1e-14)
    # every root solves cos x cosh x = -1: relative to cosh x (the size of the terms),
    # to the rounding of x itself (the residual moves by |x| eps per unit slope)
    resid = np.abs(np.cos(BETA_L) * np.cosh(BETA_L) + 1.0) / np.cosh(BETA_L)
    assert np.all(resid <= 4 * np.finfo(float).eps * BETA_L)
    # the n-th root is the one near (n - 1/2) pi: none skipped
    assert np.all(np.abs(BETA_L - (np.arange(1, 11) - 0.5) * np.pi) < 0.31)


def test_cantilever_modes_are_mass_normalised_and_tip_is_two():
    t, w = np.polynomial.legendre.leggauss(80)
    xs = 0.5 * (t + 1.0)
    P = cantilever_modes(xs, 8)
    assert np.allclose(P.T @ (0.5 * w[:, None] * P), np.eye(8), atol=1e-11)
    assert np.allclose(np.abs(cantilever_modes([1.0], 8)), 2.0, atol=1e-10)
    assert np.allclose(cantilever_modes([0.0], 8), 0.0, atol=1e-12)
    # scaled: length 3, mass 5 -> phi(x) = phi_unit(x / 3) / sqrt(5)
    np.testing.assert_allclose(cantilever_modes(3 * xs, 4, length=3.0, mass=5.0),
                               cantilever_modes(xs, 4) / np.sqrt(5.0), rtol=1e-13, atol=1e-13)


def test_closed_form_frequencies_equal_the_fe_limit():
    beam = Beam(2.5, 200, 7e10, 3e-6, 2700, 4e-3)
    ref = cantilever_frequencies(4, length=2.5, E=7e10, I=3e-6, rho=2700, area=4e-3)
    np.testing.assert_allclose(beam.modes(4).frequencies, ref, rtol=1e-8)
    shaft = TorsionShaft(1.3, 400, 8e10, 2e-8, 7800.0, 4e-8)
    ref = shaft_frequencies(3, length=1.3, G=8e10, J=2e-8, rho=7800.0, polar_inertia=4e-8)
    np.testing.assert_allclose(shaft.modes(3).frequencies, ref, rtol=5e-5)   # linear elements: h^2


def uniform_cantilever(ne, L=1.0, E=1.0, I=1.0, rho=1.0, A=1.0):
    beam = Beam(L, ne, E, I, rho, A)
    analytic = BETA_L**2 * np.sqrt(E * I / (rho * A * L**4))
    return beam, analytic


def test_cantilever_300_elements_first_10_within_1e7():
    beam, analytic = uniform_cantilever(300, L=2.5, E=7e10, I=3e-6, rho=2700, A=4e-3)
    m = beam.modes(10)
    rel = np.abs(m.frequencies / analytic - 1)
    assert rel.max() < 1e-7
    assert np.all(np.diff(m.frequencies) > 0)


def test_cantilever_1e4_elements_first_10_within_1e9():
    # The known trap: factoring the assembled K loses ~6e-3 on omega_1 here.
    beam, analytic = uniform_cantilever(10_000)
    m = beam.modes(10)
    rel = np.abs(m.frequencies / analytic - 1)
    assert rel.max() < 1e-9


def test_plain_shift_invert_on_assembled_K_is_worse_at_1e4():
    """The formulation matters: scipy's shift-invert on K itself loses digits."""
    from scipy.sparse.linalg import eigsh

    beam, analytic = uniform_cantilever(10_000)
    w2 = eigsh(beam.stiffness.tocsc(), k=1, M=beam.mass.tocsc(), sigma=0.0, which="LM")[0]
    plain = abs(np.sqrt(w2[0]) / analytic[0] - 1)
    ours = abs(beam.modes(1).frequencies[0] / analytic[0] - 1)
    assert ours < 1e-11
    assert plain > 1e3 * ours


def test_unit_cantilever_tip_value_is_two():
    beam, _ = uniform_cantilever(400)
    m = beam.modes(8)
    np.testing.assert_allclose(np.abs(m.at([1.0])[0]), 2.0, rtol=1e-6)


def test_mass_normalised_and_stiffness_orthogonal():
    beam = Beam(1.3, 60, np.linspace(1, 2, 60), 1.0, np.linspace(2, 1, 60), 1.0,
                bc=("fixed", "pinned"))
    m = beam.modes(6)
    P = m.shapes
    np.testing.assert_allclose(P.T @ beam.mass @ P, np.eye(6), atol=1e-12)
    Kt = P.T @ beam.stiffness @ P
    np.testing.assert_allclose(Kt, np.diag(m.frequencies**2), atol=1e-8 * m.frequencies[-1] ** 2)


def _rate(errors, ns):
    return -np.polyfit(np.log(ns), np.log(errors), 1)[0]


def test_beam_convergence_rate_h4():
    ns = np.array([8, 12, 16, 24, 32])
    errs = []
    for ne in ns:
        beam, analytic = uniform_cantilever(int(ne))
        errs.append(abs(beam.modes(3).frequencies[2] / analytic[2] - 1))
    rate = _rate(np.array(errs), ns)
    assert 3.8 < rate < 4.2, rate


def test_shaft_fixed_free_analytic_and_rate_h2():
    L, G, J, rho, Ip = 1.7, 2.6e10, 2e-7, 2700.0, 3e-7
    c = np.sqrt(G * J / (rho * Ip))
    analytic = (2 * np.arange(1, 6) - 1) * np.pi / (2 * L) * c
    ns = np.array([50, 100, 200, 400])
    errs = []
    for ne in ns:
        m = TorsionShaft(L, int(ne), G, J, rho, Ip).modes(5)
        errs.append(np.abs(m.frequencies / analytic - 1))
    errs = np.array(errs)
    assert errs[-1].max() < 1e-4
    # exact discrete spectrum of the uniform fixed-free chain with consistent mass:
    # omega^2 = 6 c^2 / h^2 (1 - cos t) / (2 + cos t), t = (2n - 1) pi / (2 N)
    N = int(ns[-1])
    h = L / N
    t = (2 * np.arange(1, 6) - 1) * np.pi / (2 * N)
    discrete = np.sqrt(6 * c**2 / h**2 * 2 * np.sin(t / 2) ** 2 / (2 + np.cos(t)))
    np.testing.assert_allclose(m.frequencies, discrete, rtol=1e-12)
    rate = _rate(errs[:, 0], ns)
    assert 1.95 < rate < 2.05, rate


CC = [4.730040744862704, 7.853204624095838, 10.995607838001671]   # cos cosh = 1
CP = [3.926602312047919, 7.068582745628732, 10.210176122813031]   # tan = tanh


@pytest.mark.parametrize("bc, roots, n_rigid", [
    (("fixed", "fixed"), CC, 0),
    (("pinned", "pinned"), list(np.pi * np.arange(1, 4)), 0),
    (("free", "free"), CC, 2),
    (("pinned", "free"), CP, 1),
    (("free", "pinned"), CP, 1),
    (("fixed", "pinned"), CP, 0),
    (("pinned", "fixed"), CP, 0),
    (("free", "fixed"), list(BETA_L[:3]), 0),
])
def test_beam_boundary_conditions_analytic(bc, roots, n_rigid):
    L, EI, rhoA = 2.0, 1.5, 1.4
    beam = Beam(L, 1500, EI, 1.0, rhoA, 1.0, bc=bc)
    assert beam.n_rigid == n_rigid
    m = beam.modes(n_rigid + 3)
    analytic = (np.asarray(roots) / L) ** 2 * np.sqrt(EI / rhoA)
    np.testing.assert_array_equal(m.frequencies[:n_rigid], 0.0)
    np.testing.assert_allclose(m.frequencies[n_rigid:], analytic, rtol=1e-11)
    np.testing.assert_allclose(m.shapes.T @ beam.mass @ m.shapes, np.eye(n_rigid + 3), atol=1e-12)
    # rigid modes carry no strain energy
    if n_rigid:
        R = m.shapes[:, :n_rigid]
        assert np.abs(beam.stiffness @ R).max() < 1e-9 * abs(beam.stiffness).max()


@pytest.mark.parametrize("bc, freqs, n_rigid", [
    (("fixed", "free"), [1, 3, 5], 0),
    (("free", "fixed"), [1, 3, 5], 0),
    (("fixed", "fixed"), [2, 4, 6], 0),
    (("free", "free"), [2, 4, 6], 1),
])
def test_shaft_boundary_conditions(bc, freqs, n_rigid):
    # fine mesh: FE error (h^2) below 1e-6
    L, c = 2.0, 1.3
    shaft = TorsionShaft(L, 3000, c**2, 1.0, 1.0, 1.0, bc=bc)
    m = shaft.modes(n_rigid + 3)
    analytic = np.asarray(freqs) * np.pi / (2 * L) * c
    np.testing.assert_array_equal(m.frequencies[:n_rigid], 0.0)
    np.testing.assert_allclose(m.frequencies[n_rigid:], analytic, rtol=1e-6)


def test_lanczos_and_dense_paths_agree(monkeypatch):
    E = np.linspace(1.0, 3.0, 150)
    beam = Beam(1.0, 150, E, 1.0, 1.0, np.linspace(1.0, 0.5, 150), bc=("free", "free"))
    dense = beam.modes(7)
    monkeypatch.setattr(modes_mod, "_DENSE_LIMIT", 10)
    lanczos = modes_mod.compute_modes(beam, 7)
    np.testing.assert_allclose(lanczos.frequencies[2:], dense.frequencies[2:], rtol=1e-12)
    np.testing.assert_allclose(np.abs(lanczos.shapes[:, 2:].T @ beam.mass @ dense.shapes[:, 2:]),
                               np.eye(5), atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 9), st.sampled_from(["fixed", "pinned", "free"]),
       st.sampled_from(["fixed", "pinned", "free"]), st.integers(0, 2**31 - 1))
def test_random_beams_match_dense_eigh_of_assembled(ne, left, right, seed):
    """On a coarse mesh (cond(K) small) plain eigh of the assembled matrices is exact
    enough to cross-check the element-relative formulation, all boundary conditions."""
    rng = np.random.default_rng(seed)
    beam = Beam(rng.uniform(0.5, 3), ne, rng.uniform(0.5, 2, ne), rng.uniform(0.5, 2, ne),
                rng.uniform(0.5, 2, ne), rng.uniform(0.5, 2, ne), bc=(left, right))
    n = beam.n_dof
    lam = sla.eigh(beam.stiffness.toarray(), beam.mass.toarray(), eigvals_only=True)
    m = beam.modes(n)
    nr = beam.n_rigid
    # the inverse formulation is exact for the low modes; the top of the spectrum
    # (1/omega^2 small against ||K^-1 M||) carries eps * (omega_max/omega_1)^2. The
    # reference itself (eigh of the assembled pair) is accurate to ~eps * lam_max only.
    half = nr + (n - nr) // 2
    np.testing.assert_allclose(m.frequencies[nr:half] ** 2, lam[nr:half], rtol=1e-10,
                               atol=200 * np.finfo(float).eps * lam[-1])
    np.testing.assert_allclose(m.frequencies[nr:] ** 2, lam[nr:], rtol=1e-7)
    assert np.all(np.abs(lam[:nr]) < 1e-9 * lam[-1])


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 30), st.sampled_from(["fixed", "pinned", "free"]),
       st.sampled_from(["fixed", "pinned", "free"]), st.integers(0, 2**31 - 1))
def test_solver_inverts_assembled_stiffness(ne, left, right, seed):
    rng = np.random.default_rng(seed)
    beam = Beam(1.0, ne, rng.uniform(0.5, 2, ne), 1.0, 1.0, 1.0, bc=(left, right))
    solver = beam.solver
    f = rng.standard_normal((beam.n_dof, 3))
    q = solver.apply(f)
    K = beam.stiffness.toarray()
    if solver.n_rigid == 0:
        np.testing.assert_allclose(K @ q, f, atol=1e-9 * np.abs(f).max())
    else:
        # K q equals the self-equilibrated part of f, and q is mass-orthogonal to rigid modes
        R = solver.rigid
        f_eq = f - beam.mass @ R @ (R.T @ f)
        np.testing.assert_allclose(K @ q, f_eq, atol=1e-8 * np.abs(f).max())
        np.testing.assert_allclose(R.T @ beam.mass @ q, 0, atol=1e-10 * np.abs(q).max())


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 12), st.sampled_from(["fixed", "free"]), st.sampled_from(["fixed", "free"]),
       st.integers(0, 2**31 - 1))
def test_random_shafts_match_dense_eigh_of_assembled(ne, left, right, seed):
    rng = np.random.default_rng(seed)
    shaft = TorsionShaft(rng.uniform(0.5, 3), ne, rng.uniform(0.5, 2, ne), rng.uniform(0.5, 2, ne),
                         rng.uniform(0.5, 2, ne), rng.uniform(0.5, 2, ne), bc=(left, right))
    lam = sla.eigh(shaft.stiffness.toarray(), shaft.mass.toarray(), eigvals_only=True)
    m = shaft.modes(shaft.n_dof)
    nr = shaft.n_rigid
    assert nr == (1 if (left, right) == ("free", "free") else 0)
    np.testing.assert_allclose(m.frequencies[nr:] ** 2, lam[nr:], rtol=1e-9,
                               atol=200 * np.finfo(float).eps * lam[-1])
    np.testing.assert_allclose(m.shapes.T @ shaft.mass @ m.shapes, np.eye(shaft.n_dof), atol=1e-11)
