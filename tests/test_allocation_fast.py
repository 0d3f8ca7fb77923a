"""The real-time path's shortcuts (explicit working sets, warm saturated sets) against brute force.

Every call of a smooth demand trajectory goes through the shortcut whenever its
certificate holds; these tests check each answer against brute-force KKT enumeration
(:func:`~overactuated.allocation.exhaustive.sls_reference`), that the shortcuts were
actually taken, and that no answer leaves the limits.
"""

from __future__ import annotations

import daqp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from overactuated.allocation import Constrained, admire, multirotor_x8
from overactuated.allocation.exhaustive import sls_reference


def trajectory(B, lo, hi, N, seed=0, dt=0.02, swing=1.3):
    """Smooth demands B u_t with u_t swinging to ``swing`` times the limits (some unattainable)."""
    rng = np.random.default_rng(seed)
    m = B.shape[1]
    t = np.arange(N) * dt
    w = rng.uniform(0.5, 3.0, m)
    ph = rng.uniform(0, 2 * np.pi, m)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return (mid + swing * half * np.sin(np.outer(t, w) + ph)) @ B.T


def cold(alloc):
    """The same allocator without its kept working sets: every call solves from scratch."""
    def call(v):
        alloc._fast._explicit = None
        alloc._fast._warm = None
        return alloc(v).u
    return call


def check_trajectory(alloc, B, V, lo, hi, tol=1e-8, reference=None, brute_every=1):
    """Each answer against brute force (every ``brute_every``-th call) or ``reference``."""
    iters, status = [], []
    for k, v in enumerate(V):
        res = alloc(v)
        if reference is None or k % brute_every == 0:
            ref = sls_reference(B, v, lo, hi)
        else:
            ref = reference(v)
        assert np.max(np.abs(res.u - ref)) <= tol
        assert np.all(res.u >= lo) and np.all(res.u <= hi)
        expect = "exact" if np.max(np.abs(B @ ref - v)) <= 1e-8 * max(1.0, np.max(np.abs(v))) else "saturated"
        assert res.status == expect
        assert res.solver == "daqp"
        iters.append(res.iterations)
        status.append(res.status)
    return np.array(iters), np.array(status)


@pytest.mark.parametrize("model", [admire(), multirotor_x8()], ids=lambda m: m.name)
def test_trajectory_shortcuts_are_exact(model):
    # Brute force at every third call for ADMIRE, at two calls for the octorotor (m = 8:
    # ~2 s a call); the cold DAQP path (tested against brute force in
    # test_allocation_constrained) at the others.
    B, lo, hi = model.B, model.lower, model.upper
    V = trajectory(B, lo, hi, 200)
    every = 3 if model.name == "ADMIRE" else 120
    ref = cold(Constrained(B, lo, hi))
    iters, status = check_trajectory(Constrained(B, lo, hi), B, V, lo, hi, reference=ref, brute_every=every)
    # the explicit working set (0 DAQP iterations) answers most calls of a smooth trajectory
    assert np.mean(iters == 0) > 0.5
    if model.name == "ADMIRE":
        assert np.any(status == "saturated") and np.any(status == "exact")
        # saturated calls answered on a kept working set, too
        assert np.any((iters == 0) & (status == "saturated"))


def test_jumping_demands_fall_back_and_stay_exact():
    # Demands that jump around the attainable set: the kept working set rarely holds, each
    # failed certificate must hand over to DAQP and still give the exact answer.
    m = admire()
    rng = np.random.default_rng(3)
    V = rng.standard_normal((40, 3)) * rng.choice([0.1, 0.5, 2.0], size=(40, 1))
    check_trajectory(Constrained(m.B, m.lower, m.upper), m.B, V, m.lower, m.upper)


