"""The CVXPY reference path of :class:`~overactuated.allocation.Constrained`.

Every problem is built once with ``cp.Parameter`` s (DPP) and re-solved with
Clarabel at tight tolerances; the interior-point answer then goes through an exact
KKT refinement (:func:`refine`). It is the reference the fast path is tested
against, and its fallback.

SLS levels: level k minimises ``||T_k B u - T_k v||^2`` within the box, subject to
the levels above held at their achieved values ``y_j`` to within ``delta`` (a
polyhedral relaxation that keeps the problem feasible when ``y_j`` carries the
interior-point round-off); a last problem minimises ``||W_u (u - u_p)||^2``.
WLS is written in the well-conditioned stacked form
``min ||W_u (u - u_p)||^2 + ||r||^2, r = sqrt(gamma) W_v (B u - v)`` (the residual
variable carries ``sqrt(gamma)``, so neither objective term is scaled by ``1/gamma``
or ``gamma``; fed the raw Hessian with gamma = 1e6, or the objective divided by
gamma, Clarabel leaves u undetermined by 1e-4 to O(1)).

Refinement: an interior-point answer is accurate to about 1e-8 (and the SLS
relaxation caps it there), short of the 1e-8 the allocation promises. The actuators
it shows on a bound are fixed there, the lexicographic least-squares problem over the
free ones is solved exactly (null-space method, one SVD per level); primal
active-set steps correct the set (an actuator leaving the box is fixed, a bound with a
wrong-signed multiplier freed), and the result is accepted only with a certificate:
inside the box and, at every level, KKT multipliers of the right sign for the bounds
(a bounded least squares over the multipliers, so degenerate active sets are handled).
A few thresholds for "on a bound" are tried; if none certifies, the clipped
interior-point answer is returned and ``refined`` reads False.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np
import scipy.linalg as sla
from scipy.optimize import lsq_linear

from ..errors import SolverError

CLARABEL = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11, "tol_ktratio": 1e-9,
            "max_iter": 500}
_OK = {cp.OPTIMAL, cp.OPTIMAL_INACCURATE}
# Relative distances to a bound below which an interior-point actuator is taken as on it.
_ACTIVE_TOLS = (1e-7, 1e-9, 1e-5, 1e-4)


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


def _face_solution(levels, lo, hi, at_lo, at_hi):
    """Exact lexicographic least squares with the actuators ``at_lo``/``at_hi`` on their bounds.

    The free actuators are ``z = z0 + N w``; each level's least squares fixes part of
    ``w`` (minimum-norm particular solution, null space of the projected rows), the
    last level (full column rank) fixes the rest.
    """
    u = np.where(at_lo, lo, np.where(at_hi, hi, 0.0))
    F = ~(at_lo | at_hi)
    z0 = np.zeros(int(F.sum()))
    N = np.eye(z0.size)
    for C, d in levels:
        if N.shape[1] == 0:
            break
        CF = C[:, F]
        CN = CF @ N
        rhs = d - C[:, ~F] @ u[~F] - CF @ z0
        # Rank relative to the level's own rows, not to CN: a level whose rows lie in the
        # span of the levels above leaves CN at round-off, which must not be inverted.
        Us, s, Vt = sla.svd(CN, full_matrices=True)
        k = int(np.sum(s > 1e-12 * max(1.0, np.linalg.norm(C, 2))))
        w = Vt[:k].T @ ((Us[:, :k].T @ rhs) / s[:k])
        z0 = z0 + N @ w
        N = N @ Vt[k:].T
    if N.shape[1]:
        return None  # the last level did not determine u (cannot happen with W_u > 0)
    u[F] = z0
    return u


def _kkt(levels, u, lo, hi, at_lo, at_hi):
    """KKT of every level: ``g_k + E_k^T mu - lam = 0``, lam >= 0 on lower, <= 0 on upper bounds.

    ``E_k`` stacks the rows of the levels above (held at their values). Returns
    ``(True, None)`` when certified, else ``(False, i)`` with ``i`` the actuator whose
    bound multiplier has the worst wrong sign (None if there is none to blame).
    The multipliers come from a bounded least squares, so degenerate active sets
    (dependent rows) are handled.
    """
    m = u.size
    fixed = lo >= hi
    A = np.flatnonzero(at_lo | at_hi)
    signed = ~fixed[A]
    lb_lam = np.where(signed & at_lo[A], 0.0, -np.inf)
    ub_lam = np.where(signed & at_hi[A], 0.0, np.inf)
    P = np.zeros((m, A.size))
    P[A, np.arange(A.size)] = 1.0
    E = np.zeros((0, m))
    for C, d in levels:
        g = C.T @ (C @ u - d)
        nC = np.linalg.norm(C, 2)
        scale = nC * (nC * np.max(np.abs(u), initial=1.0) + np.max(np.abs(d), initial=0.0) + 1.0)
        M = np.hstack([E.T, -P])
        if M.shape[1]:
            lb = np.concatenate([np.full(E.shape[0], -np.inf), lb_lam])
            ub = np.concatenate([np.full(E.shape[0], np.inf), ub_lam])
            nM = np.linalg.norm(M, 2)
            ok = False
            for method in ("bvls", "trf"):
                x = lsq_linear(M, -g, bounds=(lb, ub), method=method, tol=1e-15, lsmr_tol=None).x
                # Round-off of g and of M x (the multipliers of a degenerate level can be large).
                ok = np.max(np.abs(M @ x + g)) <= 1e-13 * (scale + nM * np.max(np.abs(x)))
                if ok:
                    break
        else:
            ok = np.max(np.abs(g)) <= 1e-13 * scale
        # A wrongly fixed actuator leaves a residual far above round-off.
        if not ok:
            if not A.size:
                return False, None
            lam = np.linalg.lstsq(M, -g, rcond=None)[0][E.shape[0]:]
            wrong = np.where(signed, np.maximum(lb_lam - lam, lam - ub_lam), 0.0)
            j = int(np.argmax(wrong))
            return False, (int(A[j]) if wrong[j] > 0 else None)
        E = np.vstack([E, C])
    return True, None


def refine(levels, u_ref, lo, hi):
    """Exact lexicographic optimum from an approximate one, or None if it cannot be certified.

    ``levels`` is a list of ``(C, d)`` minimised one after another over the box
    ``[lo, hi]`` (the last one with full column rank ``C``). The active set read from
    ``u_ref`` is corrected by primal active-set steps (a free actuator leaving the box is
    fixed on the bound it crosses, a bound with a wrong-signed multiplier is freed);
    only a certified answer (:func:`_kkt`) is returned.
    """
    m = lo.size
    span = 1.0 + (hi - lo)
    box_tol = 1e-12 * span
    fixed = lo >= hi
    for tol in _ACTIVE_TOLS:
        at_lo = fixed | (u_ref - lo <= tol * span)
        at_hi = ~at_lo & (hi - u_ref <= tol * span)
        seen = set()
        for _ in range(3 * m + 3):
            key = (at_lo.tobytes(), at_hi.tobytes())
            if key in seen:
                break
            seen.add(key)
            u = _face_solution(levels, lo, hi, at_lo, at_hi)
            if u is None or not np.all(np.isfinite(u)):
                break
            out = np.maximum(lo - u, u - hi)
            if np.any(out > box_tol):
                i = int(np.argmax(out))
                at_lo = at_lo.copy()
                at_hi = at_hi.copy()
                if u[i] < lo[i]:
                    at_lo[i] = True
                else:
                    at_hi[i] = True
                continue
            ok, i = _kkt(levels, u, lo, hi, at_lo, at_hi)
            if ok:
                return np.minimum(np.maximum(u, lo), hi)
            if i is None:
                break
            at_lo = at_lo.copy()
            at_hi = at_hi.copy()
            at_lo[i] = at_hi[i] = False
    return None


class CvxpySLS:
    """Lexicographic levels with CVXPY, then the exact refinement (see the module docstring)."""

    def __init__(self, B, levels_T, Wu, up, delta: float = 1e-8):
        n, m = B.shape
        self.levels_T = levels_T
        self.levels_C = [T @ B for T in levels_T]
        self.Wu = np.asarray(Wu, float)
        self.up = np.asarray(up, float)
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
        """Solve the levels and refine; returns ``(u, iterations, refined)``.

        A level held too tightly for Clarabel is retried with 10x ``delta``.
        """
        self.lo.value = lo
        self.hi.value = hi
        for attempt in range(3):
            try:
                u, iters = self._solve_levels(v, lo, hi, self.delta * 10.0 ** attempt)
                break
            except SolverError:
                if attempt == 2:
                    raise
        levels = [(C, T @ v) for T, C in zip(self.levels_T, self.levels_C)]
        levels.append((self.Wu, self.Wu @ self.up))
        ue = refine(levels, np.clip(u, lo, hi), lo, hi)
        return (u, iters, False) if ue is None else (ue, iters, True)

    def _solve_levels(self, v, lo, hi, delta):
        iters = 0
        for k, (T, C, prob) in enumerate(zip(self.levels_T, self.levels_C, self.problems)):
            self.d[k].value = T @ v
            iters += _solve(prob)
            uk = np.clip(self.u.value, lo, hi)
            self.y[k].value = C @ uk
            self.tol[k].value = delta * (1.0 + np.abs(self.y[k].value))
        iters += _solve(self.final)
        return np.asarray(self.u.value, dtype=float), iters


class CvxpyWLS:
    """QCAT's WLS in the stacked form (residual variable carrying sqrt(gamma)), then refined."""

    def __init__(self, B, Wv, Wu, up, gamma):
        n, m = B.shape
        sg = np.sqrt(gamma)
        self.u = cp.Variable(m)
        r = cp.Variable(n)
        self.lo = cp.Parameter(m)
        self.hi = cp.Parameter(m)
        self.wv = cp.Parameter(n)  # sqrt(gamma) W_v v
        self.Mv = sg * np.asarray(Wv, float)
        self.C = np.vstack([self.Mv @ B, Wu])
        self.up_term = np.asarray(Wu, float) @ np.asarray(up, float)
        obj = cp.sum_squares(Wu @ (self.u - up)) + cp.sum_squares(r)
        cons = [r == (self.Mv @ B) @ self.u - self.wv, self.u >= self.lo, self.u <= self.hi]
        self.prob = cp.Problem(cp.Minimize(obj), cons)

    def solve(self, v, lo, hi):
        """Solve and refine; returns ``(u, iterations, refined)``."""
        self.lo.value = lo
        self.hi.value = hi
        self.wv.value = self.Mv @ v
        iters = _solve(self.prob)
        u = np.asarray(self.u.value, dtype=float)
        levels = [(self.C, np.concatenate([self.Mv @ v, self.up_term]))]
        ue = refine(levels, np.clip(u, lo, hi), lo, hi)
        return (u, iters, False) if ue is None else (ue, iters, True)
