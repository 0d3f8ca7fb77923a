"""Constrained: a diagonal ``weight=`` at call time equals an allocator built with that weight."""

from __future__ import annotations

import numpy as np
import pytest

from overactuated.allocation import Constrained, admire, random_model
from overactuated.allocation.brute_force import sls_reference, wls_reference
from overactuated.errors import InputError, NonFiniteError, ShapeError


def _draws(rng, model, k, scale=1.4):
    """Demands B u for u uniform in the box scaled by ``scale`` (some unattainable)."""
    u = rng.uniform(model.lower, model.upper, size=(k, model.lower.size)) * scale
    return u @ model.B.T


@pytest.mark.parametrize("seed", range(4))
def test_call_time_weight_equals_brute_force_and_a_rebuilt_allocator(seed):
    rng = np.random.default_rng(seed)
    model = random_model(3, 6, seed=seed)
    alloc = Constrained(model.B, model.lower, model.upper)
    saturated = 0
    for v in _draws(rng, model, 12):
        w = rng.uniform(0.2, 5.0, 6)
        B = model.B * rng.uniform(0.8, 1.2, model.B.shape)   # a call-time B as well
        res = alloc(v, B=B, weight=w)
        ref = sls_reference(B, v, model.lower, model.upper, weight=np.diag(w))
        built = Constrained(B, model.lower, model.upper, weight=np.diag(w), precompute=0)(v)
        scale = 1.0 + np.abs(ref).max()
        assert np.abs(res.u - ref).max() <= 1e-9 * scale
        assert np.abs(res.u - built.u).max() <= 1e-9 * scale
        assert res.status == built.status
        assert np.all(res.u >= model.lower) and np.all(res.u <= model.upper)
        assert res.B is B and np.array_equal(res.box_lower, model.lower)
        saturated += res.status == "saturated"
    assert 0 < saturated < 12   # both routes were exercised


def test_call_time_weight_relative_to_a_built_diagonal_weight_and_effort_weight():
    rng = np.random.default_rng(7)
    m = admire()
    w0 = np.array([0.5, 2.0, 1.0, 3.0])
    by_weight = Constrained(m.B, m.lower, m.upper, weight=np.diag(w0))
    by_effort = Constrained(m.B, m.lower, m.upper, effort_weight=np.diag(1.0 / np.sqrt(w0)))
    for v in _draws(rng, m, 20, scale=1.2):
        w = rng.uniform(0.1, 10.0, 4)
        ref = sls_reference(m.B, v, m.lower, m.upper, weight=np.diag(w))
        for alloc in (by_weight, by_effort):
            u = alloc(v, weight=np.diag(w)).u
            assert np.abs(u - ref).max() <= 1e-9 * (1.0 + np.abs(ref).max())


def test_call_time_weight_with_wls_failures_and_rate_limits():
    rng = np.random.default_rng(3)
    m = admire()
    wls = Constrained(m.B, m.lower, m.upper, method="wls", gamma=1e4)
    failed = Constrained(m.B, m.lower, m.upper, failed=[1])
    rated = Constrained(m.B, m.lower, m.upper, rate_limit=0.5, dt=0.1)
    for v in _draws(rng, m, 15, scale=1.2):
        w = rng.uniform(0.2, 5.0, 4)
        ref = wls_reference(m.B, v, m.lower, m.upper, gamma=1e4, weight=np.diag(w))
        assert np.abs(wls(v, weight=w).u - ref).max() <= 1e-8 * (1.0 + np.abs(ref).max())
        res = failed(v, weight=w)
        assert res.u[1] == 0.0
        lo, hi = failed.lower.copy(), failed.upper.copy()
        ref = sls_reference(m.B, v, lo, hi, weight=np.diag(w))
        assert np.abs(res.u - ref).max() <= 1e-9 * (1.0 + np.abs(ref).max())
        u_prev = rng.uniform(m.lower, m.upper)
        res = rated(v, u_prev, weight=w)
        assert np.all(res.u >= res.box_lower) and np.all(res.u <= res.box_upper)
        ref = sls_reference(m.B, v, res.box_lower, res.box_upper, weight=np.diag(w))
        assert np.abs(res.u - ref).max() <= 1e-9 * (1.0 + np.abs(ref).max())


def test_call_time_weight_is_checked_by_name():
    m = admire()
    alloc = Constrained(m.B, m.lower, m.upper)
    v = np.array([0.1, 0.0, 0.0])
    for bad, error in (([1.0, 2.0, 3.0], ShapeError), (np.ones((4, 4)), InputError),
                       ([1.0, -1.0, 1.0, 1.0], InputError), ([1.0, np.nan, 1.0, 1.0], NonFiniteError),
                       ([1.0, 0.0, 1.0, 1.0], InputError), ("heavy", InputError),
                       ([1.0, 1j, 1.0, 1.0], InputError)):
        with pytest.raises(error, match="weight"):
            alloc(v, weight=bad)
    full = np.eye(4) + 0.1
    with pytest.raises(InputError, match="full effort matrix"):
        Constrained(m.B, m.lower, m.upper, weight=full)(v, weight=np.ones(4))
    with pytest.raises(InputError, match="preferred"):
        Constrained(m.B, m.lower, m.upper, preferred=0.1 * m.upper)(v, weight=np.ones(4))
    # the identity weight at call time is the built problem (through the call-time-B route,
    # so equal to rounding)
    assert np.abs(alloc(v, weight=np.ones(4)).u - alloc(v).u).max() <= 1e-14


@pytest.mark.parametrize("scale", [1e-9, 1e9])
def test_call_time_weight_and_its_reference_are_scale_free(scale):
    # B, the limits and the weight each scaled: the same commands, scaled, and the same status
    rng = np.random.default_rng(5)
    model = random_model(3, 6, seed=2)
    unit = Constrained(model.B, model.lower, model.upper)
    big = Constrained(scale * model.B, scale * model.lower, scale * model.upper)
    for v in _draws(rng, model, 8):
        w = rng.uniform(0.2, 5.0, 6)
        a, b = unit(v, weight=w), big(scale * scale * v, weight=scale * w)
        assert np.abs(b.u / scale - a.u).max() <= 1e-12 * (1.0 + np.abs(a.u).max())
        assert a.status == b.status
        ref = sls_reference(scale * model.B, scale * scale * v, scale * model.lower, scale * model.upper,
                            weight=np.diag(w))
        assert np.abs(ref / scale - a.u).max() <= 1e-9 * (1.0 + np.abs(a.u).max())
