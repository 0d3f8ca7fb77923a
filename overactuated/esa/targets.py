"""Orthonormal target modal matrices for first-order EsA (thesis II.B.1).

With rank(B) = n every closed loop ``A_cl = Q T Q^T`` (Q orthogonal, T the real
block-diagonal normal form of the poles) is assigned exactly by the weighted
minimum-norm gain ``K = B_W^+ (A - A_cl)`` (Lemma II.1, eq. 2.12). The gain
depends on Q; this module holds the choices of Q:

- :func:`range_of_b`: ``U`` of the SVD of ``B`` (the thesis' preferred choice);
- :func:`nearest_open_loop`: polar factor of the open-loop modal matrix
  (Juang and Maghami; eq. 2.17);
- :func:`min_gain_target`: the minimiser of ``||W^{-1/2} K||_F`` over O(n)
  (erratum 4 of THESIS-NOTES: the thesis' eq. 2.16 minimises ``||B G||``, not the
  gain, and leaves the optimum open).

The objective. With ``G = B W B^T`` and ``P = B_W^+ = W B^T G^{-1}``,
``K^T W^{-1} K = R^T G^{-1} R`` for ``R = A - Q T Q^T``, so

    f(Q) = ||W^{-1/2} K||_F^2 = tr(R^T M R),   M = (B W B^T)^{-1},

the norm that ``B_W^+`` minimises for a fixed closed loop (``||K||_F`` for W = I).
Its Euclidean gradient is ``-2 (M R Q T^T + R^T M Q T)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..linalg import weighted_pinv
from ..validation import conjugate_pairs
from .orthogonal import minimize_orthogonal, nearest_orthogonal


def real_block_form(poles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real normal form ``T`` of a spectrum and the unitary eigenvectors of ``T``.

    Pole ``k`` sits on index ``k``: a real pole gives ``T[k, k] = poles[k]``; a
    conjugate pair ``(i, j)`` with ``poles[i] = sigma + i omega`` (omega > 0) gives
    ``T[i, i] = T[j, j] = sigma``, ``T[i, j] = omega``, ``T[j, i] = -omega``
    (the 2x2 block ``[[sigma, omega], [-omega, sigma]]`` on rows/columns i, j;
    THESIS-NOTES, conventions). ``T`` is normal, so ``Q T Q^T`` is normal for any
    orthogonal Q, with eigenvectors ``Q V``.

    Returns
    -------
    T : (n, n) real ndarray
    V : (n, n) complex ndarray
        Unitary; ``T V[:, k] = poles[k] V[:, k]``: ``e_k`` for a real pole,
        ``(e_i + 1j e_j) / sqrt(2)`` and its conjugate for a pair.
    """
    poles = np.asarray(poles, dtype=complex)
    n = poles.size
    real_idx, pairs = conjugate_pairs(poles)
    T = np.zeros((n, n))
    V = np.zeros((n, n), dtype=complex)
    T[real_idx, real_idx] = poles[real_idx].real
    V[real_idx, real_idx] = 1.0
    if pairs:
        i, j = np.array(pairs).T
        sigma, omega = poles[i].real, poles[i].imag
        T[i, i] = sigma
        T[j, j] = sigma
        T[i, j] = omega
        T[j, i] = -omega
        r = np.sqrt(0.5)
        V[i, i] = r
        V[j, i] = 1j * r
        V[i, j] = r
        V[j, j] = -1j * r
    return T, V


def range_of_b(B: np.ndarray) -> np.ndarray:
    """Left singular vectors of ``B`` (n x n), column k carrying pole k (thesis II.B.1)."""
    return np.linalg.svd(B, full_matrices=True)[0]


