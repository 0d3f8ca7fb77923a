"""aggregate() on overactuated.fem structures, and its input checks."""

import numpy as np
import pytest

from overactuated.aggregation import aggregate, candidate_influence, hamdan_nayfeh
from overactuated.aggregation.candidates import min_pairwise_spacing
from overactuated.errors import InfeasibleError, InputError, ShapeError
from overactuated.fem import Beam, PointForce, PointMoment, TorsionShaft

E, RHO, B_W, H_T = 70e9, 2700.0, 0.025, 0.002
AREA, INERTIA = B_W * H_T, B_W * H_T ** 3 / 12


def strip(n_elements=30):
    return Beam(1.0, n_elements, E, INERTIA, RHO, AREA)


def test_candidate_influence_equals_projected_input_matrix():
    beam = strip(20)
    x = np.array([0.13, 0.5, 0.77, 1.0])
    S, modes = candidate_influence(beam, x, 4, "force")
    B = beam.influence([PointForce(v) for v in x])
    assert np.allclose(S, modes.shapes.T @ B, atol=1e-12)
    Sm, _ = candidate_influence(beam, x, 4, "moment")
    assert np.allclose(Sm, modes.shapes.T @ beam.influence([PointMoment(v) for v in x]), atol=1e-12)


def test_hamdan_nayfeh_does_not_change_with_the_mesh():
    x = np.array([0.2, 0.45, 0.7, 0.95])
    coarse = hamdan_nayfeh(candidate_influence(strip(20), x, 4, "force")[0])
    fine = hamdan_nayfeh(candidate_influence(strip(80), x, 4, "force")[0])
    assert np.abs(coarse - fine).max() < 1e-3


@pytest.fixture(scope="module")
def results():
    beam = strip(30)
    cand = np.linspace(0, 1, 241)[1:]
    out = {s: aggregate(beam, 8, n_modes=4, strategy=s, candidates=cand, min_spacing=0.06)
           for s in ("greedy", "spread-qp", "relax")}
    out["thesis"] = aggregate(beam, 8, n_modes=4, strategy="greedy", candidates=cand)
    return beam, out


def test_aggregate_results_are_consistent(results):
    beam, out = results
    bound = out["relax"].bound
    for name in ("greedy", "spread-qp", "relax"):
        res = out[name]
        assert res.bound == pytest.approx(bound, abs=1e-9)      # same constraints, same bound
        assert res.value <= res.bound + 1e-9 and res.gap >= -1e-9
        assert min_pairwise_spacing(res.positions) >= 0.06 * (1 - 1e-9)
        assert res.system.B.shape == (beam.n_dof, 8)
        S = res.modal_influence
        assert np.allclose(S, beam.modes(4).shapes.T @ res.system.B, atol=1e-12)
        assert res.value == pytest.approx(np.linalg.slogdet(S @ S.T)[1], rel=1e-12)
        inserts = [h for h in res.history if h.stage == "insert"]
        assert len(inserts) == 8
        assert res.history[-1].log_det == pytest.approx(res.value, rel=1e-12)
    assert out["spread-qp"].gap < 0.05 and out["relax"].gap < 0.05
    assert out["greedy"].gap > 1.0


def test_greedy_clusters_on_the_beam_and_spread_qp_is_better_conditioned(results):
    _, out = results
    thesis = out["thesis"]
    assert min_pairwise_spacing(thesis.positions) < 0.01           # neighbours on the grid
    qp = out["spread-qp"]
    assert qp.history[-1].condition_number < thesis.history[-1].condition_number
    assert qp.history[-1].condition_number < out["greedy"].history[-1].condition_number


def test_gramian_measure_and_shaft_torques():
    shaft = TorsionShaft(1.0, 20, 80e9, 1e-8, 7800.0, 2e-8)
    res = aggregate(shaft, 4, n_modes=3, strategy="relax", measure="gramian", actuator="moment",
                    candidates=np.linspace(0.05, 1.0, 20), min_spacing=0.1)
    assert res.value <= res.bound + 1e-9
    assert res.value == pytest.approx(res.history[-1].gramian_log_det, rel=1e-9)


@pytest.mark.parametrize("kwargs, exc, word", [
    (dict(n_actuators=30, candidates=np.linspace(0.1, 1, 20)), InputError, "n_actuators"),
    (dict(n_actuators=6, min_spacing=0.3), InfeasibleError, "min_spacing"),
    (dict(n_actuators=6, n_modes=500), ShapeError, "n_modes"),
    (dict(n_actuators=6, candidates=[]), ShapeError, "candidates"),
    (dict(n_actuators=2), InputError, "n_actuators"),
    (dict(n_actuators=6, strategy="best"), InputError, "strategy"),
    (dict(n_actuators=6, candidates=[0.5, 1.5, 2.0]), InputError, "candidates"),
])
def test_bad_input(kwargs, exc, word):
    beam = strip(10)
    args = dict(n_modes=3)
    args.update(kwargs)
    k = args.pop("n_actuators")
    with pytest.raises(exc, match=word):
        aggregate(beam, k, **args)


