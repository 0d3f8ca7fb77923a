"""The CVXPY reference path of :class:`~overactuated.allocation.Constrained`.

Every problem is built once with ``cp.Parameter`` s (DPP) and re-solved with
Clarabel at tight tolerances. It is the reference the fast path is tested
against, and its fallback.

SLS levels: level k minimises ``||T_k B u - T_k v||^2`` within the box, subject to
the levels above held at their achieved values ``y_j`` to within ``delta`` (a
polyhedral relaxation that keeps the problem feasible when ``y_j`` carries the
interior-point round-off); a last problem minimises ``||W_u (u - u_p)||^2``.
WLS uses a residual variable and divides the objective by gamma,
``min ||W_u (u - u_p)||^2 / gamma + ||r||^2, r = W_v (B u - v)``, so that the
objective is O(1) and the interior-point tolerances are meaningful (fed the raw
Hessian with gamma = 1e6, Clarabel and OSQP return u wrong by up to O(1)).
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

from ..errors import SolverError

CLARABEL = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11, "tol_ktratio": 1e-9,
            "max_iter": 500}
_OK = {cp.OPTIMAL, cp.OPTIMAL_INACCURATE}


def _solve(prob: cp.Problem) -> int:
    try:
        with warnings.catch_warnings():
            # "optimal_inaccurate" is accepted; the caller clips and verifies the answer.
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.CLARABEL, **CLARABEL)
    except cp.error.SolverError as exc:
        raise SolverError(f"Clarabel failed on the allocation problem: {exc}") from exc
    if prob.status not in _OK:
        raise SolverError(f"Clarabel returned status {prob.status!r} on the allocation problem")
    return int(prob.solver_stats.num_iters or 0)


class CvxpySLS:
    """Lexicographic levels with CVXPY (see the module docstring)."""

    def __init__(self, B, levels_T, Wu, up, delta: float = 1e-8):
        n, m = B.shape
        self.levels_T = levels_T
        self.levels_C = [T @ B for T in levels_T]
        self.u = cp.Variable(m)
        self.lo = cp.Parameter(m)
        self.hi = cp.Parameter(m)
        self.d = [cp.Parameter(T.shape[0]) for T in levels_T]
        self.y = [cp.Parameter(T.shape[0]) for T in levels_T]
        self.delta = delta
        self.tol = [cp.Parameter(T.shape[0], nonneg=True) for T in levels_T]
        box = [self.u >= self.lo, self.u <= self.hi]
        self.problems = []
        for k, C in enumerate(self.levels_C):
            held = [cp.abs(self.levels_C[j] @ self.u - self.y[j]) <= self.tol[j] for j in range(k)]
            self.problems.append(cp.Problem(cp.Minimize(cp.sum_squares(C @ self.u - self.d[k])), box + held))
        held = [cp.abs(self.levels_C[j] @ self.u - self.y[j]) <= self.tol[j] for j in range(len(levels_T))]
        self.final = cp.Problem(cp.Minimize(cp.sum_squares(Wu @ (self.u - up))), box + held)

    def solve(self, v, lo, hi):
        """Solve the levels; a level held too tightly for Clarabel is retried with 10x ``delta``."""
        self.lo.value = lo
        self.hi.value = hi
        for attempt in range(3):
            try:
                return self._solve_levels(v, lo, hi, self.delta * 10.0 ** attempt)
            except SolverError:
                if attempt == 2:
                    raise
        return None  # pragma: no cover

    def _solve_levels(self, v, lo, hi, delta):
        iters = 0
        for k, (T, C, prob) in enumerate(zip(self.levels_T, self.levels_C, self.problems)):
            self.d[k].value = T @ v
            iters += _solve(prob)
            uk = np.clip(self.u.value, lo, hi)
            self.y[k].value = C @ uk
            self.tol[k].value = delta * (1.0 + np.abs(self.y[k].value))
        iters += _solve(self.final)
        return np.asarray(self.u.value, dtype=float), iters, None


class CvxpyWLS:
    """QCAT's WLS with a residual variable and the objective scaled by 1/gamma."""

    def __init__(self, B, Wv, Wu, up, gamma):
        n, m = B.shape
        self.u = cp.Variable(m)
        r = cp.Variable(n)
        self.lo = cp.Parameter(m)
        self.hi = cp.Parameter(m)
        self.wv = cp.Parameter(n)
        self.Wv = Wv
        obj = cp.sum_squares(Wu @ (self.u - up)) / gamma + cp.sum_squares(r)
        cons = [r == (Wv @ B) @ self.u - self.wv, self.u >= self.lo, self.u <= self.hi]
        self.prob = cp.Problem(cp.Minimize(obj), cons)

    def solve(self, v, lo, hi):
        self.lo.value = lo
        self.hi.value = hi
        self.wv.value = self.Wv @ v
        iters = _solve(self.prob)
        return np.asarray(self.u.value, dtype=float), iters, None