def nearest_open_loop(A: np.ndarray) -> np.ndarray:
    """Orthogonal matrix nearest to the open-loop modal matrix (Juang and Maghami).

    The eigenvectors of ``A`` are sorted by increasing real part of their
    eigenvalue (ties: positive imaginary part first); a conjugate pair
    contributes the real basis ``[Re v, Im v]`` of its invariant plane. Columns
    are scaled to unit norm and the polar factor ``U_E V_E^T`` of the resulting
    real matrix ``E = U_E Sigma_E V_E^T`` is returned (eq. 2.17). Column k
    carries pole k of the requested spectrum.
    """
    lam, E = np.linalg.eig(A)
    # LAPACK returns exact conjugate pairs for real A: keep one member of each pair.
    keep = np.flatnonzero(lam.imag >= 0)
    keep = keep[np.lexsort((-lam[keep].imag, lam[keep].real))]
    n = lam.size
    cols = []
    for k in keep:
        if lam[k].imag > 0:
            cols += [E[:, k].real, E[:, k].imag]
        else:
            cols.append(E[:, k].real)
    X = np.column_stack(cols[:n])
    X = X / np.maximum(np.linalg.norm(X, axis=0, keepdims=True), np.finfo(float).tiny)
    return nearest_orthogonal(X)


def gain_metric(B: np.ndarray, weight: np.ndarray | None) -> np.ndarray:
    """``M = (B W B^T)^{-1} = P^T W^{-1} P`` with ``P = B_W^+``.

    Then ``||W^{-1/2} B_W^+ R||_F^2 = tr(R^T M R)`` (module docstring). Built from
    :func:`~overactuated.linalg.weighted_pinv` (QR, no normal equations), which also
    raises :class:`~overactuated.errors.RankError` when ``B`` lacks full row rank.
    """
    P = weighted_pinv(B, weight)
    N = P.T @ P if weight is None else P.T @ sla.cho_solve(sla.cho_factor(weight), P)
    return 0.5 * (N + N.T)


class _BlockT:
    """Products with the real normal form T (at most two nonzeros per column) in O(n^2)."""

    def __init__(self, T: np.ndarray):
        self.t = np.diag(T).copy()
        off = T - np.diag(self.t)
        # partner index of each column (itself for a real pole) and the off-diagonal entry
        self.p = np.where(np.any(off != 0, axis=0), np.argmax(off != 0, axis=0), np.arange(T.shape[0]))
        idx = np.arange(T.shape[0])
        self.o = off[self.p, idx]          # T[p[j], j]
        self.ot = off[idx, self.p]         # T[j, p[j]]
        self.symmetric = not np.any(off)

    def right(self, V):
        """``V @ T``."""
        return V * self.t + V[:, self.p] * self.o

    def right_t(self, V):
        """``V @ T.T``."""
        return V * self.t + V[:, self.p] * self.ot


def gain_objective(A: np.ndarray, Mmat: np.ndarray, T: np.ndarray):
    """``fun(Q) -> (f, grad)`` with ``f = tr(R^T M R)``, ``R = A - Q T Q^T``."""
    bt = _BlockT(T)

    def fun(Q):
        QT = bt.right(Q)
        R = A - QT @ Q.T
        MR = Mmat @ R
        f = float(np.vdot(R, MR))
        G = -2.0 * (MR @ bt.right_t(Q) + R.T @ (Mmat @ QT))
        return f, G
    return fun


def gain_hessian(A: np.ndarray, Mmat: np.ndarray, T: np.ndarray):
    """Euclidean Hessian-vector product ``hess(Q, V)`` of :func:`gain_objective`.

    With ``dR = -(V T Q^T + Q T V^T)``:
    ``H[V] = -2 (M dR Q T^T + M R V T^T + dR^T M Q T + R^T M V T)``.
    The products that depend on Q only are cached for repeated calls at one Q
    (the inner CG of the trust-region method).
    """
    bt = _BlockT(T)
    cache = {}

    def hess(Q, V):
        if cache.get("Q") is not Q:
            QT = bt.right(Q)
            R = A - QT @ Q.T
            MR = Mmat @ R
            cache.update(Q=Q, QT=QT, QTt=bt.right_t(Q), MR=MR, MQT=Mmat @ QT)
        c = cache
        VT = bt.right(V)
        X = VT @ Q.T
        dR = -(X + X.T) if bt.symmetric else -(X + c["QT"] @ V.T)
        return -2.0 * (Mmat @ (dR @ c["QTt"]) + c["MR"] @ bt.right_t(V)
                       + dR.T @ c["MQT"] + c["MR"].T @ VT)
    return hess


