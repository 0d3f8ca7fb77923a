"""Smooth minimisation over the orthogonal group O(n).

Used by the "min-gain" targets of first- and second-order EsA, which minimise a
gain norm over orthonormal modal matrices.

Method: around an anchor ``Q0`` we parametrise ``Q = Q0 C(S)`` with the Cayley
transform ``C(S) = (I - S)^{-1} (I + S)`` of a skew-symmetric ``S`` and run
L-BFGS on the n(n-1)/2 free entries of ``S``. The gradient is exact: from
``dC = 2 (I - S)^{-1} dS (I - S)^{-1}`` and ``(I - S)^{-T} = (I + S)^{-1}``,

    df/dS = 2 (I + S)^{-1} Q0^T G (I + S)^{-1},

projected onto skew matrices (``G`` the Euclidean gradient of ``f`` at ``Q``).
The Cayley map misses rotations with an eigenvalue -1 and distorts far from
``S = 0``, so the anchor is moved to the current point after each L-BFGS run
until a run makes no progress. Cayley keeps ``det Q = det Q0``; the two
components of O(n) are reached through the starting points.

With a Euclidean Hessian-vector product ``hess(Q, V)`` the optimiser is instead
a Riemannian trust-region Newton method (Absil, Baker and Gallivan 2007) with
the second-order retraction ``Q cayley(X / 2)`` (= ``Q expm(X)`` to second
order) and a truncated, optionally preconditioned, Steihaug-Toint CG inner
solver. In the chart ``X -> f(Q expm(X))`` (X skew) the gradient is
``skew(Q^T G)`` and the Hessian ``skew(Q^T H_E[Q X]) - skew((Q^T G X + X Q^T G) / 2)``.
Newton steps converge quadratically where L-BFGS crawls on badly scaled
problems (e.g. minimum-gain targets with widely spread poles).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize


@dataclass(frozen=True)
class OrthogonalOptimum:
    """Result of :func:`minimize_orthogonal`.

    Attributes
    ----------
    Q : (n, n) ndarray
        Best orthogonal matrix found.
    value : float
        Objective at ``Q``.
    start_values : tuple of float
        Objective at each starting point (before optimisation).
    final_values : tuple of float
        Objective reached from each starting point.
    iterations : int
        Total L-BFGS iterations over all starts.
    """

    Q: np.ndarray
    value: float
    start_values: tuple
    final_values: tuple
    iterations: int


def cayley(S: np.ndarray) -> np.ndarray:
    """Cayley transform ``(I - S)^{-1} (I + S)`` of a skew-symmetric matrix."""
    eye = np.eye(S.shape[0])
    return np.linalg.solve(eye - S, eye + S)


def nearest_orthogonal(X: np.ndarray) -> np.ndarray:
    """Polar factor ``U V^T`` of ``X = U Sigma V^T`` (orthogonal Procrustes)."""
    U, _, Vt = np.linalg.svd(X)
    return U @ Vt




def minimize_orthogonal(
    fun: Callable[[np.ndarray], tuple[float, np.ndarray]],
    starts: Sequence[np.ndarray],
    *,
    maxiter: int = 3000,
    rtol: float = 1e-12,
    rounds: int = 20,
    hess: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    precond: Callable[[np.ndarray], np.ndarray] | None = None,
) -> OrthogonalOptimum:
    """Minimise ``fun`` over orthogonal matrices from several starting points.

    Parameters
    ----------
    fun : callable
        ``fun(Q) -> (f, G)``: value and Euclidean gradient ``df/dQ`` (n x n).
    starts : sequence of (n, n) arrays
        Starting points; each is projected to the nearest orthogonal matrix.
    maxiter : int
        L-BFGS iterations per anchor.
    rtol : float
        A re-anchored run stops the start once it improves ``f`` by less than
        ``rtol * max(1, |f|)``.
    rounds : int
        Maximum re-anchorings per start.
    hess : callable, optional
        ``hess(Q, V) -> H_E[V]``: the Euclidean Hessian of ``f`` at ``Q`` applied
        to ``V`` (n x n). If given, the trust-region Newton method is used (with
        ``maxiter`` outer iterations per start; ``rounds`` is ignored) and a start
        stops when the Riemannian gradient norm falls below
        ``1e-3 sqrt(rtol) max(1, |f|)`` or a step improves ``f`` by less than
        ``rtol * max(1, |f|)`` with the model predicting no more.
    precond : callable, optional
        With ``hess``: ``precond(Q) -> D``, either an n x n array of positive
        numbers, an estimate of the diagonal of the Hessian in the skew
        coordinates at ``Q`` (``X_ij -> D_ij X_ij``), or a callable applying an
        approximate inverse Hessian (symmetric positive definite) to a skew
        matrix. The inner CG is preconditioned with it.

    Returns
    -------
    OrthogonalOptimum
        The best point over all starts (never worse than the best start).
    """
    starts = [nearest_orthogonal(np.asarray(Q0, dtype=float)) for Q0 in starts]
    if starts[0].shape[0] < _SINGLE_THREAD_BELOW:
        # Tiny LAPACK calls gain nothing from threads, and a threaded OpenBLAS on a
        # busy machine stalls them by orders of magnitude (measured: 3.7 s with one
        # thread vs 200 s with two on the n = 12 Procrustes test).
        from threadpoolctl import threadpool_limits

        with threadpool_limits(1):
            return _minimize(fun, starts, maxiter, rtol, rounds, hess, precond)
    return _minimize(fun, starts, maxiter, rtol, rounds, hess, precond)


_SINGLE_THREAD_BELOW = 64


def _minimize(fun, starts, maxiter, rtol, rounds, hess, precond):
    if hess is not None:
        return _minimize_trust_region(fun, hess, precond, starts, maxiter=maxiter, rtol=rtol)
    n = starts[0].shape[0]
    eye = np.eye(n)
    iu = np.triu_indices(n, 1)
    best_Q, best_f = None, np.inf
    start_vals, final_vals, total_it = [], [], 0
    for Q0 in starts:
        f0 = float(fun(Q0)[0])
        start_vals.append(f0)
        Q, fQ = Q0, f0
        if n == 1 or len(iu[0]) == 0:
            final_vals.append(fQ)
            if fQ < best_f:
                best_Q, best_f = Q, fQ
            continue
        for _ in range(rounds):
            anchor = Q

            def obj(s, anchor=anchor):
                S = np.zeros((n, n))
                S[iu] = s
                S = S - S.T
                lu_m = sla.lu_factor(eye - S, check_finite=False)
                Qs = anchor @ sla.lu_solve(lu_m, eye + S, check_finite=False)
                f, G = fun(Qs)
                # I + S = (I - S)^T for skew S: one LU serves both inverses
                inner = sla.lu_solve(lu_m, anchor.T @ G, check_finite=False, trans=1)
                D = 2.0 * sla.lu_solve(lu_m, inner.T, check_finite=False).T
                # D = 2 (I+S)^{-1} anchor^T G (I+S)^{-1}; dS_ij = D_ij - D_ji on the upper part
                return float(f), (D - D.T)[iu]

            res = minimize(obj, np.zeros(len(iu[0])), jac=True, method="L-BFGS-B",
                           options={"maxiter": maxiter, "ftol": 1e-15, "gtol": 1e-12,
                                    "maxcor": 30})
            total_it += int(res.nit)
            S = np.zeros((n, n))
            S[iu] = res.x
            S = S - S.T
            Qn = nearest_orthogonal(anchor @ cayley(S))
            fn = float(fun(Qn)[0])
            improved = fQ - fn
            if fn < fQ:
                Q, fQ = Qn, fn
            if improved <= rtol * max(1.0, abs(fQ)):
                break
        final_vals.append(fQ)
        if fQ < best_f:
            best_Q, best_f = Q, fQ
    return OrthogonalOptimum(best_Q, best_f, tuple(start_vals), tuple(final_vals), total_it)


def _skew(X: np.ndarray) -> np.ndarray:
    return 0.5 * (X - X.T)


def _truncated_cg(grad, hvp, pinv, radius, *, maxinner, kappa=0.1, theta=1.0):
    """Steihaug-Toint truncated CG for ``min <g, e> + <e, H e>/2, ||e||_P <= radius``.

    Returns the step, ``H e``, and whether the boundary (or negative curvature)
    was reached. Norms of the trust region are in the preconditioner's metric.
    """
    eta = np.zeros_like(grad)
    Heta = np.zeros_like(grad)
    r = grad
    z = pinv(r)
    rz = float(np.vdot(r, z))
    d = -z
    e_Pe, e_Pd, d_Pd = 0.0, 0.0, rz
    r0 = np.sqrt(float(np.vdot(r, r)))
    stop = r0 * min(kappa, r0 ** theta)
    for _ in range(maxinner):
        Hd = hvp(d)
        dHd = float(np.vdot(d, Hd))
        alpha = rz / dHd if dHd > 0 else np.inf
        e_Pe_new = e_Pe + 2 * alpha * e_Pd + alpha * alpha * d_Pd
        if dHd <= 0 or e_Pe_new >= radius * radius:
            tau = (-e_Pd + np.sqrt(e_Pd * e_Pd + d_Pd * (radius * radius - e_Pe))) / d_Pd
            return eta + tau * d, Heta + tau * Hd, True
        eta = eta + alpha * d
        Heta = Heta + alpha * Hd
        e_Pe = e_Pe_new
        r = r + alpha * Hd
        if np.sqrt(float(np.vdot(r, r))) <= stop:
            break
        z = pinv(r)
        rz_new = float(np.vdot(r, z))
        beta = rz_new / rz
        rz = rz_new
        d = -z + beta * d
        e_Pd = beta * (e_Pd + alpha * d_Pd)
        d_Pd = rz + beta * beta * d_Pd
    return eta, Heta, False


def _minimize_trust_region(fun, hess, precond, starts, *, maxiter, rtol):
    """Riemannian trust-region Newton from each start (see the module docstring)."""
    n = starts[0].shape[0]
    best_Q, best_f = None, np.inf
    start_vals, final_vals, total_it = [], [], 0
    eye = np.eye(n)
    for Q in starts:
        f, G = fun(Q)
        f = float(f)
        start_vals.append(f)
        if n > 1:
            radius = None
            for _ in range(maxiter):
                total_it += 1
                Gt = Q.T @ G
                grad = _skew(Gt)
                gnorm = np.sqrt(float(np.vdot(grad, grad)))
                if gnorm <= 1e-3 * np.sqrt(rtol) * max(1.0, abs(f)):
                    break
                P = None if precond is None else precond(Q)
                if P is None:
                    def pinv(R):
                        return R
                elif callable(P):
                    pinv = P
                else:
                    D = np.asarray(P, dtype=float)
                    D = 0.5 * (D + D.T)
                    D = np.maximum(D, 1e-12 * max(D.max(), 1e-300))

                    def pinv(R, D=D):
                        return R / D

                if radius is None:
                    # the size of a preconditioned gradient step, in the trust region's metric
                    radius = max(np.sqrt(float(np.vdot(grad, pinv(grad)))), 1e-8)

                def hvp(X, Q=Q, Gt=Gt):
                    return _skew(Q.T @ hess(Q, Q @ X)) - 0.5 * _skew(Gt @ X + X @ Gt)

                eta, Heta, boundary = _truncated_cg(grad, hvp, pinv, radius,
                                                    maxinner=max(n * (n - 1) // 2, 1))
                model = float(np.vdot(grad, eta)) + 0.5 * float(np.vdot(eta, Heta))
                half = 0.5 * eta
                Qn = Q @ np.linalg.solve(eye - half, eye + half)
                fn, Gn = fun(Qn)
                fn = float(fn)
                rho = (f - fn) / -model if model < 0 else -np.inf
                if rho < 0.25:
                    radius *= 0.5
                elif rho > 0.75 and boundary:
                    radius *= 2.0
                if rho > 0.1 and fn < f:
                    small = f - fn <= rtol * max(1.0, abs(f)) and -model <= rtol * max(1.0, abs(f))
                    Q, f, G = Qn, fn, Gn
                    if small:
                        break
                elif radius < 1e-14:
                    break
            Q = nearest_orthogonal(Q)
            f = float(fun(Q)[0])
        final_vals.append(f)
        if f < best_f:
            best_Q, best_f = Q, f
    best_start = int(np.argmin(start_vals))
    if start_vals[best_start] < best_f:
        best_Q, best_f = starts[best_start], start_vals[best_start]
    return OrthogonalOptimum(best_Q, best_f, tuple(start_vals), tuple(final_vals), total_it)
