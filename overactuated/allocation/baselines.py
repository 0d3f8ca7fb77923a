"""Baseline allocators as the literature defines them (no optimisation).

* :func:`pseudo_inverse_clip`: ``u = sat(B_W^+ v)`` (thesis eq. 2.12 then the limits).
* :func:`redistributed_pseudo_inverse`: the cascaded generalised inverse (Bordignon
  and Durham 1995; QCAT's ``cgi_alloc``): allocate with the pseudo-inverse, fix the
  actuators that exceed a limit at that limit, re-allocate the remaining demand
  to the others, repeat until nothing new saturates.
* :func:`daisy_chain`: Buffington and Enns' daisy chain: actuator groups in order,
  each allocating (pseudo-inverse, clipped) what the groups before it left unmet.

The pseudo-inverses are the rank-safe ones of
:func:`~overactuated.allocation.minimum_norm.truncated_pinv`, so a group that
cannot reach an axis passes that part on instead of producing huge gains.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError, describe
from . import checks
from .minimum_norm import truncated_pinv
from .result import AllocationResult, build_result, status_of


def _setup(B, v, lower, upper):
    B = checks.effectiveness(B)
    n, m = B.shape
    lo, hi = checks.limits(lower, upper, m)
    return B, checks.demand(v, n), lo, hi


def _result(B, u, v, lo, hi, solver, iterations=0):
    return AllocationResult(u=u, status=status_of(B, u, v), iterations=iterations, solver=solver, B=B, v=v,
                            lower=lo, upper=hi, box_lower=lo, box_upper=hi)


def pseudo_inverse_clip(B, v, lower, upper, *, weight=None) -> AllocationResult:
    """``u = clip(B_W^+ v, lower, upper)``: weighted minimum norm, then saturation.

    ``weight`` is the ``W`` of ``B_W^+ = W B^T (B W B^T)^{-1}`` (identity by default).
    """
    B, v, lo, hi = _setup(B, v, lower, upper)
    P = truncated_pinv(B, weight)[0]
    return _result(B, np.clip(P @ v, lo, hi), v, lo, hi, "pinv-clip")


class PinvClip:
    """Pre-built :func:`pseudo_inverse_clip` for loops: ``alloc(v, lower=None, upper=None)``."""

    def __init__(self, B, lower, upper, *, weight=None):
        self.B = checks.effectiveness(B)
        self.lower, self.upper = checks.limits(lower, upper, self.B.shape[1])
        self.P = np.ascontiguousarray(truncated_pinv(self.B, weight)[0])
        self._v_shape = (self.B.shape[0],)
        self._r_buf = np.zeros(self.B.shape[0])

    def __call__(self, v, lower=None, upper=None) -> AllocationResult:
        # The same per-call work as Constrained's real-time path, so that the comparison in
        # benchmarks/allocation.py measures the allocators, not the wrappers: a shape and
        # finiteness check, one product, the clip in place, the status on Python floats.
        v = np.asarray(v, dtype=float)
        if v.shape != self._v_shape:
            v = checks.demand(v, self.B.shape[0])
        vl = v.tolist()
        if not math.isfinite(sum(vl)):
            v = checks.demand(v, self.B.shape[0])
        if lower is None and upper is None:
            lo, hi = self.lower, self.upper
        else:  # a per-call (e.g. rate-limited) box is validated like the stored one
            lo, hi = checks.limits(self.lower if lower is None else lower,
                                   self.upper if upper is None else upper, self.B.shape[1])
        u = self.P.dot(v)
        np.maximum(u, lo, out=u)
        np.minimum(u, hi, out=u)
        r = self._r_buf
        self.B.dot(u, out=r)
        r -= v
        tol = 1e-8 * max(1.0, max(map(abs, vl))) if vl else 1e-8
        status = "exact" if max(map(abs, r.tolist()), default=0.0) <= tol else "saturated"
        return build_result(u, status, 0, "pinv-clip", self.B, v, self.lower, self.upper, lo, hi)


def redistributed_pseudo_inverse(B, v, lower, upper, *, weight=None) -> AllocationResult:
    """Cascaded generalised inverse (redistributed pseudo-inverse).

    Iterate: ``u_F = (B_F)_W^+ (v - B_S u_S)`` on the free actuators F; actuators of F
    that leave their limits join the saturated set S at that limit. Stops when no
    new actuator saturates or none is free. ``iterations`` counts the passes.
    """
    B, v, lo, hi = _setup(B, v, lower, upper)
    m = B.shape[1]
    W = None if weight is None else np.asarray(weight, dtype=float)
    free = hi > lo
    u = np.where(free, 0.0, lo)
    tol = 1e-12 * (1.0 + hi - lo)
    passes = 0
    while free.any():
        passes += 1
        idx = np.flatnonzero(free)
        Wf = None if W is None else W[np.ix_(idx, idx)]
        P = truncated_pinv(B[:, idx], Wf)[0]
        uf = P @ (v - B[:, ~free] @ u[~free])
        over = (uf > hi[idx] + tol[idx]) | (uf < lo[idx] - tol[idx])
        u[idx] = np.clip(uf, lo[idx], hi[idx])
        if not over.any():
            break
        free[idx[over]] = False
        if passes > m:  # pragma: no cover - each pass fixes at least one actuator
            break
    return _result(B, u, v, lo, hi, "redistributed-pinv", passes)


def daisy_chain(B, v, lower, upper, groups, *, weight=None) -> AllocationResult:
    """Daisy-chain allocation over actuator ``groups`` (lists of actuator indices, in order).

    Group k allocates ``u_k = clip((B_k)_W^+ r_k)`` with ``r_1 = v`` and
    ``r_{k+1} = r_k - B_k u_k``: a later group only acts on what the earlier ones
    could not deliver. Actuators in no group stay at 0 (or their limit nearest 0).
    """
    B, v, lo, hi = _setup(B, v, lower, upper)
    m = B.shape[1]
    try:
        gs = [np.asarray(g, dtype=int).ravel() for g in groups]
    except (TypeError, ValueError) as exc:
        raise InputError(f"groups must be lists of actuator indices; got {describe(groups)}") from exc
    flat = np.concatenate(gs) if gs else np.zeros(0, int)
    if not gs or any(g.size == 0 for g in gs) or np.unique(flat).size != flat.size or (
            flat.size and (flat.min() < 0 or flat.max() >= m)):
        raise InputError(f"groups must be non-empty, disjoint lists of actuator indices in 0..{m - 1}; "
                         f"got {[g.tolist() for g in gs]}")
    W = None if weight is None else np.asarray(weight, dtype=float)
    u = np.clip(np.zeros(m), lo, hi)
    r = v - B @ u
    for g in gs:
        Wg = None if W is None else W[np.ix_(g, g)]
        P = truncated_pinv(B[:, g], Wg)[0]
        ug = np.clip(u[g] + P @ r, lo[g], hi[g])
        r = r - B[:, g] @ (ug - u[g])
        u[g] = ug
    return _result(B, u, v, lo, hi, "daisy-chain", len(gs))
