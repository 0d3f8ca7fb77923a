"""Weighted minimum-norm allocation ``u = B_W^+ v`` (thesis eq. 2.12, 3.17).

For ``B`` of full row rank the allocator is the library's one weighted
pseudo-inverse, :func:`overactuated.linalg.weighted_pinv`. When ``B`` is rank
deficient or nearly so (axes that can no longer be reached independently, e.g.
after an actuator failure), a deterministic truncated SVD of the weight-scaled
matrix ``B L`` (``W = L L^T``, Cholesky) drops the singular directions below
``rtol * sigma_max`` and reports them in :attr:`MinimumNorm.unreachable`:

    B L = U S V^T,   P = L V_r S_r^{-1} U_r^T,

so ``u = P v`` is the weighted least-squares, minimum ``u^T W^{-1} u`` solution of
``B u ~ v`` restricted to the reachable axes; no gain exceeds
``||L|| / (rtol * sigma_max)``.
"""

from __future__ import annotations

import numpy as np

from ..errors import RankError
from ..linalg import RANK_RTOL, check_weight, weighted_pinv
from . import checks


def truncated_pinv(B: np.ndarray, weight=None, *, rtol: float = RANK_RTOL):
    """Weighted pseudo-inverse with singular directions below ``rtol`` dropped.

    Parameters
    ----------
    B : (n, m) ndarray
    weight : (m, m) array_like, optional
        Symmetric positive definite ``W`` of ``B_W^+ = W B^T (B W B^T)^{-1}``.
    rtol : float
        Relative singular-value threshold of ``B L`` (``W = L L^T``).

    Returns
    -------
    P : (m, n) ndarray
    rank : int
    unreachable : (n, n - rank) ndarray
        Orthonormal axis directions that ``P`` does not serve (sign fixed so that the
        entry of largest magnitude is positive, for determinism).
    """
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    W = check_weight(weight, m)
    L = np.eye(m) if W is None else np.linalg.cholesky(W)
    U, s, Vt = np.linalg.svd(B @ L, full_matrices=True)
    smax = s[0] if s.size else 0.0
    rank = int(np.sum(s > rtol * smax)) if smax > 0 else 0
    if rank == n:
        try:
            return weighted_pinv(B, W), n, np.zeros((n, 0))
        except RankError:
            pass
    Ur, sr, Vr = U[:, :rank], s[:rank], Vt[:rank].T
    P = L @ (Vr / sr) @ Ur.T
    lost = U[:, rank:].copy()
    if lost.size:
        idx = np.argmax(np.abs(lost), axis=0)
        lost *= np.sign(lost[idx, np.arange(lost.shape[1])])
    return P, rank, lost


class MinimumNorm:
    """Weighted minimum-norm allocator ``u = B_W^+ v`` built once.

    Parameters
    ----------
    B : (n, m) array_like
        Control effectiveness (n axes, m actuators).
    weight : (m, m) array_like, optional
        Symmetric positive definite ``W`` (thesis eq. 2.12): ``u`` minimises
        ``u^T W^{-1} u`` subject to ``B u = v``. Identity if omitted.
    rtol : float
        Singular directions of ``B L`` below ``rtol * sigma_max`` are dropped (see the
        module docstring); ``unreachable`` lists them.

    Attributes
    ----------
    matrix : (m, n) ndarray
        The allocation matrix ``P``.
    rank : int
        Number of independently reachable axis directions.
    unreachable : (n, n - rank) ndarray
        Orthonormal axis directions dropped (empty for full row rank).

    Notes
    -----
    Called with one demand ``(n,)`` it returns ``(m,)``; with a batch ``(N, n)`` it
    returns ``(N, m)`` with one matrix product. Limits are not considered (see
    :class:`~overactuated.allocation.Constrained`).
    """

    def __init__(self, B, weight=None, *, rtol: float = RANK_RTOL):
        self.B = checks.effectiveness(B)
        self.matrix, self.rank, self.unreachable = truncated_pinv(self.B, weight, rtol=rtol)
        self._Pt = np.ascontiguousarray(self.matrix.T)

    @property
    def full_rank(self) -> bool:
        """Whether every axis is reachable."""
        return self.rank == self.B.shape[0]

    def __call__(self, v) -> np.ndarray:
        n = self.B.shape[0]
        arr = np.asarray(v, dtype=float)
        if arr.ndim == 1:
            return self.matrix @ checks.demand(arr, n)
        return checks.demands(arr, n) @ self._Pt
