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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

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

    Returns
    -------
    OrthogonalOptimum
        The best point over all starts (never worse than the best start).
    """
    starts = [nearest_orthogonal(np.asarray(Q0, dtype=float)) for Q0 in starts]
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
                lu_p = sla.lu_factor(eye + S, check_finite=False)
                inner = sla.lu_solve(lu_p, anchor.T @ G, check_finite=False)
                D = 2.0 * sla.lu_solve(lu_p, inner.T, check_finite=False, trans=1).T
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