def gain_preconditioner(Mmat: np.ndarray, T: np.ndarray):
    """Approximate inverse of the Gauss-Newton Hessian in the skew chart ``Q expm(X)``.

    For diagonal ``T = diag(t)`` the closed loop moves by ``[X, T] = D o X``
    (``D_ij = t_j - t_i``), and the Gauss-Newton part of the Hessian of
    ``f(Q expm(X))`` is ``H X = D o (M~ Y + Y M~)`` with ``Y = D o X`` and
    ``M~ = Q^T M Q``. Its inverse is approximated by solving the Lyapunov
    equation ``M~ Y + Y M~ = R / D`` through the eigenvectors of ``M~`` (O(n^3)
    per application) and returning ``Y / D``, which copes with an ill-conditioned
    ``B W B^T`` (square B) where a diagonal preconditioner does not. For 2x2
    blocks ``t`` is their real part and ``omega^2`` is added to ``D^2``; a small
    floor keeps it definite where poles coincide (directions of invariance).
    """
    t = np.diag(T)
    w2 = np.sum(T * T, axis=1) - t * t
    spread = (t[:, None] - t[None, :]) ** 2 + w2[:, None] + w2[None, :]
    spread = spread + 1e-6 * max(float(spread.max()), 1e-300)
    n = T.shape[0]
    sign = np.where(np.arange(n)[:, None] < np.arange(n)[None, :], 1.0, -1.0)
    Dinv = sign / np.sqrt(spread)
    np.fill_diagonal(Dinv, 0.0)

    # M~ = Q^T M Q has the eigenvalues of M and eigenvectors Q^T U_M: one eigh only
    mu, U_M = np.linalg.eigh(Mmat)
    mu = np.maximum(mu, 1e-300)
    denom = mu[:, None] + mu[None, :]

    def precond(Q):
        U = Q.T @ U_M

        def apply(R):
            Z = R * Dinv
            Y = U @ (((U.T @ Z) @ U) / denom) @ U.T
            X = 0.5 * (Y + Y.T) * Dinv
            return 0.5 * (X - X.T)
        return apply
    return precond