def test_failed_actuator_trajectory():
    m = multirotor_x8()
    failed = np.zeros(8, bool)
    failed[2] = True
    alloc = Constrained(m.B, m.lower, m.upper, failed=failed)
    lo, hi = alloc.lower, alloc.upper
    V = trajectory(m.B, m.lower, m.upper, 80, seed=4, swing=1.0)
    coldref = Constrained(m.B, m.lower, m.upper, failed=failed)
    iters, _ = check_trajectory(alloc, m.B, V, lo, hi, reference=cold(coldref), brute_every=79)
    assert np.mean(iters == 0) > 0.3


def test_rate_limited_trajectory_matches_reference_on_each_box():
    # With rate limits the box moves at every call: the warm saturated route re-reads it.
    m = admire()
    alloc = Constrained(m.B, m.lower, m.upper, rate_limit=m.rate_limit, dt=m.dt)
    V = trajectory(m.B, m.lower, m.upper, 80, seed=5, swing=1.5)
    u = np.zeros(4)
    for v in V:
        lo, hi = alloc.limits(u)
        res = alloc(v, u)
        ref = sls_reference(m.B, v, lo, hi)
        assert np.max(np.abs(res.u - ref)) <= 1e-8
        assert np.all(res.u >= lo) and np.all(res.u <= hi)
        u = res.u


@settings(max_examples=6, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(4, 5))
def test_random_systems_trajectories(seed, m):
    rng = np.random.default_rng(seed)
    B = rng.standard_normal((3, m))
    lo = -rng.uniform(0.2, 1.0, m)
    hi = rng.uniform(0.2, 1.0, m)
    V = trajectory(B, lo, hi, 20, seed=seed, swing=1.4)
    check_trajectory(Constrained(B, lo, hi), B, V, lo, hi)


def test_daqp_reads_bounds_from_the_setup_buffers():
    # The fast path writes bounds in place and calls update(bupper=...) only: DAQP must keep
    # (not copy) the arrays given to setup and re-read both of them on update.
    H = np.eye(3)
    f = -np.array([5.0, -5.0, 0.0])
    bu, bl = np.ones(3), -np.ones(3)
    model = daqp.Model()
    model.setup(H, f, np.zeros((0, 3)), bu, bl, np.zeros(3, dtype=np.int32))
    assert np.allclose(model.solve()[0], [1.0, -1.0, 0.0])
    bu[0], bl[1] = 0.3, -0.5
    model.update(bupper=bu)
    assert np.allclose(model.solve()[0], [0.3, -0.5, 0.0], atol=1e-14)


def test_nonfinite_demand_after_warm_calls():
    from overactuated.errors import NonFiniteError

    m = admire()
    alloc = Constrained(m.B, m.lower, m.upper)
    for v in trajectory(m.B, m.lower, m.upper, 10):
        alloc(v)
    for bad in ([np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [-np.inf, np.inf, 0.0]):
        with pytest.raises(NonFiniteError):
            alloc(np.array(bad))
    # a huge finite demand is valid (unattainable): on the limits, reported saturated
    res = alloc(np.array([1e10, 1e10, 0.0]))
    assert res.status == "saturated"
    assert np.all(res.u >= m.lower) and np.all(res.u <= m.upper)


def test_saturated_fixed_set_needs_the_first_stage_kkt_signs():
    # Regression: the epsilon-weighted stage can suggest a fixed set whose effort stage
    # matches the epsilon objective to O(eps) but is not the level minimiser (u was off by
    # 1.7e-3 here). The gradient-sign certificate rejects it; the answer is the SLS optimum.
    from overactuated.allocation import random_model

    rm = random_model(6, 16, 1)
    v = np.array([-0.8645845602913954, -0.280661803030197, 5.667952312650613,
                  0.8256515919667364, -6.09582490112218, 0.6744086247130238])
    fast = Constrained(rm.B, rm.lower, rm.upper)
    ref = Constrained(rm.B, rm.lower, rm.upper, solver="cvxpy")
    u_ref = ref(v).u
    res = fast(v)
    assert np.max(np.abs(res.u - u_ref)) <= 1e-8
    assert np.all(res.u >= rm.lower) and np.all(res.u <= rm.upper)