def test_default_candidates_skip_the_fixed_end_and_history_is_fig11():
    res = aggregate(strip(10), 4, n_modes=3, strategy="greedy")
    assert res.candidates.size == 400 and res.candidates[0] > 0 and res.candidates[-1] == 1.0
    cond = [h.condition_number for h in res.history]
    assert cond[:2] == [np.inf, np.inf] and np.all(np.isfinite(cond[2:]))
    S = res.modal_influence
    for t, h in enumerate(res.history, 1):
        sv = np.linalg.svd(S[:, :t], compute_uv=False)
        if t >= 3:
            assert h.condition_number == pytest.approx(sv[0] / sv[-1], rel=1e-10)
            assert h.log_det == pytest.approx(2 * np.log(sv).sum(), rel=1e-10)


def test_spread_qp_does_not_cluster_without_a_hard_spacing():
    # The claim with the spread penalty alone (no min_spacing): default
    # candidates, 10 forces, 5 modes. Greedy pairs up on neighbouring grid points,
    # and so does the unconstrained log det optimum (relax); spread-qp keeps the
    # actuators at least 0.6 length / k apart and is better conditioned than greedy.
    beam = strip(30)
    k, r = 10, 5
    out = {s: aggregate(beam, k, n_modes=r, strategy=s) for s in ("greedy", "spread-qp", "relax")}
    step = out["greedy"].candidates[1] - out["greedy"].candidates[0]
    assert min_pairwise_spacing(out["greedy"].positions) <= 1.01 * step
    assert min_pairwise_spacing(out["relax"].positions) <= 1.01 * step
    qp = out["spread-qp"]
    assert min_pairwise_spacing(qp.positions) >= 0.6 * beam.length / k
    assert qp.history[-1].min_spacing == pytest.approx(min_pairwise_spacing(qp.positions))
    assert qp.history[-1].condition_number < out["greedy"].history[-1].condition_number
    # the spread is paid for in log det, and the gap says how much (same bound for all)
    assert qp.bound == pytest.approx(out["relax"].bound, abs=1e-9)
    assert 0 < qp.gap < 1.5 and out["relax"].gap < 1e-3


def test_sorted_view_beside_the_insertion_order():
    beam = strip(20)
    res = aggregate(beam, 6, n_modes=3, candidates=np.linspace(0, 1, 201)[1:], min_spacing=0.1)
    assert np.all(np.diff(res.sorted_positions) > 0)
    assert np.array_equal(res.positions[res.sort_order], res.sorted_positions)
    # positions and history keep the insertion order; the system's columns follow positions
    inserts = [h.position for h in res.history if h.stage == "insert"]
    assert res.swaps or np.array_equal(inserts, res.positions)
    B = res.system.B[:, res.sort_order]
    expected = beam.influence([PointForce(p) for p in res.sorted_positions])
    assert np.allclose(B, expected)


@pytest.mark.parametrize("kwargs, word", [
    (dict(candidates=[[0.1, 0.2], [0.3]]), "candidates"),
    (dict(candidates="0.1, 0.2"), "candidates"),
    (dict(candidates=[0.1, np.nan, 0.5]), "candidates"),
    (dict(min_spacing="0.1"), "min_spacing"),
    (dict(min_spacing=np.nan), "min_spacing"),
    (dict(min_spacing=True), "min_spacing"),
    (dict(penalty=-1.0), "penalty"),
    (dict(spread=0.0), "spread"),
    (dict(polish="yes"), "polish"),
    (dict(strategy=["greedy"]), "strategy"),
    (dict(solver="osqp"), "solver"),
    (dict(n_modes=2.0), "n_modes"),
])
def test_malformed_input_is_named(kwargs, word):
    args = dict(n_modes=3)
    args.update(kwargs)
    with pytest.raises(InputError, match=word):
        aggregate(strip(10), 4, **args)
    with pytest.raises(InputError, match="structure"):
        aggregate("beam", 4, n_modes=3)


def test_a_problem_too_large_for_memory_is_refused_before_allocating():
    import tracemalloc

    beam = strip(30)
    cand = np.linspace(0, 1, 2_000_001)[1:]
    tracemalloc.start()
    with pytest.raises(InputError, match="candidates.*memory"):
        aggregate(beam, 60, n_modes=50, measure="gramian", candidates=cand)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 10 * cand.nbytes          # the copies of the candidates, not the atoms


def test_results_with_arrays_compare_without_raising():
    from overactuated.aggregation import exhaustive_search, gramian_authority, relax
    from overactuated.aggregation.atoms import Atoms
    from overactuated.fem import ModalDamping, cantilever_modes

    x = np.linspace(0.1, 1, 8)
    atoms = Atoms.rank_one(cantilever_modes(x, 2).T)
    res = aggregate(strip(10), 3, n_modes=2, candidates=x)
    objects = [res, relax(atoms, x, 3), exhaustive_search(atoms, x, 3), res.relaxation,
               gramian_authority(cantilever_modes(x, 2).T, [3.5, 22.0], 0.02), ModalDamping([0.1, 0.2]),
               strip(5).modes(2), atoms]
    for a in objects:
        assert a == a and not (a != a)
        assert (a == object()) is False
