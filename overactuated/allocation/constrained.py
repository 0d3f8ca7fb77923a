"""Constrained control allocation: SLS (lexicographic, with priorities) and WLS.

``Constrained(B, lower, upper, ...)`` builds the problem once; ``alloc(v, u_prev)``
returns an :class:`~overactuated.allocation.AllocationResult`.

Problems (``W_u = weight``, ``W_v = axis_weight``, ``u_p = preferred``):

* ``method="sls"`` (sequential least squares, lexicographic): first minimise
  ``||W_v (B u - v)||`` within the limits, then ``||W_u (u - u_p)||`` among those
  minimisers, so ``B u = v`` exactly whenever ``v`` is attainable. With
  ``priorities`` (groups of axes), the groups are minimised one after another,
  group g with the weight ``W_v[g, g]``, then the effort.
  The achieved moment of a level is unique (the objective is strictly convex in
  it when ``W_v`` is positive definite), so the set of a level's minimisers is
  the set of feasible u that reach it, which is what the next level is held to.
* ``method="wls"`` (QCAT's weighted least squares): minimise
  ``||W_u (u - u_p)||^2 + gamma ||W_v (B u - v)||^2`` within the limits.

Limits at each call: the position limits, intersected with the rate limits from
``u_prev``: ``[max(lower, u_prev - rate dt), min(upper, u_prev + rate dt)]``.
Failed actuators (``lower == upper``, or ``failed`` mask) are held exactly.

Solvers: ``"daqp"`` (default, :mod:`overactuated.allocation.fast`) and
``"cvxpy"`` (the Clarabel reference, :mod:`overactuated.allocation.reference`).
Every reference answer (``solver="cvxpy"`` and the fallback alike, SLS with or
without priorities, and WLS) is refined exactly on the active set it shows and
certified by the KKT conditions (:func:`~overactuated.allocation.reference.refine`),
and ``status`` is computed from that final ``u`` (should the certificate fail,
the clipped interior-point answer is returned with ``solver`` ending in
``"-unrefined"``).
Every answer is clipped to the limits and verified; if the fast path cannot
certify its answer, or clipping would move ``u`` by more than ``1e-7`` (relative
to the limit range), the call falls back to the reference (``solver`` then reads
``"daqp->cvxpy"``, or ``"daqp->cvxpy+polish"`` when the fast path's own single-level
polish certified the reference's active set); if the reference fails too,
:class:`~overactuated.errors.SolverError`. In practice the fallback is reached for
demands within about 1e-9 (relative) of the attainable set's boundary.
"""

from __future__ import annotations

import math
from operator import le as _le

import numpy as np

from ..errors import BoundsError, InputError, ShapeError, SolverError, describe
from ..linalg import check_weight
from ..validation import as_vector
from . import checks
from .fast import DaqpSLS, DaqpWLS, SolveFailed
from .reference import CvxpySLS, CvxpyWLS
from .result import AllocationResult
from .result import build_result as _build

CLIP_TOL = 1e-7
_SOLVERS = ("daqp", "cvxpy")


def _priority_groups(priorities, n: int) -> list[np.ndarray]:
    if priorities is None:
        return [np.arange(n)]
    try:
        groups = [np.asarray(g, dtype=int).ravel() for g in priorities]
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"priorities must be a list of lists of axis indices; got {describe(priorities)}") from exc
    flat = np.concatenate(groups) if groups else np.zeros(0, int)
    if any(g.size == 0 for g in groups) or sorted(flat.tolist()) != list(range(n)):
        raise InputError(
            f"priorities must split the axes 0..{n - 1} into non-empty groups, each axis once; "
            f"got {[g.tolist() for g in groups]}")
    return groups