def symmetric_start(A: np.ndarray, Mmat: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Start from the best symmetric closed loop, ignoring its spectrum.

    ``S0 = argmin_{S = S^T} tr((A - S)^T M (A - S))`` solves the Lyapunov equation
    ``M S + S M = M A + A^T M``. Its eigenvectors, sorted by eigenvalue, are put on
    the columns of the poles sorted by real part (a conjugate pair takes two
    neighbouring ones). For ``M = c I`` and real poles this is the exact optimum
    (Hoffman-Wielandt: the skew part of A is unreachable and sorted spectra pair
    best).
    """
    S0 = sla.solve_sylvester(Mmat, Mmat, Mmat @ A + A.T @ Mmat)
    _, V = np.linalg.eigh(0.5 * (S0 + S0.T))
    real_idx, pairs = conjugate_pairs(poles)
    # order pole indices by real part; a pair contributes its two indices together
    groups = [(poles[i].real, (int(i),)) for i in real_idx] + [(poles[i].real, (i, j)) for i, j in pairs]
    groups.sort(key=lambda g: g[0])
    positions = [p for _, idx in groups for p in idx]
    Q = np.empty_like(V)
    Q[:, positions] = V
    return Q


@dataclass(frozen=True)
class MinGainTarget:
    """Result of :func:`min_gain_target`.

    Attributes
    ----------
    Q : (n, n) ndarray
        Orthogonal minimiser found.
    value : float
        ``||W^{-1/2} K||_F`` at ``Q``.
    start_values : dict
        ``||W^{-1/2} K||_F`` of each named start (heuristic target).
    iterations : int
        Optimiser iterations over all starts.
    gradient : float
        Norm of the Riemannian gradient of ``f = value^2`` at ``Q`` relative to
        ``max(1, f)``: 1e-8 or less at a converged optimum; larger when the
        iteration cap stopped the trust region first (seen for square, badly
        conditioned B at n >= 200).
    """

    Q: np.ndarray
    value: float
    start_values: dict
    iterations: int
    gradient: float


def min_gain_target(A: np.ndarray, B: np.ndarray, poles: np.ndarray, weight=None, *,
                    T: np.ndarray | None = None, Mmat: np.ndarray | None = None) -> MinGainTarget:
    """Orthogonal Q minimising ``||W^{-1/2} B_W^+ (A - Q T Q^T)||_F`` (rank(B) = n).

    Multi-start :func:`~overactuated.esa.orthogonal.minimize_orthogonal` (exact
    gradients) from the heuristics: range of B, nearest open loop and the
    symmetric least-squares start (:func:`symmetric_start`). The Cayley chart
    keeps ``det Q``; when some pole is real, flipping its column changes the
    determinant and leaves ``Q T Q^T`` unchanged, so one component of O(n)
    suffices; with only conjugate pairs each start is also tried with one column
    flipped. Pole order is covered: O(n) contains the permutations.

    The result is never worse than the best start (checked).
    """
    if T is None:
        T = real_block_form(poles)[0]
    if Mmat is None:
        Mmat = gain_metric(B, weight)
    fun = gain_objective(A, Mmat, T)
    named = {"range-of-b": range_of_b(B), "nearest-open-loop": nearest_open_loop(A),
             "symmetric-least-squares": symmetric_start(A, Mmat, poles)}
    starts = list(named.values())
    if np.all(poles.imag != 0):
        flip = np.ones(A.shape[0])
        flip[-1] = -1.0
        starts += [Q * flip for Q in named.values()]
    hess, precond = gain_hessian(A, Mmat, T), gain_preconditioner(Mmat, T)
    opt = minimize_orthogonal(fun, starts, hess=hess, precond=precond, maxiter=_SCREEN_ITER)
    if _relative_gradient(fun, opt.Q) > 1e-6:
        # Square, badly conditioned B (B W B^T near singular) makes the path long:
        # continue only the best start rather than all of them.
        more = minimize_orthogonal(fun, [opt.Q], hess=hess, precond=precond, maxiter=_FINISH_ITER)
        if more.value < opt.value:
            opt = type(opt)(more.Q, more.value, opt.start_values, opt.final_values,
                            opt.iterations + more.iterations)
    start_values = {k: float(np.sqrt(max(v, 0.0))) for k, v in zip(named, opt.start_values)}
    best_start = min(opt.start_values)
    Q, fQ = opt.Q, opt.value
    if not fQ <= best_start:
        # minimize_orthogonal keeps the best start; this guards the contract.
        i = int(np.argmin(opt.start_values))
        Q, fQ = nearest_orthogonal(starts[i]), best_start
    return MinGainTarget(Q, float(np.sqrt(max(fQ, 0.0))), start_values, opt.iterations,
                         _relative_gradient(fun, Q))


_SCREEN_ITER = 500    # trust-region iterations per start
_FINISH_ITER = 5000   # for the best start when the screen did not converge


def _relative_gradient(fun, Q) -> float:
    """``||skew(Q^T G)||_F / max(1, f)``: the Riemannian gradient, relative."""
    f, G = fun(Q)
    Gt = Q.T @ G
    return float(np.linalg.norm(0.5 * (Gt - Gt.T))) / max(1.0, abs(f))
