"""Model updating (fit_properties) and the morphing wing of thesis V.B."""

import json

import numpy as np
import pytest

from overactuated.errors import BoundsError, InputError
from overactuated.fem import (
    Beam,
    TorsionShaft,
    fit_properties,
    morphing_wing,
    morphing_wing_model,
)


def test_recover_grouped_beam_stiffness_from_synthetic_frequencies():
    groups = np.repeat([0, 1, 2], 8)
    true = np.array([1.3, 0.8, 1.1])
    nominal = Beam(2.0, 24, 7e10, 2e-6, 2700.0, 3e-3)
    truth = nominal.with_properties(E=7e10 * true[groups])
    measured = truth.modes(5).frequencies
    fit = fit_properties(nominal, measured, vary={"E": groups}, regularization=0.0)
    assert fit.success
    np.testing.assert_allclose(fit.multipliers["E"], true, rtol=1e-8)
    np.testing.assert_allclose(fit.values["E"], 7e10 * true[groups], rtol=1e-8)
    assert np.abs(fit.residuals).max() < 1e-12


def test_recover_shaft_stiffness_and_inertia_overdetermined():
    """Free-free shaft (rigid mode skipped): 2 stiffness + 2 inertia groups from 6 frequencies."""
    nominal = TorsionShaft(1.0, 20, 1.0, 1.0, 1.0, 1.0, bc=("free", "free"))
    g = np.repeat([0, 1], [6, 14])
    truth = nominal.with_properties(J=np.array([1.2, 0.9])[g], polar_inertia=np.array([0.85, 1.1])[g])
    measured = truth.modes(7).frequencies[1:]
    fit = fit_properties(nominal, measured, vary={"J": g, "polar_inertia": g}, regularization=0.0)
    # frequencies fix stiffness/inertia only up to one common factor (omega^2 ~ GJ / I_p):
    ratio = fit.multipliers["J"] / fit.multipliers["polar_inertia"]
    np.testing.assert_allclose(ratio / ratio[0], np.array([1.2 / 0.85, 0.9 / 1.1]) / (1.2 / 0.85),
                               rtol=1e-7)
    assert np.abs(fit.residuals).max() < 1e-10


def test_sensitivities_match_finite_differences():
    beam = Beam(1.0, 10, np.linspace(1, 2, 10), 1.0, np.linspace(2, 1, 10), 1.0,
                bc=("pinned", "pinned"))
    m = beam.modes(4)
    strain, kinetic = beam.element_energies(m.shapes)
    # d omega / d log(E_e) = phi^T k_e phi / (2 omega); d omega / d log(rho_e) = -omega phi^T m_e phi / 2
    e, eps = 3, 1e-6
    E = beam.properties["E"].copy()
    E[e] *= np.exp(eps)
    fd = (beam.with_properties(E=E).modes(4).frequencies - m.frequencies) / eps
    np.testing.assert_allclose(fd, strain[e] / (2 * m.frequencies), rtol=1e-4)
    rho = beam.properties["rho"].copy()
    rho[e] *= np.exp(eps)
    fd = (beam.with_properties(rho=rho).modes(4).frequencies - m.frequencies) / eps
    np.testing.assert_allclose(fd, -0.5 * m.frequencies * kinetic[e], rtol=1e-4)
    np.testing.assert_allclose(strain.sum(0), m.frequencies**2, rtol=1e-10)
    np.testing.assert_allclose(kinetic.sum(0), 1.0, rtol=1e-12)


def test_regularisation_pulls_toward_nominal():
    nominal = TorsionShaft(1.0, 3, 1.0, 1.0, 1.0, 1.0)
    target = nominal.modes(1).frequencies * 1.1
    # one frequency, three stiffnesses: the least-norm log-multipliers are all equal
    fit = fit_properties(nominal, target, vary="J", regularization=1e-3)
    assert fit.success
    m = np.log(fit.multipliers["J"])
    assert np.abs(fit.residuals).max() < 1e-12
    assert np.all(m > 0)
    # the minimum-norm correction follows the sensitivities: no multiplier far from nominal
    assert np.abs(m).max() < 0.5


def test_equal_inertias_cannot_reach_table_ii_but_stiffness_and_inertia_can():
    nominal = morphing_wing_model().nominal
    only_J = fit_properties(nominal, [163.3, 247.21, 341.01], vary="J", bounds=(1e-3, 1e3))
    f = only_J.frequencies
    assert f[1] / f[0] > 2.6 and np.abs(only_J.residuals).max() > 0.05 and not only_J.success
    wing = morphing_wing_model()
    assert wing.fit.success
    np.testing.assert_allclose(wing.frequencies, [163.3, 247.21, 341.01], rtol=1e-12)


def test_morphing_wing_system():
    sys = morphing_wing()
    assert sys.n_dof == 3 and sys.n_inputs == 5
    assert np.linalg.matrix_rank(sys.B) == 3
    lam = np.linalg.eigvals(sys.to_linear().A)
    np.testing.assert_allclose(np.sort(lam.imag[lam.imag > 0]), [163.3, 247.21, 341.01], rtol=1e-12)
    np.testing.assert_allclose(lam.real, 0.0, atol=1e-9)
    wing = morphing_wing_model()
    lo, hi = 0.02, 50.0
    for mult in wing.fit.multipliers.values():
        assert np.all((mult >= lo) & (mult <= hi))
    # consistent loads: each column sums to its span less the fixed root node's share,
    # int (1 - x / 0.3) dx over the part of the span in the root element
    root = [0.15, 0.0, 0.0, 0.15 - (0.3**2 - 0.15**2) / 0.6, 0.0]
    np.testing.assert_allclose(np.asarray(sys.B).sum(0), 0.3 - np.array(root), rtol=1e-12)


def test_fit_bad_input():
    s = TorsionShaft(1.0, 3, 1.0, 1.0, 1.0, 1.0)
    with pytest.raises(InputError, match="unknown property"):
        fit_properties(s, [1.0], vary="E")
    with pytest.raises(BoundsError, match="bounds"):
        fit_properties(s, [1.0], vary="J", bounds=(2.0, 3.0))
    with pytest.raises(InputError, match="elastic modes"):
        fit_properties(s, [1.0, 2.0, 3.0, 4.0], vary="J")
    with pytest.raises(InputError, match="ascending"):
        fit_properties(s, [3.0, 2.0], vary="J")
    with pytest.raises(InputError, match="positive"):
        fit_properties(s, [-1.0], vary="J")
    with pytest.raises(InputError, match="group"):
        fit_properties(s, [1.0], vary={"J": [0, 1]})


def test_morphing_wing_study_quick(tmp_path):
    from overactuated.studies.morphing_wing import run
    from overactuated.studies.registry import StudyContext

    res = run(StudyContext("morphing-wing", tmp_path, quick=True))
    nums = json.loads(json.dumps(res.numbers))
    for d in nums["designs"].values():
        assert d["exact"] and d["pole_error"] < 1e-10
        np.testing.assert_allclose(d["kappa_desired"], d["kappa_achieved"], rtol=1e-8)
        np.testing.assert_allclose(d["patel_toda"], d["patel_toda_independent"], rtol=1e-8)
    mc = nums["monte_carlo"]
    assert mc["inside_bound"] > 0 and mc["inside_bound_all_stable"]
    assert mc["inside_scaled_bound_all_stable"]
    assert all(p.exists() for p in res.figures)