class Constrained:
    """Constrained allocator built once, called per demand.

    Parameters
    ----------
    B : (n, m) array_like
        Control effectiveness, n axes x m actuators.
    lower, upper : (m,) array_like or float
        Position limits (``lower == upper`` marks a failed, stuck actuator).
    weight : (m, m) array_like, optional
        ``W_u`` of the effort term ``||W_u (u - u_p)||`` (symmetric positive definite).
    axis_weight : (n, n) array_like, optional
        ``W_v`` of the moment term ``||W_v (B u - v)||`` (symmetric positive definite).
    preferred : (m,) array_like, optional
        ``u_p``, zero by default.
    priorities : list of lists of int, optional
        Axis groups in priority order (SLS only), e.g. ``[[0, 1], [2]]``.
    rate_limit : (m,) array_like or float, optional
        Rate limits (> 0, inf allowed); needs ``dt``.
    dt : float, optional
        Sample time for the rate limits.
    method : {"sls", "wls"}
    gamma : float
        WLS weight of the moment term.
    solver : {"daqp", "cvxpy"}
        Real-time path or the CVXPY/Clarabel reference.
    failed : (m,) array_like of bool, optional
        Failed actuators; each is held at 0 (or its limit nearest 0).
    """

    def __init__(self, B, lower, upper, *, weight=None, axis_weight=None, preferred=None, priorities=None,
                 rate_limit=None, dt=None, method: str = "sls", gamma: float = 1e6, solver: str = "daqp",
                 failed=None):
        B = checks.effectiveness(B)
        n, m = B.shape
        lower, upper = checks.limits(lower, upper, m)
        if failed is not None:
            mask = np.asarray(failed)
            if mask.shape != (m,) or mask.dtype != bool:
                raise ShapeError(f"failed must be a boolean mask of {m} entries; got {describe(mask)}")
            hold = np.clip(0.0, lower, upper)
            lower = np.where(mask, hold, lower)
            upper = np.where(mask, hold, upper)
        self.B, self.lower, self.upper = B, lower, upper
        self.fixed = upper - lower <= 0
        if method not in ("sls", "wls"):
            raise InputError(f"method must be 'sls' or 'wls'; got {method!r}")
        if solver not in _SOLVERS:
            raise InputError(f"solver must be one of {_SOLVERS}; got {solver!r}")
        if not (np.isfinite(gamma) and gamma > 0):
            raise InputError(f"gamma must be a positive finite number; got {gamma!r}")
        if method == "wls" and priorities is not None:
            raise InputError("priorities need method='sls' (WLS has a single moment term)")
        self.method, self.solver, self.gamma = method, solver, float(gamma)
        Wu = check_weight(weight, m, "weight")
        Wv = check_weight(axis_weight, n, "axis_weight")
        self.Wu = np.eye(m) if Wu is None else Wu
        self.Wv = np.eye(n) if Wv is None else Wv
        self.preferred = np.zeros(m) if preferred is None else as_vector("preferred", preferred, size=m)
        self.groups = _priority_groups(priorities, n)
        if rate_limit is not None:
            rate = np.asarray(rate_limit, dtype=float)
            rate = np.full(m, float(rate)) if rate.ndim == 0 else rate
            if rate.shape != (m,) or np.any(np.isnan(rate)) or np.any(rate <= 0):
                raise BoundsError(
                    f"rate_limit must be {m} positive numbers (inf allowed); got {describe(rate)}")
            if dt is None or not (np.isfinite(dt) and dt > 0):
                raise InputError(
                    f"dt must be a positive finite sample time when rate_limit is given; got {dt!r}")
            self.step = rate * float(dt)
        else:
            self.step = None
        # Level k rows are T_k B and its target T_k v, T_k = W_v[g, g] on the group's axes.
        levels_T = []
        for g in self.groups:
            T = np.zeros((g.size, n))
            T[:, g] = self.Wv[np.ix_(g, g)]
            levels_T.append(T)
        self.levels_T = levels_T
        Hu = self.Wu.T @ self.Wu
        self._reference = None
        self._fast = None
        if solver == "daqp":
            try:
                if method == "sls":
                    self._fast = DaqpSLS(B, levels_T, Hu, self.preferred, self.fixed, self.lower, self.upper)
                else:
                    self._fast = DaqpWLS(B, self.Wv, Hu, self.preferred, self.gamma, self.fixed)
            except SolveFailed:
                self._fast = None
        if self._fast is None:
            self._reference = self._build_reference()
        self._clip_tol = CLIP_TOL * (1.0 + (upper - lower))
        self._clip_tol2 = float(np.min(self._clip_tol)) ** 2
        # A feasible exact attempt meets every axis when the rows have full rank.
        self._exact_means_met = isinstance(self._fast, DaqpSLS) and self._fast.r == n
        self._v_shape = (n,)
        self._lower_list, self._upper_list = self.lower.tolist(), self.upper.tolist()
        self._r_buf = np.zeros(n)

    def _build_reference(self):
        if self.method == "sls":
            return CvxpySLS(self.B, self.levels_T, self.Wu, self.preferred)
        return CvxpyWLS(self.B, self.Wv, self.Wu, self.preferred, self.gamma)

    @property
    def reference(self):
        """The CVXPY reference solver (built on first use)."""
        if self._reference is None:
            self._reference = self._build_reference()
        return self._reference

    def limits(self, u_prev=None) -> tuple[np.ndarray, np.ndarray]:
        """The box of one call: position limits intersected with the rate limits from ``u_prev``."""
        return checks.rate_box(self.lower, self.upper, self.step, u_prev, self.fixed)

    def __call__(self, v, u_prev=None) -> AllocationResult:
        """Allocate the demand ``v`` (n,), with rate limits from ``u_prev`` (m,) if given."""
        B = self.B
        # Cheap per-call checks (everything else was validated in __init__): shape, then
        # finiteness from one sum over a Python list (a NaN/Inf entry makes it non-finite;
        # a finite sum that overflowed is re-checked entry by entry by checks.demand).
        v = np.asarray(v, dtype=float)
        if v.shape != self._v_shape:
            v = checks.demand(v, B.shape[0])
        vl = v.tolist()
        if not math.isfinite(sum(vl)):
            v = checks.demand(v, B.shape[0])
        if u_prev is None or self.step is None:
            lo, hi = self.lower, self.upper
        else:
            lo, hi = self.limits(u_prev)
        solver = self.solver
        u = u_fast = None
        exact = None
        unclipped = False
        if self._fast is not None:
            try:
                u, iters, exact = self._fast.solve(v, lo, hi)
            except SolveFailed:
                u = None
            if u is not None:
                u_fast = u
                # Box test on Python floats (cheaper than two ufuncs on tiny arrays); only an
                # answer outside the box is clipped, and only if DAQP's primal tolerance
                # (1e-11) explains the excess; anything larger is a failure.
                lr = self._fast.last_residual
                if lr is not None and lr[0] is u and lr[3]:
                    unclipped = True  # the explicit route certified this u inside the box
                else:
                    ul = u.tolist()
                    if lo is self.lower:
                        lol, hil = self._lower_list, self._upper_list
                    else:
                        lol, hil = lo.tolist(), hi.tolist()
                    unclipped = all(map(_le, lol, ul)) and all(map(_le, ul, hil))
                if not unclipped:
                    uc = np.minimum(u, hi)
                    np.maximum(uc, lo, out=uc)
                    d = uc - u
                    u = uc if np.dot(d, d) <= self._clip_tol2 else None
            if u is None:
                solver = "daqp->cvxpy"
        if u is None:
            # The reference answer is KKT-refined (exact) when ``refined``; the status
            # below is computed from this final u.
            u, iters, refined = self.reference.solve(v, lo, hi)
            uc = np.minimum(np.maximum(u, lo), hi)
            if not np.all(np.isfinite(u)) or (np.abs(uc - u) > self._clip_tol).any():
                raise SolverError("the CVXPY reference returned u outside the limits")
            u = uc
            exact = None
            unclipped = False
            fallback = solver == "daqp->cvxpy"
            solver = "daqp->cvxpy" if fallback else "cvxpy-clarabel"
            if not refined:
                # never seen in the tests; the interior-point answer (~1e-8) is flagged, not hidden
                solver += "-unrefined"
            if fallback and isinstance(self._fast, DaqpSLS) and self._fast.single:
                # The fast path's own active-set polish (single level) where it certifies;
                # otherwise the reference's refinement stands.
                try:
                    up = self._fast.polish(u, v, lo, hi)
                    uc = np.minimum(np.maximum(up, lo), hi)
                    if not (np.abs(uc - up) > self._clip_tol).any():
                        u, solver = uc, "daqp->cvxpy+polish"
                except SolveFailed:
                    pass
        if exact is True and self._exact_means_met:
            status = "exact"
        elif unclipped and self._fast.last_residual is not None and self._fast.last_residual[0] is u_fast:
            # the warm route already has B u - v for this very u (unclipped): same test, no recompute
            _, r, vmax, _ = self._fast.last_residual  # r: B u - v as a list
            status = "exact" if max(map(abs, r), default=0.0) <= 1e-8 * max(1.0, vmax) else "saturated"
        else:
            # max |B u - v| against exact_tolerance(v) = 1e-8 max(1, max |v|), on Python floats
            # (n is small; numpy reductions cost microseconds each on tiny arrays).
            r = self._r_buf
            B.dot(u, out=r)
            r -= v
            tol = 1e-8 * max(1.0, max(map(abs, vl))) if vl else 1e-8
            status = "exact" if max(map(abs, r.tolist()), default=0.0) <= tol else "saturated"
        return _build(u, status, iters, solver, B, v, self.lower, self.upper, lo, hi)
